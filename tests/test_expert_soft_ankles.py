"""The expert on soft ankle bushes (the low end of the reference's range, 400 N m/rad): the
turn on the bushes the sensed kinematics sees (a free limb's target goes through it), the
bushes' stiffness the expert estimates standing (expert.ankle_stiffness_estimation), and the
rocking damping that keeps
the standing robot up while its arms reach (without it the integral compensation alone lets the
rocking grow until the robot falls back)."""

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest

import ladder_env  # noqa: F401
from expert import climbing_states, compliance
from expert.policy import ExpertPolicy
from expert.robot_model import RobotModel
from expert.sensed_kinematics import SensedKinematics
from models.hrp2 import ANKLE_COMPLIANCE_JOINTS
from models.ladder_spec import ladder_preset

SOFT_ANKLE_NM_PER_RAD = 420.0
SOFT_ANKLE_NMS_PER_RAD = 14.5  # the nominal damping ratio, as randomize keeps it
WIDE_NORM_LADDER = ladder_preset("iso14122").replace(clear_width=0.60)
REACH_STEPS = 1400  # 7 s: the first clamp's transfer and approach
ESTIMATE_CHECK_STEPS = 400  # the sensed bushes checked over the reach's last 2 s


def test_the_sensed_kinematics_turns_the_robot_about_its_soles_by_the_imu():
    # What a soft ankle does to a free hand's target: the robot tilted on its bushes by what
    # the IMU measures (0.03 rad) puts a hand 0.57 m up 19 mm off; the sensed hand turns too.
    robot = RobotModel.load()
    q = robot.half_sitting()
    robot.update_kinematics(q)
    imu = robot.data.oMf[robot.frame_id("imu")].rotation
    tilt = np.array([0.01, 0.03, 0.0])
    quaternion = pin.Quaternion(pin.exp3(tilt) @ imu)
    sensed = {"joint_position": np.zeros(30),
              "imu_orientation": np.array([quaternion.w, quaternion.x, quaternion.y,
                                           quaternion.z])}
    sensed["joint_position"][robot.servo_of_body_joint] = q[robot.body_joint_q]
    for field_name in ("wrench_right_ankle", "wrench_left_ankle", "wrench_right_wrist",
                       "wrench_left_wrist"):
        sensed[field_name] = np.zeros(6)
    soles = {s: robot.data.oMf[robot.frame_id(s)].translation.copy() for s in ("r_sole", "l_sole")}
    kinematics = SensedKinematics()
    kinematics.update(sensed, soles)
    pivot = np.mean(list(soles.values()), axis=0)
    hand = robot.data.oMf[robot.frame_id("r_gripper")].translation
    turned = pivot + pin.exp3(tilt) @ (hand - pivot)
    np.testing.assert_allclose(kinematics.frame_position("r_gripper"), turned, atol=1e-6)
    assert np.linalg.norm(turned - hand) > 0.015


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
        tilts, bush_errors, failure = [], [], "none"
        for step in range(REACH_STEPS):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            tilts.append(np.max(np.abs(sim.data.qpos[bushes])))  # the bushes' deflection
            if step >= REACH_STEPS - ESTIMATE_CHECK_STEPS:
                controller = policy.execution.controller
                _, sensed_bushes = controller.sensed_kinematics.bush_deflections_rad(
                    controller.parse(obs))
                bush_errors.append(np.abs(sensed_bushes[:4] - sim.data.qpos[bushes]))
            if terminated or truncated:
                failure = info["failure"]
                break
    finally:
        climbing_states.COM_ROCKING_DAMPING_S = saved
        env.close()
    estimator = policy.execution.controller.ankle_stiffness
    return {"failure": failure, "peak_bush_rad": float(np.max(tilts)),
            "expert_failure": policy.failure, "state": policy.state_name,
            "stiffness_nm_per_rad": {s: estimator.stiffness_nm_per_rad(s)
                                     for s in ("r_sole", "l_sole")},
            "bush_error_rad": float(np.max(bush_errors)) if bush_errors else np.inf}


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


def test_the_expert_finds_the_soft_bushes_stiffness_standing_and_reads_them_with_it(reaches):
    damped = reaches[climbing_states.COM_ROCKING_DAMPING_S]
    print(f"estimated ankle stiffness on {SOFT_ANKLE_NM_PER_RAD:.0f} N m/rad: "
          f"{damped['stiffness_nm_per_rad']}, sensed bush error {damped['bush_error_rad']:.4f} "
          f"rad of {damped['peak_bush_rad']:.3f}")
    for sole, stiffness in damped["stiffness_nm_per_rad"].items():
        # 12 times softer than the nominal 5000 N m/rad it starts from.
        assert stiffness == pytest.approx(SOFT_ANKLE_NM_PER_RAD, rel=0.15), (sole, damped)
    # Read with the nominal stiffness the bushes would be sensed at 1/12 of their turn.
    assert damped["bush_error_rad"] < 0.25 * damped["peak_bush_rad"], damped


def test_the_rocking_damping_bound_grows_on_softer_bushes():
    assert compliance.rocking_max_offset_m(5000.0) == compliance.ROCKING_MAX_OFFSET_M
    assert compliance.rocking_max_offset_m(
        compliance.ROCKING_SOFT_STIFFNESS_NM_PER_RAD) == compliance.ROCKING_MAX_OFFSET_M
    assert compliance.rocking_max_offset_m(412.0) == pytest.approx(0.0182, abs=1e-4)
    assert compliance.rocking_max_offset_m(100.0) == compliance.ROCKING_SOFT_MAX_OFFSET_M


# LadderMount-v0 (firm, randomize=True) at seed 1016 draws 412 N m/rad bushes (tasks-v0's climb
# seed 1016 starts with the same mount).
SOFTEST_MOUNT_SEED = 1016


def mount_reach(fixed_bound: bool) -> dict:
    """The randomized mount's first 7 s at SOFTEST_MOUNT_SEED, the rocking damping's bound
    fixed at ROCKING_MAX_OFFSET_M or (False) grown with the estimated compliance."""
    saved = compliance.ROCKING_SOFT_MAX_OFFSET_M
    if fixed_bound:
        compliance.ROCKING_SOFT_MAX_OFFSET_M = compliance.ROCKING_MAX_OFFSET_M
    env = gym.make("LadderMount-v0", gripper="firm", randomize=True)
    sim = env.unwrapped
    try:
        obs, info = env.reset(seed=SOFTEST_MOUNT_SEED)
        stiffness = sim.model.jnt_stiffness[sim.model.joint(ANKLE_COMPLIANCE_JOINTS[0]).id]
        policy = ExpertPolicy(env)
        policy.reset(obs, info)
        failure = "none"
        for _ in range(REACH_STEPS):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            if terminated or truncated:
                failure = info["failure"]
                break
        return {"failure": failure, "time_s": float(sim.data.time), "stiffness": stiffness,
                "state": policy.state_name, "expert_failure": policy.failure}
    finally:
        compliance.ROCKING_SOFT_MAX_OFFSET_M = saved
        env.close()


def test_the_softest_bushes_rocking_is_held_by_a_bound_grown_with_their_compliance():
    """Measured: under the fixed 5 mm bound the robot rocks with a growing 2.5 s period and
    falls at 4.6 s, in its first hand's transfer; with the bound grown to 18 mm it stands and
    shuts its first clamp by 7 s."""
    grown, fixed = mount_reach(fixed_bound=False), mount_reach(fixed_bound=True)
    assert grown["stiffness"] < 450.0, grown  # the seed's draw, near the range's low end
    assert fixed["failure"] == "fall", fixed
    assert grown["failure"] == "none" and grown["expert_failure"] == "", grown
    assert grown["state"] not in ("transfer_right_hand",), grown
