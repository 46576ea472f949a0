"""The servos' torque guard (expert/servo_torque_guard.py): a target the real joint cannot
follow asks its servo for at most a fraction of its torque limit, so the servo yields instead
of switching off."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.controller import Controller
from expert.servo_torque_guard import ServoTorqueGuard
from expert.standing import stand
from models.errors import ControllerError
from models.hrp2 import SERVO_JOINTS, servo_gains

WRIST_PITCH = "LARM_JOINT5"  # 16 N m, kp 460 N m/rad: a 0.6 rad step asks 276 N m
STEP_RAD = 0.6


def test_targets_are_bounded_where_the_servo_torque_reaches_its_fraction():
    kp, kv, limit = servo_gains()
    servo = SERVO_JOINTS.index(WRIST_PITCH)
    tick_s = 0.005
    guard = ServoTorqueGuard(np.array([servo]), fraction=0.9, tick_s=tick_s)
    q, qdot = np.array([0.2]), np.array([-0.5])  # damping: 5 N m
    q_end = q + qdot * tick_s  # where the joint is when the protection reads its torque
    for target, expect_bounded in ((0.2 + STEP_RAD, True), (0.2 - STEP_RAD, True),
                                   (0.21, False)):
        bounded = guard.bound(np.array([target]), q, qdot)
        torque = kp[servo] * (bounded - q_end) - kv[servo] * qdot
        assert bool(guard.bounded[0]) is expect_bounded
        if expect_bounded:
            assert abs(torque[0]) == pytest.approx(0.9 * limit[servo], rel=1e-9)
            assert np.sign(torque[0]) == np.sign(target - q[0])
        else:
            assert bounded[0] == target  # within the band: sent as it is
    with pytest.raises(ControllerError, match="fraction 1.5 must be in"):
        ServoTorqueGuard(np.array([servo]), fraction=1.5)
    with pytest.raises(ControllerError, match="tick_s -0.005 >= 0 s"):
        ServoTorqueGuard(np.array([servo]), tick_s=-0.005)


def step_the_wrist(guarded: bool) -> dict:
    """Standing, the left wrist pitch's target jumps 0.6 rad; 1 s of the servo's response with
    a servo protection that trips after 20 ms at the limit."""
    env = gym.make("LadderClimb-v0", servo_off_after_s=0.02)
    obs, _ = env.reset(seed=0)
    controller = Controller()
    tasks = stand(controller, obs)
    if not guarded:
        controller.torque_guard = None
    robot = controller.robot
    q_index = robot.model.idx_qs[robot.model.getJointId(WRIST_PITCH)]
    for _ in range(20):  # settled in the controller's hands
        obs, *_ = env.step(controller.step(obs))
    target = controller.q.copy()
    target[q_index] += STEP_RAD
    controller.q = target.copy()
    tasks.posture.set_target(target)
    sim = env.unwrapped
    actuator = sim.model.actuator(WRIST_PITCH).id
    joint = sim.model.jnt_qposadr[sim.model.joint(WRIST_PITCH).id]
    peak, info = 0.0, {}
    for _ in range(200):
        obs, _, terminated, truncated, info = env.step(controller.step(obs))
        peak = max(peak, abs(float(sim.data.actuator_force[actuator])))
        if terminated or truncated:
            break
    error = abs(float(sim.data.qpos[joint]) - target[q_index])
    limit = float(sim.model.actuator_forcerange[actuator, 1])
    env.close()
    return {"info": info, "error_rad": error, "peak_fraction": peak / limit}


def test_a_guarded_servo_follows_a_step_it_cannot_take_at_once_and_stays_on():
    guarded = step_the_wrist(guarded=True)
    assert guarded["info"]["servo_off_joints"] == ()
    assert guarded["info"]["failure"] == "none"
    assert guarded["error_rad"] < 0.02  # it got there within the second
    assert guarded["peak_fraction"] < 0.99  # under the protection's saturation level
    # The same step unguarded holds the servo at its limit until the protection trips it.
    unguarded = step_the_wrist(guarded=False)
    assert WRIST_PITCH in unguarded["info"]["servo_off_joints"]
