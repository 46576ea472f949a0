"""No motion of the bodies in contact (seed paper, III-A, constraint 2):

    S (J_c qdd + Jdot_c v) = -S v_c / T

J_c: the contact frame's 6D Jacobian (LOCAL frame), v_c its velocity, T the control period;
the right side corrects the drift of integration. S selects the constrained motions: a
contact's ``free_axes`` (e.g. the clamp's insertion axis under gripper force control) and
``free_twists`` (a clamp turning about its bar) are left out (``Contact.selection``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from expert.constraints.constraint import Constraint, LinearRows


class ContactConstraint(Constraint):
    """The no-motion rows of every active contact."""

    def __init__(self, velocity_correction: float = 1.0) -> None:
        self.velocity_correction = velocity_correction

    def compute_rows(self, context) -> LinearRows:
        robot = context.robot
        rows, rhs = [], []
        for contact in context.contacts:
            frame = robot.frame_id(contact.frame)
            jacobian = context.frame_jacobian_local(contact.frame)
            drift = pin.getFrameClassicalAcceleration(robot.model, robot.data, frame,
                                                      pin.LOCAL).vector
            velocity = pin.getFrameVelocity(robot.model, robot.data, frame, pin.LOCAL).vector
            selection = contact.selection()
            rows.append(selection @ jacobian)
            rhs.append(selection @ (-drift - self.velocity_correction * velocity / context.dt))
        if not rows:
            empty = np.zeros((0, context.n_x))
            return LinearRows(empty, np.zeros(0), np.zeros(0))
        A = np.zeros((sum(r.shape[0] for r in rows), context.n_x))
        A[:, :robot.nv] = np.vstack(rows)
        b = np.concatenate(rhs)
        return LinearRows(A, b, b.copy())
