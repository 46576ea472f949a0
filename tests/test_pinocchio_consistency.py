"""MuJoCo and pinocchio load the same MJCF: their dynamics must agree at random configurations."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from models.hrp2 import GRIPPER_SITES, SOLE_SITES, mjcf_path, pinocchio_model
from models.hrp2.pinocchio_loader import mujoco_to_pinocchio_configuration

RELATIVE_TOLERANCE = 1e-6


@pytest.fixture(scope="module")
def models():
    return mujoco.MjModel.from_xml_path(str(mjcf_path())), pinocchio_model()


def random_qpos(mj_model, rng):
    qpos = mj_model.qpos0.copy()
    qpos[:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    for j in range(1, mj_model.njnt):  # joint 0 is the free joint
        low, high = mj_model.jnt_range[j]
        qpos[mj_model.jnt_qposadr[j]] = rng.uniform(low, high)
    return qpos


def free_flyer_velocity_map(qpos):
    """T such that v_pinocchio = T v_mujoco (MuJoCo's free-joint linear velocity is in world)."""
    nv = qpos.shape[0] - 1
    rotation = np.zeros(9)
    mujoco.mju_quat2Mat(rotation, qpos[3:7])
    transform = np.eye(nv)
    transform[:3, :3] = rotation.reshape(3, 3).T
    return transform


def relative_error(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_mass_matrix_com_gravity_and_frames_agree(models, seed):
    mj_model, pin_model = models
    pin_data = pin_model.createData()
    mj_data = mujoco.MjData(mj_model)
    rng = np.random.default_rng(seed)
    qpos = random_qpos(mj_model, rng)
    mj_data.qpos[:] = qpos
    mujoco.mj_forward(mj_model, mj_data)
    q = mujoco_to_pinocchio_configuration(qpos)
    transform = free_flyer_velocity_map(qpos)

    mj_mass = np.zeros((mj_model.nv, mj_model.nv))
    mujoco.mj_fullM(mj_model, mj_data, mj_mass)
    pin_mass = pin.crba(pin_model, pin_data, q)
    pin_mass = np.triu(pin_mass) + np.triu(pin_mass, 1).T
    assert relative_error(mj_mass, transform.T @ pin_mass @ transform) < RELATIVE_TOLERANCE

    pin_com = pin.centerOfMass(pin_model, pin_data, q)
    assert relative_error(mj_data.subtree_com[1], pin_com) < RELATIVE_TOLERANCE

    pin_gravity = pin.computeGeneralizedGravity(pin_model, pin_data, q)
    mj_gravity = mj_data.qfrc_bias.copy()  # at zero velocity the bias force is gravity alone
    assert relative_error(mj_gravity, transform.T @ pin_gravity) < RELATIVE_TOLERANCE

    pin.framesForwardKinematics(pin_model, pin_data, q)
    for site in SOLE_SITES + GRIPPER_SITES:
        placement = pin_data.oMf[pin_model.getFrameId(site)]
        assert relative_error(mj_data.site(site).xpos, placement.translation) < RELATIVE_TOLERANCE
        mj_rotation = mj_data.site(site).xmat.reshape(3, 3)
        assert np.abs(mj_rotation - placement.rotation).max() < RELATIVE_TOLERANCE


def test_total_mass_agrees(models):
    mj_model, pin_model = models
    pin_mass = sum(inertia.mass for inertia in pin_model.inertias)
    assert pin_mass == pytest.approx(mj_model.body_subtreemass[0], rel=1e-9)


def test_limits_agree(models):
    mj_model, pin_model = models
    for j in range(1, mj_model.njnt):
        name = mj_model.joint(j).name
        idx_q = pin_model.idx_qs[pin_model.getJointId(name)]
        assert pin_model.lowerPositionLimit[idx_q] == pytest.approx(mj_model.jnt_range[j, 0])
        assert pin_model.upperPositionLimit[idx_q] == pytest.approx(mj_model.jnt_range[j, 1])
    for a in range(mj_model.nu):
        joint = mj_model.actuator(a).trnid[0]
        idx_v = pin_model.idx_vs[pin_model.getJointId(mj_model.joint(joint).name)]
        assert pin_model.effortLimit[idx_v] == pytest.approx(mj_model.actuator_forcerange[a, 1])
        assert np.isfinite(pin_model.velocityLimit[idx_v])


def test_a_free_limbs_force_sensor_reads_the_weight_the_controller_subtracts():
    """At the mount's start the hands touch nothing: each wrist sensor reads the weight of the
    part beyond it, which the controller's rigid model (its bush merged into the wrist link)
    must know apart from the link before the sensor (0.46 kg, 4.5 N, were counted once)."""
    import gymnasium as gym

    import ladder_env  # noqa: F401
    from expert.controller import Controller

    env = gym.make("LadderMount-v0")
    observation, _ = env.reset(seed=0)
    controller = Controller()
    controller.reset_standing(observation)
    for _ in range(100):  # 0.5 s: the soles land (the robot starts on them, at zero force)
        observation, *_ = env.step(controller.step(observation))
    robot = controller.robot
    robot.update_kinematics(controller.q)
    sensed = controller.parse(observation)
    for side, field in (("r", "wrench_right_wrist"), ("l", "wrench_left_wrist")):
        site = f"{side}_wrist_ft"
        rotation = robot.data.oMf[robot.frame_id(site)].rotation
        weight = robot.sensor_masses_kg[site] * robot.model.gravity.linear
        residual = rotation @ sensed[field][:3] - weight
        assert np.linalg.norm(residual) < 0.5, (site, residual)
    model = env.unwrapped.model
    for site, mass in robot.sensor_masses_kg.items():  # the ankles' too, as MuJoCo has them
        body = model.site_bodyid[model.site(site).id]
        assert mass == pytest.approx(model.body_subtreemass[body], abs=1e-9), site
    assert len(robot.sensor_masses_kg) == 4
    env.close()
