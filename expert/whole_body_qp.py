"""The multi-objective whole-body QP (seed paper, III-A), solved with proxsuite.

Variables x = [qdd (nv), lambda (n_lambda)]: joint accelerations, free flyer included, and the
weights of every contact point's friction-cone edges (forces f = G lambda). The objective sums
the tasks' objectives and ``lambda_weight`` ||lambda||^2; the constraints stack their rows. A
new term is a new Task or Constraint subclass: this module only sums and stacks (as mink does).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from models.deterministic_proxsuite import proxsuite

from expert.constraints import Constraint, VariableBounds
from expert.constraints.constraint import INFINITY
from expert.contact_null_space import eliminate_qdd_equalities
from expert.contacts import Contact
from expert.robot_model import RobotModel
from expert.tasks import Task
from models.errors import ControllerError

# proxsuite's inner (semi-smooth Newton) iterations per outer one: its default, 1500, let a QP
# with no solution run 285 000 iterations (8 s) before it gave up; a solvable one here needs a
# few.
MAX_INNER_ITERATIONS = 20
MAX_ITERATIONS = 200  # outer iterations of a solve
# A solve after a failed one starts afresh (proxsuite's equality-constrained guess), not from
# the failed result: warm-started from failed solves, a QP solvable again stayed failed for
# more than 10 ticks (and, with proxsuite's generic build, the test's recovery after 3
# infeasible ticks ran 3228 iterations and failed). After FAILED_SOLVES_BEFORE_CAP failures in
# a row a solve gets only MAX_ITERATIONS_WHILE_FAILING, but every FAILED_SOLVES_BEFORE_CAP-th
# the whole budget, until one succeeds: a QP with no solution tick after tick spent its whole
# budget each time (about 3000 iterations, 0.2 s a tick; an episode of LadderMount-v0 took 20
# minutes of wall time for 10 s of its safe hold); the full solves are for one that needs
# more than the cap from a fresh start.
FAILED_SOLVES_BEFORE_CAP = 10
MAX_ITERATIONS_WHILE_FAILING = 20
PROXQP_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


@dataclass
class QPContext:
    """What constraints read: the model (updated), the contacts, the control period [s]."""

    robot: RobotModel
    contacts: list[Contact]
    dt: float
    n_lambda: int = field(init=False)  # the cone-edge weights of all contacts
    n_x: int = field(init=False)  # nv + n_lambda
    _force_map: np.ndarray | None = None  # (nv, n_lambda): sum_p J_p^T G_p
    _local_jacobians: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # The contacts are fixed for the tick: sized once, read by every constraint.
        self.n_lambda = sum(c.n_lambda for c in self.contacts)
        self.n_x = self.robot.nv + self.n_lambda

    def frame_jacobian_local(self, frame: str) -> np.ndarray:
        """(6, nv) the frame's Jacobian, LOCAL frame (linear then angular), cached this tick."""
        jacobian = self._local_jacobians.get(frame)
        if jacobian is None:
            robot = self.robot
            jacobian = pin.getFrameJacobian(robot.model, robot.data, robot.frame_id(frame),
                                            pin.LOCAL)
            self._local_jacobians[frame] = jacobian
        return jacobian

    def contact_force_jacobian_transpose(self) -> np.ndarray:
        """(nv, n_lambda): the generalized force of unit cone-edge weights, sum_p J_p^T G_p
        (each contact's constant wrench basis mapped by its frame's LOCAL Jacobian)."""
        if self._force_map is None:
            force_map = np.empty((self.robot.nv, self.n_lambda))
            start = 0
            for contact in self.contacts:
                stop = start + contact.n_lambda
                np.matmul(self.frame_jacobian_local(contact.frame).T, contact.wrench_basis,
                          out=force_map[:, start:stop])
                start = stop
            self._force_map = force_map
        return self._force_map

    def point_forces(self, lam: np.ndarray) -> dict[str, np.ndarray]:
        """Each contact's point forces (k, 3) [N], world frame, exerted on the robot."""
        forces, start = {}, 0
        for contact in self.contacts:
            placement = self.robot.data.oMf[self.robot.frame_id(contact.frame)]
            forces[contact.name] = contact.point_forces(lam[start:start + contact.n_lambda],
                                                        placement.rotation)
            start += contact.n_lambda
        return forces


def _stack_constraints(terms: list, nv: int, n_x: int):
    """Stacks the constraints' terms into proxsuite's (A, b) equalities, (C, l, u) inequalities
    and (l_box, u_box) bounds: lambda >= 0, then every VariableBounds (the joint-limit dampers),
    which the solver handles far more cheaply than rows."""
    l_box = np.full(n_x, -INFINITY)
    l_box[nv:] = 0.0  # lambda >= 0
    u_box = np.full(n_x, INFINITY)
    rows = []
    for term in terms:
        if isinstance(term, VariableBounds):
            index = term.index
            l_box[index] = np.maximum(l_box[index], term.lower)
            u_box[index] = np.minimum(u_box[index], term.upper)
        elif term.A.shape[0]:
            rows.append(term)
    if not rows:
        empty = np.zeros((0, n_x))
        return empty, np.zeros(0), empty, np.zeros(0), np.zeros(0), l_box, u_box
    A_all = np.vstack([r.A for r in rows]) if len(rows) > 1 else rows[0].A
    lower = np.concatenate([r.lower for r in rows])
    upper = np.concatenate([r.upper for r in rows])
    equal = lower == upper
    inequal = ~equal
    return (A_all[equal], lower[equal], A_all[inequal], lower[inequal], upper[inequal],
            l_box, u_box)


class QPStatus(enum.Enum):
    SOLVED = "solved"
    FAILED = "failed"  # not solved (infeasible, or out of iterations): the caller falls back


@dataclass
class QPSolution:
    status: QPStatus
    qdd: np.ndarray  # (nv,) [rad/s^2, m/s^2]
    lam: np.ndarray  # (n_lambda,)
    torque: np.ndarray  # (nv - 6,) [N m] the actuated joints' torques of the solution
    iterations: int
    context: QPContext | None = None

    @property
    def point_forces(self) -> dict[str, np.ndarray]:
        """Contact name -> (k, 3) point forces [N], world frame (computed on demand: the
        control loop itself does not need them)."""
        if self.context is None:
            return {}
        return self.context.point_forces(self.lam)


class WholeBodyQP:
    """Tasks, constraints and contacts, changed at run time, solved at every control tick.

    Args:
        robot: the controller's model.
        dt: control period [s].
        lambda_weight: weight of ||lambda||^2 (keeps the Hessian positive definite).
        acceleration_weight: weight of ||qdd||^2, for the same reason.
        eliminate_contact_motion: solve the contacts' no-motion equalities first and the QP
            in their null space (:mod:`expert.contact_null_space`): the same solution, about
            half the solver's time with four contacts. False solves the QP as stated.
    """

    def __init__(self, robot: RobotModel, dt: float, lambda_weight: float = 1e-6,
                 acceleration_weight: float = 1e-6,
                 eliminate_contact_motion: bool = True) -> None:
        self.robot = robot
        self.dt = dt
        self.lambda_weight = lambda_weight
        self.acceleration_weight = acceleration_weight
        self.eliminate_contact_motion = eliminate_contact_motion
        self.tasks: dict[str, Task] = {}
        self.constraints: list[Constraint] = []
        self.contacts: dict[str, Contact] = {}
        self._solver = None
        self._dims = None
        self.failed_in_a_row = 0  # solves that failed since the last one that succeeded

    # -- run-time changes ---------------------------------------------------------------------
    def add_task(self, name: str, task: Task) -> None:
        self.tasks[name] = task

    def remove_task(self, name: str) -> None:
        self._pop(self.tasks, name, "task")

    def add_contact(self, contact: Contact) -> None:
        self.contacts[contact.name] = contact

    def remove_contact(self, name: str) -> None:
        self._pop(self.contacts, name, "contact")

    @staticmethod
    def _pop(table: dict, name: str, kind: str):
        try:
            return table.pop(name)
        except KeyError:
            raise ControllerError(f"no {kind} named {name!r}; {kind}s: {sorted(table)}") from None

    # -- solving ------------------------------------------------------------------------------
    def _objective(self, context: QPContext) -> tuple[np.ndarray, np.ndarray]:
        """(H, g) over x: the tasks' objectives plus the regularizations."""
        robot = self.robot
        nv, n_x = robot.nv, context.n_x
        H_qdd = np.zeros((nv, nv))
        g = np.zeros(n_x)
        for task in self.tasks.values():
            objective = task.compute_qp_objective(robot, robot.v)
            H_qdd += objective.H
            g[:nv] += objective.c
        H = np.zeros((n_x, n_x))
        H[:nv, :nv] = H_qdd
        diagonal = H.reshape(-1)[::n_x + 1]  # a view of H's diagonal
        diagonal[:nv] += self.acceleration_weight
        diagonal[nv:] += self.lambda_weight
        return H, g

    def solve(self) -> QPSolution:
        """Solves the QP at the model's last update(); never raises on a failed solve."""
        robot = self.robot
        context = QPContext(robot, list(self.contacts.values()), self.dt)
        nv, n_x = robot.nv, context.n_x
        H, g = self._objective(context)
        x, iterations = self._solve(H, g, [c.compute_rows(context) for c in self.constraints],
                                    nv, n_x)
        if x is None:
            self.failed_in_a_row += 1
            return QPSolution(QPStatus.FAILED, np.zeros(nv), np.zeros(n_x - nv),
                              np.zeros(nv - 6), iterations)
        self.failed_in_a_row = 0
        qdd, lam = x[:nv], x[nv:]
        generalized = (robot.data.M @ qdd + robot.data.nle
                       - context.contact_force_jacobian_transpose() @ lam)
        return QPSolution(QPStatus.SOLVED, qdd, lam, generalized[6:], iterations, context)

    def _solve(self, H, g, terms: list, nv: int, n_x: int) -> tuple[np.ndarray | None, int]:
        """(x, proxsuite's iterations) for the objective and the constraints' terms; x is None
        when the QP has no solution or the solver did not find it (a row with lower > upper:
        0 iterations)."""
        problem = _stack_constraints(terms, nv, n_x)
        A, b, C, lower, upper, l_box, u_box = problem
        if (lower > upper).any() or (l_box > u_box).any():
            # proxsuite reports such rows as solved while breaking them: no solution exists.
            return None, 0
        reduced = (eliminate_qdd_equalities(H, g, *problem, nv=nv, infinity=INFINITY)
                   if self.eliminate_contact_motion else None)
        if reduced is not None:
            results = self._run_solver(*reduced.solver_inputs(), reduced=True)
            x = reduced.full_solution(np.asarray(results.x))
        else:
            results = self._run_solver(H, g, *problem, reduced=False)
            x = np.asarray(results.x)
        if results.info.status != PROXQP_SOLVED or not np.isfinite(x).all():
            return None, int(results.info.iter)
        return x, int(results.info.iter)

    def _run_solver(self, H, g, A, b, C, lower, upper, l_box, u_box, reduced: bool):
        """proxsuite's results, warm-started from the last solve of the same dimensions."""
        n_x = H.shape[0]
        dims = (n_x, A.shape[0], C.shape[0], reduced)
        failing = self.failed_in_a_row >= FAILED_SOLVES_BEFORE_CAP
        after_failure = self.failed_in_a_row > 0
        if dims != self._dims:
            # proxsuite's primal-dual LDLT (its default here). The primal LDLT is 20 % faster
            # standing, but on the ladder it ran into hundreds of iterations, and once out of
            # them (tests/test_expert_limb_transfer.py's hand change: 1 failed tick).
            self._solver = proxsuite.proxqp.dense.QP(
                n_x, A.shape[0], C.shape[0], True,
                dense_backend=proxsuite.proxqp.dense.DenseBackend.PrimalDualLDLT)
            self._solver.settings.eps_abs = 1e-6
            self._solver.settings.max_iter_in = MAX_INNER_ITERATIONS
            self._solver.settings.verbose = False
            self._solver.init(H, g, A, b, C, lower, upper, l_box, u_box)
            self._dims = dims
        else:
            self._solver.settings.initial_guess = (
                proxsuite.proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
                if after_failure else proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT)
            self._solver.update(H, g, A, b, C, lower, upper, l_box, u_box)
        capped = failing and self.failed_in_a_row % FAILED_SOLVES_BEFORE_CAP != 0
        self._solver.settings.max_iter = (MAX_ITERATIONS_WHILE_FAILING if capped
                                          else MAX_ITERATIONS)
        self._solver.solve()
        return self._solver.results
