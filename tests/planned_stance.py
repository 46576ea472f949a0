"""Tests' helper: an environment started in a planned stance, a controller on it.

The robot is placed in the stance's planned posture (``reset(options={"initial_qpos": ...})``)
with its held clamps shut, and the climbing states' context holds the stance's contacts
(:meth:`expert.climbing_states.ClimbContext.on_planned_stance`).
"""

from __future__ import annotations

import gymnasium as gym

import ladder_env  # noqa: F401
from expert.climbing_states import HANDS, ClimbContext
from expert.controller import Controller
from ladder_env.initial_posture import planned_qpos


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
