"""The HRP-2 clamp: its geometry (used by the MJCF generator) and its presets (applied at run time).

Hand frame (the body ``r_hand`` / ``l_hand``): origin at the wrist shock absorber, parallel to the
forearm's frame; the fingers point along -z. A bar (rung or stringer) lies along the hand's y axis
inside a rectangular cavity:

    z = PALM_FACE_Z          palm (fixed): the bar rests against it when the hand pulls
    x = +/- CAVITY_HALF_WIDTH side walls (fixed)
    z = PALM_FACE_Z - CAVITY_BASE_DEPTH   inner face of the moving jaw's lip when fully shut

The moving jaw (``RARM_JOINT6`` / ``LARM_JOINT6``) is a lip hinged at the +x wall's far end about
-y: a positive angle swings the lip away from the palm and opens the cavity's far side, through
which the bar enters. The jaw closes against a stop (the joint's lower limit); the stop angle sets
the clearance, the gap in which the closed clamp lets the bar move along the pull direction.

A hand pulled away from the bar (+z in the hand frame: the robot leaning back off the ladder)
presses the bar on the lip, which is the clamp's weak point, as on the real robot (seed paper,
IV-C): the lip opens once that pull exceeds the grip strength, the jaw servo's torque limit over
the lever arm ``JAW_LEVER_M``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from models.errors import InvalidRobotOptionError

PALM_FACE_Z = -0.06  # [m] in the hand frame
CAVITY_HALF_WIDTH = 0.0375  # [m] fits a 70 mm flat stringer across the clamp
CAVITY_BASE_DEPTH = 0.036  # [m] along the pull direction: fits the norms' thickest (35 mm) rung
WALL_THICKNESS = 0.01  # [m]
HAND_HALF_LENGTH_Y = 0.03  # [m] along the bar
LIP_THICKNESS = 0.01  # [m]
# The jaw's hinge: beyond the +x wall, level with the shut lip's mid-plane.
JAW_HINGE_X = CAVITY_HALF_WIDTH + WALL_THICKNESS
JAW_HINGE_Z = PALM_FACE_Z - CAVITY_BASE_DEPTH - LIP_THICKNESS / 2
JAW_LEVER_M = JAW_HINGE_X  # [m] hinge to the cavity's centre line, where the bar presses
GRIP_SITE_Z = PALM_FACE_Z - CAVITY_BASE_DEPTH / 2  # [m] the clamp frame: cavity centre

CLEARANCE_RANGE_M = (0.0, 0.03)
STRENGTH_RANGE_N = (10.0, 3000.0)



def shut_lip_gap_m(jaw_stop_rad: float) -> float:
    """[m] from the cavity's centre (the clamp frame) to the lip's inner face, the jaw at its
    stop ``jaw_stop_rad``."""
    return float(CAVITY_BASE_DEPTH / 2 + JAW_LEVER_M * np.sin(jaw_stop_rad))


def bar_free_travel_m(jaw_stop_rad: float, bar_size_m: float) -> float:
    """[m] a bar of ``bar_size_m`` along the pull direction can move in the shut clamp, from
    the palm to the lip (0 for a bar the cavity does not fit)."""
    return max(CAVITY_BASE_DEPTH / 2 + shut_lip_gap_m(jaw_stop_rad) - bar_size_m, 0.0)

# A rectangular bar fits the shut cavity when it leaves the jaw its stop, with this much [m]
# to spare across and along it. A square bar turned to fill it corner to corner holds the jaw
# open (the grasp is not confirmed) or strains the wrist as the jaw presses it into place:
# the firm clamp turned 0.8 rad on a 34.7 mm square rung stopped its jaw at 0.27 rad (stop
# 0.04) and its wrist pitch servo switched off (LadderMount-v0, tasks-v0 seed 1008).
FIT_MARGIN_M = 0.0


def shut_cavity_size_m(jaw_stop_rad: float) -> tuple[float, float]:
    """(across, along) [m]: the shut cavity from wall to wall (hand x) and from the palm to
    the lip at the jaw's stop ``jaw_stop_rad`` (hand z, the pull direction)."""
    return 2 * CAVITY_HALF_WIDTH, CAVITY_BASE_DEPTH / 2 + shut_lip_gap_m(jaw_stop_rad)


def box_bar_extent_m(depth_m: float, thickness_m: float, turn_rad):
    """(across, along) [m] the clamp's cavity that a rectangular bar fills (``depth_m``
    horizontal, ``thickness_m`` vertical, as the ladders' square and flat rungs), the clamp
    turned ``turn_rad`` (a float or an array) about the bar from mouth-level (hand x
    vertical, its pull direction horizontal)."""
    c, s = np.abs(np.cos(turn_rad)), np.abs(np.sin(turn_rad))
    return thickness_m * c + depth_m * s, depth_m * c + thickness_m * s


def box_bar_fit_turns(jaw_stop_rad: float, depth_m: float, thickness_m: float,
                      margin_m: float = FIT_MARGIN_M, step_rad: float = 1e-3
                      ) -> tuple[tuple[float, float], ...] | None:
    """The clamp's turns [rad] about a rectangular bar (see :func:`box_bar_extent_m`) at which
    the bar fits its shut cavity with ``margin_m`` to spare: intervals (low, high) within
    [-pi, pi], found on a ``step_rad`` grid and narrowed by a step at each end (so each holds
    only turns that fit); empty when none fits, None when every turn fits. A 34.7 mm square
    bar fits the firm clamp (38 mm from palm to lip) within 0.1 rad of face-on only; the
    hrp2_2014's (51 mm) takes any norm rung at any turn."""
    across, along = shut_cavity_size_m(jaw_stop_rad)
    turns = np.arange(-math.pi, math.pi + step_rad / 2, step_rad)
    bar_across, bar_along = box_bar_extent_m(depth_m, thickness_m, turns)
    fits = (bar_across <= across - margin_m) & (bar_along <= along - margin_m)
    if fits.all():
        return None
    edges = np.flatnonzero(np.diff(np.concatenate([[0], fits.astype(int), [0]])))
    intervals = []
    for start, stop in zip(edges[::2], edges[1::2]):  # runs of fitting turns [start, stop)
        low, high = turns[start] + step_rad, turns[stop - 1] - step_rad
        if low <= high:
            intervals.append((float(low), float(high)))
    return tuple(intervals)


def check_in_range(field: str, value: float, bounds: tuple[float, float], unit: str) -> None:
    """Raises InvalidRobotOptionError unless ``value`` is finite and within ``bounds``."""
    low, high = bounds
    if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= high):
        raise InvalidRobotOptionError(
            f"{field} = {value!r} {unit} is outside the allowed range [{low}, {high}] {unit}"
        )


@dataclass(frozen=True)
class GripperPreset:
    """A clamp variant.

    Attributes:
        name: preset name.
        strength_n: pull [N] on the bar, at the cavity's centre line, that the closed jaw resists
            before it opens.
        clearance_m: gap [m] between the shut lip and a 35 mm bar resting on the palm; smaller
            bars get this plus the difference in diameter.
    """

    name: str
    strength_n: float
    clearance_m: float

    def __post_init__(self) -> None:
        check_in_range("strength_n", self.strength_n, STRENGTH_RANGE_N, "N")
        check_in_range("clearance_m", self.clearance_m, CLEARANCE_RANGE_M, "m")

    @property
    def jaw_torque_limit_nm(self) -> float:
        """The jaw servo's torque limit [N m] that gives this strength."""
        return self.strength_n * JAW_LEVER_M

    @property
    def jaw_stop_rad(self) -> float:
        """Jaw angle [rad] of the closing stop that leaves this clearance."""
        return math.asin(self.clearance_m / JAW_LEVER_M)


GRIPPER_PRESETS = {
    # The clamp of the seed paper: loose (a large gap, Fig. 8) and weak at the lip.
    "hrp2_2014": GripperPreset("hrp2_2014", strength_n=200.0, clearance_m=0.015),
    # The redesigned clamp made after the paper: tight and strong enough to hang on.
    "firm": GripperPreset("firm", strength_n=1500.0, clearance_m=0.002),
}
DEFAULT_GRIPPER = "hrp2_2014"


def gripper_preset(name_or_preset: str | GripperPreset) -> GripperPreset:
    """Returns the preset of that name (or the preset itself)."""
    if isinstance(name_or_preset, GripperPreset):
        return name_or_preset
    try:
        return GRIPPER_PRESETS[name_or_preset]
    except (KeyError, TypeError):
        raise InvalidRobotOptionError(
            f"gripper={name_or_preset!r} is not a gripper preset; "
            f"allowed: {sorted(GRIPPER_PRESETS)} or a GripperPreset"
        ) from None
