"""Posture task: the 28 body joints towards a reference configuration."""

from __future__ import annotations

import numpy as np

from expert.robot_model import RobotModel
from expert.tasks.task import Objective, Task
from models.errors import ControllerError


class PostureTask(Task):
    """e = q_target - q over the body joints (the free flyer is left to the other tasks).

    Args:
        target_q: a full configuration (nq,) whose joint part is the target [rad].
    """

    def __init__(self, robot: RobotModel, target_q: np.ndarray, weight: float = 1.0,
                 stiffness: float = 10.0, damping: float | None = None) -> None:
        super().__init__(weight, stiffness, damping)
        self.robot = robot
        self.set_target(target_q)
        selection = np.zeros((robot.body_joint_v.size, robot.nv))
        selection[np.arange(robot.body_joint_v.size), robot.body_joint_v] = 1.0
        self._jacobian = selection  # (28, nv)
        self._normal_matrix = selection.T @ selection  # J^T J

    def set_target(self, target_q: np.ndarray) -> None:
        target_q = np.asarray(target_q, dtype=float)
        if target_q.shape != (self.robot.nq,):
            raise ControllerError(
                f"PostureTask target must have shape ({self.robot.nq},), got {target_q.shape}")
        self.target = target_q[self.robot.body_joint_q].copy()

    def compute_error(self, robot: RobotModel) -> np.ndarray:
        return self.target - self._q_joints(robot)

    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        return self._jacobian

    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        return np.zeros(self._jacobian.shape[0])

    def compute_qp_objective(self, robot: RobotModel, v: np.ndarray) -> Objective:
        # J selects the body joints: J^T J is a constant diagonal and J^T r scatters r (the
        # generic products cost as much as the rest of this task).
        acceleration = self.desired_acceleration(robot, self._jacobian, v)
        c = np.zeros(robot.nv)
        c[robot.body_joint_v] = -self.weight * acceleration
        return Objective(self.weight * self._normal_matrix, c)

    def _q_joints(self, robot: RobotModel) -> np.ndarray:
        return robot.q[robot.body_joint_q]
