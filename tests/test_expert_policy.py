"""The expert as a policy of the suite (expert.policy.ExpertPolicy): its configuration map,
its plan cache, bit-for-bit determinism, and the climbing states' recovery from a grasp that
does not confirm (a jammed jaw the test provokes), in MuJoCo through LadderMount-v0."""

from __future__ import annotations

import dataclasses
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import gymnasium as gym
import numpy as np
import pytest

import ladder_env
from expert.policy import EXPERT_CONFIGS, ExpertConfig, ExpertPolicy, PlanCache, expert_config
from expert.planner import InfeasibilityReport
from expert.stances import Stance
from models.errors import (
    ControllerError,
    PlanInfeasibleError,
    PlanningBudgetError,
    PlanningError,
)
from models.ladder_spec import ladder_preset

JAM_S = 1.0  # the jaw stays where it is this long after the first shut command


class JammedJaw(gym.Wrapper):
    """The right clamp's jaw jams once: the first time the policy starts to shut it, the servo
    keeps its previous target for JAM_S (as a jaw blocked by dirt, or by the bar on the lip's
    edge, would stay open)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.jaw = env.unwrapped.model.actuator("RARM_JOINT6").id
        self.jam_until_s = None
        self.previous = None
        self.jammed_steps = 0

    def reset(self, **kwargs):
        self.jam_until_s, self.previous, self.jammed_steps = None, None, 0
        return self.env.reset(**kwargs)

    def step(self, action):
        action = np.array(action, copy=True)
        t = self.env.unwrapped.data.time
        # The first shut command: the jaw's target starts to close (it only opened before).
        closing = self.previous is not None and action[self.jaw] < self.previous - 1e-6
        if closing and self.jam_until_s is None:
            self.jam_until_s = t + JAM_S
            self.held = self.previous
        if self.jam_until_s is not None and t < self.jam_until_s:
            action[self.jaw] = self.held
            self.jammed_steps += 1
        self.previous = action[self.jaw]
        return self.env.step(action)


def test_every_registered_environment_has_an_expert_configuration():
    assert set(EXPERT_CONFIGS) == set(ladder_env.ENV_IDS)
    assert expert_config("LadderDescend-v0").direction == "down"
    with pytest.raises(ControllerError, match="no expert configuration for environment 'X-v0'"):
        expert_config("X-v0")
    with pytest.raises(ControllerError, match="direction 'sideways'"):
        ExpertConfig(direction="sideways")
    with pytest.raises(ControllerError, match="swing_joint_limit_margin nan"):
        ExpertConfig(swing_joint_limit_margin=float("nan"))


def test_expert_plans_once_per_ladder_and_needs_a_reset_first():
    env = gym.make("LadderMount-v0", gripper="firm")
    cache = PlanCache()
    policy = ExpertPolicy(env, plan_cache=cache)
    obs, info = env.reset(seed=0)
    with pytest.raises(ControllerError, match="before reset"):
        policy.act(obs)
    policy.reset(obs, info)
    first = policy.plan
    assert [len(s.stance.contacts) for s in first.stances][:3] == [2, 3, 4]
    obs, info = env.reset(seed=1)
    ExpertPolicy(env, plan_cache=cache).reset(obs, info)  # another policy, the same cache
    policy.reset(obs, info)
    assert policy.plan is first and (cache.hits, cache.misses) == (2, 1)
    action = policy.act(obs)
    assert action.dtype == np.float32 and env.action_space.contains(action)
    env.close()



def test_a_plan_cached_by_an_older_planner_revision_is_not_reused(tmp_path, monkeypatch):
    import expert.policy as policy_module

    ladder = ladder_preset("iso14122")
    config = expert_config("LadderMount-v0")
    key = PlanCache.key(ladder, 0.3, 1, config)
    assert PlanCache.key(ladder, 0.3, 1, config) == key  # stable for the same inputs
    (tmp_path / f"{key}.json").write_text("a plan made by an older planner")
    monkeypatch.setattr(policy_module, "PLAN_REVISION", policy_module.PLAN_REVISION + 1)
    newer = PlanCache.key(ladder, 0.3, 1, config)
    assert newer != key
    assert PlanCache(tmp_path).get(newer) is None

def test_one_plan_serves_every_way_of_running_it_but_not_another_planner():
    ladder = ladder_preset("iso14122")
    config = expert_config("LadderClimb-v0")
    key = PlanCache.key(ladder, 0.3, 1, config)
    for running in (dict(replan_online=True), dict(swing_postures=False)):
        assert PlanCache.key(ladder, 0.3, 1, dataclasses.replace(config, **running)) == key
    other = dataclasses.replace(config, planner=dataclasses.replace(
        config.planner, max_total_iterations=25))
    assert PlanCache.key(ladder, 0.3, 1, other) != key
    assert PlanCache.key(ladder, 0.3, 1, dataclasses.replace(config, direction="down")) != key


def test_a_ladder_the_planner_could_not_do_fails_at_once_from_the_cache(tmp_path, monkeypatch):
    env = gym.make("LadderMount-v0", gripper="firm")
    default = expert_config("LadderMount-v0")
    short_budget = ExpertConfig(planner=dataclasses.replace(default.planner,
                                                            max_total_iterations=25),
                                plan_in_fresh_process=False)  # the mount takes about 800
    obs, info = env.reset(seed=0)
    with pytest.raises(PlanningBudgetError, match="the budget of 25") as first:
        ExpertPolicy(env, config=short_budget, plan_cache=PlanCache(tmp_path)).reset(obs, info)
    assert len(list(tmp_path.glob("*.failure.json"))) == 1

    def plan_again(*args, **kwargs):
        raise AssertionError("planned again a ladder whose failure is cached")

    monkeypatch.setattr(ExpertPolicy, "_plan", plan_again)
    cache = PlanCache(tmp_path)  # another process's cache over the same folder
    for _ in range(2):
        with pytest.raises(PlanningBudgetError) as again:
            ExpertPolicy(env, config=short_budget, plan_cache=cache).reset(obs, info)
        assert str(again.value) == str(first.value)
    assert (cache.hits, cache.misses) == (2, 0)
    # Another configuration is another key: it is planned (here, refused by the patch).
    with pytest.raises(AssertionError, match="planned again"):
        ExpertPolicy(env, config=default, plan_cache=cache).reset(obs, info)
    env.close()


def test_a_cached_infeasibility_report_comes_back_whole(tmp_path):
    report = InfeasibilityReport(3, Stance.of(right_foot="rung_1", left_hand="rung_5"),
                                 "add left_hand on rung_5", "contact:left_hand", 0.006,
                                 "not_converged")
    error = PlanInfeasibleError(report)
    error.add_note("the fallback pattern 'one_rung_crouched' failed too: ...")
    PlanCache(tmp_path).put_failure("k", error)
    with pytest.raises(PlanInfeasibleError) as caught:
        PlanCache(tmp_path).get("k")
    assert caught.value.report == report and str(caught.value) == str(report)
    assert caught.value.__notes__ == error.__notes__  # the fallbacks' failures come back too
    (tmp_path / "j.failure.json").write_text('{"type": "MemoryError"}')
    with pytest.raises(PlanningError, match="'MemoryError'; known: 'PlanInfeasibleError'"):
        PlanCache(tmp_path).get("j")


def expert_mount_actions(seed: int, steps: int = 500) -> np.ndarray:
    """The expert's first ``steps`` actions on LadderMount-v0 from ``seed`` (run in a fresh
    process by the determinism test)."""
    env = gym.make("LadderMount-v0", gripper="firm")
    policy = ExpertPolicy(env)
    obs, info = env.reset(seed=seed)
    policy.reset(obs, info)
    taken = []
    for _ in range(steps):
        taken.append(policy.act(obs))
        obs, *_ = env.step(taken[-1])
    env.close()
    return np.array(taken)


def test_expert_rollout_is_bit_for_bit_deterministic(monkeypatch):
    """The same seed gives the same actions, bit for bit: in two fresh processes with
    different PYTHONHASHSEED (as two runs of one command, or the tools' workers) and again in
    this process after the others (as a benchmark's episodes in one worker). With proxsuite's
    AVX2 build the solver rounded by memory layout, and such rollouts parted after some
    thousand ticks (models/deterministic_proxsuite.py)."""
    context = multiprocessing.get_context("spawn")
    runs = []
    for hash_seed in ("1", "2"):
        monkeypatch.setenv("PYTHONHASHSEED", hash_seed)  # read by the spawned interpreter
        with ProcessPoolExecutor(max_workers=1, mp_context=context) as fresh:
            runs.append(fresh.submit(expert_mount_actions, 0).result())
    runs.append(expert_mount_actions(0))
    first, *others = runs
    for other in others:
        np.testing.assert_array_equal(first, other)
    assert np.ptp(first, axis=0).max() > 0.01  # the expert moves: not a held posture


def test_expert_retries_a_grasp_that_does_not_confirm():
    env = JammedJaw(gym.make("LadderMount-v0", gripper="firm"))
    policy = ExpertPolicy(env)
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    execution = policy.execution
    grasped_at = None
    for _ in range(4000):
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        if terminated or truncated or policy.failure:
            break
        if policy.state_name == "transfer_left_hand":  # the right grasp is done
            grasped_at = info["time"]
            break
    names = [record.name for record in execution.log]
    assert env.jammed_steps > 0
    assert policy.failure == "", policy.failure
    assert grasped_at is not None, names
    assert len(execution.retries) == 1
    assert execution.retries[0].startswith("shut_right_hand: grasp_unconfirmed")
    retried = names[names.index("shut_right_hand"):]
    assert retried[:5] == ["shut_right_hand", "open_right_hand", "back_off_right_hand",
                           "approach_right_hand", "shut_right_hand"]
    assert "add_right_hand" in names and "shift_onto_right_hand" in names
    # The retried grasp holds the rung, the jaw at its stop.
    assert info["grasping"]["right_hand"] == "rung_4"
    servo = execution.controller.robot.gripper_servos[0]
    assert obs[servo] < policy.plan.jaw_stop_rad + 0.1
    env.close()


def test_expert_demonstrations_record_its_states_and_replay_exactly(tmp_path):
    from ladder_env.datasets import collect, load_dataset

    summary = collect("LadderMount-v0", 1, tmp_path / "mount-expert", policy="expert",
                      env_options=dict(gripper="firm"), seed=5, progress=False)
    assert summary["kept"] == 1
    dataset = load_dataset(tmp_path / "mount-expert")
    episode = next(dataset.iterate_episodes())
    states = [s.decode() for s in episode.infos["policy_state"]]
    first_seen = list(dict.fromkeys(s for s in states if s))
    assert first_seen[:5] == ["transfer_right_hand", "approach_right_hand", "shut_right_hand",
                              "add_right_hand", "shift_onto_right_hand"]
    env = dataset.recover_environment()
    obs, _ = env.reset(seed=5)
    np.testing.assert_array_equal(obs, episode.observations[0])
    for step, action in enumerate(episode.actions):
        obs, *_ = env.step(action)
        np.testing.assert_array_equal(obs, episode.observations[step + 1])
    env.close()


PRY_AFTER_S = 0.5  # into the left hand's transfer, the right jaw is pried open ...
PRY_S = 0.6  # ... this long (its servo target held wide open)


def test_expert_re_establishes_a_grasp_lost_during_another_limbs_transfer():
    """On a norm ladder 0.60 m wide (where the expert mounts), the right clamp's jaw is pried
    open while the left hand is carried to the rung: the transfer stops, the right clamp is
    shut again and confirmed, the transfer goes on, and the mount succeeds."""
    ladder = ladder_preset("iso14122").replace(clear_width=0.60)
    env = gym.make("LadderMount-v0", gripper="firm", ladder=ladder)
    sim = env.unwrapped
    jaw = sim.model.actuator("RARM_JOINT6").id
    left_clamp = sim.model.site("l_gripper").id
    policy = ExpertPolicy(env)
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    transfer_from = pried_steps = None
    regrasp_left_clamp = []  # the left clamp's position [m] while the right one is re-shut
    regrasp_targets = []  # the left clamp's position task target [m] meanwhile
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy.act(obs)
        if policy.state_name == "transfer_left_hand" and transfer_from is None:
            transfer_from = info["time"]
        if (transfer_from is not None
                and transfer_from + PRY_AFTER_S <= info["time"] < transfer_from + PRY_AFTER_S
                + PRY_S):
            action[jaw] = 1.0  # the jaw servo's target wide open
            pried_steps = (pried_steps or 0) + 1
        if policy.state_name == "regrasp_right_hand":
            regrasp_left_clamp.append(sim.data.site_xpos[left_clamp].copy())
            position_task, _ = policy.execution.context.limb_tasks["left_hand"]
            regrasp_targets.append(position_task.target.copy())
        obs, _, terminated, truncated, info = env.step(action)
    names = [record.name for record in policy.execution.log]
    assert pried_steps == round(PRY_S / 0.005)
    assert policy.failure == "", policy.failure
    assert info["is_success"], (info["failure"], names)
    assert len(policy.execution.retries) == 1
    assert policy.execution.retries[0].startswith("transfer_left_hand: grasp_lost: right_hand")
    lost = names.index("regrasp_right_hand")
    assert names[lost - 1:lost + 3] == ["transfer_left_hand", "regrasp_right_hand",
                                        "transfer_left_hand", "approach_left_hand"]
    # Detected within 0.1 s of the pry; held until the jaw is back (the pry lasts 0.6 s).
    regrasp = policy.execution.log[lost]
    assert regrasp.start_s - (transfer_from + PRY_AFTER_S) < 0.1
    assert len(regrasp_left_clamp) * 0.005 >= PRY_S - 0.1
    # The free hand waits while the grasp is re-established: the real clamp is held where it
    # was sensed (its model target moves against the body's lean on the loose clamp), and it
    # stops within a centimetre (its momentum; measured 2.2 mm).
    assert np.ptp(np.array(regrasp_targets), axis=0).max() < 0.05
    waited = float(np.linalg.norm(regrasp_left_clamp[-1] - regrasp_left_clamp[0]))
    print(f"grasp lost at {regrasp.start_s:.2f} s, re-established in "
          f"{len(regrasp_left_clamp) * 0.005:.2f} s; the free clamp moved {waited * 1e3:.1f} mm "
          "meanwhile")
    assert waited < 0.01
    assert info["grasping"] == {"right_hand": "rung_4", "left_hand": "rung_4"}
    env.close()
