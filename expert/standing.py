"""Standing on the floor: the contacts and tasks of double support, shared by the tests, the
benchmarks and the FSM's floor states."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from expert.contacts import SOLE_SUPPORT_MARGIN_M, sole_on_plane
from expert.controller import Controller
from expert.tasks import ComTask, FrameOrientationTask, PostureTask

FLOOR_FRICTION = 1.0  # the floor's, as the robot's model of the world knows it
SOLE_MARGIN_M = SOLE_SUPPORT_MARGIN_M  # the QP's centre of pressure keeps inside the soles


@dataclass
class StandingTasks:
    com: ComTask
    posture: PostureTask
    waist: FrameOrientationTask


def stand(controller: Controller, observation: np.ndarray) -> StandingTasks:
    """Resets the controller on the floor from ``observation`` and holds both soles, the CoM
    where it is, the waist upright and the sensed posture."""
    controller.reset_standing(observation)
    robot = controller.robot
    for side, name in (("r", "right_foot"), ("l", "left_foot")):
        controller.add_contact(sole_on_plane(name, side, FLOOR_FRICTION, SOLE_MARGIN_M))
    tasks = StandingTasks(
        com=ComTask(robot, robot.data.com[0].copy(), weight=100.0, stiffness=20.0),
        posture=PostureTask(robot, controller.q.copy(), weight=1.0, stiffness=10.0),
        waist=FrameOrientationTask(robot, "waist", np.eye(3), weight=10.0, stiffness=20.0),
    )
    controller.add_task("com", tasks.com)
    controller.add_task("posture", tasks.posture)
    controller.add_task("waist", tasks.waist)
    return tasks
