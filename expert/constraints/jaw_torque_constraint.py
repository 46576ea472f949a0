"""The bar's push on each held clamp's moving jaw within what the jaw's servo holds.

The clamp's weak point is its jaw (seed paper, IV-C): the bar pressed on the lip opens it once
the push's torque about the jaw's hinge exceeds the jaw servo's limit. The QP's clamp cone spans
every wrench (palm, walls and lip together), so without this row it may lean on the lip as hard
as on the palm. For each clamp among the contacts, one row over its cone-edge weights:

    sum over the jaw's points p of  M . (r_p x F_p)  <=  fraction * tau_jaw

(M the jaw motor's axis, r_p from its hinge: :func:`expert.contacts.jaw_torque_rows`; positive
opens the jaw).
"""

from __future__ import annotations

import math

import numpy as np

from expert.constraints.constraint import INFINITY, Constraint, LinearRows
from expert.contacts import jaw_torque_rows
from models.errors import ControllerError


class JawTorqueConstraint(Constraint):
    """Args:
        jaw_torque_limit_nm: the jaw servo's torque limit [N m]
            (``GripperPreset.jaw_torque_limit_nm``).
        fraction: the share of it the QP may load the jaw with [-], in (0, 1].
    """

    def __init__(self, jaw_torque_limit_nm: float, fraction: float = 0.8) -> None:
        if not (math.isfinite(jaw_torque_limit_nm) and jaw_torque_limit_nm > 0):
            raise ControllerError(
                f"jaw_torque_limit_nm must be > 0 [N m], got {jaw_torque_limit_nm}")
        if not 0 < fraction <= 1:
            raise ControllerError(f"jaw torque fraction must be in (0, 1], got {fraction}")
        self.jaw_torque_limit_nm = float(jaw_torque_limit_nm)
        self.fraction = float(fraction)
        # Contact name -> (the contact, its summed jaw torque row): the row is fixed in the
        # clamp frame, so it is built once per contact, not every tick.
        self._rows: dict[str, tuple[object, np.ndarray]] = {}

    def _jaw_torque_row(self, contact) -> np.ndarray:
        cached = self._rows.get(contact.name)
        if cached is None or cached[0] is not contact:
            cached = (contact, jaw_torque_rows(contact).sum(axis=0))
            self._rows[contact.name] = cached
        return cached[1]

    def compute_rows(self, context) -> LinearRows:
        nv = context.robot.nv
        rows, start = [], nv
        for contact in context.contacts:
            if contact.kind == "clamp_on_bar":
                row = np.zeros(context.n_x)
                row[start:start + contact.n_lambda] = self._jaw_torque_row(contact)
                rows.append(row)
            start += contact.n_lambda
        A = np.array(rows).reshape(-1, context.n_x)
        return LinearRows(A, np.full(A.shape[0], -INFINITY),
                          np.full(A.shape[0], self.fraction * self.jaw_torque_limit_nm))
