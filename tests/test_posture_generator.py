"""The posture generator (expert/posture_generator.py): statically stable postures for a stance,
checked independently with pinocchio (equilibrium, torque limits, cones), coal (clearances)
and MuJoCo (no penetration, soles on their rungs)."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from expert.collision_geometry import CollisionGeometry
from expert.contacts import clamp_on_bar, sole_on_plane, sole_on_rung
from expert.posture_generator import (
    ContactTarget,
    PostureProblem,
    PostureWeights,
    clearance_pairs_for,
    generate_posture,
    jaw_motor_torque,
)
from expert.robot_model import RobotModel
from ladder_env.initial_posture import CLIMBING_REFERENCE
from ladder_env.scene import build_scene
from models.errors import ControllerError
from models.hrp2 import GRIPPER_JOINTS, GRIPPER_PRESETS
from models.hrp2 import gripper as clamp
from models.hrp2 import spec as hrp2_spec
from models.ladder_spec import ladder_preset
from models.stance_geometry import RUNG_AHEAD_OF_ANKLE_M, LadderStance

# A bar frame: T (x column) along the rung (world y), B = world z, N = world x.
BAR_ROTATION = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
JAW_STOP = GRIPPER_PRESETS["firm"].jaw_stop_rad


@pytest.fixture(scope="module")
def robot():
    return RobotModel.load()


def check_statics(robot, result, problem, rel=1e-6):
    """Independent check: g(q) - sum_p J_p^T F_p = [0, tau], |tau| <= effort, F_p in cones.
    Returns (equilibrium residual [N, N m], largest |tau| / effort)."""
    model, data = robot.model, robot.model.createData()
    q = result.q
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    tau = pin.computeGeneralizedGravity(model, data, q).copy()
    weight = pin.computeTotalMass(model) * 9.81
    for target in problem.contacts:
        contact = target.contact
        frame = robot.frame_id(contact.frame)
        placement = data.oMf[frame]
        jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        forces = result.forces[contact.name]
        for point, normal, force in zip(contact.points, contact.normals, forces):
            lever = placement.rotation @ point
            point_jacobian = jacobian[:3] - pin.skew(lever) @ jacobian[3:]
            tau -= point_jacobian.T @ force
            n = placement.rotation @ normal
            normal_force = force @ n
            tangential = np.linalg.norm(force - normal_force * n)
            assert normal_force >= -1e-6 * weight
            assert tangential <= contact.friction * normal_force + 1e-6 * weight
    residual = float(np.max(np.abs(tau[:6])))
    assert residual <= rel * weight, f"free-flyer residual {residual} N"
    effort = model.effortLimit[6:]
    fraction = float(np.max(np.abs(tau[6:]) / effort))
    assert np.all(np.abs(tau[6:]) <= effort * (1 + rel)), fraction
    np.testing.assert_allclose(tau[6:], result.tau[6:], atol=rel * weight)
    return residual, fraction


# -- 1. on the floor -------------------------------------------------------------------------

def test_standing_on_floor(robot):
    q_half = robot.half_sitting()
    pin.framesForwardKinematics(robot.model, robot.data, q_half)
    targets = []
    for side in ("r", "l"):
        y = robot.data.oMf[robot.frame_id(f"{side}_sole")].translation[1]
        targets.append(ContactTarget(sole_on_plane(f"{side}_foot", side, 1.0), "planar",
                                     pin.SE3.Identity(),
                                     rectangle=(-0.02, 0.02, y - 0.02, y + 0.02)))
    q_ref = q_half.copy()
    q_ref[0] += 0.06  # the waist shifted forward and down: the CoM moves over the toes
    q_ref[2] -= 0.03
    problem = PostureProblem(robot, targets, q_ref)
    result = generate_posture(problem, q_half)
    assert result.status == "converged", result.status
    residual, fraction = check_statics(robot, result, problem)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, result.q)
    for side in ("r", "l"):
        placement = data.oMf[robot.frame_id(f"{side}_sole")]
        assert abs(placement.translation[2]) < 1e-4
        assert placement.rotation[2, 2] > 1 - 1e-8
    print(f"floor: {result.iterations} iterations, {result.solve_time_ms:.1f} ms, "
          f"equilibrium residual {residual:.2e} N, max |tau|/effort {fraction:.3f}")


# -- 2. on the ladder ------------------------------------------------------------------------

def ladder_problem(robot, spec, stance, weights=None, hand_height_m=None):
    """The stance's cylindrical contacts (soles on rungs, clamps on rungs) and clearances."""
    collision = CollisionGeometry(spec, robot.model)
    collision.set_jaw_angles([JAW_STOP, JAW_STOP])
    half_width = spec.clear_width / 2
    radius = spec.rung_diameter / 2

    def bar(rung, z=None):
        centre = spec.rung_center(rung)
        if z is not None:
            centre = np.array([centre[0], centre[1], z])
        return pin.SE3(BAR_ROTATION, centre)

    targets = []
    sole_range = half_width - hrp2_spec.SOLE_HALF_WIDTH_M - 0.01
    for side, rung, low, high in (("r", stance.right_foot, -sole_range, -0.03),
                                  ("l", stance.left_foot, 0.03, sole_range)):
        contact = sole_on_rung(f"{side}_foot", side, spec.friction, RUNG_AHEAD_OF_ANKLE_M,
                               half_width)
        targets.append(ContactTarget(contact, "cylindrical", bar(rung), slide_range=(low, high),
                                     point_in_frame=[RUNG_AHEAD_OF_ANKLE_M, 0.0, -radius]))
    lip_gap = clamp.CAVITY_BASE_DEPTH / 2 + clamp.JAW_LEVER_M * np.sin(JAW_STOP)
    rest = max(lip_gap - spec.rung_step_depth / 2, 0.0)  # the bar against the shut lip
    for side, rung, low, high in (("r", stance.right_hand, -half_width + 0.06, -0.05),
                                  ("l", stance.left_hand, 0.05, half_width - 0.06)):
        contact = clamp_on_bar(f"{side}_hand", side, spec.friction)
        targets.append(ContactTarget(contact, "cylindrical", bar(rung, hand_height_m),
                                     slide_range=(low, high), point_in_frame=[0.0, 0.0, -rest]))
    q = robot.half_sitting()
    lower_foot = spec.rung_center(min(stance.right_foot, stance.left_foot))
    q[0:3] = [lower_foot[0] - 0.45, 0.0, lower_foot[2] + 0.65]
    for name, value in CLIMBING_REFERENCE.items():
        q[robot.model.idx_qs[robot.model.getJointId(name)]] = value
    problem = PostureProblem(robot, targets, q.copy(), weights=weights or PostureWeights(),
                             collision=collision,
                             clearance_pairs=clearance_pairs_for(collision, targets))
    return problem, q


DESCEND_STANCE = LadderStance(right_foot=4, left_foot=5, right_hand=9, left_hand=9)


@pytest.fixture(scope="module")
def ladder_solution(robot):
    spec = ladder_preset("iso14122")
    problem, q_init = ladder_problem(robot, spec, DESCEND_STANCE)
    return spec, problem, generate_posture(problem, q_init)


def mujoco_qpos(model, robot, q):
    """pinocchio q -> MuJoCo qpos: quaternion xyzw -> wxyz, joints by name, compliance 0,
    jaws at the firm preset's stop."""
    qpos = np.zeros(model.nq)
    qpos[0:3] = q[0:3]
    qpos[3:7] = q[[6, 3, 4, 5]]
    for joint_id in range(2, robot.model.njoints):
        name = robot.model.names[joint_id]
        qpos[model.jnt_qposadr[model.joint(name).id]] = q[robot.model.idx_qs[joint_id]]
    for name in GRIPPER_JOINTS:
        qpos[model.jnt_qposadr[model.joint(name).id]] = JAW_STOP
    return qpos


def test_descend_start_stance_on_ladder(robot, ladder_solution):
    spec, problem, result = ladder_solution
    assert result.status == "converged", result.status
    residual, fraction = check_statics(robot, result, problem)
    # Every listed clearance pair, by coal at the solution.
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, result.q)
    for pair in problem.clearance_pairs:
        distance = problem.collision.distance(data, pair.robot_geom, pair.other_geom).distance
        assert distance >= pair.margin_m - 1e-4, (pair, distance)
    # The physical check, in MuJoCo.
    model = build_scene(spec)
    mj_data = mujoco.MjData(model)
    mj_data.qpos[:] = mujoco_qpos(model, robot, result.q)
    mujoco.mj_forward(model, mj_data)
    robot_geoms = set(problem.collision.robot_names)
    ladder_geoms = set(problem.collision.ladder_names)
    deepest = 0.0
    for contact in mj_data.contact[: mj_data.ncon]:
        names = {model.geom(contact.geom1).name, model.geom(contact.geom2).name}
        if names & robot_geoms and names & ladder_geoms:
            deepest = min(deepest, contact.dist)
    assert deepest > -3e-3, f"robot-ladder penetration {deepest} m"
    from_to = np.zeros(6)
    for sole, rung in (("r_sole", DESCEND_STANCE.right_foot), ("l_sole", DESCEND_STANCE.left_foot)):
        distance = mujoco.mj_geomDistance(model, mj_data, model.geom(sole).id,
                                          model.geom(f"rung_{rung}").id, 0.05, from_to)
        assert abs(distance) < 2e-3, (sole, distance)
    print(f"ladder: {result.iterations} iterations, {result.solve_time_ms:.1f} ms, "
          f"equilibrium residual {residual:.2e} N, max |tau|/effort {fraction:.3f}, "
          f"deepest MuJoCo contact {deepest * 1e3:.2f} mm")


# -- 3. the clamp-motor torque term ----------------------------------------------------------

def total_jaw_torque(problem, result):
    return sum(abs(jaw_motor_torque(t.contact, result.lambdas[t.contact.name]))
               for t in problem.contacts if t.contact.kind == "clamp_on_bar")


def test_clamp_torque_term_lowers_jaw_torque(robot, ladder_solution):
    spec, problem, result = ladder_solution
    free = total_jaw_torque(problem, result)
    weighted_problem, q_init = ladder_problem(robot, spec, DESCEND_STANCE,
                                              weights=PostureWeights(clamp_torque=10.0))
    weighted = generate_posture(weighted_problem, q_init)
    assert weighted.status == "converged", weighted.status
    check_statics(robot, weighted, weighted_problem)
    weighted_torque = total_jaw_torque(weighted_problem, weighted)
    print(f"jaw-motor torque: weight 0: {free:.4f} N m, weight 10: {weighted_torque:.4f} N m")
    assert free > 0.5
    assert weighted_torque < 0.1 * free


def waist_turn_rad(problem, result):
    """The waist's turn [rad] from the reference posture's attitude."""
    rotation = pin.Quaternion(result.q[3:7]).toRotationMatrix()
    reference = pin.Quaternion(problem.q_ref[3:7]).toRotationMatrix()
    return float(np.linalg.norm(pin.log3(reference.T @ rotation)))


def test_the_waist_attitude_weight_keeps_the_waist_upright(robot, ladder_solution):
    spec, problem, result = ladder_solution
    free = waist_turn_rad(problem, result)
    weights = PostureWeights(base_orientation=(100.0, 100.0, 100.0))
    weighted_problem, q_init = ladder_problem(robot, spec, DESCEND_STANCE, weights=weights)
    weighted = generate_posture(weighted_problem, q_init)
    assert weighted.status == "converged", weighted.status
    check_statics(robot, weighted, weighted_problem)
    upright = waist_turn_rad(weighted_problem, weighted)
    print(f"waist turn from the reference: weight 1e-3: {np.degrees(free):.1f} deg, "
          f"weight 100: {np.degrees(upright):.1f} deg")
    assert upright < 0.5 * free


def joints_near_limits(robot, q, within_rad):
    """Names of the actuated joints of ``q`` within ``within_rad`` of a limit."""
    model = robot.model
    distance = np.minimum(q[7:] - model.lowerPositionLimit[7:],
                          model.upperPositionLimit[7:] - q[7:])
    return [model.names[2 + int(i)] for i in np.flatnonzero(distance < within_rad)]


def test_a_joint_limit_margin_keeps_the_posture_off_its_joint_limits(robot, ladder_solution):
    """The ladder stance puts joints at their limits (the shoulder rolls at the chest, as in
    most planned stances); weighted out of a 0.1 rad band at each limit, the posture keeps
    them off, and it still meets the stance."""
    spec, problem, result = ladder_solution
    at_limits = joints_near_limits(robot, result.q, 0.02)
    assert at_limits, "the stance should put joints at their limits"
    weights = PostureWeights(joint_limit_margin=100.0)
    weighted_problem, q_init = ladder_problem(robot, spec, DESCEND_STANCE, weights=weights)
    assert weighted_problem.joint_limit_margin_rad == pytest.approx(0.1)
    weighted = generate_posture(weighted_problem, q_init)
    assert weighted.status == "converged", weighted.status
    check_statics(robot, weighted, weighted_problem)
    kept_off = joints_near_limits(robot, weighted.q, 0.02)
    depth = weighted_problem.joint_limit_band_depths(weighted.q)
    print(f"joints within 0.02 rad of a limit: {at_limits} free, {kept_off} weighted; deepest "
          f"in the band weighted {np.abs(depth).max():.3f} rad")
    assert len(kept_off) < len(at_limits)
    assert np.abs(depth).max() < np.abs(problem.joint_limit_band_depths(result.q)).max()


# -- 4. unreachable --------------------------------------------------------------------------

def test_unreachable_stance_reports_not_converged(robot):
    spec = ladder_preset("iso14122")
    stance = LadderStance(right_foot=1, left_foot=1, right_hand=2, left_hand=2)
    problem, q_init = ladder_problem(robot, spec, stance,
                                     hand_height_m=spec.rung_top_z(1) + 2.5)
    problem.max_iterations = 40
    result = generate_posture(problem, q_init)
    assert result.status.startswith("not_converged"), result.status
    assert np.all(np.isfinite(result.q))


def test_bad_input_raises(robot):
    contact = sole_on_plane("r_foot", "r", 1.0)
    target = ContactTarget(contact, "planar", pin.SE3.Identity())
    with pytest.raises(ControllerError):
        generate_posture(PostureProblem(robot, [target], robot.half_sitting()), np.zeros(3))
    with pytest.raises(ControllerError):
        ContactTarget(contact, "hinged", pin.SE3.Identity())
    with pytest.raises(ControllerError):
        generate_posture(PostureProblem(robot, [], robot.half_sitting()), robot.half_sitting())
    with pytest.raises(ControllerError, match="turn_weight -1.0 must be >= 0"):
        ContactTarget(contact, "planar", pin.SE3.Identity(), turn_weight=-1.0)
    with pytest.raises(ControllerError, match="turn_weight needs the cylindrical model"):
        ContactTarget(contact, "planar", pin.SE3.Identity(), turn_weight=1.0)
    floor = ContactTarget(contact, "planar", pin.SE3.Identity())
    for weights, message in ((PostureWeights(base_orientation=(1.0, 1.0)), "3 weights"),
                             (PostureWeights(base_orientation=(1.0, -1.0, 1.0)), ">= 0"),
                             (PostureWeights(joint_limit_margin=-1.0),
                              "joint_limit_margin -1.0 must be >= 0"),
                             (PostureWeights(clamp_force=-1.0),
                              "clamp_force -1.0 must be >= 0")):
        with pytest.raises(ControllerError, match=message):
            generate_posture(PostureProblem(robot, [floor], robot.half_sitting(),
                                            weights=weights), robot.half_sitting())


# -- 5. a joint's own torque fraction --------------------------------------------------------

def test_a_joint_torque_fraction_bounds_that_joints_static_torque(robot, ladder_solution):
    spec, _, result = ladder_solution
    model = robot.model
    effort = model.effortLimit[6:]
    arm_joints = [name for name in model.names[2:] if "ARM_JOINT" in name]
    column = {name: model.idx_vs[model.getJointId(name)] - 6 for name in arm_joints}
    ratio = {name: abs(result.tau[6:][column[name]]) / effort[column[name]]
             for name in arm_joints}
    loaded = max(ratio, key=ratio.get)
    assert ratio[loaded] > 0.05, ratio  # the stance loads its arms
    fraction = 0.5 * ratio[loaded]
    bounded_problem, q_init = ladder_problem(robot, spec, DESCEND_STANCE)
    bounded_problem.joint_torque_fractions = {loaded: fraction}
    assert bounded_problem.effort_limit()[column[loaded]] == pytest.approx(
        fraction * effort[column[loaded]])
    bounded = generate_posture(bounded_problem, q_init)
    assert bounded.status == "converged", bounded.status
    check_statics(robot, bounded, bounded_problem)
    assert abs(bounded.tau[6:][column[loaded]]) <= fraction * effort[column[loaded]] * (1 + 1e-3)


def test_a_joint_torque_fraction_must_name_a_joint_and_lie_in_0_1(robot, ladder_solution):
    spec, _, _ = ladder_solution
    problem, q_init = ladder_problem(robot, spec, DESCEND_STANCE)
    problem.joint_torque_fractions = {"RARM_JOINT9": 0.5}
    with pytest.raises(ControllerError, match="unknown joint 'RARM_JOINT9'"):
        generate_posture(problem, q_init)
    problem.joint_torque_fractions = {"RARM_JOINT5": 0.0}
    with pytest.raises(ControllerError, match=r"RARM_JOINT5.*must be in \(0, 1\]"):
        generate_posture(problem, q_init)


# -- 6. a planar contact's yaw range -----------------------------------------------------------

def sole_yaws_on_floor(robot, right_yaw_range):
    """Both soles on the floor, the right one's yaw within ``right_yaw_range``: the soles'
    yaws [rad] about the floor's normal from the world's x axis."""
    q_half = robot.half_sitting()
    pin.framesForwardKinematics(robot.model, robot.data, q_half)
    targets = []
    for side, yaw_range in (("r", right_yaw_range), ("l", None)):
        y = robot.data.oMf[robot.frame_id(f"{side}_sole")].translation[1]
        targets.append(ContactTarget(sole_on_plane(f"{side}_foot", side, 1.0), "planar",
                                     pin.SE3.Identity(),
                                     rectangle=(-0.02, 0.02, y - 0.02, y + 0.02),
                                     yaw_range=yaw_range))
    problem = PostureProblem(robot, targets, q_half.copy())
    result = generate_posture(problem, q_half)
    assert result.status == "converged", result.status
    check_statics(robot, result, problem)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, result.q)
    rotations = {side: data.oMf[robot.frame_id(f"{side}_sole")].rotation for side in ("r", "l")}
    return {side: float(np.arctan2(r[1, 0], r[0, 0])) for side, r in rotations.items()}


def test_a_yaw_range_turns_a_planar_sole_into_it(robot):
    free = sole_yaws_on_floor(robot, None)
    assert abs(free["r"]) < 1e-3, free  # half-sitting's soles point along x
    turned = sole_yaws_on_floor(robot, (0.10, 0.15))
    assert 0.10 - 1e-4 <= turned["r"] <= 0.15 + 1e-4, turned
    with pytest.raises(ControllerError, match="empty yaw range"):
        ContactTarget(sole_on_plane("r_foot", "r", 1.0), "planar", pin.SE3.Identity(),
                      yaw_range=(0.2, 0.1))
