"""The controller on the ladder, in MuJoCo (LadderDescend-v0's start: feet on two rungs, both
clamps shut on a rung): holding four contacts, and the gripper force control restoring a clamp's
contact force after a push loosens the grasp (issue 3, test 5)."""

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.contacts import clamp_on_bar, sole_on_rung
from expert.controller import Controller
from expert.gripper_force_control import GripperForceControl
from expert.tasks import FrameOrientationTask, PostureTask
from expert.whole_body_qp import QPStatus
from ladder_env.initial_posture import descend_stance_candidates
from models.stance_geometry import RUNG_AHEAD_OF_ANKLE_M

PUSH_N = 300.0  # towards the ladder, on the waist: the bar then floats in the loose clamp
SETTLE_TICKS, PUSHED_TICKS = 100, 500


def on_ladder(force_control: bool) -> dict:
    env = gym.make("LadderDescend-v0", gripper="hrp2_2014", max_episode_steps=10_000)
    obs, info = env.reset(seed=0)
    sim, ladder = env.unwrapped, info["ladder"]
    controller = Controller()
    controller.reset_on_ladder(obs, ladder, descend_stance_candidates(ladder)[0])
    robot = controller.robot
    for side, name in (("r", "right_foot"), ("l", "left_foot")):
        controller.add_contact(sole_on_rung(name, side, ladder.friction, RUNG_AHEAD_OF_ANKLE_M,
                                            ladder.clear_width / 2))
    for side, name in (("r", "right_hand"), ("l", "left_hand")):
        controller.add_contact(clamp_on_bar(name, side, ladder.friction))
    controller.set_gripper("right", shut=True)
    controller.set_gripper("left", shut=True)
    controller.add_task("posture", PostureTask(robot, controller.q.copy(), weight=1.0))
    waist = robot.data.oMf[robot.frame_id("waist")].rotation.copy()
    controller.add_task("waist", FrameOrientationTask(robot, "waist", waist, weight=10.0))
    if force_control:
        controller.force_controls = [GripperForceControl(controller, "right_hand", "right"),
                                     GripperForceControl(controller, "left_hand", "left")]
    s = sim.observation_structure
    record = {"right_force": [], "status": [], "failure": "none"}
    for tick in range(SETTLE_TICKS + PUSHED_TICKS):
        if tick == SETTLE_TICKS:
            sim.data.xfrc_applied[sim.model.body("waist").id, :3] = [PUSH_N, 0.0, 0.0]
        obs, _, terminated, _, info = env.step(controller.step(obs))
        record["right_force"].append(np.linalg.norm(obs[s["wrench_right_wrist"]][:3]))
        record["status"].append(controller.diagnostics.status)
        if terminated:
            record["failure"] = info["failure"]
            break
    record["grasping"] = info["grasping"]
    record["right_hand_contacts"] = info["contacts"]["right_hand"]
    record["activations"] = sum(f.activations for f in controller.force_controls)
    env.close()
    return record


@pytest.fixture(scope="module")
def runs():
    return {"off": on_ladder(False), "on": on_ladder(True)}


def test_four_contacts_hold_on_the_ladder(runs):
    for run in runs.values():
        assert run["failure"] == "none"
        assert all(status is QPStatus.SOLVED for status in run["status"])
        assert run["grasping"]["right_hand"].startswith("rung_")
        assert run["grasping"]["left_hand"].startswith("rung_")
        # Before the push the right clamp carries the robot hanging back (> 50 N).
        assert np.mean(run["right_force"][SETTLE_TICKS - 50:SETTLE_TICKS]) > 50.0


def test_a_push_loosens_the_grasp_without_force_control(runs):
    off = runs["off"]
    assert np.mean(off["right_force"][-100:]) < 20.0  # the hand's weight alone: no contact
    assert off["right_hand_contacts"] == ()


def test_force_control_restores_the_contact_force(runs):
    on = runs["on"]
    assert on["activations"] >= 1
    assert np.mean(on["right_force"][-100:]) > 40.0
    assert on["right_hand_contacts"] != ()
