"""Safety of the whole-body controller (expert/): no simulator inside it, bad sensor values
refused before any command, a failed QP handled inside the loop, and standing still in MuJoCo.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.constraints import (
    CollisionConstraint,
    Constraint,
    ContactConstraint,
    DynamicsConstraint,
    JointLimitConstraint,
    LinearRows,
    VariableBounds,
)
from expert.contacts import sole_on_plane
from expert.controller import FALLBACK_DAMPING, Controller
from expert.tasks import ComTask, FrameOrientationTask, PostureTask
from expert.whole_body_qp import (
    FAILED_SOLVES_BEFORE_CAP,
    MAX_INNER_ITERATIONS,
    MAX_ITERATIONS_WHILE_FAILING,
    QPSolution,
    QPStatus,
)
from ladder_env.observation_layout import observation_structure
from models.errors import InvalidObservationError

EXPERT_DIR = Path(__file__).resolve().parents[1] / "expert"
EXPERT_MODULES = ("expert", "expert.controller", "expert.whole_body_qp", "expert.tasks",
                  "expert.constraints", "expert.contacts", "expert.robot_model")
FRICTION = 1.0
STANDING_STEPS = 2000  # 10 s
COM_TOLERANCE_M = 0.01


@pytest.fixture(scope="module")
def env():
    environment = gym.make("LadderClimb-v0")
    yield environment
    environment.close()


@pytest.fixture
def observation(env) -> np.ndarray:
    obs, _ = env.reset(seed=0)
    return obs


def standing_controller(obs: np.ndarray) -> tuple[Controller, np.ndarray]:
    """The issue's standing set-up: both soles flat, CoM, posture and waist attitude held."""
    controller = Controller()
    controller.reset_standing(obs)
    robot = controller.robot
    com0 = robot.data.com[0].copy()
    controller.add_contact(sole_on_plane("right_foot", "r", FRICTION))
    controller.add_contact(sole_on_plane("left_foot", "l", FRICTION))
    controller.add_task("com", ComTask(robot, com0, weight=100, stiffness=20))
    controller.add_task("posture", PostureTask(robot, controller.q.copy(), weight=1,
                                               stiffness=10))
    controller.add_task("waist", FrameOrientationTask(robot, "waist", np.eye(3), weight=10,
                                                      stiffness=20))
    return controller, com0


# -- no simulator in the expert ---------------------------------------------------------------


def test_expert_imports_no_simulator():
    code = ("import sys\n"
            f"import {', '.join(EXPERT_MODULES)}\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'dm_control'))\n"
            "print(bad)\n"
            "sys.exit(1 if bad else 0)\n")
    result = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                            text=True, timeout=60, cwd=EXPERT_DIR.parent)
    assert result.returncode == 0, (
        f"importing the expert loads a simulator: {result.stdout}{result.stderr}")


SIMULATOR_IMPORT = re.compile(
    r"^\s*(?:from\s+(?:mujoco|dm_control)\b|import\s+(?:[\w.]+\s*(?:as\s+\w+)?\s*,\s*)*"
    r"(?:mujoco|dm_control)\b)|import_module\(\s*[\"'](?:mujoco|dm_control)|"
    r"__import__\(\s*[\"'](?:mujoco|dm_control)", re.MULTILINE)


def test_no_simulator_import_line_under_expert():
    files = sorted(EXPERT_DIR.rglob("*.py"))
    assert len(files) >= 10, f"expert/ sources not found under {EXPERT_DIR}"
    offenders = [f"{path.relative_to(EXPERT_DIR.parent)}: {match.group(0).strip()}"
                 for path in files
                 for match in SIMULATOR_IMPORT.finditer(path.read_text())]
    assert not offenders, f"simulator imports in expert/: {offenders}"


def test_simulator_import_pattern_catches_the_forms():
    for line in ("import mujoco", "import mujoco.viewer", "from mujoco import viewer",
                 "    import numpy as np, mujoco", "from dm_control import mjcf",
                 "import dm_control.suite", "importlib.import_module('mujoco')"):
        assert SIMULATOR_IMPORT.search(line), line
    for line in ("# the expert never imports mujoco", "import numpy", "x = 'mujoco'"):
        assert not SIMULATOR_IMPORT.search(line), line


# -- bad observations -------------------------------------------------------------------------


@pytest.mark.parametrize("field,index,value", [("imu_gyro", 1, np.nan),
                                               ("joint_position", 3, np.inf),
                                               ("wrench_left_ankle", 2, -np.inf),
                                               ("imu_orientation", 0, np.nan)])
def test_non_finite_sensor_value_raises_naming_the_field(observation, field, index, value):
    structure = observation_structure(False)
    controller, _ = standing_controller(observation)
    controller.step(observation)
    q_before, v_before = controller.q.copy(), controller.v.copy()
    diagnostics_before = controller.diagnostics.status, controller.diagnostics.fallbacks
    solution_before = controller.diagnostics.solution
    bad = observation.copy()
    bad[structure[field]][index] = value
    with pytest.raises(InvalidObservationError, match=field) as raised:
        controller.step(bad)
    assert isinstance(raised.value, ValueError)
    # Nothing moved: the model, its velocity, the last solution.
    assert np.array_equal(controller.q, q_before) and np.array_equal(controller.v, v_before)
    assert (controller.diagnostics.status, controller.diagnostics.fallbacks) == diagnostics_before
    assert controller.diagnostics.solution is solution_before
    # A fresh controller is not started from the bad observation either.
    fresh = Controller()
    with pytest.raises(InvalidObservationError, match=field):
        fresh.step(bad)
    assert fresh.q is None
    with pytest.raises(InvalidObservationError, match=field):
        fresh.reset_standing(bad)


def test_short_or_malformed_observation_raises_naming_the_size(observation):
    controller = Controller()
    expected = observation_structure(False)["ladder"].stop
    assert controller.observation_size == expected == observation.size
    for bad in (observation[:-1], observation[:10], np.zeros(0)):
        with pytest.raises(InvalidObservationError, match=str(expected)):
            controller.step(bad)
    with pytest.raises(InvalidObservationError, match=str(expected)):
        controller.step(np.stack([observation, observation]))
    assert controller.q is None
    # A longer (privileged) observation holds the sensed fields first: accepted.
    action = controller.step(np.concatenate([observation, np.zeros(25)]))
    assert action.shape == (30,) and np.all(np.isfinite(action))


# -- a failed QP ------------------------------------------------------------------------------


class ContradictoryContactRows(Constraint):
    """The contact rows, the second asking for the first's acceleration plus 1: no solution,
    with the dimensions of the feasible QP (the solver is updated, warm-started)."""

    def __init__(self) -> None:
        self.inner = ContactConstraint()

    def compute_rows(self, context) -> LinearRows:
        A, lower, _ = self.inner.compute_rows(context)
        A, b = A.copy(), lower.copy()
        A[1] = A[0]
        b[1] = b[0] + 1.0
        return LinearRows(A, b, b.copy())


class ContradictoryEquality(Constraint):
    """Extra rows qdd_0 = 1 and qdd_0 = 2: no solution, and new QP dimensions."""

    def compute_rows(self, context) -> LinearRows:
        A = np.zeros((2, context.n_x))
        A[:, 0] = 1.0
        return LinearRows(A, np.array([1.0, 2.0]), np.array([1.0, 2.0]))


class InvertedJointLimits(Constraint):
    """The joint-limit bounds, one asking lower > upper (10 <= qdd_i <= -10): no solution."""

    def __init__(self) -> None:
        self.inner = JointLimitConstraint()

    def compute_rows(self, context) -> VariableBounds:
        index, lower, upper = self.inner.compute_rows(context)
        lower, upper = lower.copy(), upper.copy()
        lower[0], upper[0] = 10.0, -10.0
        return VariableBounds(index, lower, upper)


def moving_controller(env, observation, ticks: int = 40) -> Controller:
    """The standing controller with its CoM target moved 3 cm forward: the model moves."""
    controller, com0 = standing_controller(observation)
    controller.qp.tasks["com"].set_target(com0 + np.array([0.03, 0.0, 0.0]))
    obs = observation
    for _ in range(ticks):
        obs, _, terminated, truncated, _ = env.step(controller.step(obs))
        assert controller.diagnostics.status is QPStatus.SOLVED
        assert not (terminated or truncated)
    assert np.linalg.norm(controller.v) > 1e-3, "the model should be moving"
    return controller, obs


def check_fallback_tick(controller, obs, fallbacks_before):
    v_before = controller.v.copy()
    action = controller.step(obs)  # must not raise
    assert action.shape == (30,) and action.dtype == np.float32
    assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
    assert controller.diagnostics.status is QPStatus.FAILED
    assert controller.diagnostics.fallbacks == fallbacks_before + 1
    assert np.all(np.isfinite(controller.q)) and np.all(np.isfinite(controller.v))
    assert np.linalg.norm(controller.v) < np.linalg.norm(v_before)
    np.testing.assert_allclose(controller.v, (1 - FALLBACK_DAMPING) * v_before, atol=1e-12)
    return action


def test_failed_solution_falls_back_damps_and_recovers(env, observation, monkeypatch):
    controller, obs = moving_controller(env, observation)
    nv = controller.robot.nv
    n_lambda = 2 * 16
    failed = QPSolution(QPStatus.FAILED, np.full(nv, np.nan), np.zeros(n_lambda),
                        np.zeros(nv - 6), {}, 200)
    monkeypatch.setattr(controller.qp, "solve", lambda: failed)
    for i in range(3):
        action = check_fallback_tick(controller, obs, i)
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
    monkeypatch.undo()
    controller.step(obs)
    assert controller.diagnostics.status is QPStatus.SOLVED
    assert controller.diagnostics.fallbacks == 3


def run_infeasible_then_feasible(env, controller, obs, replace, replacement):
    constraints = controller.qp.constraints
    index = next(i for i, c in enumerate(constraints) if isinstance(c, replace))
    feasible = constraints[index]
    if replacement is None:
        constraints.append(ContradictoryEquality())
    else:
        constraints[index] = replacement
    for i in range(3):
        action = check_fallback_tick(controller, obs, i)
        assert controller.diagnostics.solution.status is QPStatus.FAILED
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
    if replacement is None:
        constraints.pop()
    else:
        constraints[index] = feasible
    for _ in range(5):  # recovers at once, and stays solved
        obs, _, terminated, _, _ = env.step(controller.step(obs))
        assert controller.diagnostics.status is QPStatus.SOLVED
        assert np.all(np.isfinite(controller.diagnostics.solution.qdd))
        assert not terminated
    assert controller.diagnostics.fallbacks == 3


@pytest.mark.parametrize("case", ["same_dimensions", "extra_rows"])
def test_infeasible_qp_falls_back_damps_and_recovers(env, observation, case):
    controller, obs = moving_controller(env, observation)
    if case == "same_dimensions":
        run_infeasible_then_feasible(env, controller, obs, ContactConstraint,
                                     ContradictoryContactRows())
    else:
        run_infeasible_then_feasible(env, controller, obs, ContactConstraint, None)


def test_a_qp_failing_tick_after_tick_gets_few_iterations_until_it_solves(env, observation):
    controller, obs = moving_controller(env, observation)
    constraints = controller.qp.constraints
    index = next(i for i, c in enumerate(constraints) if isinstance(c, ContactConstraint))
    feasible, constraints[index] = constraints[index], ContradictoryContactRows()
    iterations = []
    for _ in range(2 * FAILED_SOLVES_BEFORE_CAP + 5):
        obs, _, terminated, _, _ = env.step(controller.step(obs))
        assert controller.diagnostics.status is QPStatus.FAILED and not terminated
        iterations.append(controller.diagnostics.qp_iterations)
    assert controller.qp.failed_in_a_row == 2 * FAILED_SOLVES_BEFORE_CAP + 5
    # proxsuite counts inner iterations: a solve under the cap makes at most this many.
    capped = MAX_ITERATIONS_WHILE_FAILING * MAX_INNER_ITERATIONS
    # Each failed solve is followed by a fresh start: warm-started from the failed ones, the
    # first ten made up to 1129 iterations each (AVX2 build); from the equality-constrained
    # guess these fail in 1-2.
    assert sum(iterations) <= len(iterations) * capped, iterations
    under_cap = [n for k, n in enumerate(iterations)
                 if k >= FAILED_SOLVES_BEFORE_CAP and k % FAILED_SOLVES_BEFORE_CAP != 0]
    assert max(under_cap) <= capped, iterations
    # Solvable again, it solves at once (started afresh, not from the failed solve).
    constraints[index] = feasible
    obs, _, _, _, _ = env.step(controller.step(obs))
    assert controller.diagnostics.status is QPStatus.SOLVED
    assert controller.qp.failed_in_a_row == 0


def test_rows_with_lower_above_upper_are_a_failed_qp(env, observation):
    controller, obs = moving_controller(env, observation)
    run_infeasible_then_feasible(env, controller, obs, JointLimitConstraint,
                                 InvertedJointLimits())


def test_zero_torque_limits_never_raise(env, observation):
    """With zero torque bounds the QP may not hold the robot: whatever its status, a step
    returns a valid action and the statuses and fallbacks stay consistent."""
    controller, _ = standing_controller(observation)
    constraints = controller.qp.constraints
    index = next(i for i, c in enumerate(constraints) if isinstance(c, DynamicsConstraint))
    constraints[index] = DynamicsConstraint(np.zeros(controller.robot.nv - 6))
    failures = 0
    for _ in range(3):
        action = controller.step(observation)
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
        solution = controller.diagnostics.solution
        if solution.status is QPStatus.FAILED:
            failures += 1
        else:
            assert np.max(np.abs(solution.torque)) <= 1e-4
    assert controller.diagnostics.fallbacks == failures


# -- standing in MuJoCo -----------------------------------------------------------------------


def test_standing_ten_seconds_in_mujoco(env, observation):
    controller, com0 = standing_controller(observation)
    robot = controller.robot
    unwrapped = env.unwrapped
    waist = unwrapped.model.body("waist").id
    effort = robot.model.effortLimit[6:]
    obs = observation
    com_errors = np.empty(STANDING_STEPS)
    worst_cone = -np.inf  # max over points of (tangential - mu normal) and (-normal)
    worst_torque = 0.0  # max |tau| / limit
    for step in range(STANDING_STEPS):
        action = controller.step(obs)
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= 1.0)
        solution = controller.diagnostics.solution
        assert solution.status is QPStatus.SOLVED, f"step {step}: QP {solution.status}"
        assert np.all(np.abs(solution.torque) <= effort + 1e-6), (
            f"step {step}: torque beyond limits by "
            f"{np.max(np.abs(solution.torque) - effort):.3g} N m")
        worst_torque = max(worst_torque, np.max(np.abs(solution.torque) / effort))
        assert set(solution.point_forces) == {"right_foot", "left_foot"}
        for name, forces in solution.point_forces.items():
            normal = forces[:, 2]  # flat soles: the normal is world z
            tangential = np.linalg.norm(forces[:, :2], axis=1)
            assert np.all(normal >= -1e-6), f"step {step}: {name} pulls: {normal}"
            assert np.all(tangential <= FRICTION * normal + 1e-6), (
                f"step {step}: {name} outside its friction cone: {tangential} > {normal}")
            worst_cone = max(worst_cone, np.max(tangential - FRICTION * normal),
                             np.max(-normal))
        obs, _, terminated, truncated, _ = env.step(action)
        assert not terminated, f"fell at step {step} ({step * controller.dt:.3f} s)"
        assert not truncated
        com_errors[step] = np.linalg.norm(unwrapped.data.subtree_com[waist] - com0)
        assert com_errors[step] <= COM_TOLERANCE_M, (
            f"step {step}: CoM {1e3 * com_errors[step]:.2f} mm from its start")
    assert np.all(obs[observation_structure(False)["servo_on"]] == 1.0), "a servo tripped"
    assert controller.diagnostics.fallbacks == 0
    print(f"\nstanding 10 s: max CoM error {1e3 * com_errors.max():.2f} mm "
          f"(final {1e3 * com_errors[-1]:.2f} mm), max |tau|/limit {worst_torque:.3f}, "
          f"worst cone margin {worst_cone:.1f} N")


# -- a collision pair inside its security distance, pinned by the contacts --------------------


def test_pinned_pair_inside_its_security_distance_is_held_not_pushed_out(env, observation):
    """The soles, both held by their contacts, 5 cm inside the security distance of a sole
    pair: dampers that asked them apart would leave the QP no solution. Held from coming
    closer instead, every tick solves and the soles stay where they are."""
    controller, _ = standing_controller(observation)
    robot = controller.robot
    probe = CollisionConstraint([("r_sole", "l_sole")], influence_m=1.0, security_m=0.5)
    apart_m = probe.pair_distances(robot)[("r_sole", "l_sole")].distance
    controller.qp.constraints.append(CollisionConstraint(
        [("r_sole", "l_sole")], influence_m=1.0, security_m=apart_m + 0.05,
        geometry=probe.geometry))
    obs = observation
    for _ in range(20):
        obs, *_ = env.step(controller.step(obs))
    assert controller.diagnostics.fallbacks == 0
    robot.update_kinematics(controller.q)
    now_m = probe.pair_distances(robot)[("r_sole", "l_sole")].distance
    assert abs(now_m - apart_m) < 1e-3  # held: neither pushed apart nor closer
