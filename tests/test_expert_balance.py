"""The controller in MuJoCo, through LadderClimb-v0: shifting the CoM over one foot, lifting
the other 5 cm and putting it back (issue 3, test 2)."""

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.contacts import sole_on_plane
from expert.controller import Controller
from expert.standing import FLOOR_FRICTION, stand
from expert.tasks import FrameOrientationTask, FramePositionTask
from expert.whole_body_qp import QPStatus

LIFT_M = 0.05
TOUCH_FORCE_N = 30.0


def ramp(start, end, n):
    for i in range(1, n + 1):
        yield start + (end - start) * i / n


@pytest.fixture(scope="module")
def shift_and_lift():
    env = gym.make("LadderClimb-v0", max_episode_steps=10_000)
    obs, _ = env.reset(seed=0)
    sim = env.unwrapped
    controller = Controller()
    tasks = stand(controller, obs)
    robot = controller.robot
    com0 = robot.data.com[0].copy()
    right_sole = robot.data.oMf[robot.frame_id("r_sole")].translation.copy()
    left_sole = robot.data.oMf[robot.frame_id("l_sole")].translation.copy()
    record = {"left_sole_z": [], "left_force_z": [], "failures": [], "status": []}
    s = sim.observation_structure

    def run(targets, task, until=lambda: False):
        nonlocal obs
        for target in targets:
            task.set_target(target)
            obs, _, terminated, _, info = env.step(controller.step(obs))
            record["left_sole_z"].append(sim.data.site("l_sole").xpos[2])
            record["left_force_z"].append(obs[s["wrench_left_ankle"]][2])
            record["status"].append(controller.diagnostics.status)
            if terminated:
                record["failures"].append(info["failure"])
                return
            if until():
                return

    over_right = np.array([right_sole[0] + 0.02, right_sole[1] + 0.015, com0[2]])
    run(ramp(com0, over_right, 300), tasks.com)
    run([over_right] * 200, tasks.com)
    record["lift_start"] = len(record["left_sole_z"])
    controller.remove_contact("left_foot")
    foot = FramePositionTask(robot, "l_sole", left_sole, weight=100.0, stiffness=50.0)
    controller.add_task("left_foot", foot)
    controller.add_task("left_foot_attitude",
                        FrameOrientationTask(robot, "l_sole", np.eye(3), weight=50.0))
    lifted = left_sole + [0.0, 0.0, LIFT_M]
    run(ramp(left_sole, lifted, 200), foot)
    run([lifted] * 300, foot)
    # Down until the ankle's force sensor feels the floor (a guarded move: the real sole stands
    # a few mm off the model's, by servo sag and compliance).
    touched = lambda: obs[s["wrench_left_ankle"]][2] > TOUCH_FORCE_N  # noqa: E731
    run(ramp(lifted, left_sole - [0.0, 0.0, 0.02], 400), foot, until=touched)
    record["touched"] = touched()
    # Then press the model's sole down to its place on the model's floor: the real sole is
    # already there, so this levels the robot the sag had tilted, and the contact starts flat.
    run(ramp(foot.target.copy(), left_sole, 100), foot)
    record["lift_end"] = len(record["left_sole_z"])
    controller.remove_task("left_foot")
    controller.remove_task("left_foot_attitude")
    controller.add_contact(sole_on_plane("left_foot", "l", FLOOR_FRICTION))
    run(ramp(over_right, com0, 300), tasks.com)
    run([com0] * 200, tasks.com)
    record["com_error_end"] = np.linalg.norm(sim.data.subtree_com[sim.model.body("waist").id]
                                             - com0)
    record["both_feet"] = (obs[s["wrench_right_ankle"]][2], obs[s["wrench_left_ankle"]][2])
    record["weight"] = sim.model.body_subtreemass[sim.model.body("waist").id] * 9.81
    env.close()
    return record


def test_shift_lift_and_put_back_without_falling(shift_and_lift):
    assert shift_and_lift["failures"] == []
    assert all(status is QPStatus.SOLVED for status in shift_and_lift["status"])


def test_the_left_foot_leaves_the_floor_by_about_the_lift(shift_and_lift):
    heights = np.array(shift_and_lift["left_sole_z"])
    lift = heights.max()
    # The model lifts the sole 5 cm; servo sag and the ankle bush take ~1 cm of it back
    # (what compliance compensation is for).
    assert 0.035 < lift < 0.06
    during = np.array(shift_and_lift["left_force_z"])[
        shift_and_lift["lift_start"] + 100: shift_and_lift["lift_end"] - 150]
    assert np.abs(during).max() < 10.0  # the lifted foot carries nothing [N]


def test_the_foot_is_put_back_and_both_feet_carry_the_robot(shift_and_lift):
    assert shift_and_lift["touched"]
    assert shift_and_lift["left_sole_z"][-1] < 0.005  # the sole site, 0.03 m from its heel edge
    right, left = shift_and_lift["both_feet"]
    weight = shift_and_lift["weight"]
    # Both soles bear weight (their split is set by the posture: two stiff legs on one floor).
    assert right > 0.15 * weight and left > 0.15 * weight
    assert shift_and_lift["com_error_end"] < 0.01
