"""A set-point task of the whole-body QP (seed paper, III-A).

A task compares a quantity of the model, x(q), with its target. Its error is e = target - x(q)
and its Jacobian J = dx/dq (so that dx/dt = J v). The QP asks the joint accelerations to give
the task the acceleration of a critically damped spring:

    J qdd + Jdot v = a*,   a* = k e - 2 sqrt(k) J v

(k: stiffness [1/s^2]; the damping 2 sqrt(k) may be overridden), with the weight w:
minimize w || J qdd + Jdot v - a* ||^2.
"""

from __future__ import annotations

import abc
import math
from typing import NamedTuple

import numpy as np

from expert.robot_model import RobotModel
from models.errors import ControllerError


class Objective(NamedTuple):
    """A quadratic objective over qdd: 1/2 qdd^T H qdd + c^T qdd."""

    H: np.ndarray  # (nv, nv)
    c: np.ndarray  # (nv,)


class Task(abc.ABC):
    """Base class of the set-point tasks.

    Args:
        weight: the task's weight in the QP's objective.
        stiffness: k [1/s^2].
        damping: [1/s]; default 2 sqrt(k) (critical damping).
    """

    def __init__(self, weight: float, stiffness: float, damping: float | None = None) -> None:
        for name, value in (("weight", weight), ("stiffness", stiffness)):
            if not (math.isfinite(value) and value >= 0):
                raise ControllerError(f"{type(self).__name__}: {name} must be >= 0, got {value}")
        self.weight = float(weight)
        self.stiffness = float(stiffness)
        self.damping = 2.0 * math.sqrt(stiffness) if damping is None else float(damping)
        # Added to the error in the set point; the compliance compensation integrates it.
        self.error_offset = 0.0

    @abc.abstractmethod
    def compute_error(self, robot: RobotModel) -> np.ndarray:
        """e = target - x(q), shape (n,)."""

    @abc.abstractmethod
    def compute_jacobian(self, robot: RobotModel) -> np.ndarray:
        """J = dx/dq, shape (n, nv)."""

    @abc.abstractmethod
    def compute_drift(self, robot: RobotModel) -> np.ndarray:
        """Jdot v, the task's acceleration at zero joint acceleration, shape (n,)."""

    def desired_acceleration(self, robot: RobotModel, jacobian: np.ndarray, v: np.ndarray
                             ) -> np.ndarray:
        error = self.compute_error(robot) + self.error_offset
        return self.stiffness * error - self.damping * (jacobian @ v)

    def compute_qp_objective(self, robot: RobotModel, v: np.ndarray) -> Objective:
        jacobian = self.compute_jacobian(robot)  # (n, nv)
        residual = self.compute_drift(robot) - self.desired_acceleration(robot, jacobian, v)
        weighted = self.weight * jacobian.T
        return Objective(weighted @ jacobian, weighted @ residual)
