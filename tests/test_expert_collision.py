"""Collision avoidance of the whole-body QP (seed paper, III-A, constraint 5): the collision
shapes against MuJoCo's, the velocity damper's Jacobian row against finite differences, and the
closed loop in LadderClimb-v0 (a hand pulled through a rung stops in front of it)."""

import gymnasium as gym
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import ladder_env  # noqa: F401
from expert.collision_geometry import CollisionGeometry
from expert.constraints import CollisionConstraint
from expert.controller import Controller
from expert.robot_model import RobotModel
from expert.standing import stand
from expert.tasks import FramePositionTask
from ladder_env.initial_posture import descend_start_qpos
from ladder_env.scene import build_scene
from models.errors import ControllerError
from models.hrp2 import ANKLE_COMPLIANCE_JOINTS, GRIPPER_JOINTS, WRIST_COMPLIANCE_JOINTS
from models.ladder_spec import ladder_preset

TOLERANCE_M = 1e-3
PENETRATION_M = 1e-3  # deeper penetrations may be deeper than MuJoCo's
HAND_GEOMS = ("r_palm", "r_clamp_wall_front", "r_clamp_wall_back", "r_clamp_jaw", "r_forearm")


@pytest.fixture(scope="module")
def robot():
    return RobotModel.load()


def pinocchio_q(robot, model, qpos):
    """The reduced pinocchio q of a MuJoCo qpos (quaternion w, x, y, z -> x, y, z, w)."""
    q = pin.neutral(robot.model)
    q[:3] = qpos[:3]
    q[3:7] = qpos[[4, 5, 6, 3]]
    for joint in range(2, robot.model.njoints):
        name = robot.model.names[joint]
        q[robot.model.idx_qs[joint]] = qpos[model.jnt_qposadr[model.joint(name).id]]
    return q


def on_ladder_configurations(model, ladder, n_perturbed=3, seed=0):
    """The descent's start qpos and perturbed ones, compliance hinges at 0 (the reduced
    model locks them there), jaws as the start has them."""
    qpos, stance = descend_start_qpos(model, ladder, wrist_compliance=True, jaw_stop_rad=0.32)
    for name in ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS:
        qpos[model.jnt_qposadr[model.joint(name).id]] = 0.0
    rng = np.random.default_rng(seed)
    body = [model.jnt_qposadr[j] for j in range(1, model.njnt)
            if model.joint(j).name not in ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS
            + GRIPPER_JOINTS]
    configurations = [qpos]
    for _ in range(n_perturbed):
        perturbed = qpos.copy()
        perturbed[body] += rng.uniform(-0.08, 0.08, len(body))
        perturbed[:3] += rng.uniform(-0.02, 0.02, 3)
        configurations.append(perturbed)
    return configurations, stance


@pytest.mark.parametrize("ladder_name,profile", [("iso14122", "round"),
                                                 ("iso14122", "square"),
                                                 ("drc_2013", "flat")])
def test_distances_and_normals_match_mujoco(robot, ladder_name, profile):
    ladder = ladder_preset(ladder_name)
    if ladder.rung_profile != profile:
        ladder = ladder.replace(rung_profile=profile, rung_depth=0.03, rung_thickness=0.03)
    model = build_scene(ladder)
    data = mujoco.MjData(model)
    geometry = CollisionGeometry(ladder, robot.model)
    assert len(geometry.robot_names) == 29
    expected_ladder = {f"rung_{i}" for i in range(1, ladder.n_rungs + 1)}
    expected_ladder |= {"left_stringer", "right_stringer"} | ({"landing"} if ladder.landing
                                                              else set())
    assert set(geometry.ladder_names) == expected_ladder
    configurations, stance = on_ladder_configurations(model, ladder)
    k = stance.right_foot + 1  # the rung above the right foot: knee and shin close to it
    named = [("r_knee_cover", f"rung_{k}"), ("r_shin", f"rung_{k}"),
             ("l_forearm", f"rung_{stance.left_hand - 1}"), ("chest", "left_stringer")]
    fromto = np.zeros(6)
    worst, near_pairs, deep = 0.0, 0, 0
    for qpos in configurations:
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        robot.update(pinocchio_q(robot, model, qpos), np.zeros(robot.nv))
        geometry.set_jaw_angles([qpos[model.jnt_qposadr[model.joint(n).id]]
                                 for n in GRIPPER_JOINTS])
        pairs = [(r, lad) for r in geometry.robot_names for lad in geometry.ladder_names]
        bounds = geometry.distance_lower_bounds(robot.data)
        for first, second in pairs:
            reference = mujoco.mj_geomDistance(model, data, model.geom(first).id,
                                               model.geom(second).id, 10.0, fromto)
            ours = geometry.distance(robot.data, first, second)
            # The broad phase's bound (bounding capsules) never exceeds the distance, and is
            # the distance itself between two capsules (a shin and a round rung).
            bound = bounds[geometry.robot_geometry_index[first], geometry.ladder_index[second]]
            assert bound <= ours.distance + 1e-9, (first, second, bound, ours.distance)
            capsules = (first.endswith(("shin", "thigh", "arm")) and second.startswith("rung")
                        and profile == "round")
            if capsules and ours.distance > 0.0:
                assert bound == pytest.approx(ours.distance, abs=1e-6), (first, second)
            error = abs(reference - ours.distance)
            if reference < -PENETRATION_M and error >= TOLERANCE_M:
                # Deep in a box, MuJoCo's box-capsule collider reports about the capsule's
                # radius; coal's EPA gives the least separating translation, deeper.
                assert ours.distance < reference, (first, second, reference, ours.distance)
                deep += 1
                continue
            worst = max(worst, error)
            assert error < TOLERANCE_M, (first, second, reference, ours.distance)
            assert abs(np.linalg.norm(ours.normal) - 1.0) < 1e-9
            assert np.allclose(ours.point - ours.other_point, ours.distance * ours.normal,
                               atol=1e-6)
            if 2e-3 < reference < 0.3:
                near_pairs += 1
                # MuJoCo's segment goes from geom1 (robot) to geom2 (ladder).
                direction = fromto[:3] - fromto[3:]
                direction /= np.linalg.norm(direction)
                assert ours.normal @ direction > 0.999, (first, second, ours.normal, direction)
        for first, second in named:
            assert geometry.distance(robot.data, first, second).distance < 0.5
    assert near_pairs >= 10
    print(f"{ladder_name}/{profile}: max |delta - MuJoCo| = {worst:.2e} m "
          f"over {len(configurations)} configurations ({deep} deep penetrations differ)")


def test_floor_distances_match_mujoco(robot):
    """With ``floor=True`` the floor is a shape (the planner's): every robot geom's distance
    from it matches MuJoCo's from its floor plane, the lowest of its ``floor_points`` is that
    distance, and the broad phase's bound never exceeds it; without, no floor."""
    ladder = ladder_preset("iso14122")
    model = build_scene(ladder)
    data = mujoco.MjData(model)
    assert "floor" not in CollisionGeometry(ladder, robot.model).ladder_names
    geometry = CollisionGeometry(ladder, robot.model, floor=True)
    assert "floor" in geometry.ladder_names
    configurations, _ = on_ladder_configurations(model, ladder)
    floor = model.geom("floor").id
    fromto = np.zeros(6)
    lowest = np.inf
    for qpos in configurations:
        # The robot lowered until its lowest geom is 10 mm into the floor.
        qpos = qpos.copy()
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        qpos[2] -= 0.01 + min(mujoco.mj_geomDistance(model, data, model.geom(name).id, floor,
                                                     10.0, fromto)
                              for name in geometry.robot_names)
        data.qpos[:] = qpos
        mujoco.mj_forward(model, data)
        robot.update(pinocchio_q(robot, model, qpos), np.zeros(robot.nv))
        bounds = geometry.distance_lower_bounds(robot.data)
        column = geometry.ladder_index["floor"]
        for name in geometry.robot_names:
            if name.endswith("clamp_jaw"):
                continue  # placed at the jaw angles: the same in both only once set
            reference = mujoco.mj_geomDistance(model, data, model.geom(name).id, floor, 10.0,
                                               fromto)
            ours = geometry.distance(robot.data, name, "floor").distance
            assert ours == pytest.approx(reference, abs=1e-6), name
            heights = geometry.floor_points(robot.data, name)[:, 2]
            assert heights.min() == pytest.approx(ours, abs=1e-9), name
            assert bounds[geometry.robot_geometry_index[name], column] <= ours + 1e-9, name
            lowest = min(lowest, ours)
    assert lowest < 0.0  # some geom in the floor: signed distances compared too


def test_robot_geometry_is_on_the_reduced_model(robot):
    geometry = CollisionGeometry(robot_model=robot.model)
    assert list(geometry.model.names) == list(robot.model.names)
    # The jaw hangs from the wrist of the reduced model, and follows set_jaw_angles.
    assert robot.model.names[geometry.parent_joint("r_clamp_jaw")] == "RARM_JOINT5"
    robot.update(robot.half_sitting(), np.zeros(robot.nv))
    assert np.allclose(geometry.jaw_angles, [1.6, 1.6])  # open until told
    opened = geometry.placement(robot.data, "r_clamp_jaw").translation.copy()
    geometry.set_jaw_angles([0.32, 1.6])
    shut = geometry.placement(robot.data, "r_clamp_jaw").translation
    assert np.linalg.norm(shut - opened) > 0.02
    with pytest.raises(ControllerError, match="r_palm"):
        geometry.distance(robot.data, "r_hand_typo", "chest")
    with pytest.raises(ControllerError, match="jaw angles"):
        geometry.set_jaw_angles([0.3])


def test_unknown_pair_names_raise_listing_the_names():
    ladder = ladder_preset("iso14122")
    with pytest.raises(ControllerError, match="rung_1.*left_stringer|r_palm"):
        CollisionConstraint([("r_palm", "rung_99")], ladder=ladder)
    with pytest.raises(ControllerError, match="r_palm"):
        CollisionConstraint([("right_palm", "rung_1")], ladder=ladder)
    with pytest.raises(ControllerError, match="no robot geom"):
        CollisionConstraint([("rung_1", "rung_2")], ladder=ladder)
    swapped = CollisionConstraint([("rung_1", "r_palm")], ladder=ladder)
    assert swapped.pairs == [("r_palm", "rung_1")]


@pytest.fixture(scope="module")
def on_ladder(robot):
    ladder = ladder_preset("iso14122")
    model = build_scene(ladder)
    configurations, stance = on_ladder_configurations(model, ladder, n_perturbed=1, seed=1)
    return ladder, pinocchio_q(robot, model, configurations[1]), stance


def test_jacobian_row_and_drift_match_finite_differences(robot, on_ladder):
    ladder, q, stance = on_ladder
    k = stance.right_foot + 1
    pairs = [("r_shin", f"rung_{k}"), ("r_knee_cover", f"rung_{k}"),
             ("chest", "left_stringer"), ("l_forearm", f"rung_{stance.left_hand - 1}"),
             ("r_forearm", "chest"), ("r_clamp_wall_front", "r_thigh")]  # two self pairs
    constraint = CollisionConstraint(pairs, ladder=ladder)
    geometry = constraint.geometry
    rng = np.random.default_rng(3)
    v = rng.normal(0.0, 0.5, robot.nv)
    robot.update(q, v)
    eps, h = 1e-6, 1e-4
    for first, second in pairs:
        witness = geometry.distance(robot.data, first, second)
        row, drift = constraint.witness_terms(robot, first, second, witness)
        # d(delta) along random directions, and along v.
        for dq in [*rng.normal(0.0, 1.0, (3, robot.nv)), v]:
            numeric = (distance_after(robot, geometry, q, eps * dq, first, second)
                       - distance_after(robot, geometry, q, -eps * dq, first, second)) / (2 * eps)
            assert numeric == pytest.approx(row @ dq, rel=1e-4, abs=1e-6), (first, second)
        # The witness points, fixed on their bodies, accelerate by Jdot v at qdd = 0.
        points = [witness_points_after(robot, geometry, q, s * h * v, first, second, witness)
                  for s in (1.0, 0.0, -1.0)]
        second_difference = (points[0] - 2 * points[1] + points[2]) / h**2
        assert witness.normal @ second_difference == pytest.approx(drift, rel=1e-3, abs=1e-4)


def distance_after(robot, geometry, q, step, first, second):
    """The pair's distance at q (+) step."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, pin.integrate(robot.model, q, step))
    return geometry.distance(data, first, second).distance


def witness_points_after(robot, geometry, q, step, first, second, witness):
    """At q (+) step, the witness point on ``first`` (minus the one on ``second`` if it is a
    robot geom), both carried rigidly by their joints from robot.data's configuration."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, pin.integrate(robot.model, q, step))
    joint = geometry.parent_joint(first)
    point = data.oMi[joint].act(robot.data.oMi[joint].actInv(witness.point))
    if geometry.is_robot(second):
        other = geometry.parent_joint(second)
        point = point - data.oMi[other].act(robot.data.oMi[other].actInv(witness.other_point))
    return point


def test_rows_are_velocity_dampers(robot, on_ladder):
    ladder, q, stance = on_ladder
    k = stance.right_foot + 1
    near = ("r_shin", f"rung_{k}")
    far = ("head", "rung_1")
    constraint = CollisionConstraint([near, far], influence_m=0.05, security_m=0.005,
                                     damping=0.5, ladder=ladder, tilt_rad=0.0)
    v = np.random.default_rng(4).normal(0.0, 0.2, robot.nv)
    robot.update(q, v)
    context = type("Context", (), {"robot": robot, "dt": 0.005, "n_x": robot.nv + 7})()
    rows = constraint.compute_rows(context)
    witness = constraint.distances[near]
    assert witness.distance < 0.05 < constraint.pair_distances(robot)[far].distance
    assert far not in constraint.distances  # the broad phase left it out
    assert rows.A.shape == (1, robot.nv + 7)
    assert not rows.A[:, robot.nv:].any()
    row, drift = constraint.witness_terms(robot, *near, witness)
    assert np.allclose(rows.A[0, :robot.nv], 0.005 * row)
    expected = (-0.5 * (witness.distance - 0.005) / 0.045 - row @ v - 0.005 * drift)
    assert rows.lower[0] == pytest.approx(expected)
    assert rows.upper[0] >= 1e19
    # Far from everything: no rows.
    constraint.influence = 1e-3
    assert constraint.compute_rows(context).A.shape == (0, robot.nv + 7)


def test_a_geom_can_keep_a_larger_security_distance(robot, on_ladder):
    """``security_by_geom``: the pair takes its geom's delta_s, and its delta_i grows by as
    much (the head keeps 25 mm in the climbing states)."""
    ladder, q, stance = on_ladder
    near = ("r_shin", f"rung_{stance.right_foot + 1}")
    constraint = CollisionConstraint([near], influence_m=0.05, security_m=0.005, damping=0.5,
                                     ladder=ladder, tilt_rad=0.0,
                                     security_by_geom={"r_shin": 0.02})
    assert constraint.pair_security(*near) == pytest.approx((0.02, 0.065))
    assert constraint.pair_security("head", "rung_1") == pytest.approx((0.005, 0.05))
    v = np.random.default_rng(4).normal(0.0, 0.2, robot.nv)
    robot.update(q, v)
    context = type("Context", (), {"robot": robot, "dt": 0.005, "n_x": robot.nv + 7})()
    rows = constraint.compute_rows(context)
    witness = constraint.distances[near]
    row, drift = constraint.witness_terms(robot, *near, witness)
    expected = -0.5 * (witness.distance - 0.02) / 0.045 - row @ v - 0.005 * drift
    assert rows.lower[0] == pytest.approx(min(expected, -row @ v - 0.005 * drift))
    with pytest.raises(ControllerError, match="'rung_1' is not a robot geom"):
        CollisionConstraint([], ladder=ladder, security_by_geom={"rung_1": 0.02})
    with pytest.raises(ControllerError, match=r"security_by_geom\['head'\] = nan"):
        CollisionConstraint([], ladder=ladder, security_by_geom={"head": float("nan")})


def test_controller_places_the_jaw_geoms_at_the_sensed_angles():
    env = gym.make("LadderMount-v0")
    obs, info = env.reset(seed=0)
    controller = Controller()
    stand(controller, obs)
    constraint = CollisionConstraint([("r_palm", "rung_4")], ladder=info["ladder"])
    controller.qp.constraints.append(constraint)
    constraint.geometry.set_jaw_angles([1.6, 1.6])
    controller.step(obs)
    sensed = obs[env.unwrapped.observation_structure["joint_position"]]
    jaws = sensed[controller.robot.gripper_servos]
    np.testing.assert_allclose(constraint.geometry.jaw_angles, jaws)
    env.close()


# -- closed loop --------------------------------------------------------------------------------


def pull_hand_through_rung(with_constraint: bool, ticks: int = 400):
    """Standing in front of the ladder, the right gripper is pulled from 10 cm in front of a
    rung at about 1.05 m to 10 cm behind it. Returns the model's least distance between the
    hand geoms and the rung over every tick, MuJoCo's contacts between them, the QP's
    fallbacks and whether the episode ended."""
    env = gym.make("LadderClimb-v0")
    obs, _ = env.reset(seed=0)
    sim = env.unwrapped
    ladder = sim.ladder
    controller = Controller()
    stand(controller, obs)
    robot = controller.robot
    heights = ladder.rung_heights
    k = int(np.flatnonzero((heights >= 1.0) & (heights <= 1.3))[0]) + 1
    rung = f"rung_{k}"
    center = ladder.rung_center(k)
    front = center + [-0.10, -0.15, 0.0]
    behind = center + [0.10, -0.15, 0.0]
    # The simulated hand lags the model's by up to ~5 cm while it moves fast: a 3 cm security
    # distance keeps the real clamp off the rung, and the arm off the stringer. (2.5 cm kept it
    # 4 mm off while the dampers pushed a pair back out of its security distance; held there
    # instead, the real clamp touched the rung, 37 um deep, at 2 ticks.)
    pairs = [(g, rung) for g in HAND_GEOMS]
    pairs += [(g, "right_stringer") for g in (*HAND_GEOMS, "r_upper_arm")]
    constraint = CollisionConstraint(pairs, influence_m=0.07, security_m=0.03, damping=0.5,
                                     ladder=ladder)
    constraint.geometry.set_jaw_angles(controller.jaw_targets)
    if with_constraint:
        controller.qp.constraints.append(constraint)
    hand = FramePositionTask(robot, "r_gripper", front, weight=1000.0, stiffness=50.0)
    controller.add_task("hand", hand)
    geometry, data = constraint.geometry, robot.model.createData()
    hand_ids = {sim.model.geom(g).id for g in HAND_GEOMS}
    rung_id = sim.model.geom(rung).id
    least, contacts, terminated, tick = np.inf, [], False, 0
    for tick in range(ticks):
        hand.set_target(front if tick < 150 else behind)
        obs, _, terminated, _, _ = env.step(controller.step(obs))
        pin.forwardKinematics(robot.model, data, controller.q)  # the model after the tick
        least = min(least, min(geometry.distance(data, g, rung).distance for g in HAND_GEOMS))
        for contact in sim.data.contact[:sim.data.ncon]:
            pair = {contact.geom1, contact.geom2}
            if rung_id in pair and pair & hand_ids and contact.dist <= 0.0:
                contacts.append((tick, contact.dist))
        if terminated:
            break
    gripper = robot.data.oMf[robot.frame_id("r_gripper")].translation.copy()
    env.close()
    return {"least": least, "contacts": contacts,
            "fallbacks": controller.diagnostics.fallbacks, "terminated": terminated,
            "ticks": tick + 1, "gripper": gripper, "center": center,
            "security": constraint.security}


@pytest.fixture(scope="module")
def with_constraint():
    return pull_hand_through_rung(True)


@pytest.fixture(scope="module")
def without_constraint():
    return pull_hand_through_rung(False)


def test_without_the_constraint_the_model_hand_goes_through_the_rung(without_constraint):
    result = without_constraint
    assert result["least"] < 0.0, result
    assert result["gripper"][0] > result["center"][0] + 0.05  # it got behind the rung


def test_with_the_constraint_the_hand_keeps_the_security_distance(with_constraint):
    result = with_constraint
    print(f"least model distance with the constraint: {result['least']:.4f} m")
    assert not result["terminated"] and result["ticks"] == 400
    # Within 0.5 mm: the damper is exact to first order in the period (measured: ~25 um).
    assert result["least"] >= result["security"] - 5e-4, result
    assert result["contacts"] == [], result["contacts"][:5]
    assert result["fallbacks"] <= 3, result
