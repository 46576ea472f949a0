"""Equation of motion with torque bounds (seed paper, III-A, constraint 1):

    tau_min <= M qdd + N - sum_points J_p^T G_p lambda_p <= tau_max   (actuated joints)
               M qdd + N - sum_points J_p^T G_p lambda_p  = 0         (free flyer)
    lambda >= 0 (the QP's bounds)

so the contact forces stay in their linearized friction cones.
"""

from __future__ import annotations

import numpy as np

from expert.constraints.constraint import Constraint, LinearRows
from models.errors import ControllerError


class DynamicsConstraint(Constraint):
    """Args: torque_limit: (nv - 6,) torque bounds [N m] of the actuated joints (symmetric)."""

    def __init__(self, torque_limit: np.ndarray) -> None:
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        # A negative (or NaN) bound gives rows with lower > upper, which proxsuite reports as
        # solved with a solution that breaks them: refuse it here.
        if self.torque_limit.ndim != 1 or not np.all(self.torque_limit >= 0):
            raise ControllerError(
                f"torque_limit must be a vector of bounds >= 0 [N m], got {self.torque_limit}")

    def compute_rows(self, context) -> LinearRows:
        robot = context.robot
        nv = robot.nv
        A = np.zeros((nv, context.n_x))
        A[:, :nv] = robot.data.M
        A[:, nv:] = -context.contact_force_jacobian_transpose()  # (nv, n_lambda)
        bias = robot.data.nle
        lower = -bias.copy()
        upper = -bias.copy()
        lower[6:] -= self.torque_limit
        upper[6:] += self.torque_limit
        return LinearRows(A, lower, upper)
