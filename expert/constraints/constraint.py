"""A constraint of the whole-body QP: rows ``lower <= A x <= upper`` over x = [qdd, lambda],
or bounds ``lower <= x[index] <= upper`` on single variables.

Rows with lower == upper are equalities. ``A`` is (m, nv + n_lambda); a constraint that only
concerns qdd pads zeros for lambda. A constraint on single variables (the joint-limit dampers)
gives VariableBounds: the solver takes them as its box, far more cheaply than rows.
"""

from __future__ import annotations

import abc
from typing import NamedTuple

import numpy as np

# A row's or a bound's missing side, as the whole-body QP gives it to proxsuite.
INFINITY = 1e20


class LinearRows(NamedTuple):
    A: np.ndarray  # (m, n_x)
    lower: np.ndarray  # (m,)
    upper: np.ndarray  # (m,)


class VariableBounds(NamedTuple):
    index: np.ndarray  # (m,) distinct indices into x
    lower: np.ndarray  # (m,)
    upper: np.ndarray  # (m,)


class Constraint(abc.ABC):
    """Base class: a constraint gives its rows for the current model state and contacts."""

    @abc.abstractmethod
    def compute_rows(self, context) -> LinearRows | VariableBounds:
        """``context`` is the QP's ``QPContext`` (robot, contacts, their lambda offsets, dt)."""
