"""The users' tools: the benchmark harness on a tiny suite, Minari demonstration datasets
(round trip, replay, filtering, interruption), the policy loader, pushes, and the command line.

The expert's own episodes are in tests/test_expert_policy.py; here cheap policies (random,
hold) make the episodes, which end in a second or less.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import ladder_env
from ladder_env import cli
from ladder_env.benchmark import evaluate, markdown_table, wilson_interval, write_report
from ladder_env.datasets import collect, load_dataset
from ladder_env.perturbations import Push, PushWrapper
from ladder_env.policies import CallablePolicy, HoldPolicy, RandomPolicy, load_policy
from ladder_env.rollout import run_episode
from ladder_env.suites import SUITES, Condition, Suite, get_suite
from models.errors import InvalidEnvOptionError

TINY_SUITE = Suite("tiny-v0", "two conditions, for the tests", (
    Condition("climb/firm", "LadderClimb-v0", dict(gripper="firm")),
    Condition("mount/weak", "LadderMount-v0", dict(gripper="hrp2_2014"), seed_base=7),
))


# -- the benchmark harness ----------------------------------------------------------------------
def test_wilson_interval_matches_known_values():
    low, high = wilson_interval(0, 2)
    assert low == 0.0 and high == pytest.approx(0.6576, abs=1e-3)
    low, high = wilson_interval(48, 50)
    assert low == pytest.approx(0.8654, abs=1e-3) and high == pytest.approx(0.9890, abs=1e-3)
    assert wilson_interval(50, 50)[1] == pytest.approx(1.0)
    assert wilson_interval(50, 50)[0] == pytest.approx(0.9287, abs=1e-3)


def test_harness_measures_a_tiny_suite_and_writes_its_report(tmp_path):
    report = evaluate("random", TINY_SUITE, episodes=2, progress=False)
    model = gym.make("LadderClimb-v0").unwrapped.model
    actuators = {model.actuator(index).name for index in range(model.nu)}
    assert [c["summary"]["name"] for c in report["conditions"]] == ["climb/firm", "mount/weak"]
    for entry in report["conditions"]:
        summary, episodes = entry["summary"], entry["episodes"]
        assert summary["episodes"] == 2 and len(episodes) == 2
        # Random servo targets never climb: the robot falls or its servos switch off.
        assert summary["success_rate"] == 0.0
        assert summary["success_ci95"][0] == 0.0 and summary["success_ci95"][1] < 0.7
        assert sum(summary["failures"].values()) == 2
        assert set(summary["failures"]) <= {"fall", "servo_off", "simulation_unstable"}
        assert summary["falls"] + summary["servo_offs"] >= 1
        switched_off = [j for e in episodes for j in e["servo_off_joints"]]
        assert sum(summary["servo_off_joints"].values()) == len(switched_off)
        for episode in episodes:
            assert len(episode["servo_off_joints"]) == episode["servo_offs"]
            assert set(episode["servo_off_joints"]) <= actuators
            assert 0 < episode["steps"] < 2000
            assert episode["peak_torque_fraction"] > 0.9  # random targets hit the limits
            assert episode["energy_j"] > 0
            assert episode["real_time_factor"] > 0
    seeds = [e["seed"] for e in report["conditions"][1]["episodes"]]
    assert seeds == [7, 8]

    paths = write_report(report, tmp_path / "bench")
    data = json.loads(paths["json"].read_text())
    assert data["suite"]["name"] == "tiny-v0" and data["policy"] == "random"
    table = paths["markdown"].read_text()
    assert "| climb/firm | 0% |" in table and "| mount/weak | 0% |" in table
    # One row per episode, with its seed and how it ended.
    rows = [line for line in table.splitlines() if line.startswith("| mount/weak | ")]
    assert [row.split(" | ")[1] for row in rows[1:]] == ["7", "8"]  # after the summary's
    for row, episode in zip(rows[1:], data["conditions"][1]["episodes"]):
        ended = episode["failure"] if episode["failure"] != "none" else (
            "time_limit" if episode["truncated"] else "none")
        assert row.endswith(f"| {ended} |"), row
    any_switched_off = any(e["servo_off_joints"] for c in data["conditions"] for e in c["episodes"])
    assert ("Servos switched off (episodes per joint):" in table) == any_switched_off
    assert paths["plot"].stat().st_size > 10_000
    assert sorted(p.name for p in (tmp_path / "bench").iterdir()) == [
        "results.json", "results.md", "success_vs_ladder.png"]  # no temporary file left


def test_harness_is_deterministic_per_seed():
    def episode_figures(report):
        return [(e["steps"], e["episode_return"], e["failure"], e["energy_j"])
                for c in report["conditions"] for e in c["episodes"]]

    suite = Suite("one-v0", "", (TINY_SUITE.conditions[0],))
    first = evaluate("random", suite, episodes=2, progress=False)
    second = evaluate("random", suite, episodes=2, progress=False)
    assert episode_figures(first) == episode_figures(second)


def test_harness_runs_each_named_policys_episode_in_a_fresh_process():
    # The expert's rollouts are bit for bit the same in a fresh process only (coal's distances
    # part by 1e-13 after other episodes), so a seed's outcome must not hang on the seeds a
    # worker ran before it, whatever the number of workers.
    suite = Suite("one-v0", "", (TINY_SUITE.conditions[0],))
    for workers in (1, 2):
        report = evaluate("policies_for_tests:episode_counting", suite, episodes=3,
                          workers=workers, max_steps=20, progress=False, stop_after_give_up_s=0)
        episodes = report["conditions"][0]["episodes"]
        assert [e["policy_failure"] for e in episodes] == ["episode 1 of its process"] * 3


def test_harness_takes_any_callable_policy():
    suite = Suite("one-v0", "", (TINY_SUITE.conditions[0],))
    report = evaluate(lambda env: HoldPolicy(env), suite, episodes=1, max_steps=50,
                      progress=False)
    episode = report["conditions"][0]["episodes"][0]
    assert episode["steps"] == 50 and episode["failure"] == "none"
    table = markdown_table(report)
    assert "cut at 50 steps" in table
    assert f"| {suite.conditions[0].name} | {episode['seed']} | no | 0 | 0.2 | none |" \
        in table


class GivesUpAfter(HoldPolicy):
    """Holds still, and after ``steps`` steps says it gave up (as the expert's safe hold)."""

    def __init__(self, env, steps: int) -> None:
        super().__init__(env)
        self.steps, self.failure = steps, ""

    def reset(self, observation, info):
        super().reset(observation, info)
        self.taken, self.failure = 0, ""

    @property
    def state_name(self) -> str:
        return "given_up" if self.failure else "holding"

    def act(self, observation):
        self.taken += 1
        if self.taken >= self.steps:
            self.failure = "transfer_blocked: a test's"
        return super().act(observation)


def test_the_harness_can_end_an_episode_after_the_policy_gave_up():
    suite = Suite("one-v0", "", (TINY_SUITE.conditions[0],))
    report = evaluate(lambda env: GivesUpAfter(env, 40), suite, episodes=1, max_steps=400,
                      progress=False, stop_after_give_up_s=0.5)
    episode = report["conditions"][0]["episodes"][0]
    assert episode["steps"] == 40 + 100  # 0.5 s of 5 ms steps after it gave up
    assert episode["policy_failure"] == "transfer_blocked: a test's"
    assert episode["policy_state"] == "given_up"  # where the policy was at the end
    table = markdown_table(report)
    assert "ended 0.5 s after the policy gave up" in table
    assert "| no | 0 | 0.7 | policy: transfer_blocked: a test's |" in table  # 140 steps of 5 ms
    # Without it the episode runs to its limit.
    held = evaluate(lambda env: GivesUpAfter(env, 40), suite, episodes=1, max_steps=400,
                    progress=False)
    assert held["conditions"][0]["episodes"][0]["steps"] == 400
    with pytest.raises(InvalidEnvOptionError, match="stop_after_give_up_s=-1"):
        evaluate("random", suite, episodes=1, progress=False, stop_after_give_up_s=-1)


def test_suites_are_versioned_and_name_registered_environments():
    for name, suite in SUITES.items():
        assert name.endswith("-v0") and suite.name == name
        names = [c.name for c in suite.conditions]
        assert len(names) == len(set(names))
        for condition in suite.conditions:
            assert condition.env_id in ladder_env.ENV_IDS
            json.dumps(condition.describe())
    tasks = get_suite("tasks-v0")
    assert {c.env_id for c in tasks.conditions} == set(ladder_env.ENV_IDS)
    mount = tasks.only("LadderMount-v0")
    assert mount.name == "tasks-v0[LadderMount-v0]"
    assert [c.name for c in mount.conditions] == ["LadderMount-v0/firm", "LadderMount-v0/hrp2_2014"]
    # A full name is that condition alone, though another's name contains it.
    climb = tasks.only("LadderClimb-v0/firm")
    assert [c.name for c in climb.conditions] == ["LadderClimb-v0/firm"]
    assert [c.name for c in tasks.only("LadderClimb-v0").conditions] == [
        "LadderClimb-v0/firm", "LadderClimb-v0/hrp2_2014", "InclinedLadderClimb-v0/firm",
        "InclinedLadderClimb-v0/hrp2_2014"]
    with pytest.raises(InvalidEnvOptionError, match="no condition of suite 'tasks-v0' matches"):
        tasks.only("Walk")
    with pytest.raises(InvalidEnvOptionError, match="suite 'nope'.*allowed"):
        get_suite("nope")
    with pytest.raises(InvalidEnvOptionError, match="episodes=0"):
        evaluate("random", TINY_SUITE, episodes=0, progress=False)


class PushAwayFromTheLadder(HoldPolicy):
    """Holds the start posture but swings both shoulders 0.5 rad: the arms push the body off
    the ladder and pull the clamps off their rung, the jaws still commanded shut."""

    def reset(self, observation, info):
        super().reset(observation, info)
        model, ctrl = self.sim.model, self.sim.data.ctrl.copy()
        for joint in ("RARM_JOINT0", "LARM_JOINT0"):
            ctrl[model.actuator(joint).id] += 0.5
        self.action = self.sim.action_mapping.to_action(ctrl)


def test_grasp_losses_count_clamps_pulled_off_their_rung_not_a_steady_hold():
    env = gym.make("LadderDescend-v0", gripper="hrp2_2014")
    held = run_episode(env, HoldPolicy(env), 0, max_steps=300)
    pulled = run_episode(env, PushAwayFromTheLadder(env), 0, max_steps=1500)
    env.close()
    assert held.grasp_losses == 0 and held.failure == "none"
    assert 1 <= pulled.grasp_losses <= 2 * 2  # each clamp lost at most twice
    assert pulled.failure in ("fall", "servo_off")


# -- perturbations ------------------------------------------------------------------------------
def test_push_moves_the_standing_robot_and_its_direction_follows_the_seed():
    def waist_travel(push: Push | None, seed: int):
        env = gym.make("LadderClimb-v0", gripper="firm")
        if push is not None:
            env = PushWrapper(env, push)
        policy = HoldPolicy(env)
        waist = env.unwrapped.model.body("waist").id
        start = []
        direction = None

        def on_step(step, *_args):
            if step == 1:
                start.append(env.unwrapped.data.xpos[waist, :2].copy())

        result = run_episode(env, policy, seed, max_steps=120, on_step=on_step)
        if push is not None:
            direction = env.direction.copy()
        travel = env.unwrapped.data.xpos[waist, :2] - start[0]
        env.close()
        return travel, direction, result

    push = Push(force_n=150.0, start_s=0.05, duration_s=0.2)
    still, _, _ = waist_travel(None, 3)
    pushed, direction, _ = waist_travel(push, 3)
    _, same_direction, _ = waist_travel(push, 3)
    _, other_direction, _ = waist_travel(push, 4)
    assert np.linalg.norm(still) < 0.005
    # 150 N for 0.2 s on 58 kg: about 0.5 m/s; the waist moves centimetres along the push.
    assert float(pushed @ direction[:2]) > 0.01
    np.testing.assert_array_equal(direction, same_direction)
    assert not np.allclose(direction, other_direction)
    with pytest.raises(InvalidEnvOptionError, match="force_n"):
        Push(force_n=float("nan"))


# -- policies -----------------------------------------------------------------------------------
def test_load_policy_knows_builtins_callables_and_rejects_the_rest(tmp_path):
    env = gym.make("LadderClimb-v0", gripper="firm")
    assert isinstance(load_policy("hold", env), HoldPolicy)
    assert isinstance(load_policy("random", env), RandomPolicy)
    policy = load_policy("policies_for_tests:zeros", env)
    assert isinstance(policy, CallablePolicy)
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    assert np.all(policy.act(obs) == 0)
    with pytest.raises(InvalidEnvOptionError, match="policy 'walk'.*allowed"):
        load_policy("walk", env)
    with pytest.raises(InvalidEnvOptionError, match="does not exist"):
        load_policy(str(tmp_path / "missing.zip"), env)
    with pytest.raises(InvalidEnvOptionError, match="no_module"):
        load_policy("no_module_here:factory", env)
    env.close()


def test_stable_baselines_model_file_is_a_policy(tmp_path):
    from stable_baselines3 import PPO

    env = gym.make("LadderClimb-v0", gripper="firm")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, seed=0, device="cpu")
    model.save(tmp_path / "ppo.zip")
    policy = load_policy(str(tmp_path / "ppo.zip"), env)
    obs, info = env.reset(seed=0)
    policy.reset(obs, info)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(policy.act(obs), expected)
    env.close()


# -- demonstration datasets ---------------------------------------------------------------------
@pytest.fixture(scope="module")
def random_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("datasets") / "climb-random"
    summary = collect("LadderClimb-v0", 3, out, policy="random",
                      env_options=dict(gripper="firm"), seed=10, workers=2, progress=False)
    return out, summary


def test_collect_records_seeds_ladders_states_and_versions(random_dataset):
    out, summary = random_dataset
    assert summary["episodes"] == 3 and summary["kept"] == 3
    dataset = load_dataset(out)
    assert dataset.total_episodes == 3
    assert dataset.spec.env_spec.id == "LadderClimb-v0"
    assert dataset.spec.env_spec.kwargs["gripper"] == "firm"
    requirements = dataset.storage.metadata["requirements"]
    assert any(r.startswith("mujoco==") for r in requirements)
    assert any(r.startswith("hrp2-ladder==") for r in requirements)
    extra = json.loads(dataset.storage.metadata["ladder_climb"])
    assert extra["seeds"] == [10, 11, 12] and extra["policy"] == "random"
    episodes = list(dataset.storage.get_episode_metadata(range(3)))
    assert [e["seed"] for e in episodes] == [10, 11, 12]  # seed order, whatever the workers
    for meta, episode in zip(episodes, dataset.iterate_episodes()):
        assert json.loads(meta["ladder"])["name"] == "iso14122"
        assert not meta["success"] and meta["failure"] in ("fall", "servo_off")
        assert set(episode.infos) == {"policy_state", "is_success", "failure", "time"}
        assert len(episode.infos["time"]) == len(episode) + 1  # the reset's info, then steps


def test_replaying_a_recorded_episode_reproduces_its_observations(random_dataset):
    out, _ = random_dataset
    dataset = load_dataset(out)
    env = dataset.recover_environment()
    seeds = [e["seed"] for e in dataset.storage.get_episode_metadata(range(3))]
    for seed, episode in zip(seeds, dataset.iterate_episodes()):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_array_equal(obs, episode.observations[0])
        for step, action in enumerate(episode.actions):
            obs, reward, terminated, _, _ = env.step(action)
            np.testing.assert_array_equal(obs, episode.observations[step + 1])
            assert reward == episode.rewards[step]
        assert terminated == bool(episode.terminations[-1])
    env.close()


def test_collect_keeps_only_successes_on_request_and_says_when_none(tmp_path):
    with pytest.raises(InvalidEnvOptionError, match="0 of 2 succeeded"):
        collect("LadderClimb-v0", 2, tmp_path / "none", policy="random",
                env_options=dict(gripper="firm"), only_successful=True, progress=False)
    assert list(tmp_path.iterdir()) == []  # nothing left behind, no temporary folder either


def test_interrupted_collection_leaves_the_previous_dataset_intact(random_dataset, tmp_path):
    import shutil

    out = tmp_path / "climb"
    shutil.copytree(random_dataset[0], out)
    before = sorted((p.relative_to(out), p.stat().st_size) for p in out.rglob("*"))
    with pytest.raises(KeyboardInterrupt):
        collect("LadderClimb-v0", 2, out, policy="policies_for_tests:interrupting",
                env_options=dict(gripper="firm"), progress=False)
    after = sorted((p.relative_to(out), p.stat().st_size) for p in out.rglob("*"))
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["climb"]
    assert load_dataset(out).total_episodes == 3


def test_collect_rejects_bad_arguments(tmp_path):
    with pytest.raises(InvalidEnvOptionError, match="env 'Nope-v0'.*allowed"):
        collect("Nope-v0", 1, tmp_path / "x", progress=False)
    with pytest.raises(InvalidEnvOptionError, match="workers=0"):
        collect("LadderClimb-v0", 1, tmp_path / "x", workers=0, progress=False)
    with pytest.raises(InvalidEnvOptionError, match="unknown option"):
        collect("LadderClimb-v0", 1, tmp_path / "x", env_options=dict(colour="red"),
                progress=False)
    with pytest.raises(InvalidEnvOptionError, match="not a dataset folder"):
        load_dataset(tmp_path)


# -- the command line ---------------------------------------------------------------------------
def test_cli_bench_and_demo_write_their_files(tmp_path, capsys):
    assert cli.main(["bench", "--policy", "random", "--suite", "smoke-v0", "--episodes", "1",
                     "--max-steps", "20", "--out", str(tmp_path / "bench"), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| LadderMount-v0 |" in out and "results.json" in out
    assert cli.main(["demo", "--policy", "hold", "--seconds", "0.5", "--no-video", "--quiet",
                     "--out", str(tmp_path / "demo")]) == 0
    out = capsys.readouterr().out
    assert "LadderClimb-v0  policy=hold" in out and "simulated 0.50 s" in out
    summary = json.loads((tmp_path / "demo" / "summary.json").read_text())
    assert summary["result"]["steps"] == 100 and summary["result"]["failure"] == "none"
    assert (tmp_path / "demo" / "demo.png").stat().st_size > 10_000


def test_cli_reports_bad_input_clearly(tmp_path, capsys):
    assert cli.main(["bench", "--suite", "nope", "--out", str(tmp_path)]) == 2
    assert "suite 'nope'" in capsys.readouterr().err
    assert cli.main(["demo", "--policy", "walk", "--no-video", "--out", str(tmp_path)]) == 2
    assert "policy 'walk'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["demo", "--seconds", "-1"])
    assert "must be > 0" in capsys.readouterr().err
    assert cli.main(["demo", "--policy", "hold", "--clear-width", "1.5", "--no-video",
                     "--out", str(tmp_path)]) == 2
    assert "clear_width" in capsys.readouterr().err  # LadderSpec allows 0.30 to 1.20 m


def test_cli_makes_the_preset_as_wide_as_asked(tmp_path, capsys):
    assert cli.main(["demo", "--policy", "hold", "--seconds", "0.1", "--no-video", "--quiet",
                     "--clear-width", "0.58", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["ladder"]["clear_width"] == 0.58 and summary["ladder"]["name"] == "iso14122"
