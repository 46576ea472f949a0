"""The whole-body QP's tasks and contact terms against finite differences (as mink tests its tasks).

At random configurations q (joint angles within their limits, a random free-flyer pose) and random
tangent directions dq (pinocchio's tangent space: the waist's linear and angular velocity in the
waist frame, then the joint rates):

* every task's Jacobian: (x(q + eps dq) - x(q - eps dq)) / (2 eps) = J dq, the sums on the
  configuration manifold taken with ``pin.integrate``; for the orientation task x is a rotation
  and the difference is log3(R(q+) R(q-)^T), world frame;
* every task's error follows its Jacobian: d e / dq . dq = -J dq (e = target - x(q));
* every task's drift: d/dt (J(q(t)) v) at t = 0 = Jdot v for q(t) = q + t v (qdd = 0);
* the contact constraint's Jacobian and drift, and the contact-force map of ``QPContext``
  against a direct construction (J_point^T edge for each cone edge);
* the friction-cone edges, and the set-point objective (H, c) of every task.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize

from expert.constraints import ContactConstraint, DynamicsConstraint, JointLimitConstraint
from expert.contacts import (
    Contact,
    clamp_on_bar,
    clamp_wall_points,
    sole_on_plane,
    sole_on_rung,
    turning_about_bar,
    with_frictionless_walls,
)
from expert.robot_model import RobotModel
from expert.tasks import (
    ComTask,
    FrameLinearVelocityTask,
    FrameOrientationTask,
    FramePositionTask,
    PostureTask,
)
from expert.whole_body_qp import QPContext
from models.errors import ControllerError

EPS = 1e-6  # finite-difference step (configuration and time)
SEEDS = range(4)
FRAMES = ("r_sole", "l_gripper", "waist")
DT = 0.005


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.load()


def random_state(robot: RobotModel, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, v, dq): body joints uniform within their limits, a random free-flyer pose, a random
    velocity v and a random unit tangent direction dq."""
    rng = np.random.default_rng(seed)
    model = robot.model
    q = pin.neutral(model)
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    quaternion = rng.normal(size=4)
    q[3:7] = quaternion / np.linalg.norm(quaternion)
    low = model.lowerPositionLimit[robot.body_joint_q]
    high = model.upperPositionLimit[robot.body_joint_q]
    q[robot.body_joint_q] = rng.uniform(low, high)
    v = rng.normal(size=robot.nv)
    dq = rng.normal(size=robot.nv)
    return q, v, dq / np.linalg.norm(dq)


def shifted(robot: RobotModel, q: np.ndarray, dq: np.ndarray, step: float) -> np.ndarray:
    return pin.integrate(robot.model, q, step * dq)


def central_difference(robot, q, dq, quantity, v=None, eps=EPS):
    """(quantity(q + eps dq) - quantity(q - eps dq)) / (2 eps), the model updated at each
    side with velocity v (zero by default); ``quantity(robot)`` reads the updated model."""
    v = np.zeros(robot.nv) if v is None else v
    robot.update(shifted(robot, q, dq, eps), v)
    plus = np.array(quantity(robot), dtype=float)
    robot.update(shifted(robot, q, dq, -eps), v)
    minus = np.array(quantity(robot), dtype=float)
    return (plus - minus) / (2 * eps)


def time_derivative_of_velocity(robot, q, v, velocity, eps=EPS):
    """d/dt velocity(q(t), v) at t = 0 for q(t) = q + t v (qdd = 0): central differences."""
    return central_difference(robot, q, v, velocity, v=v, eps=eps)


def assert_close(actual, expected, tolerance, what):
    actual, expected = np.asarray(actual), np.asarray(expected)
    error = np.max(np.abs(actual - expected))
    scale = max(1.0, np.max(np.abs(expected)))
    assert error <= tolerance * scale, (
        f"{what}: max error {error:.3g} (scale {scale:.3g})\nactual   {actual}\n"
        f"expected {expected}")


def frame_position(frame_id):
    return lambda robot: robot.data.oMf[frame_id].translation.copy()


def make_tasks(robot: RobotModel, q: np.ndarray, seed: int) -> dict[str, object]:
    """One task of each kind (several frames), targets random near the current values."""
    rng = np.random.default_rng(1000 + seed)
    robot.update(q, np.zeros(robot.nv))
    tasks = {"posture": PostureTask(robot, random_state(robot, 500 + seed)[0], weight=2.0,
                                    stiffness=10.0),
             "com": ComTask(robot, robot.data.com[0] + rng.normal(scale=0.05, size=3),
                            weight=100.0, stiffness=20.0),
             "com_xy": ComTask(robot, rng.normal(size=3), weight=3.0, axes=(0, 1))}
    for frame in FRAMES:
        tasks[f"position_{frame}"] = FramePositionTask(
            robot, frame, rng.normal(size=3), weight=5.0, stiffness=50.0)
        tasks[f"orientation_{frame}"] = FrameOrientationTask(
            robot, frame, pin.exp3(rng.normal(size=3)), weight=10.0, stiffness=30.0,
            damping=4.0)
        tasks[f"linear_velocity_{frame}"] = FrameLinearVelocityTask(
            robot, frame, rng.normal(size=3), weight=7.0, stiffness=15.0)
    tasks["position_z_r_sole"] = FramePositionTask(robot, "r_sole", rng.normal(size=3), axes=(2,))
    tasks["orientation_xy_waist"] = FrameOrientationTask(robot, "waist", np.eye(3), axes=(0, 1))
    return tasks


# -- Jacobians --------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_posture_jacobian_and_error(robot, seed):
    q, _, dq = random_state(robot, seed)
    task = PostureTask(robot, random_state(robot, 500 + seed)[0])
    robot.update(q, np.zeros(robot.nv))
    jacobian = task.compute_jacobian(robot)
    assert jacobian.shape == (28, robot.nv)
    assert np.all(jacobian[:, :6] == 0), "the posture task must leave the free flyer alone"
    measured = central_difference(robot, q, dq, lambda r: r.q[r.body_joint_q])
    assert_close(jacobian @ dq, measured, 1e-7, "posture J dq")
    measured_error = central_difference(robot, q, dq, task.compute_error)
    assert_close(-jacobian @ dq, measured_error, 1e-7, "posture d e = -J dq")
    robot.update(q, np.zeros(robot.nv))
    assert_close(task.compute_error(robot), task.target - q[robot.body_joint_q], 1e-12,
                 "posture error")


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("seed", SEEDS)
def test_frame_position_jacobian_and_error(robot, seed, frame):
    q, _, dq = random_state(robot, seed)
    task = FramePositionTask(robot, frame, np.array([0.3, -0.2, 0.5]))
    robot.update(q, np.zeros(robot.nv))
    jacobian = task.compute_jacobian(robot).copy()
    assert jacobian.shape == (3, robot.nv)
    measured = central_difference(robot, q, dq, frame_position(task.frame_id))
    assert_close(jacobian @ dq, measured, 1e-6, f"{frame} position J dq")
    measured_error = central_difference(robot, q, dq, task.compute_error)
    assert_close(-jacobian @ dq, measured_error, 1e-6, f"{frame} position d e = -J dq")


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("seed", SEEDS)
def test_frame_orientation_jacobian_and_error(robot, seed, frame):
    q, _, dq = random_state(robot, seed)
    task = FrameOrientationTask(robot, frame, np.eye(3))
    robot.update(q, np.zeros(robot.nv))
    jacobian = task.compute_jacobian(robot).copy()
    rotation = robot.data.oMf[task.frame_id].rotation.copy()
    assert jacobian.shape == (3, robot.nv)
    robot.update(shifted(robot, q, dq, EPS), np.zeros(robot.nv))
    plus = robot.data.oMf[task.frame_id].rotation.copy()
    robot.update(shifted(robot, q, dq, -EPS), np.zeros(robot.nv))
    minus = robot.data.oMf[task.frame_id].rotation.copy()
    measured = pin.log3(plus @ minus.T) / (2 * EPS)  # world-frame angular velocity
    assert_close(jacobian @ dq, measured, 1e-6, f"{frame} orientation J dq")
    # At the target (e = 0) the error moves as -omega: d e = -J dq.
    task.set_target(rotation)
    measured_error = central_difference(robot, q, dq, task.compute_error)
    assert_close(-jacobian @ dq, measured_error, 1e-6, f"{frame} orientation d e = -J dq")
    # Away from the target, e = log3(R_target R^T): R = exp3(-e) R_target.
    target = pin.exp3(np.array([0.3, -0.5, 0.2]))
    task.set_target(target)
    robot.update(q, np.zeros(robot.nv))
    assert_close(pin.exp3(-task.compute_error(robot)) @ target, rotation, 1e-9,
                 f"{frame} orientation error")


@pytest.mark.parametrize("seed", SEEDS)
def test_com_jacobian_and_error(robot, seed):
    q, _, dq = random_state(robot, seed)
    task = ComTask(robot, np.array([0.1, 0.0, 0.8]))
    robot.update(q, np.zeros(robot.nv))
    jacobian = task.compute_jacobian(robot).copy()
    assert jacobian.shape == (3, robot.nv)
    com = robot.data.com[0].copy()
    direct = pin.centerOfMass(robot.model, robot.model.createData(), q)
    assert_close(com, direct, 1e-12, "CoM of update()")
    measured = central_difference(robot, q, dq, lambda r: r.data.com[0].copy())
    assert_close(jacobian @ dq, measured, 1e-6, "CoM J dq")
    measured_error = central_difference(robot, q, dq, task.compute_error)
    assert_close(-jacobian @ dq, measured_error, 1e-6, "CoM d e = -J dq")
    xy = ComTask(robot, np.array([0.1, 0.0, 0.8]), axes=(0, 1))
    robot.update(q, np.zeros(robot.nv))
    assert_close(xy.compute_jacobian(robot), jacobian[:2], 0.0, "CoM axis selection")


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("seed", SEEDS)
def test_frame_linear_velocity_jacobian_and_error(robot, seed, frame):
    q, v, dq = random_state(robot, seed)
    target = np.array([0.2, -0.1, 0.4])
    task = FrameLinearVelocityTask(robot, frame, target)
    robot.update(q, v)
    jacobian = task.compute_jacobian(robot).copy()
    assert jacobian.shape == (3, robot.nv)
    linear = pin.getFrameJacobian(robot.model, robot.data, task.frame_id,
                                  pin.LOCAL_WORLD_ALIGNED)[:3]
    assert_close(jacobian, linear, 0.0, f"{frame} velocity task J = linear frame Jacobian")
    assert_close(task.compute_error(robot), target - jacobian @ v, 1e-9,
                 f"{frame} velocity error = target - J v")
    measured = central_difference(robot, q, dq, frame_position(task.frame_id))
    assert_close(jacobian @ dq, measured, 1e-6, f"{frame} velocity-task J dq")


# -- drifts (Jdot v) --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_task_drifts_match_time_derivative_of_task_velocity(robot, seed):
    q, v, _ = random_state(robot, seed)
    tasks = make_tasks(robot, q, seed)
    for name, task in tasks.items():
        robot.update(q, v)
        drift = task.compute_drift(robot).copy()
        measured = time_derivative_of_velocity(
            robot, q, v, lambda r, t=task: t.compute_jacobian(r) @ r.v)
        assert_close(drift, measured, 1e-5, f"{name} drift Jdot v")


@pytest.mark.parametrize("seed", SEEDS)
def test_linear_velocity_task_error_rate_is_minus_drift_at_zero_acceleration(robot, seed):
    """With qdd = 0 the frame's velocity changes by Jdot v: d e / dt = -Jdot v."""
    q, v, _ = random_state(robot, seed)
    task = FrameLinearVelocityTask(robot, "l_gripper", np.zeros(3))
    robot.update(q, v)
    drift = task.compute_drift(robot).copy()
    measured = time_derivative_of_velocity(robot, q, v, task.compute_error)
    assert_close(-drift, measured, 1e-5, "velocity-task d e/dt")


# -- contact constraint and contact forces ----------------------------------------------------


def contacts_for_tests() -> list[Contact]:
    return [sole_on_plane("right_foot", "r", 0.7), clamp_on_bar("left_hand", "l", 0.9),
            sole_on_rung("left_foot", "l", 0.5, 0.03, 0.2)]


@pytest.mark.parametrize("seed", SEEDS)
def test_contact_constraint_jacobian_and_drift(robot, seed):
    q, v, dq = random_state(robot, seed)
    contacts = contacts_for_tests()
    contacts[1].free_axes = (2,)  # the clamp's insertion axis under force control
    constraint = ContactConstraint(velocity_correction=0.0)

    def rows_of(contact_list, r):
        return constraint.compute_rows(QPContext(r, contact_list, DT))

    def rows(r):
        return rows_of(contacts, r)

    robot.update(q, v)
    context = QPContext(robot, contacts, DT)
    A, lower, upper = rows(robot)
    assert A.shape == (6 + 5 + 6, context.n_x)
    assert np.array_equal(lower, upper), "the contact rows are equalities"
    assert np.all(A[:, robot.nv:] == 0)
    kept = [list(range(6)), [0, 1, 3, 4, 5], list(range(6))]
    # Jacobian: the LOCAL twist, log6(M(q-)^-1 M(q+)) / (2 eps).
    frames = [robot.frame_id(c.frame) for c in contacts]
    robot.update(shifted(robot, q, dq, EPS), v)
    plus = [robot.data.oMf[f].copy() for f in frames]
    robot.update(shifted(robot, q, dq, -EPS), v)
    minus = [robot.data.oMf[f].copy() for f in frames]
    measured = np.concatenate([pin.log6(m.inverse() * p).vector[k] / (2 * EPS)
                               for p, m, k in zip(plus, minus, kept)])
    assert_close(A[:, :robot.nv] @ dq, measured, 1e-6, "contact J dq (LOCAL)")

    # Drift: the rows ask that the frame's origin accelerates (world frame, seen in the frame)
    # as J qdd + drift, and its angular velocity likewise: with qdd = 0,
    # R^T d/dt (R J_local v) = -lower (velocity_correction 0). The world velocity needs all six
    # axes: it is taken from the same contacts with no free axes.
    held = [Contact(c.name, c.frame, c.kind, c.points, c.normals, c.friction) for c in contacts]

    def world_velocity(r):
        local = (constraint.compute_rows(QPContext(r, held, DT)).A[:, :r.nv] @ r.v).reshape(-1, 6)
        return np.concatenate([np.concatenate([r.data.oMf[f].rotation @ twist[:3],
                                               r.data.oMf[f].rotation @ twist[3:]])
                               for f, twist in zip(frames, local)])

    robot.update(q, v)
    rotations = [robot.data.oMf[f].rotation.copy() for f in frames]
    full = rows_of(held, robot).lower
    rate = time_derivative_of_velocity(robot, q, v, world_velocity).reshape(-1, 6)
    expected = [np.concatenate([rotation.T @ r[:3], rotation.T @ r[3:]])
                for rotation, r in zip(rotations, rate)]
    assert_close(-full, np.concatenate(expected), 1e-5, "contact drift")
    assert_close(lower, np.concatenate([full[6 * i:6 * i + 6][k] for i, k in enumerate(kept)]),
                 0.0, "free axes leave their rows out")

    # The velocity correction: -S v_c / T.
    robot.update(q, v)
    corrected = ContactConstraint(velocity_correction=1.0).compute_rows(context)
    assert_close(corrected.lower - lower, -(A[:, :robot.nv] @ v) / DT, 1e-9,
                 "contact velocity correction")


def point_jacobian_by_finite_differences(robot, q, frame_id, point):
    """(3, nv) d p / dq of the world position of a point fixed in a frame."""
    columns = []
    for k in range(robot.nv):
        direction = np.zeros(robot.nv)
        direction[k] = 1.0
        columns.append(central_difference(
            robot, q, direction, lambda r: r.data.oMf[frame_id].act(point)))
    return np.array(columns).T


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_contact_force_map_is_point_jacobian_transpose_times_edge(robot, seed):
    q, _, _ = random_state(robot, seed)
    # The QP's clamp (frictionless walls: one edge at some points, four at the others) too.
    qp_clamp = with_frictionless_walls(clamp_on_bar("right_hand", "r", 0.8))
    for contacts in ([sole_on_plane("right_foot", "r", 0.8)], contacts_for_tests() + [qp_clamp]):
        robot.update(q, np.zeros(robot.nv))
        context = QPContext(robot, contacts, DT)
        force_map = context.contact_force_jacobian_transpose().copy()
        assert force_map.shape == (robot.nv, context.n_lambda)
        column = 0
        for contact in contacts:
            frame = robot.frame_id(contact.frame)
            robot.update(q, np.zeros(robot.nv))
            edges = contact.cone_edges(robot.data.oMf[frame].rotation.copy())
            for p, point in enumerate(contact.points):
                jacobian = point_jacobian_by_finite_differences(robot, q, frame, point)
                for edge in edges[contact.point_edges(p)]:
                    assert_close(force_map[:, column], jacobian.T @ edge, 1e-6,
                                 f"{contact.name} column {column}")
                    column += 1
        assert column == context.n_lambda

        # point_forces: the same edges, the same lambda ordering.
        robot.update(q, np.zeros(robot.nv))
        lam = np.random.default_rng(seed).uniform(0.0, 10.0, context.n_lambda)
        forces = context.point_forces(lam)
        start = 0
        generalized = np.zeros(robot.nv)
        for contact in contacts:
            frame = robot.frame_id(contact.frame)
            placement = robot.data.oMf[frame]
            edges = contact.cone_edges(placement.rotation)
            weights = lam[start:start + contact.n_lambda]
            expected = np.array([weights[contact.point_edges(p)] @ edges[contact.point_edges(p)]
                                 for p in range(contact.points.shape[0])])
            assert_close(forces[contact.name], expected, 1e-12, f"{contact.name} point forces")
            jacobian = pin.getFrameJacobian(robot.model, robot.data, frame,
                                            pin.LOCAL_WORLD_ALIGNED)
            for point, force in zip(contact.points, forces[contact.name]):
                lever = placement.rotation @ point
                moment = np.cross(lever, force)
                generalized += jacobian[:3].T @ force + jacobian[3:].T @ moment
            start += contact.n_lambda
        assert_close(force_map @ lam, generalized, 1e-9, "generalized contact force")


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_dynamics_constraint_rows_are_the_equation_of_motion(robot, seed):
    q, v, _ = random_state(robot, seed)
    rng = np.random.default_rng(seed)
    contacts = contacts_for_tests()
    robot.update(q, v)
    context = QPContext(robot, contacts, DT)
    limit = robot.model.effortLimit[6:]
    A, lower, upper = DynamicsConstraint(limit).compute_rows(context)
    qdd = rng.normal(size=robot.nv)
    lam = rng.uniform(0.0, 5.0, context.n_lambda)
    x = np.concatenate([qdd, lam])
    tau = pin.rnea(robot.model, robot.model.createData(), q, v, qdd)
    contact = context.contact_force_jacobian_transpose() @ lam
    # A x - lower = tau - J^T f + limit (actuated), A x - lower = tau - J^T f (free flyer)
    assert_close(A @ x + robot.data.nle, tau - contact, 1e-8, "M qdd + N - J^T f")
    assert_close(upper - lower, np.concatenate([np.zeros(6), 2 * limit]), 1e-9,
                 "torque bounds")
    assert_close(lower[:6], upper[:6], 0.0, "free flyer: equality")


def test_dynamics_constraint_refuses_negative_or_nan_torque_limits(robot):
    from models.errors import ControllerError

    for limit in (np.full(28, -1.0), np.full(28, np.nan), np.zeros((2, 14))):
        with pytest.raises(ControllerError):
            DynamicsConstraint(limit)
    DynamicsConstraint(np.zeros(28))  # zero is a bound (an unpowered joint)


def test_joint_limit_constraint_bounds(robot):
    q = robot.half_sitting()
    v = np.zeros(robot.nv)
    model = robot.model
    index_q, index_v = robot.body_joint_q[3], robot.body_joint_v[3]  # RLEG_JOINT3 (knee)
    constraint = JointLimitConstraint(influence_rad=0.1, security_rad=0.01, damping=0.5)
    q[index_q] = model.upperPositionLimit[index_q] - 0.05
    v[index_v] = 0.3
    robot.update(q, v)
    bounds = constraint.compute_rows(QPContext(robot, [], DT))
    assert list(bounds.index) == list(robot.body_joint_v)  # one bound per body joint's qdd
    row = list(bounds.index).index(index_v)
    damper = 0.5 * (0.05 - 0.01) / (0.1 - 0.01)
    assert bounds.upper[row] == pytest.approx((damper - 0.3) / DT)
    assert bounds.lower[row] == pytest.approx((-model.velocityLimit[index_v] - 0.3) / DT)
    assert np.all(bounds.lower <= bounds.upper)


# -- friction cones and objectives ------------------------------------------------------------


@pytest.mark.parametrize("mu", [0.3, 0.7, 1.0, 2.5])
@pytest.mark.parametrize("n_edges", [3, 4, 6, 8])
def test_cone_edges_are_unit_vectors_at_friction_angle(mu, n_edges):
    rng = np.random.default_rng(n_edges)
    normals = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(4, 3))])
    points = rng.normal(size=normals.shape)
    contact = Contact("c", "r_sole", "sole_on_plane", points, normals, mu, n_edges=n_edges)
    for rotation in (np.eye(3), pin.exp3(rng.normal(size=3))):
        edges = contact.cone_edges(rotation)
        assert edges.shape == (normals.shape[0] * n_edges, 3)
        for p, normal_local in enumerate(contact.normals):
            point_edges = edges[contact.point_edges(p)]
            normal = rotation @ normal_local
            assert_close(np.linalg.norm(point_edges, axis=1), np.ones(n_edges), 1e-12,
                         "unit edges")
            angles = np.arccos(np.clip(point_edges @ normal, -1.0, 1.0))
            assert_close(angles, np.full(n_edges, math.atan(mu)), 1e-9, "edge angles")
            # evenly spread around the normal: their sum lies along it
            total = point_edges.sum(axis=0)
            assert_close(np.cross(total, normal), np.zeros(3), 1e-9, "edges around the normal")
            assert len({tuple(np.round(e, 9)) for e in point_edges}) == n_edges


def test_the_qp_clamp_with_frictionless_walls_still_holds_every_wrench():
    full = clamp_on_bar("h", "r", 0.8)
    clamp = with_frictionless_walls(full)
    walls = clamp_wall_points(clamp)
    assert walls.size == 4 and np.allclose(np.abs(clamp.normals[walls, 0]), 1.0)
    assert (full.n_lambda, clamp.n_lambda) == (32, 20)
    for p in range(clamp.points.shape[0]):  # a wall's one edge is its normal
        edges = clamp.edges_local[clamp.point_edges(p)]
        if p in walls:
            assert_close(edges, clamp.normals[p][None, :], 1e-12, f"wall point {p}")
        else:
            assert_close(edges, full.edges_local[full.point_edges(p)], 1e-12, f"point {p}")
    # The cone weights still reach every wrench (force and moment about the frame's origin):
    # each of the 12 unit wrenches +-e_i is a non-negative combination of the basis columns.
    for sign in (1.0, -1.0):
        for axis in range(6):
            target = sign * np.eye(6)[axis]
            weights, residual = scipy.optimize.nnls(clamp.wrench_basis, target)
            assert residual < 1e-9, f"wrench {target} out of the clamp's cone ({residual:.3g})"
    # A point whose index is not one of the contact's is refused, named.
    with pytest.raises(ControllerError, match="frictionless_points"):
        Contact("c", "r_sole", "sole_on_plane", np.zeros((2, 3)), [(0, 0, 1)] * 2, 0.5,
                frictionless_points=(2,))
    with pytest.raises(ControllerError, match="only a clamp"):
        with_frictionless_walls(sole_on_plane("s", "r", 0.8))


def test_contact_kinds_normals_are_unit_and_point_into_the_robot():
    sole = sole_on_plane("s", "r", 0.8)
    assert sole.points.shape == (4, 3) and np.allclose(sole.normals, [0, 0, 1])
    clamp = clamp_on_bar("h", "r", 0.8)
    assert np.allclose(np.linalg.norm(clamp.normals, axis=1), 1.0)
    # Each face's normal points from the bar (inside the cavity, near the frame's origin)
    # towards the face, i.e. away from the cavity's centre: n . p > 0.
    assert np.all(np.einsum("kd,kd->k", clamp.normals, clamp.points) > 0)


@pytest.mark.parametrize("seed", SEEDS)
def test_set_point_objective(robot, seed):
    q, v, _ = random_state(robot, seed)
    for name, task in make_tasks(robot, q, seed).items():
        robot.update(q, v)
        J = task.compute_jacobian(robot)
        e = task.compute_error(robot)
        drift = task.compute_drift(robot)
        k, w = task.stiffness, task.weight
        if isinstance(task, FrameLinearVelocityTask):
            desired = k * e  # first-order set point on the velocity
        else:
            d = task.damping
            if name.startswith("orientation_") and name != "orientation_xy_waist":
                assert d == 4.0
            else:
                assert d == pytest.approx(2 * math.sqrt(k))
            desired = k * e - d * (J @ v)
        H, c = task.compute_qp_objective(robot, v)
        assert_close(H, w * J.T @ J, 1e-9, f"{name} H")
        assert_close(c, w * J.T @ (drift - desired), 1e-9, f"{name} c")
        # the minimizer of 1/2 x'Hx + c'x reaches the set point in the task space when J has
        # full row rank
        qdd = np.linalg.lstsq(J, desired - drift, rcond=None)[0]
        assert_close(H @ qdd + c, np.zeros(robot.nv), 1e-6, f"{name} stationarity")


def test_critical_damping_default_and_bad_gains(robot):
    from models.errors import ControllerError

    task = ComTask(robot, np.zeros(3), stiffness=16.0)
    assert task.damping == pytest.approx(8.0)
    with pytest.raises(ControllerError):
        ComTask(robot, np.zeros(3), weight=-1.0)
    with pytest.raises(ControllerError):
        ComTask(robot, np.zeros(3), stiffness=float("nan"))
    with pytest.raises(ControllerError):
        ComTask(robot, np.zeros(2))
    with pytest.raises(ControllerError):
        FrameOrientationTask(robot, "waist", np.eye(2))
    with pytest.raises(ControllerError):
        FramePositionTask(robot, "no_such_frame", np.zeros(3))


def test_a_clamp_turning_about_its_bar_is_free_to_turn_only(robot):
    """turning_about_bar frees one twist, the turn about the bar's axis (through a point off
    the frame's origin): the contact rows annihilate it and keep the other five motions."""
    contact = turning_about_bar(clamp_on_bar("left_hand", "l", 0.9), np.array([0.01, 0.0, -0.02]))
    selection = contact.selection()
    assert selection.shape == (5, 6)
    np.testing.assert_allclose(selection @ selection.T, np.eye(5), atol=1e-12)
    turn = contact.free_twists[0]
    np.testing.assert_allclose(selection @ turn, 0.0, atol=1e-12)
    # The axis point does not move under that twist: v_c = v_o + w x c = 0.
    np.testing.assert_allclose(turn[:3] + np.cross(turn[3:], [0.01, 0.0, -0.02]), 0.0,
                               atol=1e-12)
    contact.free_axes = (2,)  # and the insertion axis under force control too
    assert contact.selection().shape == (4, 6)
    with pytest.raises(ControllerError, match="only a clamp"):
        turning_about_bar(sole_on_plane("right_foot", "r", 0.7), np.zeros(3))


def test_the_expert_qp_takes_a_planned_clamp_with_frictionless_walls():
    from expert.plan import PlannedContact
    from expert.stance_contacts import qp_contact
    from models.ladder_spec import ladder_preset

    ladder = ladder_preset("iso14122")
    clamp = clamp_on_bar("right_hand", "r", ladder.friction)
    placement = np.eye(4)
    placement[:3, 3] = ladder.rung_center(4)
    planned = PlannedContact("right_hand", "rung_4", "clamp_on_bar", "cylindrical", "r_gripper",
                             clamp.points, clamp.normals, np.zeros_like(clamp.points),
                             placement, ladder.friction)
    contact = qp_contact(planned, ladder)
    assert contact.n_lambda == 20 and contact.frictionless_points == tuple(
        clamp_wall_points(clamp))
    assert_close(contact.wrench_basis, with_frictionless_walls(clamp).wrench_basis, 1e-12,
                 "the QP clamp's wrench basis")
    if ladder.rung_profile == "round":  # still free to turn about its rung
        assert contact.free_twists.shape == (1, 6)
    sole = sole_on_plane("right_foot", "r", 0.8)
    planned_sole = PlannedContact("right_foot", "floor", "sole_on_plane", "planar", "r_sole",
                                  sole.points, sole.normals, np.zeros_like(sole.points),
                                  np.eye(4), 0.8)
    assert qp_contact(planned_sole, ladder).n_lambda == 16
