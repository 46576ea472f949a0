"""Ankle compliance compensation (issue 3, test 6, on the floor): HRP-2 reaching forward with
both arms leans back on its ankle bushes and sagging servos; the compensated controller keeps the
real waist upright and the real CoM over its target, measurably better than without."""

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from forward_reach import add_reaching_hands, move_hands

import ladder_env  # noqa: F401
from expert.compliance import ComplianceEstimator
from expert.controller import Controller
from expert.standing import stand

REACH_TICKS, HOLD_TICKS = 400, 600
MEASURED_TICKS = 200  # the last ones: the integral terms have converged
INTEGRAL_GAIN = 3.0  # K_i / K_p [1/s]


def reach_forward(compensate: bool) -> dict:
    env = gym.make("LadderClimb-v0", max_episode_steps=10_000)
    obs, _ = env.reset(seed=0)
    sim = env.unwrapped
    controller = Controller()
    tasks = stand(controller, obs)
    robot = controller.robot
    tasks.com.weight, tasks.waist.weight = 1000.0, 100.0
    controller.compensation.max_offset = 0.1
    if compensate:
        controller.compensation.compensate("com", INTEGRAL_GAIN)
        controller.compensation.compensate("waist", INTEGRAL_GAIN)
    com_target = tasks.com.target.copy()
    hands = add_reaching_hands(controller)
    waist = sim.model.body("waist").id
    com_errors, tilts, estimate_errors = [], [], []
    for tick in range(REACH_TICKS + HOLD_TICKS):
        move_hands(hands, (tick + 1) / REACH_TICKS)
        obs, _, terminated, _, info = env.step(controller.step(obs))
        assert not terminated, info["failure"]
        if tick >= REACH_TICKS + HOLD_TICKS - MEASURED_TICKS:
            com_errors.append(np.linalg.norm((sim.data.subtree_com[waist] - com_target)[:2]))
            tilts.append(np.linalg.norm(pin.log3(sim.data.xmat[waist].reshape(3, 3))[:2]))
            estimate = ComplianceEstimator(robot).estimate(
                obs[sim.observation_structure["imu_orientation"]], ["r_sole", "l_sole"])
            real = sim.data.xmat[waist].reshape(3, 3)
            estimated = pin.XYZQUATToSE3(estimate[:7]).rotation
            estimate_errors.append(np.linalg.norm(pin.log3(estimated @ real.T)[:2]))
    env.close()
    return {"com_error": max(com_errors), "waist_tilt": max(tilts),
            "estimate_error": max(estimate_errors)}


@pytest.fixture(scope="module")
def results():
    return {"off": reach_forward(False), "on": reach_forward(True)}


def test_the_estimate_sees_the_real_waist_attitude(results):
    # q_estimate turns the model by the IMU's attitude: the waist's real tilt within 0.5 deg.
    assert results["off"]["estimate_error"] < np.radians(0.5)


def test_compensation_keeps_the_real_waist_upright(results):
    off, on = results["off"]["waist_tilt"], results["on"]["waist_tilt"]
    assert off > 0.05  # [rad]: without it the real robot leans back ~4 deg
    assert on < 0.4 * off


def test_compensation_brings_the_real_com_to_its_target(results):
    off, on = results["off"]["com_error"], results["on"]["com_error"]
    assert off > 0.04  # [m]
    assert on < 0.5 * off
