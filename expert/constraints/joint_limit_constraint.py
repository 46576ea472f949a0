"""Joint position and velocity limits as velocity dampers (seed paper, III-A, constraints 3-4).

For each actuated joint, over one control period T:

    max(-vmax, -xi (d_low - d_s) / (d_i - d_s)) <= qd + qdd T <= min(vmax, xi (d_up - d_s) / (d_i - d_s))

where d_low = q - q_min and d_up = q_max - q are the distances to the limits, d_i the distance
at which the damper starts to act and d_s the security distance never entered; the damper
terms apply only within d_i of a limit. They bound qdd directly (the QP's box).
"""

from __future__ import annotations

import numpy as np

from expert.constraints.constraint import Constraint, VariableBounds


class JointLimitConstraint(Constraint):
    """Args:
        influence_rad: d_i [rad]; security_rad: d_s [rad]; damping: xi [rad/s].
    """

    def __init__(self, influence_rad: float = 0.1, security_rad: float = 0.01,
                 damping: float = 0.5) -> None:
        self.influence = influence_rad
        self.security = security_rad
        self.damping = damping

    def velocity_bounds(self, robot) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint velocity bounds [rad/s] of the body joints now."""
        q = robot.q[robot.body_joint_q]
        model = robot.model
        q_min = model.lowerPositionLimit[robot.body_joint_q]
        q_max = model.upperPositionLimit[robot.body_joint_q]
        v_max = model.velocityLimit[robot.body_joint_v]
        scale = self.damping / (self.influence - self.security)
        lower, upper = -v_max.copy(), v_max.copy()
        near_low = (q - q_min) < self.influence
        near_up = (q_max - q) < self.influence
        lower[near_low] = np.maximum(lower[near_low],
                                     -scale * ((q - q_min)[near_low] - self.security))
        upper[near_up] = np.minimum(upper[near_up],
                                    scale * ((q_max - q)[near_up] - self.security))
        return lower, upper

    def compute_rows(self, context) -> VariableBounds:
        robot = context.robot
        lower_v, upper_v = self.velocity_bounds(robot)
        v = robot.v[robot.body_joint_v]
        lower = (lower_v - v) / context.dt
        upper = (upper_v - v) / context.dt
        return VariableBounds(robot.body_joint_v, np.minimum(lower, upper), upper)
