"""The expert climbing down (LadderDescend-v0, firm): planned at reset from where the robot is
(its stance located from the sensed posture), then its first rung down in MuJoCo: the lower
foot up beside the other, both hands down a rung, a foot down a rung."""

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.plan_checker import check_plan
from expert.planner import HELD_TURN_RAD
from expert.policy import ExpertPolicy
from expert.robot_model import RobotModel
from expert.stances import Stance

# The first four moves (eight contact changes) end at 48.2 s simulated; the rest of the 60 s lets
# a later move fail without failing these tests.
DESCENT_STEPS = 12_000


@pytest.fixture(scope="module")
def descent():
    env = gym.make("LadderDescend-v0", gripper="firm")
    policy = ExpertPolicy(env)
    observation, info = env.reset(seed=0)
    policy.reset(observation, info)
    sensed = {frame: env.unwrapped.data.site_xpos[env.unwrapped.model.site(frame).id].copy()
              for frame in ("r_sole", "l_sole", "r_gripper", "l_gripper")}
    infos = []
    for _ in range(DESCENT_STEPS):
        observation, _, terminated, truncated, info = env.step(policy.act(observation))
        infos.append(info)
        if terminated or truncated or policy.failure:
            break
    yield policy, sensed, infos
    env.close()


def test_the_descent_is_planned_from_where_the_robot_is(descent):
    """The plan starts in the stance the environment started the robot in, its contacts
    where the robot holds them, and ends standing on the floor; the independent checker
    passes it."""
    policy, sensed, _ = descent
    plan = policy.plan
    assert plan.direction == "down"
    assert plan.stances[0].stance == Stance.of(right_foot="rung_4", left_foot="rung_5",
                                               right_hand="rung_9", left_hand="rung_9")
    assert plan.stances[-1].stance == Stance.of(right_foot="floor", left_foot="floor")
    for contact in plan.stances[0].contacts:
        # The planned contact on its rung, the real limb on the same rung within the
        # environment's start noise and the clamps' play.
        assert np.linalg.norm(contact.placement_world[:3, 3] - sensed[contact.frame]) < 0.03
    assert check_plan(plan, RobotModel.load(), held_turn_rad=HELD_TURN_RAD).passed


def test_the_expert_climbs_down_a_rung(descent):
    """The lower foot steps up beside the other, the hands come down to rung 8 one after the
    other and the left foot down to rung 4, every contact made as the simulator sees it."""
    policy, _, infos = descent
    added = [record.name for record in policy.execution.log if record.name.startswith("add_")]
    assert added[:4] == ["add_right_foot", "add_right_hand", "add_left_hand", "add_left_foot"]

    def one_rung_down(info):
        contacts = info["contacts"]
        return ("rung_4" in contacts["left_foot"] and "rung_5" in contacts["right_foot"]
                and "rung_8" in contacts["right_hand"] and "rung_8" in contacts["left_hand"]
                and all(info["grasping"].values()))

    reached = next(i for i, info in enumerate(infos) if one_rung_down(info))
    for info in infos[:reached + 1]:
        assert info["failure"] == "none" and all(info["servo_on"])
