"""Centre-of-mass task."""

from __future__ import annotations

import numpy as np

from expert.robot_model import RobotModel
from expert.tasks.task import Task
from models.errors import ControllerError


class ComTask(Task):
    """e = c_target - c(q) [m], world frame; optional axis selection (e.g. x, y only).

    Args:
        target_world: (3,) target CoM position [m].
        axes: indices of the world axes to control.
    """

    def __init__(self, robot: RobotModel, target_world, weight: float = 1.0,
                 stiffness: float = 20.0, damping: float | None = None, axes=(0, 1, 2)) -> None:
        super().__init__(weight, stiffness, damping)
        self.axes = np.asarray(axes, dtype=int)
        self.set_target(target_world)

    def set_target(self, target_world) -> None:
        target = np.asarray(target_world, dtype=float)
        if target.shape != (3,):
            raise ControllerError(f"CoM target must have shape (3,), got {target.shape}")
        self.target = target.copy()

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        return (self.target - robot.data.com[0])[self.axes]

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        return robot.data.Jcom[self.axes]

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        return robot.data.acom[0][self.axes]  # CoM acceleration at zero joint acceleration
