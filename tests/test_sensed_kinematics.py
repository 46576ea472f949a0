"""The sensed kinematics (expert.sensed_kinematics): where the real robot's frames are, from its
encoders, force sensors and IMU. HRP-2 reaching forward with both arms sags on its servos and
bushes; the sensed clamps are where MuJoCo has them, the controller's model's are not."""

import gymnasium as gym
import numpy as np
import pytest
from forward_reach import add_reaching_hands, move_hands

import ladder_env  # noqa: F401
from expert.collision_geometry import CollisionGeometry
from expert.controller import Controller
from expert.sensed_kinematics import SensedKinematics
from expert.standing import stand
from models.errors import ControllerError
from models.hrp2 import ANKLE_COMPLIANCE_JOINTS, WRIST_COMPLIANCE_JOINTS
from models.ladder_spec import ladder_preset

REACH_TICKS, HOLD_TICKS = 400, 200
FRAMES = ("r_gripper", "l_gripper", "r_sole", "l_sole")


def reach_forward(kinematics: SensedKinematics) -> dict:
    env = gym.make("LadderClimb-v0", max_episode_steps=10_000)
    obs, _ = env.reset(seed=0)
    sim = env.unwrapped
    controller = Controller()
    stand(controller, obs)
    robot = controller.robot
    hands = add_reaching_hands(controller)
    model_errors = {f: 0.0 for f in FRAMES}
    sensed_errors = {f: 0.0 for f in FRAMES}
    bush_errors, bush_angles = [], []
    bushes = ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS
    bush_q = [kinematics.model.idx_qs[kinematics.model.getJointId(n)] for n in bushes]
    for tick in range(REACH_TICKS + HOLD_TICKS):
        move_hands(hands, (tick + 1) / REACH_TICKS)
        obs, _, terminated, _, info = env.step(controller.step(obs))
        assert not terminated, info["failure"]
        if tick < REACH_TICKS:
            continue
        sensed = controller.parse(obs)
        anchors = {s: robot.data.oMf[robot.frame_id(s)].translation for s in ("r_sole", "l_sole")}
        q = kinematics.update(sensed, anchors)
        for frame in FRAMES:
            real = sim.data.site(frame).xpos
            model = robot.data.oMf[robot.frame_id(frame)].translation
            model_errors[frame] = max(model_errors[frame], np.linalg.norm(model - real))
            sensed_errors[frame] = max(sensed_errors[frame],
                                       np.linalg.norm(kinematics.frame_position(frame) - real))
        real_bushes = np.array([sim.data.joint(n).qpos[0] for n in bushes])
        bush_errors.append(np.abs(q[bush_q] - real_bushes))
        bush_angles.append(np.abs(real_bushes))
    env.close()
    return {"model": model_errors, "sensed": sensed_errors,
            "bush_error": dict(zip(bushes, np.max(bush_errors, axis=0))),
            "bush_angle": dict(zip(bushes, np.max(bush_angles, axis=0)))}


@pytest.fixture(scope="module")
def reach():
    return reach_forward(SensedKinematics())


def test_the_sensed_clamps_are_where_the_simulator_has_them(reach):
    for hand in ("r_gripper", "l_gripper"):
        assert reach["model"][hand] > 0.015, reach  # the servos' sag: the model is cm off
        assert reach["sensed"][hand] < 0.004, reach
        assert reach["sensed"][hand] < 0.25 * reach["model"][hand], reach


def test_the_sensed_soles_stay_on_their_anchors(reach):
    for sole in ("r_sole", "l_sole"):
        assert reach["sensed"][sole] < 0.003, reach


def test_the_bush_deflections_are_the_force_sensors_moments_over_the_stiffness(reach):
    errors, angles = reach["bush_error"], reach["bush_angle"]
    for hinge in ANKLE_COMPLIANCE_JOINTS:  # [rad], the nominal stiffness of this robot
        assert errors[hinge] < max(0.1 * angles[hinge], 2e-4), reach
    assert angles["R_ANKLE_COMPLIANCE_PITCH"] > 5e-3, reach  # leaning back ~6.5 mrad
    # The free hands' bushes also carry the hands' inertia, which statics leaves out
    # (measured: 3.7 mrad off at 7 mrad while the arms settle).
    for hinge in WRIST_COMPLIANCE_JOINTS:
        assert errors[hinge] < 5e-3, reach


def test_a_yaw_fitted_to_the_anchors_also_finds_the_clamps():
    reach = reach_forward(SensedKinematics(yaw_from_anchors=True))
    for hand in ("r_gripper", "l_gripper"):
        assert reach["sensed"][hand] < 0.006, reach


def test_the_sensed_kinematics_needs_an_anchor():
    kinematics = SensedKinematics()
    with pytest.raises(ControllerError, match="anchor"):
        kinematics.update({}, {})
    with pytest.raises(ControllerError, match="no frame named 'r_hoof'"):
        kinematics.frame_position("r_hoof")


def test_a_sensed_shift_moves_a_geoms_distances_to_the_real_place():
    controller = Controller()
    robot = controller.robot
    q = robot.half_sitting()
    robot.update_kinematics(q)
    geometry = CollisionGeometry(ladder_preset("iso14122"), robot.model)
    before = geometry.distance(robot.data, "r_palm", "rung_3")
    joint = geometry.parent_joint("r_palm")
    shift = 0.02 * before.normal  # 2 cm along the normal, away from the rung
    geometry.set_sensed_shift(joint, shift)
    after = geometry.distance(robot.data, "r_palm", "rung_3")
    assert after.distance == pytest.approx(before.distance + 0.02, abs=1e-4)
    np.testing.assert_allclose(after.point, before.point + shift, atol=1e-4)
    np.testing.assert_allclose(geometry.shift_of(joint), shift)
    geometry.set_sensed_shift(joint, None)
    assert geometry.shift_of(joint) is None
    assert geometry.distance(robot.data, "r_palm", "rung_3").distance == pytest.approx(
        before.distance, abs=1e-9)
