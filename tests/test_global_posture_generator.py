"""The global posture generator (expert/global_posture_generator.py): two consecutive stances
of a climb on the iso14122 ladder solved at once, the contacts they share linked, each stance
checked independently with pinocchio (equilibrium, torque limits, cones)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from expert.collision_geometry import CollisionGeometry
from expert.contacts import clamp_on_bar, sole_on_rung
from expert.global_posture_generator import generate_postures, shared_contacts
from expert.posture_generator import (
    ContactTarget,
    PostureProblem,
    clearance_pairs_for,
    generate_posture,
)
from expert.robot_model import RobotModel
from ladder_env.initial_posture import CLIMBING_REFERENCE
from models.errors import ControllerError
from models.hrp2 import GRIPPER_PRESETS
from models.hrp2 import gripper as clamp
from models.hrp2 import spec as hrp2_spec
from models.ladder_spec import ladder_preset
from models.stance_geometry import RUNG_AHEAD_OF_ANKLE_M, LadderStance

# A bar frame: T (x column) along the rung (world y), B = world z, N = world x.
BAR_ROTATION = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
JAW_STOP = GRIPPER_PRESETS["firm"].jaw_stop_rad
STANCE = LadderStance(right_foot=4, left_foot=5, right_hand=9, left_hand=9)
SHARED_FRAMES = {"r_foot": "r_sole", "l_foot": "l_sole", "r_hand": "r_gripper"}


@pytest.fixture(scope="module")
def robot():
    return RobotModel.load()


def ladder_problem(robot, spec, stance, hands=("r", "l")):
    """The stance's cylindrical contacts, each free to slide along its rung, and clearances
    (as in tests/test_posture_generator.py), keeping only the clamps of ``hands``."""
    collision = CollisionGeometry(spec, robot.model)
    collision.set_jaw_angles([JAW_STOP, JAW_STOP])
    half_width = spec.clear_width / 2
    radius = spec.rung_diameter / 2
    targets = []
    sole_range = half_width - hrp2_spec.SOLE_HALF_WIDTH_M - 0.01
    for side, rung, low, high in (("r", stance.right_foot, -sole_range, -0.03),
                                  ("l", stance.left_foot, 0.03, sole_range)):
        contact = sole_on_rung(f"{side}_foot", side, spec.friction, RUNG_AHEAD_OF_ANKLE_M,
                               half_width)
        targets.append(ContactTarget(contact, "cylindrical",
                                     pin.SE3(BAR_ROTATION, spec.rung_center(rung)),
                                     slide_range=(low, high),
                                     point_in_frame=[RUNG_AHEAD_OF_ANKLE_M, 0.0, -radius]))
    lip_gap = clamp.CAVITY_BASE_DEPTH / 2 + clamp.JAW_LEVER_M * np.sin(JAW_STOP)
    rest = max(lip_gap - spec.rung_step_depth / 2, 0.0)
    for side, rung, low, high in (("r", stance.right_hand, -half_width + 0.06, -0.05),
                                  ("l", stance.left_hand, 0.05, half_width - 0.06)):
        if side not in hands:
            continue
        contact = clamp_on_bar(f"{side}_hand", side, spec.friction)
        targets.append(ContactTarget(contact, "cylindrical",
                                     pin.SE3(BAR_ROTATION, spec.rung_center(rung)),
                                     slide_range=(low, high), point_in_frame=[0.0, 0.0, -rest]))
    q = robot.half_sitting()
    lower_foot = spec.rung_center(min(stance.right_foot, stance.left_foot))
    q[0:3] = [lower_foot[0] - 0.45, 0.0, lower_foot[2] + 0.65]
    for name, value in CLIMBING_REFERENCE.items():
        q[robot.model.idx_qs[robot.model.getJointId(name)]] = value
    return PostureProblem(robot, targets, q.copy(), collision=collision,
                          clearance_pairs=clearance_pairs_for(collision, targets)), q


def check_statics(robot, q, forces, problem, rel=1e-6):
    """Independent check: g(q) - sum_p J_p^T F_p = [0, tau], |tau| <= effort, F_p in cones.
    Returns (free-flyer residual [N, N m], largest |tau| / effort)."""
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    tau = pin.computeGeneralizedGravity(model, data, q).copy()
    weight = pin.computeTotalMass(model) * 9.81
    for target in problem.contacts:
        contact = target.contact
        placement = data.oMf[robot.frame_id(contact.frame)]
        jacobian = pin.getFrameJacobian(model, data, robot.frame_id(contact.frame),
                                        pin.LOCAL_WORLD_ALIGNED)
        for point, normal, force in zip(contact.points, contact.normals,
                                        forces[contact.name]):
            point_jacobian = jacobian[:3] - pin.skew(placement.rotation @ point) @ jacobian[3:]
            tau -= point_jacobian.T @ force
            n = placement.rotation @ normal
            normal_force = force @ n
            assert normal_force >= -1e-6 * weight
            assert np.linalg.norm(force - normal_force * n) <= (
                contact.friction * normal_force + 1e-6 * weight)
    residual = float(np.max(np.abs(tau[:6])))
    assert residual < 1e-4, f"free-flyer residual {residual} N"
    effort = model.effortLimit[6:]
    assert np.all(np.abs(tau[6:]) <= effort * (1 + rel))
    return residual, float(np.max(np.abs(tau[6:]) / effort))


def frame_placement(robot, q, frame):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.frame_id(frame)]


def placement_gap(robot, q_a, q_b, frame):
    """(position [m], orientation [rad]) difference of ``frame`` between two postures."""
    a, b = frame_placement(robot, q_a, frame), frame_placement(robot, q_b, frame)
    return (float(np.linalg.norm(a.translation - b.translation)),
            float(np.linalg.norm(pin.log3(a.rotation @ b.rotation.T))))


def bar_contact_gap(robot, q_a, q_b, target):
    """(position [m], bar-axis angle [rad]) difference, between two postures, of a contact on
    a bar: the frame's point held on the bar's axis and the frame's axis along the bar (the
    contact may turn about the bar)."""
    frame = target.contact.frame
    a, b = frame_placement(robot, q_a, frame), frame_placement(robot, q_b, frame)
    point = target.point_in_frame
    axis_a, axis_b = a.rotation @ target.bar_axis_in_frame, b.rotation @ target.bar_axis_in_frame
    return (float(np.linalg.norm(a.act(point) - b.act(point))),
            float(np.arccos(np.clip(axis_a @ axis_b, -1.0, 1.0))))


@pytest.fixture(scope="module")
def two_stances(robot):
    spec = ladder_preset("iso14122")
    problem_a, q_a = ladder_problem(robot, spec, STANCE)
    problem_b, q_b = ladder_problem(robot, spec, STANCE, hands=("r",))
    return problem_a, q_a, problem_b, q_b


def test_two_stances_share_their_common_contacts(robot, two_stances):
    problem_a, q_a, problem_b, q_b = two_stances
    shared = shared_contacts([problem_a, problem_b])
    assert sorted(shared) == [(0, "l_foot"), (0, "r_foot"), (0, "r_hand")]
    result = generate_postures([problem_a, problem_b], shared, [q_a, q_b])
    assert result.status == "converged", result.status
    assert all(stance.converged for stance in result.stances)
    figures = []
    for problem, stance in zip((problem_a, problem_b), result.stances):
        residual, fraction = check_statics(robot, stance.q, stance.forces, problem)
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, stance.q)
        for pair in problem.clearance_pairs:
            distance = problem.collision.distance(data, pair.robot_geom, pair.other_geom)
            assert distance.distance >= pair.margin_m - 1e-4, (pair, distance.distance)
        figures.append(f"residual {residual:.2e} N, max |tau|/effort {fraction:.3f}")
    gaps = {}
    targets = {t.contact.name: t for t in problem_a.contacts}
    for name, frame in SHARED_FRAMES.items():
        # Every contact here is on a bar (cylindrical): linked by its point on the bar and the
        # bar's direction, free to turn about the bar.
        position, orientation = bar_contact_gap(robot, result.stances[0].q,
                                                result.stances[1].q, targets[name])
        assert position < 1e-4 and orientation < 1e-4, (frame, position, orientation)
        gaps[frame] = (position, orientation)
        assert result.linking[f"stance 0-1:{name}:position"] < 1e-4
    # The stances are different postures: B hangs from one hand.
    assert np.linalg.norm(result.stances[0].q[7:] - result.stances[1].q[7:]) > 1e-2

    # Alone, stance B from its own initial guess does not land where the global solve puts
    # it: either it does not converge, or a shared frame sits elsewhere than in stance A.
    alone_a = generate_posture(problem_a, q_a)
    alone_b = generate_posture(problem_b, q_b)
    assert alone_a.converged, alone_a.status
    alone = {frame: placement_gap(robot, alone_a.q, alone_b.q, frame)
             for frame in SHARED_FRAMES.values()}
    largest = max(alone, key=lambda frame: alone[frame][0])
    assert not alone_b.converged or alone[largest][0] > 1e-3, alone
    print(f"\nglobal: {result.iterations} iterations, {result.solve_time_ms:.0f} ms; "
          f"A: {figures[0]}; B: {figures[1]}")
    print("global shared-contact gaps (bar point, bar axis) [m, rad]: " + ", ".join(
        f"{f} {p:.1e}/{o:.1e}" for f, (p, o) in gaps.items()))
    print(f"alone: A {alone_a.iterations} it {alone_a.solve_time_ms:.0f} ms, "
          f"B {alone_b.iterations} it {alone_b.solve_time_ms:.0f} ms ({alone_b.status[:80]}); gaps "
          "[m, rad]: " + ", ".join(f"{f} {p:.4f}/{o:.4f}" for f, (p, o) in alone.items()))


def test_bad_input_raises(robot, two_stances):
    problem_a, q_a, problem_b, q_b = two_stances
    with pytest.raises(ControllerError):  # the left hand is not in stance B
        generate_postures([problem_a, problem_b], [(0, "l_hand")], [q_a, q_b])
    with pytest.raises(ControllerError):  # no stance after stance 1
        generate_postures([problem_a, problem_b], [(1, "r_foot")], [q_a, q_b])
    with pytest.raises(ControllerError):
        generate_postures([problem_a, problem_b], [(0, "r_foot")], [q_a])
    with pytest.raises(ControllerError):
        generate_postures([problem_a, problem_b], [(0, "r_foot")], [q_a, np.zeros(3)])
    with pytest.raises(ControllerError):
        generate_postures([], [], [])
