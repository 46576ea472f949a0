"""Tests' helper: an environment started in a planned stance, a controller on it; the
expert's plan of the default climb's first hand changes.

The robot is placed in the stance's planned posture (``reset(options={"initial_qpos": ...})``)
with its held clamps shut, and the climbing states' context holds the stance's contacts
(:meth:`expert.climbing_states.ClimbContext.on_planned_stance`).
"""

from __future__ import annotations

import gymnasium as gym

import ladder_env  # noqa: F401
from expert.climbing_pattern import climbing_sequence, resolve_pattern
from expert.climbing_states import HANDS, ClimbContext
from expert.controller import Controller
from expert.plan_process import plan_stances_in_fresh_process
from expert.policy import expert_config
from expert.robot_model import RobotModel
from ladder_env.initial_posture import planned_qpos
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import FLOOR, ladder_preset


def start_in_stance(env_id: str, plan, index: int, gripper: str = "firm"):
    """(env, observation, controller, context) with the robot in stance ``index`` of
    ``plan`` on the plan's ladder. The caller closes ``env``."""
    env = gym.make(env_id, gripper=gripper, ladder=plan.ladder, max_episode_steps=100_000)
    env.reset(seed=0)
    sim = env.unwrapped
    stance = plan.stances[index]
    obs, _ = env.reset(seed=0, options={
        "initial_qpos": planned_qpos(sim.model, plan.joint_names, stance.q, plan.jaw_stop_rad),
        "shut_clamps": [HANDS[c.limb] for c in stance.contacts if c.limb in HANDS]})
    controller = Controller()
    context = ClimbContext.on_planned_stance(controller, plan, index, obs)
    return env, obs, controller, context


# The default climb's stances through both clamps on rung 5 (the first two hand changes, both
# soles on rung 1): the hand-change tests' plan.
FIRST_HAND_CHANGES_STANCES = 11


def expert_plan_of_first_hand_changes():
    """The expert's plan (its settings, held-turn cost included, from half-sitting) of
    LadderClimb-v0's default ladder (iso14122, firm clamps), its first
    ``FIRST_HAND_CHANGES_STANCES`` stances: those of the full climb's plan (the one-by-one pass
    is greedy), without the later ones the hand-change tests do not need. Planned in a fresh
    process: in this one the SQP's path would depend on the tests run before."""
    ladder = ladder_preset("iso14122")
    pattern = resolve_pattern(ladder, None)
    stances = climbing_sequence(ladder, pattern, target_rung=2)[:FIRST_HAND_CHANGES_STANCES]
    return plan_stances_in_fresh_process(
        ladder=ladder, stances=stances, jaw_stop_rad=GRIPPER_PRESETS["firm"].jaw_stop_rad,
        pattern=pattern, settings=expert_config("LadderClimb-v0").planner,
        q_start=RobotModel.load().half_sitting())


def on_rung_one_index(plan) -> int:
    """The first stance of ``plan`` with both soles on rung 1 and both clamps on a rung."""
    for index, planned in enumerate(plan.stances):
        stance = planned.stance
        if (stance.surface("right_foot") == stance.surface("left_foot") == "rung_1"
                and all(stance.surface(hand) for hand in HANDS)):
            return index
    raise AssertionError("the plan has no stance on rung 1 with both clamps held")


def both_hands_standing_index(plan) -> int:
    """The first stance of ``plan`` with both clamps on a rung and both soles on the floor."""
    for index, planned in enumerate(plan.stances):
        stance = planned.stance
        if (stance.surface("right_foot") == stance.surface("left_foot") == FLOOR
                and all(stance.surface(hand) for hand in HANDS)):
            return index
    raise AssertionError("the plan has no standing stance with both clamps held")
