"""Global posture generation (seed paper, II-B): the N stances of a contact sequence at once.

For a contact sequence the stances are solved "as if we had N robots": stance i has its own
configuration q_i and cone weights lambda_i, and meets every single-stance constraint of
:mod:`expert.posture_generator` (its contacts, static equilibrium with torque bounds, cones,
joint limits, clearances). Each contact that consecutive stances i and i + 1 share is linked:
its frame has the same world placement in both,

    p_i(q_i) - p_{i+1}(q_{i+1}) = 0,        log3(R_i(q_i) R_{i+1}(q_{i+1})^T) = 0,

which matters where the contact's model leaves the frame free (a slide along a bar, a position
inside a rectangle): without the link, each stance would pick its own spot. A contact on a bar
(cylindrical in both stances) is linked by its point on the bar and the bar's direction: it may
still turn about the bar from one stance to the next. The cost is the sum of the stances' costs,
C = sum_i C_i.

Method: a sequential QP as in :func:`expert.posture_generator.generate_posture`, on the stacked
x = (dq_1, lambda_1, ..., dq_N, lambda_N). Each iteration linearizes every stance at its own
(q_i, lambda_i) -- the rows built exactly as the single-stance generator builds them, placed
block-diagonally -- and adds the linking rows

    p_i + J_i dq_i - p_j - J_j dq_j = 0,
    log3(R) + Jlog3(R) R^T (J_wi dq_i - R J_wj dq_j) = 0,     R = R_i R_j^T,

with J_i, J_wi the linear and angular rows of the frame's LOCAL_WORLD_ALIGNED Jacobian (for a
left perturbation R -> exp(w) R the log changes by Jlog3(R) R^T w). One dense proxsuite QP per
iteration. Linking rows whose error is larger than the step limit can close go into the cost
with the contact-penalty weight (as the single-stance generator does for far contacts), so that
the QP stays feasible far from the solution.

Convergence: every stance's residuals below its tolerance and every linking residual (position
[m], orientation [rad]) below the smallest tolerance. This module never imports mujoco.

Frames and units: world frame z up; lengths in m, angles in rad, forces in N, torques in N m.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from models.deterministic_proxsuite import proxsuite

from expert.posture_generator import (
    QP_EPS_ABS,
    QP_MAX_ITER,
    QP_MAX_ITER_IN,
    PostureProblem,
    PostureResult,
    TrustRegion,
    _check_problem,
    _frame_jacobian_world,
    _posture_result,
    _residuals,
    _stance_block,
    _update_kinematics,
)
from models.errors import ControllerError

__all__ = ["GlobalPostureResult", "SharedContact", "generate_postures", "shared_contacts"]

SharedContact = tuple[int, str]  # (stance i, contact name): the contact links i and i + 1


@dataclass
class GlobalPostureResult:
    """The global generator's answer.

    Attributes:
        stances: per stance, its :class:`PostureResult` (its status from its own residuals;
            iterations and solve_time_ms those of the whole global solve).
        linking: per shared contact, "stance i-i+1:<name>:position" [m] and
            "...:orientation" [rad]: the final world-placement difference of the frame.
        status: "converged" or "not_converged: <residual> = <value>, ..." (every residual above
            tolerance, worst first, stance residuals prefixed "stance i:").
        iterations: SQP iterations made; solve_time_ms: wall time [ms].
    """

    stances: list[PostureResult]
    linking: dict[str, float]
    status: str
    iterations: int
    solve_time_ms: float

    @property
    def converged(self) -> bool:
        return self.status == "converged"


def shared_contacts(problems: list[PostureProblem]) -> list[SharedContact]:
    """Every contact name present in both stances i and i + 1 (same frame), for each i."""
    shared = []
    for i in range(len(problems) - 1):
        later = {t.contact.name: t.contact.frame for t in problems[i + 1].contacts}
        for target in problems[i].contacts:
            if later.get(target.contact.name) == target.contact.frame:
                shared.append((i, target.contact.name))
    return shared


# -- one stance's QP block -------------------------------------------------------------------

# -- linking rows ----------------------------------------------------------------------------

def _frame_state(problem: PostureProblem, q: np.ndarray,
                 frame_name: str) -> tuple[pin.SE3, np.ndarray]:
    robot = problem.robot
    _update_kinematics(robot, q)
    frame = robot.frame_id(frame_name)
    return robot.data.oMf[frame].copy(), _frame_jacobian_world(robot, frame).copy()


def _linking_rows(problems, qs, link) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(value (m,), Ji (m, nv_i), Jj (m, nv_j), residuals (position, orientation)) of the
    link: value + Ji dq_i + Jj dq_j ~ 0. A contact on a bar (the cylindrical model in both
    stances) is linked by its point on the bar and the bar's direction only (m = 5): it may
    turn about the bar between the stances, as a held contact does from one stance to the
    next in the one-by-one planner. Any other contact: the whole placement (m = 6)."""
    i, name = link
    target_i = {t.contact.name: t for t in problems[i].contacts}[name]
    target_j = {t.contact.name: t for t in problems[i + 1].contacts}[name]
    frame = target_i.contact.frame
    placement_i, jacobian_i = _frame_state(problems[i], qs[i], frame)
    placement_j, jacobian_j = _frame_state(problems[i + 1], qs[i + 1], frame)
    on_bar = target_i.model == target_j.model == "cylindrical"
    point = target_i.point_in_frame if on_bar else np.zeros(3)
    offset_i, offset_j = placement_i.rotation @ point, placement_j.rotation @ point
    rotation = placement_i.rotation @ placement_j.rotation.T
    angle = pin.log3(rotation)
    left = pin.Jlog3(rotation) @ rotation.T
    position = (placement_i.translation + offset_i) - (placement_j.translation + offset_j)
    linear_i = jacobian_i[:3] - pin.skew(offset_i) @ jacobian_i[3:]
    linear_j = jacobian_j[:3] - pin.skew(offset_j) @ jacobian_j[3:]
    angular_i, angular_j = left @ jacobian_i[3:], -left @ rotation @ jacobian_j[3:]
    if on_bar:  # only the angle's components normal to the bar (world)
        axis = target_i.placement.rotation[:, 0]
        normal = np.linalg.svd(np.eye(3) - np.outer(axis, axis))[0][:, :2].T  # (2, 3)
        angle, angular_i, angular_j = normal @ angle, normal @ angular_i, normal @ angular_j
    value = np.concatenate([position, angle])
    rows_i = np.vstack([linear_i, angular_i])
    rows_j = np.vstack([-linear_j, angular_j])
    residuals = np.array([np.linalg.norm(position), np.linalg.norm(angle)])
    return value, rows_i, rows_j, residuals


def _link_key(link: SharedContact) -> str:
    return f"stance {link[0]}-{link[0] + 1}:{link[1]}"


def _linking_residuals(problems, qs, shared) -> dict[str, float]:
    residuals = {}
    for link in shared:
        _, _, _, (position, orientation) = _linking_rows(problems, qs, link)
        residuals[f"{_link_key(link)}:position"] = float(position)
        residuals[f"{_link_key(link)}:orientation"] = float(orientation)
    return residuals


# -- the global QP ---------------------------------------------------------------------------

def _global_step(problems, qs, lams, shared, penalty_only=False, step_limit=None):
    """One stacked QP: returns per stance (dq_i, lambda_i), or None if it failed.
    ``step_limit``: the trust region's radius (default: each problem's ``max_step``)."""
    blocks = [_stance_block(p, q, lam, penalty_only, step_limit)
              for p, q, lam in zip(problems, qs, lams)]
    sizes = [b.g.size for b in blocks]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    n = int(offsets[-1])
    H = np.zeros((n, n))
    g = np.zeros(n)
    A_parts, b_parts, C_parts, cl_parts, cu_parts = [], [], [], [], []
    for block, start, size in zip(blocks, offsets[:-1], sizes):
        sl = slice(start, start + size)
        H[sl, sl] = block.H
        g[sl] = block.g
        A = np.zeros((block.A.shape[0], n))
        A[:, sl] = block.A
        C = np.zeros((block.C.shape[0], n))
        C[:, sl] = block.C
        A_parts.append(A)
        b_parts.append(block.b)
        C_parts.append(C)
        cl_parts.append(block.c_lower)
        cu_parts.append(block.c_upper)
    for link in shared:
        i = link[0]
        value, rows_i, rows_j, _ = _linking_rows(problems, qs, link)
        rows = np.zeros((value.size, n))
        nv_i, nv_j = rows_i.shape[1], rows_j.shape[1]
        rows[:, offsets[i]:offsets[i] + nv_i] = rows_i
        rows[:, offsets[i + 1]:offsets[i + 1] + nv_j] = rows_j
        reach = 0.5 * min(problems[i].max_step, problems[i + 1].max_step,
                          step_limit if step_limit is not None else np.inf)
        if penalty_only or np.max(np.abs(value)) > reach:
            weight = min(problems[i].weights.contact_penalty,
                         problems[i + 1].weights.contact_penalty)
            H += weight * rows.T @ rows
            g += weight * rows.T @ value
            continue
        A_parts.append(rows)
        b_parts.append(-value)
    A = np.vstack(A_parts)
    C = np.vstack(C_parts)
    lower = np.concatenate([b.lower for b in blocks])
    upper = np.concatenate([b.upper for b in blocks])
    qp = proxsuite.proxqp.dense.QP(n, A.shape[0], C.shape[0], True)
    qp.settings.eps_abs = QP_EPS_ABS
    qp.settings.max_iter = QP_MAX_ITER
    qp.settings.max_iter_in = QP_MAX_ITER_IN
    qp.settings.verbose = False
    qp.init(H, g, A, np.concatenate(b_parts), C, np.concatenate(cl_parts),
            np.concatenate(cu_parts), lower, upper)
    qp.solve()
    if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        return None
    x = qp.results.x
    solution = []
    for problem, start in zip(problems, offsets[:-1]):
        nv = problem.robot.nv
        size = sizes[len(solution)]
        solution.append((x[start:start + nv].copy(),
                         np.maximum(x[start + nv:start + size], 0.0)))
    return solution


def _check_input(problems, shared, q_inits) -> list[np.ndarray]:
    if not isinstance(problems, (list, tuple)) or not problems:
        raise ControllerError("generate_postures needs a non-empty list of PostureProblems")
    if len(q_inits) != len(problems):
        raise ControllerError(f"{len(problems)} problems but {len(q_inits)} initial postures")
    q_inits = [np.asarray(q, dtype=float) for q in q_inits]
    for problem, q in zip(problems, q_inits):
        if not isinstance(problem, PostureProblem):
            raise ControllerError(f"expected a PostureProblem, got {type(problem).__name__}")
        _check_problem(problem, q)
    seen = set()
    for link in shared:
        if not (isinstance(link, tuple) and len(link) == 2):
            raise ControllerError(f"a shared contact is (stance index, name), got {link!r}")
        i, name = link
        if not (isinstance(i, (int, np.integer)) and 0 <= i < len(problems) - 1):
            raise ControllerError(f"shared contact {name!r}: stance index {i} must be in "
                                  f"[0, {len(problems) - 2}] (it links stances i and i + 1)")
        frames = []
        for k in (i, i + 1):
            named = {t.contact.name: t.contact.frame for t in problems[k].contacts}
            if name not in named:
                raise ControllerError(f"shared contact {name!r} missing in stance {k} "
                                      f"(has {sorted(named)})")
            frames.append(named[name])
        if frames[0] != frames[1]:
            raise ControllerError(f"shared contact {name!r}: frame {frames[0]} in stance {i}, "
                                  f"{frames[1]} in stance {i + 1}")
        if problems[i].robot.nv != problems[i + 1].robot.nv:
            raise ControllerError("linked stances need the same robot model")
        if (int(i), name) in seen:
            raise ControllerError(f"shared contact {link!r} listed twice")
        seen.add((int(i), name))
    return q_inits


def _stance_result(problem, q, lam, step, iterations, elapsed_ms) -> PostureResult:
    return _posture_result(problem, q, lam, step, iterations, elapsed_ms)


def generate_postures(problems: list[PostureProblem], shared: list[SharedContact] | None,
                      q_inits: list[np.ndarray]) -> GlobalPostureResult:
    """Solves the stances ``problems`` together, each from its ``q_inits[i]`` (nq,), linking
    the contacts of ``shared``: each (i, name) makes the frame of contact ``name`` take the
    same world placement in stances i and i + 1 (``None``: :func:`shared_contacts`, every
    name common to consecutive stances). The iteration limit is the largest of the problems'.

    Never raises on non-convergence (the status says so and names the worst residual).

    Raises:
        ControllerError: on bad input (shapes, a shared name missing from a stance, an index
            out of range, a name listed twice, any single-stance check).
    """
    if shared is None:
        shared = shared_contacts(problems) if isinstance(problems, (list, tuple)) else []
    shared = [tuple(link) if isinstance(link, list) else link for link in shared]
    q_inits = _check_input(problems, shared, q_inits)
    started = time.perf_counter()
    qs = [pin.normalize(p.robot.model, q.copy()) for p, q in zip(problems, q_inits)]
    lams = [np.zeros(sum(t.contact.n_lambda for t in p.contacts)) for p in problems]
    steps = [np.inf] * len(problems)
    link_tolerance = min(p.tolerance for p in problems)
    max_iterations = max(p.max_iterations for p in problems)
    failure = ""
    iterations = 0

    def done() -> bool:
        for problem, q, lam, step in zip(problems, qs, lams, steps):
            residuals, _ = _residuals(problem, q, lam, step)
            if max(residuals.values()) >= problem.tolerance:
                return False
        linking = _linking_residuals(problems, qs, shared)
        return not linking or max(linking.values()) < link_tolerance

    trust = TrustRegion(max(p.max_step for p in problems), 0.5 * link_tolerance)
    for iterations in range(1, max_iterations + 1):
        solution = _global_step(problems, qs, lams, shared, step_limit=trust.radius)
        if solution is None:
            solution = _global_step(problems, qs, lams, shared, penalty_only=True,
                                    step_limit=trust.radius)
        if solution is None:
            failure = "qp_failed"
            break
        trust.update(np.concatenate([dq for dq, _ in solution]))
        for k, (problem, (dq, lam)) in enumerate(zip(problems, solution)):
            qs[k] = pin.integrate(problem.robot.model, qs[k], dq)
            lams[k] = lam
            steps[k] = float(np.max(np.abs(dq)))
        if done():
            break
    elapsed_ms = 1e3 * (time.perf_counter() - started)
    stances = [_stance_result(p, q, lam, step, iterations, elapsed_ms)
               for p, q, lam, step in zip(problems, qs, lams, steps)]
    linking = _linking_residuals(problems, qs, shared)
    everything: dict[str, float] = dict(linking)
    failing = [(k, v) for k, v in linking.items() if v >= link_tolerance]
    for index, (problem, stance) in enumerate(zip(problems, stances)):
        for key, value in stance.residuals.items():
            everything[f"stance {index}:{key}"] = value
            if value >= problem.tolerance:
                failing.append((f"stance {index}:{key}", value))
    failing.sort(key=lambda item: item[1], reverse=True)
    worst = max(everything, key=everything.get)
    if failure:
        status = (f"not_converged: {failure} at iteration {iterations}; worst residual "
                  f"{worst} = {everything[worst]:.3g}")
    elif not failing:
        status = "converged"
    else:
        status = "not_converged: " + ", ".join(f"{k} = {v:.3g}" for k, v in failing)
    return GlobalPostureResult(stances=stances, linking=linking, status=status,
                               iterations=iterations,
                               solve_time_ms=1e3 * (time.perf_counter() - started))
