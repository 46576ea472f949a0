"""Body orientation task: a frame's rotation towards a target rotation, world frame."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from expert.robot_model import RobotModel
from expert.tasks.frame_kinematics import ANGULAR, frame_drift_rows, frame_jacobian_rows
from expert.tasks.task import Task
from models.errors import ControllerError


class FrameOrientationTask(Task):
    """e = log3(R_target R_frame^T) [rad], world frame; optional axis selection.

    Args:
        frame: an operational frame (MJCF site) or body of the model.
        target_rotation: (3, 3) frame-to-world rotation to reach.
        axes: indices of the world axes of rotation to control (e.g. (0, 1): roll and pitch).
    """

    def __init__(self, robot: RobotModel, frame: str, target_rotation, weight: float = 1.0,
                 stiffness: float = 50.0, damping: float | None = None, axes=(0, 1, 2)) -> None:
        super().__init__(weight, stiffness, damping)
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.axes = np.asarray(axes, dtype=int)
        self.set_target(target_rotation)

    def set_target(self, target_rotation) -> None:
        rotation = np.asarray(target_rotation, dtype=float)
        if rotation.shape != (3, 3):
            raise ControllerError(
                f"target rotation of {self.frame} must have shape (3, 3), got {rotation.shape}")
        self.target = rotation.copy()

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        current = robot.data.oMf[self.frame_id].rotation
        return pin.log3(self.target @ current.T)[self.axes]

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        return frame_jacobian_rows(robot, self.frame_id, ANGULAR, self.axes)

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        return frame_drift_rows(robot, self.frame_id, ANGULAR, self.axes)
