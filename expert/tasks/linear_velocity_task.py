"""Body linear velocity task: a frame's origin moving at a given velocity, world frame."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from expert.robot_model import RobotModel
from expert.tasks.frame_kinematics import LINEAR, frame_drift_rows, frame_jacobian_rows
from expert.tasks.task import Task
from models.errors import ControllerError


class FrameLinearVelocityTask(Task):
    """The velocity of a frame's origin towards v_target [m/s], world frame.

    Its error is e = v_target - J v, and the QP asks J qdd + Jdot v = k e (a first-order set
    point: ``stiffness`` is a gain [1/s]; there is no damping term).
    """

    def __init__(self, robot: RobotModel, frame: str, target_velocity_world, weight: float = 1.0,
                 stiffness: float = 20.0, axes=(0, 1, 2)) -> None:
        super().__init__(weight, stiffness, damping=0.0)
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        self.axes = np.asarray(axes, dtype=int)
        self.set_target(target_velocity_world)

    def set_target(self, target_velocity_world) -> None:
        target = np.asarray(target_velocity_world, dtype=float)
        if target.shape != (3,):
            raise ControllerError(
                f"velocity target of {self.frame} must have shape (3,), got {target.shape}")
        self.target = target.copy()

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        velocity = pin.getFrameVelocity(robot.model, robot.data, self.frame_id,
                                        pin.LOCAL_WORLD_ALIGNED).linear
        return (self.target - velocity)[self.axes]

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        return frame_jacobian_rows(robot, self.frame_id, LINEAR, self.axes)

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        return frame_drift_rows(robot, self.frame_id, LINEAR, self.axes)

    def desired_acceleration(self, robot, jacobian, v):
        return self.stiffness * self.compute_error(robot)
