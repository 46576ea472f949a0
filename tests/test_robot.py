"""The HRP-2 model against the published figures, and its physical behaviour.

Each test measures an outcome in simulation (or reads the compiled model) and compares it with
the reference (../shared/reference/hrp2.md), whose figures are copied here on purpose: the model's
own spec.py is what is under test.
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from ladder_env.randomization import ModelParameterWriter, PhysicsParameters
from ladder_env.scene import build_scene
from ladder_env.servo_protection import ServoProtection
from models.hrp2 import (
    ANKLE_COMPLIANCE_JOINTS,
    DEFAULT_GRIPPER,
    GRIPPER_JOINTS,
    GRIPPER_PRESETS,
    SERVO_JOINTS,
    WRIST_COMPLIANCE_JOINTS,
    mjcf_path,
    pinocchio_model,
    velocity_limits,
)
from models.hrp2 import gripper as G
from models.ladder import ladder_preset

GRAVITY = 9.81
CONTROL_PERIOD_S = 0.005  # the real robot's 200 Hz

# --- the reference table (right side), copied from hrp2.md -----------------------------------
X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
# name suffix: (axis, lower, upper, effort [N m], velocity [rad/s])
REFERENCE_LEG = {
    "JOINT0": (Z, -0.7854, 0.5236, 86.2, 3.541),
    "JOINT1": (X, -0.6109, 0.3491, 175.4, 3.810),
    "JOINT2": (Y, -2.1817, 0.7330, 151.4, 4.422),
    "JOINT3": (Y, -0.0349, 2.6180, 168.3, 3.980),
    "JOINT4": (Y, -1.3090, 0.7330, 131.6, 5.079),
    "JOINT5": (X, -0.3491, 0.6109, 73.1, 9.143),
}
REFERENCE_CENTRAL = {
    "CHEST_JOINT0": (Z, -0.7854, 0.7854, 151.8, 4.402),
    "CHEST_JOINT1": (Y, -0.0873, 1.0472, 278.9, 2.396),
    "HEAD_JOINT0": (Z, -0.7854, 0.7854, 9.6, 6.877),
    "HEAD_JOINT1": (Y, -0.5236, 0.7854, 9.6, 6.877),
}
REFERENCE_ARM = {
    "JOINT0": (Y, -3.1416, 1.0472, 160.3, 4.170),
    "JOINT1": (X, -1.6581, 0.1745, 100.4, 2.419),
    "JOINT2": (Z, -1.6057, 1.6057, 48.7, 4.157),
    "JOINT3": (Y, -2.3911, 0.0349, 108.5, 2.238),
    "JOINT4": (Z, -1.6057, 1.6057, 13.9, 4.728),
    "JOINT5": (Y, -1.6057, 1.6057, 16.0, 2.771),
}
# The left side mirrors the roll and yaw limits (hrp2.md lists them).
REFERENCE_LEFT_LIMITS = {
    "LLEG_JOINT0": (-0.5236, 0.7854),
    "LLEG_JOINT1": (-0.3491, 0.6109),
    "LLEG_JOINT5": (-0.6109, 0.3491),
    "LARM_JOINT1": (-0.1745, 1.6581),
}
EXPECTED_SERVO_ORDER = (
    [f"RLEG_JOINT{i}" for i in range(6)] + [f"LLEG_JOINT{i}" for i in range(6)]
    + ["CHEST_JOINT0", "CHEST_JOINT1", "HEAD_JOINT0", "HEAD_JOINT1"]
    + [f"RARM_JOINT{i}" for i in range(7)] + [f"LARM_JOINT{i}" for i in range(7)]
)
REFERENCE_MASS_KG = 58.0
REFERENCE_HEIGHT_M = 1.54
REFERENCE_HALF_SITTING_WAIST_M = 0.648702


def reference_body_joints() -> dict[str, tuple]:
    """(axis, lower, upper, effort, velocity) of the 28 body servos, left limits mirrored."""
    table = {}
    for prefix in ("RLEG", "LLEG"):
        for suffix, row in REFERENCE_LEG.items():
            table[f"{prefix}_{suffix}"] = row
    table.update(REFERENCE_CENTRAL)
    for prefix in ("RARM", "LARM"):
        for suffix, row in REFERENCE_ARM.items():
            table[f"{prefix}_{suffix}"] = row
    for name, (lower, upper) in REFERENCE_LEFT_LIMITS.items():
        axis, _, _, effort, velocity = table[name]
        table[name] = (axis, lower, upper, effort, velocity)
    return table


# --- helpers ----------------------------------------------------------------------------------


def robot_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(mjcf_path()))


def scene(ladder: str = "iso14122") -> mujoco.MjModel:
    return build_scene(ladder_preset(ladder))


def robot_body_ids(model: mujoco.MjModel) -> np.ndarray:
    waist = model.body("waist").id
    ids = []
    for body in range(model.nbody):
        b = body
        while b not in (0, waist):
            b = model.body_parentid[b]
        if b == waist:
            ids.append(body)
    return np.array(ids)


def qpos_index(model, joint: str) -> int:
    return int(model.jnt_qposadr[model.joint(joint).id])


def geom_z_extent(model, data, geom: int) -> tuple[float, float]:
    """World (lowest, highest) z of a box, sphere or capsule geom."""
    centre = data.geom_xpos[geom]
    rotation = data.geom_xmat[geom].reshape(3, 3)
    size = model.geom_size[geom]
    kind = model.geom_type[geom]
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        z = centre[2] + (corners * size) @ rotation[2]
        return float(z.min()), float(z.max())
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return centre[2] - size[0], centre[2] + size[0]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        half = abs(rotation[2, 2]) * size[1] + size[0]  # segment along the geom's local z
        return centre[2] - half, centre[2] + half
    raise AssertionError(f"geom {model.geom(geom).name} has an unexpected type {kind}")


def rotation_angle_deg(r0: np.ndarray, r1: np.ndarray) -> float:
    cos = (np.trace(r0.T @ r1) - 1.0) / 2.0
    return math.degrees(math.acos(np.clip(cos, -1.0, 1.0)))


def half_sitting_standing(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("half_sitting").id)
    mujoco.mj_forward(model, data)
    return data


# --- 1. joints --------------------------------------------------------------------------------


def test_servo_joints_match_the_reference_table():
    model = robot_model()
    assert model.nu == 30
    actuated = [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
    assert actuated == EXPECTED_SERVO_ORDER
    assert [model.actuator(a).name for a in range(model.nu)] == EXPECTED_SERVO_ORDER
    assert list(SERVO_JOINTS) == EXPECTED_SERVO_ORDER

    table = reference_body_joints()
    assert len(table) == 28
    limits = velocity_limits()
    for name, (axis, lower, upper, effort, velocity) in table.items():
        joint = model.joint(name)
        actuator = model.actuator(name)
        assert joint.type[0] == mujoco.mjtJoint.mjJNT_HINGE, name
        np.testing.assert_allclose(joint.axis, axis, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(joint.range, (lower, upper), atol=1e-9, err_msg=name)
        np.testing.assert_allclose(actuator.ctrlrange, (lower, upper), atol=1e-9, err_msg=name)
        np.testing.assert_allclose(actuator.forcerange, (-effort, effort), atol=1e-9,
                                   err_msg=name)
        assert model.jnt_actfrclimited[joint.id], name
        np.testing.assert_allclose(model.jnt_actfrcrange[joint.id], (-effort, effort),
                                   atol=1e-9, err_msg=name)
        assert limits[name] == pytest.approx(velocity, abs=1e-9), name
        assert model.jnt_stiffness[joint.id] == 0.0, name  # a servo, not a spring

    # The jaws: hinged about -y, closing on the default preset's stop with its torque limit.
    preset = GRIPPER_PRESETS[DEFAULT_GRIPPER]
    for name in GRIPPER_JOINTS:
        joint = model.joint(name)
        np.testing.assert_allclose(joint.axis, (0, -1, 0), atol=1e-12)
        assert joint.range[0] == pytest.approx(preset.jaw_stop_rad, abs=1e-9)
        torque = preset.jaw_torque_limit_nm
        np.testing.assert_allclose(model.actuator(name).forcerange, (-torque, torque))
        np.testing.assert_allclose(model.jnt_actfrcrange[joint.id], (-torque, torque))
        assert math.isfinite(limits[name]) and limits[name] > 0
    assert set(limits) == set(EXPECTED_SERVO_ORDER)


def test_compliance_hinges_are_passive_springs():
    model = robot_model()
    hinges = [model.joint(j).name for j in range(model.njnt)
              if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert len(hinges) == 38  # 30 servos + 4 ankle + 4 wrist compliance hinges
    passive = sorted(set(hinges) - set(EXPECTED_SERVO_ORDER))
    assert passive == sorted(ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS)
    actuated_joints = set(model.actuator_trnid[:, 0])
    for name in ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS:
        joint = model.joint(name)
        assert joint.id not in actuated_joints
        np.testing.assert_allclose(joint.axis, X if name.endswith("ROLL") else Y, atol=1e-12)
        assert model.jnt_stiffness[joint.id] > 0 and model.dof_damping[joint.dofadr[0]] > 0
    # The ankle bush sits between the ankle roll link and the sole.
    assert model.body(model.body("r_sole_plate").parentid[0]).name == "r_ankle_bush"
    assert model.body(model.body("r_ankle_bush").parentid[0]).name == "RLEG_LINK5"


# --- 2. mass and height -----------------------------------------------------------------------


def test_total_mass():
    model = robot_model()
    total = model.body_subtreemass[model.body("waist").id]
    assert total == pytest.approx(REFERENCE_MASS_KG, abs=1.0)


def test_height_standing_straight():
    model = robot_model()
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0  # every hinge at 0, waist upright
    mujoco.mj_kinematics(model, data)
    extents = {model.geom(g).name: geom_z_extent(model, data, g) for g in range(model.ngeom)}
    sole_bottom = min(extents["r_sole"][0], extents["l_sole"][0])
    # Put the soles on z = 0, then measure.
    data.qpos[2] -= sole_bottom
    mujoco.mj_kinematics(model, data)
    extents = {model.geom(g).name: geom_z_extent(model, data, g) for g in range(model.ngeom)}
    lowest = min(low for low, _ in extents.values())
    highest = max(high for _, high in extents.values())
    assert extents["r_sole"][0] == pytest.approx(0.0, abs=1e-9)
    assert extents["l_sole"][0] == pytest.approx(0.0, abs=1e-9)
    assert lowest == pytest.approx(0.0, abs=1e-9), "a geom reaches below the soles"
    assert highest == pytest.approx(extents["head"][1]), "the head is not the highest point"
    assert extents["head"][1] - lowest == pytest.approx(REFERENCE_HEIGHT_M, abs=0.03)


# --- 3. half-sitting --------------------------------------------------------------------------


def test_half_sitting_keyframe_puts_the_soles_on_the_floor():
    model = robot_model()
    data = half_sitting_standing(model)
    assert data.xpos[model.body("waist").id][2] == pytest.approx(
        REFERENCE_HALF_SITTING_WAIST_M, abs=1e-3)
    for sole in ("r_sole", "l_sole"):
        low, high = geom_z_extent(model, data, model.geom(sole).id)
        assert low == pytest.approx(0.0, abs=1e-3), sole
        assert high - low == pytest.approx(2 * model.geom(sole).size[2], abs=1e-6)  # flat


def test_half_sitting_stands_still_for_5_s():
    model = scene()
    data = half_sitting_standing(model)
    waist = model.body("waist").id
    soles = {name: model.body(f"{name[0]}_sole_plate").id for name in ("r_sole", "l_sole")}
    floor = model.geom("floor").id
    weight = model.body_subtreemass[waist] * GRAVITY
    x0 = data.xpos[waist].copy()
    r0 = data.xmat[waist].reshape(3, 3).copy()
    np.testing.assert_allclose(data.ctrl, model.key("half_sitting").ctrl)

    steps = int(round(5.0 / model.opt.timestep))
    worst_tilt_deg = 0.0
    for step in range(steps):
        mujoco.mj_step(model, data)
        if step % 50 == 49:
            for name, body in soles.items():
                z_axis = data.xmat[body].reshape(3, 3)[:, 2]
                worst_tilt_deg = max(worst_tilt_deg, math.degrees(math.acos(min(z_axis[2], 1))))
                touching = [c for c in data.contact[:data.ncon]
                            if {c.geom1, c.geom2} == {floor, model.geom(name).id}]
                assert touching, f"{name} lost contact with the floor at t = {data.time:.2f} s"

    drift = np.linalg.norm(data.xpos[waist] - x0)
    turn = rotation_angle_deg(r0, data.xmat[waist].reshape(3, 3))
    assert drift < 0.01, f"waist moved {drift * 1e3:.1f} mm"
    assert turn < 1.0, f"waist turned {turn:.2f} deg"
    assert worst_tilt_deg < 1.0
    for joint in ANKLE_COMPLIANCE_JOINTS:
        assert abs(data.qpos[qpos_index(model, joint)]) < math.radians(1.0), joint
    assert np.abs(data.qvel).max() < 0.01  # at rest

    # The ankle force sensors carry the weight (vertical component in the world frame).
    carried = 0.0
    for site in ("r_ankle_ft", "l_ankle_ft"):
        force_site = data.sensor(f"{site}:force").data
        force_world = data.site(site).xmat.reshape(3, 3) @ force_site
        assert -force_world[2] > 0.3 * weight, f"{site} carries {-force_world[2]:.0f} N"
        carried += -force_world[2]
    assert carried == pytest.approx(weight, rel=0.03)


# --- 4. ankle compliance ----------------------------------------------------------------------


@pytest.mark.parametrize("side", ["R", "L"])
@pytest.mark.parametrize("stiffness", [None, 500.0])  # None: the model's default (5000)
def test_ankle_compliance_deflects_as_its_stiffness_predicts(side, stiffness):
    """A torque pair across the bush (on the sole plate, and its reaction on the ankle link)
    with gravity off: each hinge settles at T / k, and the other hinge does not move."""
    model = robot_model()
    model.opt.gravity[:] = 0.0
    compliance = [f"{side}_ANKLE_COMPLIANCE_ROLL", f"{side}_ANKLE_COMPLIANCE_PITCH"]
    if stiffness is not None:
        for joint in compliance:
            model.jnt_stiffness[model.joint(joint).id] = stiffness
    sole = model.body(f"{side.lower()}_sole_plate").id
    ankle = model.body(f"{side}LEG_LINK5").id
    torque_nm = 40.0
    for loaded, other in (compliance, compliance[::-1]):
        data = half_sitting_standing(model)
        joint = model.joint(loaded).id
        k = model.jnt_stiffness[joint]
        for _ in range(int(1.5 / model.opt.timestep)):
            axis = data.xaxis[joint]  # the hinge's axis in the world
            data.xfrc_applied[sole, 3:] = torque_nm * axis
            data.xfrc_applied[ankle, 3:] = -torque_nm * axis
            mujoco.mj_step(model, data)
        deflection = data.qpos[qpos_index(model, loaded)]
        assert deflection == pytest.approx(torque_nm / k, rel=0.05), loaded
        assert abs(data.qpos[qpos_index(model, other)]) < 0.05 * abs(deflection), other


# --- 5. the gripper ---------------------------------------------------------------------------

# Hand frame in the world: fingers (-z) toward +x, hand y along the bar (world y).
HAND_ROTATION = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
BAR_RADIUS = 0.015  # the seed paper's 30 mm rungs (ladder preset hrp2_2014)
INITIAL_GAP_M = 2e-4  # the bar starts just off the shut lip (no impact when the pull starts)
RAMP_S, HOLD_S = 0.2, 0.3
OPEN_RAD = 0.6  # a jaw beyond this angle is open
# Contact penetration allowed while the jaw is shut: under the hold test's pull, and up to the
# opening pull (about 1.5 kN for the firm clamp), well under the lip's 10 mm thickness.
MAX_SINK_HOLD_M, MAX_SINK_OPENING_M = 1e-3, 3e-3


def preset_jaw_parameters(preset) -> dict[str, np.ndarray]:
    """The right jaw's parameters in a scene where ModelParameterWriter wrote ``preset``."""
    model = scene("hrp2_2014")
    ModelParameterWriter(model, robot_body_ids(model)).write(PhysicsParameters(gripper=preset))
    joint, actuator = model.joint("RARM_JOINT6").id, model.actuator("RARM_JOINT6").id
    return dict(jnt_range=model.jnt_range[joint].copy(),
                jnt_actfrcrange=model.jnt_actfrcrange[joint].copy(),
                actuator_forcerange=model.actuator_forcerange[actuator].copy(),
                actuator_ctrlrange=model.actuator_ctrlrange[actuator].copy(),
                actuator_gainprm=model.actuator_gainprm[actuator].copy(),
                actuator_biasprm=model.actuator_biasprm[actuator].copy())


def write_jaw_preset(model: mujoco.MjModel, preset) -> None:
    """Writes ``preset``'s jaw parameters (preset_jaw_parameters) into ``model``'s right jaw."""
    joint, act = model.joint("RARM_JOINT6").id, model.actuator("RARM_JOINT6").id
    params = preset_jaw_parameters(preset)
    model.jnt_range[joint] = params["jnt_range"]
    model.jnt_actfrcrange[joint] = params["jnt_actfrcrange"]
    model.actuator_forcerange[act] = params["actuator_forcerange"]
    model.actuator_ctrlrange[act] = params["actuator_ctrlrange"]
    model.actuator_gainprm[act] = params["actuator_gainprm"]
    model.actuator_biasprm[act] = params["actuator_biasprm"]


def hand_on_bar_model(preset) -> mujoco.MjModel:
    """The robot's right hand (its MJCF subtree: palm, walls, jaw and the jaw's servo), free and
    weightless, around a fixed bar along world y; the preset written as the environment does."""
    robot = ET.parse(mjcf_path()).getroot()
    hand = copy.deepcopy(robot.find(".//body[@name='r_hand']"))
    for joint in hand.findall("joint"):  # the wrist compliance hinge: the hand is free here
        hand.remove(joint)
    hand.insert(0, ET.Element("freejoint", name="hand"))
    actuator = copy.deepcopy(robot.find("actuator/position[@joint='RARM_JOINT6']"))
    ladder = ladder_preset("hrp2_2014")
    assert ladder.rung_diameter == pytest.approx(2 * BAR_RADIUS)
    root = ET.Element("mujoco", model="hand_on_bar")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep="0.001", integrator="implicitfast", gravity="0 0 0")
    world = ET.SubElement(root, "worldbody")
    # The bar has the ladder geoms' contact attributes (models/ladder.py, class "ladder").
    ET.SubElement(world, "geom", name="bar", type="capsule", size=f"{BAR_RADIUS}",
                  fromto="0 -0.3 0 0 0.3 0", contype="1", conaffinity="1", condim="3",
                  friction=f"{ladder.friction} 0.005 0.0001", margin="0", gap="0")
    world.append(hand)
    ET.SubElement(root, "actuator").append(actuator)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    write_jaw_preset(model, preset)
    return model


class HandOnBar:
    """The hand with its jaw shut around the bar, the bar resting on the lip."""

    def __init__(self, preset) -> None:
        self.preset = preset
        self.model = m = hand_on_bar_model(preset)
        self.data = d = mujoco.MjData(m)
        self.hand = m.body("r_hand").id
        self.jaw_q = qpos_index(m, "RARM_JOINT6")
        self.jaw_act = m.actuator("RARM_JOINT6").id
        self.bar, self.lip = m.geom("bar").id, m.geom("r_clamp_jaw").id
        self.site = m.site("r_gripper").id
        assert m.jnt_range[m.joint("RARM_JOINT6").id, 0] == pytest.approx(preset.jaw_stop_rad)
        # The clamp's centre on the bar's axis, the jaw on its stop, then the hand moved along its
        # -z until the lip just clears the bar (the pull then presses the bar on the lip).
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, HAND_ROTATION.ravel())
        d.qpos[3:7] = quat
        d.qpos[:3] = -HAND_ROTATION @ m.site_pos[self.site]
        d.qpos[self.jaw_q] = preset.jaw_stop_rad
        for _ in range(20):
            mujoco.mj_kinematics(m, d)
            gap = self.lip_gap()
            d.qpos[:3] += (gap - INITIAL_GAP_M) * HAND_ROTATION[:, 2]
        mujoco.mj_forward(m, d)
        assert self.lip_gap() == pytest.approx(INITIAL_GAP_M, abs=2e-5)
        assert self.bar_in_cavity()
        d.ctrl[self.jaw_act] = m.actuator_ctrlrange[self.jaw_act, 0]  # shut: the low end
        assert d.ctrl[self.jaw_act] == pytest.approx(-0.4)

    def lip_gap(self) -> float:
        """Signed distance [m] from the bar to the lip (negative: penetration)."""
        return mujoco.mj_geomDistance(self.model, self.data, self.bar, self.lip, 0.1, None)

    def bar_in_hand(self) -> np.ndarray:
        """The bar's centre (on the hand's y = 0 plane) in the hand frame."""
        site = self.data.site(self.site)
        rotation = self.data.xmat[self.hand].reshape(3, 3)
        axis_point = np.array([0.0, site.xpos[1], 0.0])  # the bar's axis is world y at x = z = 0
        return rotation.T @ (axis_point - self.data.xpos[self.hand])

    def bar_in_cavity(self) -> bool:
        """Whether the bar's centre is inside the shut clamp's cavity (3 mm slack at the lip)."""
        x, _, z = self.bar_in_hand()
        lowest = G.PALM_FACE_Z - G.CAVITY_BASE_DEPTH - self.preset.clearance_m + BAR_RADIUS
        return (abs(x) <= G.CAVITY_HALF_WIDTH - BAR_RADIUS + 1e-3
                and lowest - 3e-3 <= z <= G.PALM_FACE_Z - BAR_RADIUS + 1e-3)

    def jaw_angle(self) -> float:
        return float(self.data.qpos[self.jaw_q])

    def pull(self, force_n: float, ramp_s: float = RAMP_S, hold_s: float = HOLD_S) -> dict:
        """Pulls the hand along its +z with ``force_n``, ramped then held; records the grip."""
        m, d = self.model, self.data
        for _ in range(50):  # the shut jaw settles on its stop
            mujoco.mj_step(m, d)
        record = dict(max_opening=0.0, min_gap=np.inf, min_gap_before_opening=np.inf,
                      left=False, in_cavity=True)
        n_ramp, n_total = int(ramp_s / m.opt.timestep), int((ramp_s + hold_s) / m.opt.timestep)
        for step in range(n_total):
            force = force_n * min(1.0, (step + 1) / n_ramp)
            d.xfrc_applied[self.hand, :3] = force * d.xmat[self.hand].reshape(3, 3)[:, 2]
            mujoco.mj_step(m, d)
            record["max_opening"] = max(record["max_opening"],
                                        self.jaw_angle() - self.preset.jaw_stop_rad)
            record["min_gap"] = min(record["min_gap"], self.lip_gap())
            if self.jaw_angle() < OPEN_RAD:
                record["min_gap_before_opening"] = min(record["min_gap_before_opening"],
                                                       self.lip_gap())
            record["in_cavity"] &= self.bar_in_cavity()
            if np.linalg.norm(self.bar_in_hand() - m.site_pos[self.site]) > 0.15:
                record["left"] = True  # the hand is off the bar: stop pulling
                break
        record["final_opening"] = self.jaw_angle() - self.preset.jaw_stop_rad
        return record


@pytest.mark.parametrize("preset_name", sorted(GRIPPER_PRESETS))
def test_gripper_holds_below_its_strength(preset_name):
    preset = GRIPPER_PRESETS[preset_name]
    hold = HandOnBar(preset).pull(0.6 * preset.strength_n)
    assert not hold["left"]
    assert hold["in_cavity"]
    assert hold["max_opening"] < 0.1, f"jaw opened {hold['max_opening']:.3f} rad"
    sunk = -hold["min_gap"]
    assert sunk < MAX_SINK_HOLD_M, f"bar penetrated the lip by {sunk * 1e3:.1f} mm"


@pytest.mark.parametrize("preset_name", sorted(GRIPPER_PRESETS))
def test_gripper_lets_go_above_its_strength(preset_name):
    preset = GRIPPER_PRESETS[preset_name]
    let_go = HandOnBar(preset).pull(1.6 * preset.strength_n)
    assert let_go["max_opening"] + preset.jaw_stop_rad > OPEN_RAD, "the jaw did not open"
    assert let_go["left"], "the hand did not leave the bar"
    # The jaw opened before the bar could sink into the lip: it let go, nothing tunnelled.
    sunk = -let_go["min_gap_before_opening"]
    assert sunk < MAX_SINK_OPENING_M, f"bar sank {sunk * 1e3:.1f} mm before the jaw opened"


@pytest.mark.parametrize("preset_name", sorted(GRIPPER_PRESETS))
def test_gripper_opens_at_its_strength(preset_name):
    """A slow ramp of the pull (0 to twice the strength in 2 s): the jaw starts opening (0.1 rad
    off its stop) at the preset's strength."""
    preset = GRIPPER_PRESETS[preset_name]
    hand = HandOnBar(preset)
    model, data = hand.model, hand.data
    for _ in range(50):
        mujoco.mj_step(model, data)
    steps = int(2.0 / model.opt.timestep)
    opening_force = None
    for step in range(steps):
        force = 2.0 * preset.strength_n * (step + 1) / steps
        data.xfrc_applied[hand.hand, :3] = force * data.xmat[hand.hand].reshape(3, 3)[:, 2]
        mujoco.mj_step(model, data)
        if hand.jaw_angle() - preset.jaw_stop_rad > 0.1:
            opening_force = force
            break
        assert hand.lip_gap() > -MAX_SINK_OPENING_M, f"bar sank into the lip at {force:.0f} N"
    assert opening_force is not None, "the jaw never opened"
    assert opening_force == pytest.approx(preset.strength_n, rel=0.15)


def hand_around_box_bar_model(preset, depth_m: float, thickness_m: float,
                              turn_rad: float) -> tuple[mujoco.MjModel, float]:
    """The right hand (palm, walls, jaw and its servo, the preset written as the environment
    does) fixed around a rectangular bar along world y (``depth_m`` along x, ``thickness_m``
    along z, as the ladders' square and flat rungs), turned ``turn_rad`` about the bar from
    mouth-level and resting on the palm; the jaw open. Returns it and the jaw's open angle."""
    robot = ET.parse(mjcf_path()).getroot()
    hand = copy.deepcopy(robot.find(".//body[@name='r_hand']"))
    for joint in hand.findall("joint"):  # the wrist compliance hinge: the hand is fixed here
        hand.remove(joint)
    actuator = copy.deepcopy(robot.find("actuator/position[@joint='RARM_JOINT6']"))
    rotation = np.array([[math.cos(turn_rad), 0.0, math.sin(turn_rad)], [0.0, 1.0, 0.0],
                         [-math.sin(turn_rad), 0.0, math.cos(turn_rad)]]) @ HAND_ROTATION
    _, along = G.box_bar_extent_m(depth_m, thickness_m, turn_rad)
    # The bar's centre in the hand frame: on the cavity's centre line, its section touching
    # the palm (0.2 mm off it).
    centre_in_hand = np.array([0.0, 0.0, G.PALM_FACE_Z - along / 2 - 2e-4])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    hand.set("pos", " ".join(map(str, -rotation @ centre_in_hand)))
    hand.set("quat", " ".join(map(str, quat)))
    root = ET.Element("mujoco", model="hand_around_box_bar")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep="0.001", integrator="implicitfast", gravity="0 0 0")
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "geom", name="bar", type="box",
                  size=f"{depth_m / 2} 0.3 {thickness_m / 2}", contype="1", conaffinity="1",
                  condim="3", margin="0", gap="0")
    world.append(hand)
    ET.SubElement(root, "actuator").append(actuator)
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    write_jaw_preset(model, preset)
    return model, 1.2


def shut_jaw_around_box_bar(preset_name: str, side_m: float, turn_rad: float) -> float:
    """[rad] past its stop where the jaw comes to rest, shut around a square bar of
    ``side_m`` held at ``turn_rad`` (1 s of the jaw's servo at its shut command)."""
    preset = GRIPPER_PRESETS[preset_name]
    model, open_rad = hand_around_box_bar_model(preset, side_m, side_m, turn_rad)
    data = mujoco.MjData(model)
    jaw_q = qpos_index(model, "RARM_JOINT6")
    data.qpos[jaw_q] = open_rad
    act = model.actuator("RARM_JOINT6").id
    data.ctrl[act] = model.actuator_ctrlrange[act, 0]
    for _ in range(1000):
        mujoco.mj_step(model, data)
    return float(data.qpos[jaw_q]) - preset.jaw_stop_rad


SQUARE_RUNG_M = 0.0347  # tasks-v0 seed 1008's rungs, near the norms' thickest (35 mm)


def test_a_square_bar_lets_the_jaw_shut_only_where_it_fits():
    """A square bar shut in the firm clamp: at the turns where box_bar_fit_turns says it fits
    (within 0.1 rad of face-on for a 34.7 mm bar) the jaw reaches its stop; turned 0.25 rad
    or 0.8 rad (the mount's plan for tasks-v0 seed 1008, whose jaw stopped 0.27 rad open) the
    bar fills the cavity corner to corner and holds the jaw open. The hrp2_2014 clamp's
    deeper cavity takes it at any turn."""
    firm = GRIPPER_PRESETS["firm"]
    fits = G.box_bar_fit_turns(firm.jaw_stop_rad, SQUARE_RUNG_M, SQUARE_RUNG_M)
    around_level = [interval for interval in fits if interval[0] <= 0.0 <= interval[1]]
    assert len(around_level) == 1
    low, high = around_level[0]
    assert high == pytest.approx(0.098, abs=0.005) and low == pytest.approx(-high, abs=2e-3)
    assert G.box_bar_fit_turns(GRIPPER_PRESETS["hrp2_2014"].jaw_stop_rad, SQUARE_RUNG_M,
                               SQUARE_RUNG_M) is None
    openings = {turn: shut_jaw_around_box_bar("firm", SQUARE_RUNG_M, turn)
                for turn in (0.0, high - 0.01, high + 0.05, 0.25, 0.8)}
    print("firm jaw past its stop [rad] by turn:", {t: round(o, 3) for t, o in openings.items()})
    for turn in (0.0, high - 0.01):
        assert openings[turn] < 0.01, f"at {turn:.2f} rad the jaw stopped {openings[turn]:.3f} open"
    # Beyond, held open by about the bar's excess over the lever (measured from where the
    # jaw shuts on nothing: its servo presses it 0.02 rad into its soft stop).
    for turn in (high + 0.05, 0.25, 0.8):
        _, along = G.box_bar_extent_m(SQUARE_RUNG_M, SQUARE_RUNG_M, turn)
        depth = G.shut_cavity_size_m(firm.jaw_stop_rad)[1]
        held_open = openings[turn] - openings[0.0]
        assert held_open > 0.5 * (along - depth) / G.JAW_LEVER_M, (
            f"at {turn:.2f} rad the bar ({along * 1e3:.1f} mm in a {depth * 1e3:.1f} mm "
            f"cavity) held the jaw only {held_open:.3f} rad open")
    assert openings[0.8] > 0.1  # JAW_CONFIRM_RAD: the expert would not confirm it
    assert shut_jaw_around_box_bar("hrp2_2014", SQUARE_RUNG_M, 0.8) < 0.01


# --- 6. servo protection ----------------------------------------------------------------------


def test_servo_protection_switches_off_a_blocked_servo_and_reset_restores_it():
    """The elbow is commanded toward full flexion while a torque pair (upper arm / forearm, as a
    rung caught in the elbow would) 1.5 times its torque limit holds it stretched."""
    model = scene()
    data = half_sitting_standing(model)
    protection = ServoProtection(model, trip_after_s=0.5)
    elbow = model.actuator("RARM_JOINT3").id
    elbow_joint = model.joint("RARM_JOINT3").id
    elbow_dof = model.jnt_dofadr[elbow_joint]
    jaws = [model.actuator(n).id for n in GRIPPER_JOINTS]
    limit = model.actuator_forcerange[elbow, 1]
    forearm, upper_arm = model.body("RARM_LINK3").id, model.body("RARM_LINK2").id
    data.ctrl[elbow] = model.actuator_ctrlrange[elbow, 0]  # flex fully: -2.39 rad
    data.ctrl[jaws] = model.actuator_ctrlrange[jaws, 0]  # grippers shut: saturated by design
    block_nm = 1.5 * limit

    tripped_at = None
    jaw_saturated_s = 0.0
    steps_per_period = int(round(CONTROL_PERIOD_S / model.opt.timestep))
    for _period in range(int(0.8 / CONTROL_PERIOD_S)):
        for _ in range(steps_per_period):
            axis = data.xaxis[elbow_joint]
            data.xfrc_applied[forearm, 3:] = block_nm * axis  # toward extension (+ about the axis)
            data.xfrc_applied[upper_arm, 3:] = -block_nm * axis
            mujoco.mj_step(model, data)
        on_before = protection.servo_on[elbow]
        tripped = protection.update(data, CONTROL_PERIOD_S)
        if np.all(np.abs(data.actuator_force[jaws]) >= 0.99 * model.actuator_forcerange[jaws, 1]):
            jaw_saturated_s += CONTROL_PERIOD_S
        if elbow in tripped:
            assert on_before
            tripped_at = data.time
        if data.time < 0.5 - 1e-9:
            assert protection.servo_on[elbow], f"tripped early, at {data.time:.3f} s"
            # Meanwhile the servo fights the block with its full torque.
            assert abs(data.actuator_force[elbow]) >= 0.99 * limit
    assert tripped_at is not None, "the blocked elbow servo never switched off"
    assert 0.5 <= tripped_at <= 0.5 + 2 * CONTROL_PERIOD_S + 1e-9
    assert not protection.servo_on[elbow]
    assert np.flatnonzero(~protection.servo_on).tolist() == [elbow]  # only the elbow
    # Off: no gain, no actuator torque on the joint; the block stretches it to its stop.
    assert model.actuator_gainprm[elbow, 0] == 0 and np.all(model.actuator_biasprm[elbow, :3] == 0)
    assert data.actuator_force[elbow] == 0.0
    assert data.qfrc_actuator[elbow_dof] == 0.0
    assert data.qpos[model.jnt_qposadr[elbow_joint]] == pytest.approx(
        model.jnt_range[elbow_joint, 1], abs=0.02)
    # The grippers pressed shut at full torque for longer than 0.5 s, and stayed on.
    assert jaw_saturated_s > 0.6
    assert protection.servo_on[jaws].all()

    protection.reset()
    assert protection.servo_on.all()
    data.xfrc_applied[:] = 0.0
    mujoco.mj_forward(model, data)
    assert abs(data.actuator_force[elbow]) >= 0.99 * limit  # pulling toward its target again
    probe = scene()
    np.testing.assert_array_equal(model.actuator_gainprm, probe.actuator_gainprm)
    np.testing.assert_array_equal(model.actuator_biasprm, probe.actuator_biasprm)


# --- 7. pinocchio -----------------------------------------------------------------------------


def test_pinocchio_model_without_wrist_compliance():
    full = pinocchio_model()
    rigid = pinocchio_model(wrist_compliance=False)
    assert full.nv - rigid.nv == 4
    assert full.nq - rigid.nq == 4
    for name in WRIST_COMPLIANCE_JOINTS:
        assert full.existJointName(name) and not rigid.existJointName(name)
    mass_full = sum(inertia.mass for inertia in full.inertias)
    mass_rigid = sum(inertia.mass for inertia in rigid.inertias)
    assert mass_rigid == pytest.approx(mass_full, rel=1e-9)
    assert mass_full == pytest.approx(robot_model().body_subtreemass[1], rel=1e-9)
    # The same dofs as the MuJoCo scene made without wrist compliance.
    rigid_scene = build_scene(ladder_preset("iso14122"), wrist_compliance=False)
    assert rigid_scene.nv == rigid.nv
    assert full.nv == robot_model().nv


@pytest.mark.parametrize("preset_name", sorted(GRIPPER_PRESETS))
def test_the_shut_clamps_gaps_are_the_ones_the_expert_plans_with(preset_name):
    """The bar resting on the shut lip sits ``shut_lip_gap_m - radius`` from the clamp frame
    (where the planner puts a held clamp), and moves ``bar_free_travel_m`` from there to the
    palm (the gripper force control's reach), in the MuJoCo model, within 1 mm."""
    preset = GRIPPER_PRESETS[preset_name]
    hand = HandOnBar(preset)
    model, data = hand.model, hand.data
    z_hand = data.xmat[hand.hand].reshape(3, 3)[:, 2]
    bar = data.geom_xpos[hand.bar]
    offset = float((data.site_xpos[hand.site] - bar) @ z_hand)
    assert offset == pytest.approx(G.shut_lip_gap_m(preset.jaw_stop_rad) - BAR_RADIUS, abs=1e-3)
    travel = G.bar_free_travel_m(preset.jaw_stop_rad, 2 * BAR_RADIUS)
    palm = model.geom("r_palm").id

    def palm_distance(shift_m: float) -> float:
        data.qpos[:3] -= shift_m * z_hand  # the clamp moves onto the bar, the bar to the palm
        mujoco.mj_kinematics(model, data)
        distance = mujoco.mj_geomDistance(model, data, hand.bar, palm, 0.1, None)
        data.qpos[:3] += shift_m * z_hand
        return distance

    assert palm_distance(0.0) == pytest.approx(travel, abs=1e-3)
    assert palm_distance(travel - 1e-3) > 0.0
    assert palm_distance(travel + 1e-3) < 0.0
