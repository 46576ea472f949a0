"""Where HRP-2's soles and clamps go on a ladder's rungs: the stance geometry that the starting
postures, the controller and the planner share (numpy only, no simulator).

World frame as in :mod:`models.ladder_spec`: z up, the ladder in front of the robot along +x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.hrp2.gripper import shut_lip_gap_m
from models.ladder_spec import LadderSpec

# Hand frame axes in world when grasping a rung from the front: fingers (-z_hand) towards +x,
# the bar along y_hand = y_world.
HAND_ON_RUNG_ROTATION = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
# A sole stands on a rung with the rung's axis this far [m] ahead of the ankle.
RUNG_AHEAD_OF_ANKLE_M = 0.03
FOOT_HALF_SPACING_M = 0.095  # the hips' half spacing [m]
# A sole's site stays this far [m] inside a stringer's inner face (the sole's half width and a
# margin).
SOLE_INSET_FROM_STRINGER_M = 0.08
# The widest |y| [m] of a sole's site on a rung in a planned climb: the stance planned and held
# on the 0.60 m iso14122 ladder (hips at +-0.06 m, the legs rolled out about 15 degrees).
CLIMBING_FOOT_MAX_HALF_SPACING_M = 0.22
CLIMBING_REFERENCE = {  # joint angles [rad] of a crouched on-ladder posture (IK regularizer)
    "RLEG_JOINT2": -0.9, "RLEG_JOINT3": 1.4, "RLEG_JOINT4": -0.5,
    "LLEG_JOINT2": -0.9, "LLEG_JOINT3": 1.4, "LLEG_JOINT4": -0.5,
    # Arms forward, shoulders yawed and elbows bent: with shoulder roll limited to 0.17 rad
    # inwards, that is how HRP-2's hands reach rungs narrower than its shoulders.
    "RARM_JOINT0": -1.6, "RARM_JOINT2": 0.8, "RARM_JOINT3": -1.8,
    "LARM_JOINT0": -1.6, "LARM_JOINT2": -0.8, "LARM_JOINT3": -1.8,
}


@dataclass(frozen=True)
class LadderStance:
    """Which rung each limb holds (1-indexed)."""

    right_foot: int
    left_foot: int
    right_hand: int
    left_hand: int


def foot_half_spacing(ladder: LadderSpec) -> float:
    """|y| [m] of a sole's site on a rung in the environments' starting stances on the ladder:
    the hips' spacing, or less on a narrow ladder."""
    return min(FOOT_HALF_SPACING_M, ladder.clear_width / 2 - SOLE_INSET_FROM_STRINGER_M)


def climbing_foot_half_spacing(ladder: LadderSpec) -> float:
    """|y| [m] of a sole's site on a rung in a planned climb: as wide as the ladder allows, up
    to CLIMBING_FOOT_MAX_HALF_SPACING_M, so that each sole stands nearly under its clamp (the
    clamps grasp the rungs near their ends). With one hand on the ladder, its pull towards the
    ladder (the body hangs behind the rungs) then meets the reaction of the sole below it.
    With the soles at the hips' spacing (+-0.095 m) under clamps at +-0.24 m, that pull's yaw
    moment had to come from opposite frictions on the two soles, which the position-controlled
    robot does not produce: its soles turned on their rung, or the held arm took the moment
    (LARM_JOINT2 at 97 % of its torque limit while the right hand moved)."""
    return min(CLIMBING_FOOT_MAX_HALF_SPACING_M,
               ladder.clear_width / 2 - SOLE_INSET_FROM_STRINGER_M)


DESCEND_START_FOOT_RUNG = 4  # LadderDescend-v0 starts with its lower foot on this rung


def descend_start_foot_rung(ladder: LadderSpec) -> int:
    """The rung (1-based) of the lower foot where ``LadderDescend-v0`` starts: rung
    DESCEND_START_FOOT_RUNG, or lower on a ladder too short to leave room above it for the
    other foot and the hands (0 or less: too short to start on)."""
    return min(DESCEND_START_FOOT_RUNG, ladder.n_rungs - 3)


def sole_on_rung_position(ladder: LadderSpec, rung: int, y: float) -> np.ndarray:
    """(3,) world position [m] of a sole's site standing flat on ``rung`` at lateral ``y``."""
    centre = ladder.rung_center(rung)
    return np.array([centre[0] - RUNG_AHEAD_OF_ANKLE_M, y, ladder.rung_top_z(rung)])


def clamp_on_rung_position(ladder: LadderSpec, rung: int, y: float,
                           jaw_stop_rad: float) -> np.ndarray:
    """(3,) world position [m] of a clamp's frame (the cavity's centre) on ``rung`` at ``y``,
    the bar resting against the shut lip, where a robot hanging back presses it."""
    bar_rest_offset = max(shut_lip_gap_m(jaw_stop_rad) - ladder.rung_step_depth / 2, 0.0)
    centre = ladder.rung_center(rung)
    position = np.array([centre[0], y, centre[2]])
    return position + HAND_ON_RUNG_ROTATION[:, 2] * bar_rest_offset  # hand +z: to the robot
