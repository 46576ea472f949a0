"""The expert solves LadderMount-v0, in MuJoCo, closed loop on observations: from standing in
front of the ladder, both clamps shut on rung 4 and the right foot on rung 1.

Two iso14122 norm ladders (the norms allow 0.40 to 0.60 m of clear width): 0.60 m wide, with
both gripper presets, and the environment's preset (0.50 m) with the firm clamps. On 0.50 m,
with both clamps on one rung, the model's chest must turn about 40 degrees (a clamp lies in
its forearm's plane and each elbow stays 0.237 m from the chest's mid-plane), and the arms
fight through the bar as the weight shifts: the held clamps' load control
(expert/clamp_load_control.py) is what lets it mount there. With the `hrp2_2014` clamps on
0.50 m the right wrist pitch's servo still switches off during the right foot's transfer.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.policy import ExpertPolicy
from models.ladder_spec import ladder_preset

WIDE_NORM_LADDER = ladder_preset("iso14122").replace(clear_width=0.60)


def mount(gripper: str, ladder=None) -> dict:
    env = gym.make("LadderMount-v0", gripper=gripper,
                   **({} if ladder is None else {"ladder": ladder}))
    sim = env.unwrapped
    policy = ExpertPolicy(env)
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    limit = sim.model.actuator_forcerange[:, 1]
    # The clamps' jaws press at their torque limit by design (the grip): body servos only.
    jaws = [sim.model.actuator(name).id for name in ("RARM_JOINT6", "LARM_JOINT6")]
    body = np.setdiff1d(np.arange(sim.model.nu), jaws)
    wrists = [sim.observation_structure[f"wrench_{side}_wrist"] for side in ("right", "left")]
    per_tick = []  # each tick's largest |torque| / limit
    wrist_force = 0.0  # the largest |force| either wrist sensor measured [N]
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        per_tick.append(float(np.max(np.abs(sim.data.actuator_force[body]) / limit[body])))
        wrist_force = max(wrist_force, *(float(np.linalg.norm(obs[w][:3])) for w in wrists))
    cavity = {hand: sim._contacts.bar_in_cavity(sim.data, hand)
              for hand in ("right_hand", "left_hand")}
    per_tick = np.array(per_tick)
    result = dict(info=info, policy_failure=policy.failure, cavity=cavity,
                  torque_p99=float(np.percentile(per_tick, 99)),
                  torque_peak=float(per_tick.max()), wrist_force_n=wrist_force,
                  states=[record.name for record in policy.execution.log],
                  fallbacks=policy.execution.controller.diagnostics.fallbacks)
    env.close()
    return result


@pytest.fixture(scope="module", params=[("firm", WIDE_NORM_LADDER),
                                        ("hrp2_2014", WIDE_NORM_LADDER), ("firm", None)],
                ids=["firm-0.60m", "hrp2_2014-0.60m", "firm-preset-0.50m"])
def mounted(request):
    return mount(*request.param)


def test_the_expert_mounts_the_ladder(mounted):
    info = mounted["info"]
    assert mounted["policy_failure"] == ""
    assert info["is_success"], (info["failure"], mounted["states"])
    assert info["failure"] == "none"
    assert info["contacts"]["right_foot"] == ("rung_1",)
    assert info["time"] < 35.0  # the episode allows 40 s


def test_both_bars_are_inside_the_shut_clamps(mounted):
    # The simulator's own check: the rung's axis runs through each clamp's cavity (a clamp
    # shut in front of its bar would report touching it, not holding it).
    assert mounted["cavity"] == {"right_hand": "rung_4", "left_hand": "rung_4"}
    assert mounted["info"]["grasping"] == {"right_hand": "rung_4", "left_hand": "rung_4"}


def test_the_mount_stays_within_the_servos_limits(mounted):
    # The jaws close at JAW_SPEED_RAD_S: sent straight to their targets they struck the bar
    # (1.3 kN at the wrist for a tick, an arm servo at its limit).
    assert mounted["torque_peak"] < 0.95
    assert mounted["torque_p99"] < 0.8
    assert mounted["wrist_force_n"] < 400.0
    assert not mounted["info"]["servo_off_joints"]
    assert mounted["fallbacks"] == 0
