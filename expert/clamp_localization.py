"""Where the real robot is, from the clamps it has shut on rungs of the known ladder.

The sensed kinematics (:class:`expert.sensed_kinematics.SensedKinematics`) places the real
robot's closed chain so that its held soles are where their contacts were made. A sole that
slides on the floor breaks that: on tasks-v0's climb seed 1008 (firm) both soles slid 8-10 cm
towards the ladder while the robot hung from one clamp in the mount; the sensed clamp then lay
69 mm behind its rung, 140 mm by the right foot's step, which put that foot's toe on the rung's
edge 12 cm short of its target, and the left foot's transfer was blocked.

A shut clamp knows better: the rung it holds is a known bar, and that bar lies in the clamp's
cavity, somewhere in the room the shut cavity leaves it (the clearance between the lip and the
palm, and across the cavity: 75 mm for a 25 mm rung). :func:`cavity_offset_world` is the least
translation of a clamp, as the sensors place it, that puts its rung's axis back in that room: 0
while the two agree, the misplacement beyond the room when they do not. Only what the clamp
cannot tell is left: the along-rung direction, and a position inside the room.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from models.hrp2.gripper import CAVITY_BASE_DEPTH, CAVITY_HALF_WIDTH, bar_free_travel_m
from models.ladder_spec import LadderSpec

ACROSS_AXIS_LOCAL, ALONG_AXIS_LOCAL, PULL_AXIS_LOCAL = 0, 1, 2  # the clamp frame's x, y, z
RUNG_AXIS_WORLD = 1  # every ladder's rungs lie along world y


def bar_room_local(ladder: LadderSpec, jaw_stop_rad: float) -> tuple[tuple[float, float],
                                                                        tuple[float, float]]:
    """((low, high) across, (low, high) along the pull) [m]: where the axis of one of
    ``ladder``'s rungs can lie in a clamp's frame (the cavity's centre) shut at
    ``jaw_stop_rad``, the rung's vertical size across the cavity (the clamp frame's x, world up
    when the hand hangs from a rung) and its step depth along the pull (z: the bar on the palm
    at high, :func:`models.hrp2.gripper.bar_free_travel_m` nearer the shut lip at low). A bar
    bigger than the room leaves it a line."""
    across = max(CAVITY_HALF_WIDTH - ladder.rung_vertical_size / 2, 0.0)
    palm = CAVITY_BASE_DEPTH / 2 - ladder.rung_step_depth / 2
    return (-across, across), (palm - bar_free_travel_m(jaw_stop_rad, ladder.rung_step_depth),
                               palm)


def cavity_offset_world(ladder: LadderSpec, jaw_stop_rad: float, rung: int,
                        clamp_world: pin.SE3) -> np.ndarray:
    """(3,) [m, world] the least translation of a clamp shut on ``rung`` at ``clamp_world``
    (its frame's placement, world) that puts the rung's axis in the shut cavity's room
    (:func:`bar_room_local`); no component along the rung (what a clamp cannot tell).
    Plain floats where it can: it runs every control tick for each held clamp."""
    rotation = clamp_world.rotation
    axis_local = rotation.T @ (ladder.rung_center(rung) - clamp_world.translation)
    direction_local = rotation[RUNG_AXIS_WORLD]  # the rung's direction in the clamp's frame
    axis_local -= float(axis_local @ direction_local) * direction_local
    (across_low, across_high), (pull_low, pull_high) = bar_room_local(ladder, jaw_stop_rad)
    across, pull = float(axis_local[ACROSS_AXIS_LOCAL]), float(axis_local[PULL_AXIS_LOCAL])
    # The clamp moves by what takes the axis from where it is in the clamp to the room.
    outside = axis_local
    outside[ALONG_AXIS_LOCAL] = 0.0
    outside[ACROSS_AXIS_LOCAL] = across - min(max(across, across_low), across_high)
    outside[PULL_AXIS_LOCAL] = pull - min(max(pull, pull_low), pull_high)
    offset = rotation @ outside
    offset[RUNG_AXIS_WORLD] = 0.0
    return offset
