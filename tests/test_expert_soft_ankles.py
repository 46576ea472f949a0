"""The expert on soft ankle bushes (the low end of the reference's range, 400 N m/rad): the
compliance estimate's turn, undone for a free limb's target, and the rocking damping that keeps
the standing robot up while its arms reach (without it the integral compensation alone lets the
rocking grow until the robot falls back)."""

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest

import ladder_env  # noqa: F401
from expert import climbing_states
from expert.compliance import ComplianceCompensation
from expert.policy import ExpertPolicy
from expert.robot_model import RobotModel
from models.hrp2 import ANKLE_COMPLIANCE_JOINTS
from models.ladder_spec import ladder_preset

SOFT_ANKLE_NM_PER_RAD = 420.0
SOFT_ANKLE_NMS_PER_RAD = 14.5  # the nominal damping ratio, as randomize keeps it
WIDE_NORM_LADDER = ladder_preset("iso14122").replace(clear_width=0.60)
REACH_STEPS = 1400  # 7 s: the first clamp's transfer and approach


def test_model_point_undoes_the_estimated_turn_of_the_robot():
    robot = RobotModel.load()
    compensation = ComplianceCompensation(robot)
    compensation.compensate("com", 1.0)
    robot.update(robot.half_sitting(), np.zeros(robot.nv))
    imu = robot.data.oMf[robot.frame_id("imu")].rotation
    leaning = pin.exp3(np.array([0.01, 0.03, 0.0])) @ imu  # what the IMU measures
    quaternion = pin.Quaternion(leaning)
    wxyz = np.array([quaternion.w, quaternion.x, quaternion.y, quaternion.z])
    for _ in range(400):  # 2 s: the filter (0.2 s) has converged
        compensation.update({}, wxyz, ["r_sole", "l_sole"], 0.005)
    estimator = compensation.estimator
    np.testing.assert_allclose(estimator.tilt_rad, [0.01, 0.03, 0.0], atol=1e-9)
    hand_target = np.array([0.30, -0.20, 1.05])
    model_point = compensation.model_point(hand_target)
    turned = estimator.pivot_m + pin.exp3(estimator.tilt_rad) @ (model_point - estimator.pivot_m)
    np.testing.assert_allclose(turned, hand_target, atol=1e-6)  # the real hand on its target
    assert np.linalg.norm(model_point - hand_target) > 0.03  # 3 cm at a 1 m lever
    compensation.enabled = False
    np.testing.assert_array_equal(compensation.model_point(hand_target), hand_target)


def reach_on_soft_ankles(damping_s: float) -> dict:
    env = gym.make("LadderMount-v0", ladder=WIDE_NORM_LADDER,
                   ankle_stiffness=SOFT_ANKLE_NM_PER_RAD, ankle_damping=SOFT_ANKLE_NMS_PER_RAD)
    sim = env.unwrapped
    bushes = [sim.model.jnt_qposadr[sim.model.joint(name).id] for name in ANKLE_COMPLIANCE_JOINTS]
    saved = climbing_states.COM_ROCKING_DAMPING_S
    climbing_states.COM_ROCKING_DAMPING_S = damping_s
    try:
        policy = ExpertPolicy(env)
        obs, info = env.reset(seed=0)
        policy.reset(obs, info)
        tilts, failure = [], "none"
        for _ in range(REACH_STEPS):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            tilts.append(np.max(np.abs(sim.data.qpos[bushes])))  # the bushes' deflection
            if terminated or truncated:
                failure = info["failure"]
                break
    finally:
        climbing_states.COM_ROCKING_DAMPING_S = saved
        env.close()
    return {"failure": failure, "peak_bush_rad": float(np.max(tilts)),
            "expert_failure": policy.failure, "state": policy.state_name}


@pytest.fixture(scope="module")
def reaches():
    return {damping: reach_on_soft_ankles(damping)
            for damping in (climbing_states.COM_ROCKING_DAMPING_S, 0.0)}


def test_the_damped_robot_stays_up_and_reaches_its_first_bar(reaches):
    damped = reaches[climbing_states.COM_ROCKING_DAMPING_S]
    assert damped["failure"] == "none", damped
    assert damped["expert_failure"] == "", damped
    assert damped["state"] not in ("transfer_right_hand",), damped  # the transfer is done


def test_the_damping_rocks_the_robot_less_than_the_integral_term_alone(reaches):
    damped, undamped = reaches[climbing_states.COM_ROCKING_DAMPING_S], reaches[0.0]
    print(f"peak ankle bush deflection on {SOFT_ANKLE_NM_PER_RAD:.0f} N m/rad: damped "
          f"{damped['peak_bush_rad']:.3f} rad, undamped {undamped['peak_bush_rad']:.3f} rad "
          f"({undamped['failure']})")
    assert damped["peak_bush_rad"] < 0.1
    assert undamped["failure"] != "none" or (
        undamped["peak_bush_rad"] > 1.5 * damped["peak_bush_rad"]), undamped
