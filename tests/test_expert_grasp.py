"""From LadderMount-v0's start, standing: reach and shut one clamp on a rung, then the other
(issue 3, test 3); the grasps are measured in the simulator: the shut clamp touches the rung."""

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.controller import Controller
from expert.standing import stand
from expert.tasks import FrameOrientationTask, FramePositionTask
from models.stance_geometry import HAND_ON_RUNG_ROTATION

RUNG = 4  # 1.05 m up on the default ladder: at the reach of a standing HRP-2
HAND_Y_M = 0.16
INTEGRAL_GAIN = 3.0  # compliance compensation of the CoM and waist tasks [1/s]
PRE_GRASP_BACK_M, PRE_GRASP_LOW_M = 0.14, 0.02


def ramp(task, start, end, ticks):
    return lambda tick: task.set_target(start + (end - start) * min(1.0, (tick + 1) / ticks))


@pytest.fixture(scope="module")
def grasps():
    env = gym.make("LadderMount-v0", max_episode_steps=10_000)
    obs, info = env.reset(seed=0)
    ladder = info["ladder"]
    controller = Controller()
    tasks = stand(controller, obs)
    robot = controller.robot
    tasks.com.weight, tasks.waist.weight = 1000.0, 100.0
    controller.compensation.max_offset = 0.1
    controller.compensation.compensate("com", INTEGRAL_GAIN)
    controller.compensation.compensate("waist", INTEGRAL_GAIN)
    centre = ladder.rung_center(RUNG)
    record = {"failure": "none", "after": {}}

    def run(ticks, update=lambda tick: None):
        nonlocal obs, info
        for tick in range(ticks):
            update(tick)
            obs, _, terminated, _, info = env.step(controller.step(obs))
            if terminated:
                record["failure"] = info["failure"]
                return False
        return True

    hands = {}
    for side, hand, y in (("r", "right", -HAND_Y_M), ("l", "left", HAND_Y_M)):
        site = f"{side}_gripper"
        controller.set_gripper(hand, shut=False)
        start = robot.data.oMf[robot.frame_id(site)].translation.copy()
        position = FramePositionTask(robot, site, start, weight=50.0, stiffness=30.0)
        controller.add_task(f"{hand}_hand", position)
        controller.add_task(f"{hand}_hand_attitude", FrameOrientationTask(
            robot, site, HAND_ON_RUNG_ROTATION, weight=20.0, stiffness=30.0, axes=(0, 2)))
        pre = np.array([centre[0] - PRE_GRASP_BACK_M, y, centre[2] - PRE_GRASP_LOW_M])
        hands[hand] = (position, start, pre, np.array([centre[0], y, centre[2]]))

    def both_to_pre_grasp(tick):
        for position, start, pre, _ in hands.values():
            ramp(position, start, pre, 300)(tick)

    if not run(500, both_to_pre_grasp):
        return record
    for hand, (position, _, pre, inside) in hands.items():
        if not run(500, ramp(position, pre, inside, 300)):
            return record
        controller.set_gripper(hand, shut=True)
        if not run(200):
            return record
        record["after"][hand] = {"grasping": dict(info["grasping"]),
                                 "contacts": {k: v for k, v in info["contacts"].items()}}
    env.close()
    return record


def test_standing_throughout(grasps):
    assert grasps["failure"] == "none"
    for hand in ("right", "left"):
        feet = grasps["after"][hand]["contacts"]
        assert feet["right_foot"] == ("floor",) and feet["left_foot"] == ("floor",)


def test_the_first_clamp_shuts_on_the_rung(grasps):
    after = grasps["after"]["right"]
    assert after["grasping"]["right_hand"] == f"rung_{RUNG}"
    assert after["grasping"]["left_hand"] == ""  # the left clamp is still open
    assert f"rung_{RUNG}" in after["contacts"]["right_hand"]


def test_then_the_second(grasps):
    after = grasps["after"]["left"]
    assert after["grasping"] == {"right_hand": f"rung_{RUNG}", "left_hand": f"rung_{RUNG}"}
    assert f"rung_{RUNG}" in after["contacts"]["left_hand"]
