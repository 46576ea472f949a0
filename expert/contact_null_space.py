"""The whole-body QP with its contacts' no-motion equalities solved for first (eliminated).

The no-motion rows of the contacts (``S J_c qdd = b_c``, :mod:`expert.constraints.
contact_constraint`) involve qdd only. With J = S J_c of full row rank r, every qdd they allow
is qdd = qdd_0 + N z: qdd_0 their least-norm solution, N (nv, nv - r) an orthonormal basis of
J's null space (Householder QR of J^T, which moves continuously with J, so the previous tick's z
stays a good warm start). In x = [qdd, lambda] = x_0 + T y, y = [z, lambda], the QP keeps its
cost and its other rows; the bounds on qdd (the joint-limit dampers) become rows, lambda keeps
its box. For four contacts (24 no-motion rows, nv = 36) the solver's KKT system shrinks from
160 to 112 unknowns (n + n_eq), and its solve halves (benchmarks/controller_speed.py).

Not used when J loses rank (an arm stretched to its singularity), nor when a row the contacts
make constant is broken: the caller solves the full QP, whose solver then tells a consistent
equality from an impossible one. The rows the contacts make constant and that hold are left out.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

# |R_ii| of J^T's QR below this, relative to the largest, is a lost rank.
RANK_TOLERANCE = 1e-9
# A row whose norm in y falls below this fraction of its norm in x constrains nothing the
# contacts leave free (a collision pair of a held sole: its distance moves as the contact
# does): it is a constant, met or not. Left in, its rounding-level coefficients (1e-19) were
# scaled up by proxsuite's equilibration, and a QP the full form solves in 11 iterations ran
# out of 4000 (LadderClimb-v0, firm, tasks-v0 seed 1007).
CONSTANT_ROW_TOLERANCE = 1e-9
# A constant row broken by more than this [the row's units] makes the QP infeasible: the full
# QP is then solved, and its solver says so.
CONSTANT_ROW_SLACK = 1e-6


class ReducedQP(NamedTuple):
    """The QP in y, for proxsuite: min 1/2 y^T H y + g^T y, A y = b, l <= C y <= u, box."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    l_box: np.ndarray
    u_box: np.ndarray
    null_basis: np.ndarray  # N (nv, nz)
    qdd_particular: np.ndarray  # qdd_0 (nv,)

    def solver_inputs(self) -> tuple[np.ndarray, ...]:
        """(H, g, A, b, C, lower, upper, l_box, u_box), in proxsuite's order."""
        return (self.H, self.g, self.A, self.b, self.C, self.lower, self.upper, self.l_box,
                self.u_box)

    def full_solution(self, y: np.ndarray) -> np.ndarray:
        """x = [qdd_0 + N z, lambda] of the reduced solution y = [z, lambda]."""
        nz = self.null_basis.shape[1]
        return np.concatenate([self.qdd_particular + self.null_basis @ y[:nz], y[nz:]])


def qdd_only_rows(A: np.ndarray, nv: int) -> np.ndarray:
    """Mask of the equality rows that involve qdd only (no lambda column)."""
    return ~A[:, nv:].any(axis=1)


def eliminate_qdd_equalities(H, g, A, b, C, lower, upper, l_box, u_box, nv: int,
                             infinity: float) -> ReducedQP | None:
    """The QP over x = [qdd (nv), lambda] with its qdd-only equality rows eliminated; None when
    there are none, when they lose rank, or when an inequality they make constant is broken
    (the full QP is then the one to solve). Bounds on qdd with both ends at +-``infinity``
    stay out."""
    eliminated = qdd_only_rows(A, nv)
    J, b_J = A[eliminated, :nv], b[eliminated]
    r = J.shape[0]
    if r == 0 or r >= nv:
        return None
    # J^T = Q [R; 0], Householder QR through LAPACK itself: numpy's qr wrapper alone took
    # longer than the factorization of this 36 x 24 matrix. R is the reflectors' upper
    # triangle, which is all dtrtrs reads.
    reflectors, tau, _, info = lapack.dgeqrf(J.T)
    diagonal = np.abs(reflectors.diagonal())
    if info != 0 or diagonal.min() <= RANK_TOLERANCE * diagonal.max():
        return None
    square = np.zeros((nv, nv), order="F")
    square[:, :r] = reflectors
    Q, _, info = lapack.dorgqr(square, tau)
    if info != 0:
        return None
    # J qdd_0 = b_J with qdd_0 in range(J^T) = span(Q[:, :r]): R^T w = b_J, qdd_0 = Q_r w.
    qdd_particular = Q[:, :r] @ lapack.dtrtrs(reflectors[:r], b_J, trans=1)[0]
    N = Q[:, r:]
    nz = nv - r
    n_y = H.shape[0] - r  # y = [z (nz), lambda]

    # The cost over y = T^T x, T = blockdiag(N, I): T^T H T and T^T (g + H x_0), block by
    # block into one array (stacking the blocks first cost a copy of the (nv, n_x) rows).
    H_reduced = np.empty((n_y, n_y))
    H_qq_N = H[:nv, :nv] @ N
    H_reduced[:nz, :nz] = N.T @ H_qq_N
    np.matmul(N.T, H[:nv, nv:], out=H_reduced[:nz, nz:])
    np.matmul(H[nv:, :nv], N, out=H_reduced[nz:, :nz])
    H_reduced[nz:, nz:] = H[nv:, nv:]
    g_shifted = g + H[:, :nv] @ qdd_particular
    g_reduced = np.empty(n_y)
    np.matmul(N.T, g_shifted[:nv], out=g_reduced[:nz])
    g_reduced[nz:] = g_shifted[nv:]

    def rows_in_y(M: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.matmul(M[:, :nv], N, out=out[:, :nz])
        out[:, nz:] = M[:, nv:]
        return out

    kept = ~eliminated
    A_kept = A[kept]
    A_reduced = rows_in_y(A_kept, np.empty((A_kept.shape[0], n_y)))
    b_reduced = b[kept] - A_kept[:, :nv] @ qdd_particular
    # The qdd bounds become rows [N_i, 0] after the other inequalities.
    bounded = np.flatnonzero((l_box[:nv] > -infinity) | (u_box[:nv] < infinity))
    n_in = C.shape[0]
    C_reduced = np.zeros((n_in + bounded.size, n_y))
    rows_in_y(C, C_reduced[:n_in])
    C_reduced[n_in:, :nz] = N[bounded]
    C_shift = np.concatenate([C[:, :nv] @ qdd_particular, qdd_particular[bounded]])
    lower_reduced = np.concatenate([lower, l_box[bounded]]) - C_shift
    upper_reduced = np.concatenate([upper, u_box[bounded]]) - C_shift
    # Squared row norms, in y and in x (a bound's row is a unit one in x).
    norm2_in_x = np.ones(n_in + bounded.size)
    norm2_in_x[:n_in] = np.einsum("ij,ij->i", C, C)
    norm2_in_y = np.einsum("ij,ij->i", C_reduced, C_reduced)
    constant = norm2_in_y <= CONSTANT_ROW_TOLERANCE ** 2 * norm2_in_x
    if constant.any():
        if (lower_reduced[constant].max() > CONSTANT_ROW_SLACK
                or upper_reduced[constant].min() < -CONSTANT_ROW_SLACK):
            return None
        kept_rows = ~constant
        C_reduced = C_reduced[kept_rows]
        lower_reduced, upper_reduced = lower_reduced[kept_rows], upper_reduced[kept_rows]
    l_box_reduced = np.empty(n_y)
    l_box_reduced[:nz] = -infinity
    l_box_reduced[nz:] = l_box[nv:]
    u_box_reduced = np.empty(n_y)
    u_box_reduced[:nz] = infinity
    u_box_reduced[nz:] = u_box[nv:]
    return ReducedQP(H_reduced, g_reduced, A_reduced, b_reduced, C_reduced, lower_reduced,
                     upper_reduced, l_box_reduced, u_box_reduced, N, qdd_particular)
