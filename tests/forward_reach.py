"""The standing robot reaching forward with both clamps, 1 m up in front of the ladder: the
load that leans it back on its ankle bushes and sags its servos (the compliance tests')."""

from __future__ import annotations

import numpy as np

from expert.controller import Controller
from expert.tasks import FrameOrientationTask, FramePositionTask
from ladder_env.initial_posture import HAND_ON_RUNG_ROTATION

REACH_TARGETS_M = {"r": np.array([0.22, -0.2, 1.0]), "l": np.array([0.22, 0.2, 1.0])}


def add_reaching_hands(controller: Controller) -> list[tuple[FramePositionTask, np.ndarray,
                                                              np.ndarray]]:
    """Adds both clamps' position and attitude tasks; (task, start, end) per clamp."""
    robot = controller.robot
    hands = []
    for side, end in REACH_TARGETS_M.items():
        site = f"{side}_gripper"
        start = robot.data.oMf[robot.frame_id(site)].translation.copy()
        position = FramePositionTask(robot, site, start, weight=50.0, stiffness=30.0)
        controller.add_task(site, position)
        controller.add_task(f"{site}_attitude", FrameOrientationTask(
            robot, site, HAND_ON_RUNG_ROTATION, weight=20.0, axes=(0, 2)))
        hands.append((position, start, end))
    return hands


def move_hands(hands, fraction: float) -> None:
    """Puts each clamp's target ``fraction`` (0 to 1) of the way from its start to its end."""
    for position, start, end in hands:
        position.set_target(start + min(1.0, fraction) * (end - start))
