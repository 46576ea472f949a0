"""The whole-body QP solved in its contacts' null space gives the full QP's solution."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.contact_null_space import eliminate_qdd_equalities, qdd_only_rows
from expert.contacts import clamp_on_bar, sole_on_plane
from expert.controller import Controller
from expert.tasks import ComTask, FrameOrientationTask, PostureTask
from expert.whole_body_qp import INFINITY, QPStatus
from models.deterministic_proxsuite import proxsuite

DATA = Path(__file__).parent / "data" / "controller_qp_two_ticks.npz"
NV = 36


def recorded_qp() -> list[np.ndarray]:
    data = np.load(DATA)
    return [data[f"{name}_0"] for name in ("H", "g", "A", "b", "C", "lower", "upper",
                                             "l_box", "u_box")]


def solve(H, g, A, b, C, lower, upper, l_box, u_box) -> np.ndarray:
    qp = proxsuite.proxqp.dense.QP(H.shape[0], A.shape[0], C.shape[0], True)
    qp.settings.eps_abs = 1e-10
    qp.init(H, g, A, b, C, lower, upper, l_box, u_box)
    qp.solve()
    assert qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    return np.asarray(qp.results.x)


def test_the_reduced_qp_has_the_full_qps_solution():
    problem = recorded_qp()
    H, g, A, b, C, lower, upper, l_box, u_box = problem
    reduced = eliminate_qdd_equalities(*problem, nv=NV, infinity=INFINITY)
    assert reduced is not None
    eliminated = qdd_only_rows(A, NV).sum()
    assert eliminated >= 12  # two soles' no-motion rows at least
    assert reduced.H.shape[0] == H.shape[0] - eliminated
    x_full = solve(*problem)
    x = reduced.full_solution(solve(*reduced.solver_inputs()))
    np.testing.assert_allclose(x, x_full, atol=1e-6)
    # The eliminated equalities hold to rounding; the other rows and bounds as in the full QP.
    np.testing.assert_allclose(A @ x, b, atol=1e-9)
    assert np.all(C @ x >= lower - 1e-7) and np.all(C @ x <= upper + 1e-7)
    assert np.all(x >= l_box - 1e-7) and np.all(x <= u_box + 1e-7)
    cost = 0.5 * x @ H @ x + g @ x
    cost_full = 0.5 * x_full @ H @ x_full + g @ x_full
    assert cost == pytest.approx(cost_full, rel=1e-8, abs=1e-12)


def test_equalities_that_lose_rank_are_not_eliminated():
    H, g, A, b, C, lower, upper, l_box, u_box = recorded_qp()
    rows = np.flatnonzero(qdd_only_rows(A, NV))
    A, b = A.copy(), b.copy()
    A[rows[1]] = A[rows[0]]  # two identical rows: J loses rank
    b[rows[1]] = b[rows[0]] + 1.0  # and no qdd meets both
    assert eliminate_qdd_equalities(H, g, A, b, C, lower, upper, l_box, u_box, nv=NV,
                                    infinity=INFINITY) is None


def four_contact_controller() -> Controller:
    env = gym.make("LadderClimb-v0")
    obs, _ = env.reset(seed=0)
    env.close()
    controller = Controller()
    controller.reset_standing(obs)
    robot = controller.robot
    for contact in (sole_on_plane("right_foot", "r", 1.0), sole_on_plane("left_foot", "l", 1.0),
                    clamp_on_bar("right_hand", "r", 0.8), clamp_on_bar("left_hand", "l", 0.8)):
        controller.add_contact(contact)
    target = robot.data.com[0] + np.array([0.03, 0.02, -0.01])  # a task that moves the model
    controller.add_task("com", ComTask(robot, target, weight=100.0))
    controller.add_task("waist", FrameOrientationTask(robot, "waist", np.eye(3), weight=10.0))
    controller.add_task("posture", PostureTask(robot, controller.q.copy(), weight=1.0))
    controller.robot.update(controller.q, controller.v)
    return controller


def test_the_controllers_qp_solves_the_same_with_and_without_elimination():
    controller = four_contact_controller()
    qp = controller.qp
    qp.eliminate_contact_motion = False
    full = qp.solve()
    qp.eliminate_contact_motion = True
    reduced = qp.solve()
    assert full.status is QPStatus.SOLVED and reduced.status is QPStatus.SOLVED
    assert np.abs(full.qdd).max() > 0.1  # the CoM task asks for motion
    np.testing.assert_allclose(reduced.qdd, full.qdd, atol=1e-4)
    np.testing.assert_allclose(reduced.torque, full.torque, atol=1e-2)  # [N m]
    total = {name: f.sum(axis=0) for name, f in reduced.point_forces.items()}
    for name, force in full.point_forces.items():
        np.testing.assert_allclose(total[name], force.sum(axis=0), atol=0.05)  # [N]


def with_row_the_contacts_fix(lower_offset: float) -> list[np.ndarray]:
    """The recorded QP with one more inequality row, a no-motion row's own qdd (the contacts
    fix its value, as they fix a held sole's distance to its rung): ``row qdd >= its fixed
    value + lower_offset``."""
    H, g, A, b, C, lower, upper, l_box, u_box = recorded_qp()
    contact_row = np.flatnonzero(qdd_only_rows(A, NV))[0]
    C = np.vstack([C, A[contact_row]])
    lower = np.append(lower, b[contact_row] + lower_offset)
    upper = np.append(upper, INFINITY)
    return [H, g, A, b, C, lower, upper, l_box, u_box]


def test_a_row_the_contacts_fix_is_left_out_when_it_holds():
    problem = with_row_the_contacts_fix(-1e-3)
    plain = eliminate_qdd_equalities(*recorded_qp(), nv=NV, infinity=INFINITY)
    reduced = eliminate_qdd_equalities(*problem, nv=NV, infinity=INFINITY)
    # In y its coefficients are rounding (1e-19): kept, proxsuite's scaling blew them up.
    assert reduced.C.shape[0] == plain.C.shape[0]
    np.testing.assert_allclose(reduced.full_solution(solve(*reduced.solver_inputs())), solve(*problem),
                               atol=1e-6)


def test_a_row_the_contacts_fix_that_breaks_leaves_the_qp_to_the_full_solver():
    problem = with_row_the_contacts_fix(+1e-3)
    assert eliminate_qdd_equalities(*problem, nv=NV, infinity=INFINITY) is None
