"""The expert climbs LadderClimb-v0 in MuJoCo, closed loop on observations: from standing in
front of the default ladder (iso14122 preset, 0.50 m, firm clamps, seed 0) to both feet on
rung 2, the hands changed twice on the way (the issue's short climb)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.policy import ExpertPolicy

TARGET_RUNG = 2


@pytest.fixture(scope="module")
def climbed() -> dict:
    env = gym.make("LadderClimb-v0", gripper="firm", target_rung=TARGET_RUNG)
    sim = env.unwrapped
    policy = ExpertPolicy(env)
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    context = policy.execution.context
    turns = []  # each reanchoring's turn of the model [rad]
    reanchor = context.reanchor_model

    def recorded(sensed):
        turns.append(reanchor(sensed))
        return turns[-1]

    context.reanchor_model = recorded
    limit = sim.model.actuator_forcerange[:, 1]
    jaws = [sim.model.actuator(name).id for name in ("RARM_JOINT6", "LARM_JOINT6")]
    body = np.setdiff1d(np.arange(sim.model.nu), jaws)
    peak = 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        peak = max(peak, float(np.max(np.abs(sim.data.actuator_force[body]) / limit[body])))
    result = dict(info=info, terminated=terminated, failure=policy.failure, turns=turns,
                  peak=peak, added=[r.name for r in policy.execution.log
                                    if r.name.startswith("add_")],
                  time_s=float(sim.data.time))
    env.close()
    return result


def test_the_expert_climbs_to_rung_2(climbed):
    info = climbed["info"]
    assert climbed["terminated"] and info["success"], (climbed["failure"], info["failure"])
    assert climbed["failure"] == ""
    # Success is both feet at or above rung 2 (the left sole lands on it as the episode ends):
    # the right foot made its contacts on rungs 1 and 2, each hand on its mount rung and two
    # rungs above it.
    assert climbed["added"].count("add_right_foot") == 2
    assert climbed["added"].count("add_right_hand") == 3
    assert climbed["added"].count("add_left_hand") == 3
    assert climbed["time_s"] < 150.0


def test_the_climb_stays_within_the_servos_limits(climbed):
    assert climbed["info"]["servo_off_joints"] == ()
    assert climbed["info"]["failure"] == "none"
    assert climbed["peak"] < 1.0


def test_the_model_is_turned_onto_the_sensed_attitude_at_each_contact(climbed):
    turns = np.array(climbed["turns"])
    assert len(turns) == len(climbed["added"])
    # Every contact is made with a sole held (on the floor, then on a rung); on the ladder the
    # model has drifted by several centiradians between two contacts.
    assert np.count_nonzero(turns) == len(turns)
    assert 0.02 < turns.max() < 0.2
