"""Body position task: a frame's origin towards a point, world frame."""

from __future__ import annotations

import numpy as np

from expert.robot_model import RobotModel
from expert.tasks.frame_kinematics import LINEAR, frame_drift_rows, frame_jacobian_rows
from expert.tasks.task import Task
from models.errors import ControllerError


class FramePositionTask(Task):
    """e = p_target - p_frame [m], world frame; optional axis selection (e.g. z only).

    Args:
        frame: an operational frame (MJCF site) or body of the model.
        target_world: (3,) target position [m], world frame.
        axes: indices of the world axes to control (default all).
    """

    def __init__(self, robot: RobotModel, frame: str, target_world, weight: float = 1.0,
                 stiffness: float = 50.0, damping: float | None = None, axes=(0, 1, 2)) -> None:
        super().__init__(weight, stiffness, damping)
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.axes = np.asarray(axes, dtype=int)
        self.set_target(target_world)

    def set_target(self, target_world) -> None:
        target = np.asarray(target_world, dtype=float)
        if target.shape != (3,):
            raise ControllerError(f"target of {self.frame} must have shape (3,), got {target.shape}")
        self.target = target.copy()

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        return (self.target - robot.data.oMf[self.frame_id].translation)[self.axes]

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        return frame_jacobian_rows(robot, self.frame_id, LINEAR, self.axes)

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        return frame_drift_rows(robot, self.frame_id, LINEAR, self.axes)
