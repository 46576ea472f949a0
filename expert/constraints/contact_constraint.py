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
        model, data, nv = robot.model, robot.data, robot.nv
        selections = [contact.selection() for contact in context.contacts]
        A = np.zeros((sum(s.shape[0] for s in selections), context.n_x))
        b = np.empty(A.shape[0])
        start = 0
        for contact, selection in zip(context.contacts, selections):
            frame = robot.frame_id(contact.frame)
            jacobian = context.frame_jacobian_local(contact.frame)
            drift = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL).vector
            velocity = pin.getFrameVelocity(model, data, frame, pin.LOCAL).vector
            rhs = -drift - (self.velocity_correction / context.dt) * velocity
            stop = start + selection.shape[0]
            if stop - start == 6:  # every axis held: S is the identity
                A[start:stop, :nv] = jacobian
                b[start:stop] = rhs
            else:
                A[start:stop, :nv] = selection @ jacobian
                b[start:stop] = selection @ rhs
            start = stop
        return LinearRows(A, b, b.copy())
