"""The benchmark harness: a policy over a suite (:mod:`ladder_env.suites`), its metrics per
condition, and the report (a markdown table, a JSON file and plots).

    ladder-climb bench --policy expert --suite tasks-v0 --episodes 50 --out out/bench
"""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Callable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ladder_env.files import write_atomically
from ladder_env.policies import Policy, load_policy
from ladder_env.rollout import EpisodeResult, run_episode
from ladder_env.suites import Condition, Suite
from models.errors import InvalidEnvOptionError

CONFIDENCE_Z = 1.959964  # 95 % two-sided
REPORT_VERSION = 1


def wilson_interval(successes: int, trials: int, z: float = CONFIDENCE_Z) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default)."""
    if trials <= 0:
        return 0.0, 1.0
    rate = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (rate + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(rate * (1 - rate) / trials + z * z / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass
class ConditionSummary:
    """A condition's metrics over its episodes."""

    name: str
    env_id: str
    episodes: int
    success_rate: float
    success_ci95: tuple[float, float]
    rungs_climbed_mean: float
    seconds_per_rung_mean: float | None
    falls: int
    servo_offs: int
    grasp_losses: int
    peak_torque_fraction_max: float
    peak_torque_fraction_mean: float
    energy_j_mean: float
    real_time_factor_mean: float | None
    failures: dict[str, int]
    servo_off_joints: dict[str, int]  # per joint, the episodes in which its servo switched off

    @classmethod
    def of(cls, condition: Condition, results: list[EpisodeResult]) -> ConditionSummary:
        successes = sum(r.success for r in results)
        stepped = [r for r in results if r.steps > 0]  # not those the policy could not start
        per_rung = [r.seconds_per_rung for r in results if r.seconds_per_rung is not None]
        failures: dict[str, int] = {}
        for r in results:
            reason = end_reason(r.failure, r.policy_failure, r.truncated)
            if not r.success:
                failures[reason] = failures.get(reason, 0) + 1
        servo_off_joints: dict[str, int] = {}
        for r in results:
            for joint in r.servo_off_joints:
                servo_off_joints[joint] = servo_off_joints.get(joint, 0) + 1
        return cls(
            name=condition.name, env_id=condition.env_id, episodes=len(results),
            success_rate=successes / len(results),
            success_ci95=wilson_interval(successes, len(results)),
            rungs_climbed_mean=float(np.mean([r.rungs_climbed for r in results])),
            seconds_per_rung_mean=float(np.mean(per_rung)) if per_rung else None,
            falls=sum(r.failure == "fall" for r in results),
            servo_offs=sum(r.servo_offs > 0 for r in results),
            grasp_losses=sum(r.grasp_losses for r in results),
            peak_torque_fraction_max=max(r.peak_torque_fraction for r in results),
            peak_torque_fraction_mean=float(np.mean([r.peak_torque_fraction for r in results])),
            energy_j_mean=float(np.mean([r.energy_j for r in results])),
            real_time_factor_mean=(float(np.mean([r.real_time_factor for r in stepped]))
                                   if stepped else None),
            failures=failures, servo_off_joints=dict(sorted(servo_off_joints.items())))


def _versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for package in ("hrp2-ladder", "gymnasium", "mujoco", "pin", "proxsuite",
                    "stable-baselines3", "numpy"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "absent"
    return versions


def _make_policy(policy_spec: str | Callable[[Any], Policy], env,
                 plan_cache_dir: str | None) -> Policy:
    if not isinstance(policy_spec, str):
        return policy_spec(env)
    if policy_spec == "expert" and plan_cache_dir is not None:
        from expert.policy import PlanCache

        return load_policy(policy_spec, env, plan_cache=PlanCache(plan_cache_dir))
    return load_policy(policy_spec, env)


def _condition_episodes(job: tuple) -> list[EpisodeResult]:
    """Worker: the episodes of one condition over some seeds (one environment, one policy)."""
    condition, policy_spec, seeds, max_steps, plan_cache_dir, stop_after_give_up_s = job
    env = condition.make()
    policy = _make_policy(policy_spec, env, plan_cache_dir)
    results = [run_episode(env, policy, seed, max_steps=max_steps,
                           linger_after_policy_failure_s=stop_after_give_up_s)
               for seed in seeds]
    env.close()
    return results


def evaluate(policy_spec: str | Callable[[Any], Policy], suite: Suite, episodes: int, *,
             max_steps: int | None = None, workers: int = 1,
             plan_cache_dir: str | None = None, progress: bool = True,
             stop_after_give_up_s: float | None = None) -> dict[str, Any]:
    """Runs the policy over every condition of ``suite``, ``episodes`` seeds each.

    Args:
        policy_spec: a name :func:`ladder_env.policies.load_policy` knows, or a factory
            ``f(env) -> policy`` (then ``workers`` must be 1).
        max_steps: cut every episode after this many steps (a quick look; the report says so).
        workers: processes running episodes in parallel. A policy given by name runs each
            episode in a new process (spawned, one episode per process): the expert's climbs
            are bit for bit the same in a fresh process but not after other episodes in the
            same one (coal's distances part by 1e-13: see the README), so a seed's outcome
            does not depend on ``workers`` or on the seeds before it. A factory runs its
            episodes one after the other in this process.
        plan_cache_dir: the expert's plans are kept there as JSON, shared by the workers and
            by later runs.
        stop_after_give_up_s: end an episode this long [s] after the policy reports that it
            gave up (its ``failure`` attribute: the expert holding its contacts for good),
            instead of at the time limit: it can no longer succeed, and a fall or servo-off
            within that time still counts (None: run to the time limit; the report says).

    Returns:
        The report: the suite, the policy, per-condition summaries and every episode.
    """
    import multiprocessing

    from tqdm import tqdm

    for name, value in (("episodes", episodes), ("workers", workers)):
        if not isinstance(value, int) or value < 1:
            raise InvalidEnvOptionError(f"{name}={value!r} must be an integer >= 1")
    if stop_after_give_up_s is not None and not stop_after_give_up_s >= 0:
        raise InvalidEnvOptionError(f"stop_after_give_up_s={stop_after_give_up_s!r} must be "
                                    ">= 0 s or None")
    if workers > 1 and not isinstance(policy_spec, str):
        raise InvalidEnvOptionError("workers > 1 needs the policy by name (a factory does not "
                                    "cross processes)")
    report: dict[str, Any] = dict(
        report_version=REPORT_VERSION, suite=suite.describe(),
        policy=policy_spec if isinstance(policy_spec, str) else repr(policy_spec),
        episodes_per_condition=episodes, max_steps=max_steps,
        stop_after_give_up_s=stop_after_give_up_s, versions=_versions(), conditions=[])
    jobs = [(index, (condition, policy_spec, (seed,), max_steps, plan_cache_dir,
                     stop_after_give_up_s))
            for index, condition in enumerate(suite.conditions)
            for seed in range(condition.seed_base, condition.seed_base + episodes)]
    results: dict[int, list[EpisodeResult]] = {i: [] for i in range(len(suite.conditions))}
    with tqdm(total=len(jobs), desc=f"bench {suite.name}", unit="episode",
              disable=not progress) as bar:
        if not isinstance(policy_spec, str):
            for index, job in jobs:
                bar.set_postfix_str(f"{job[0].name} seed {job[2][0]}")
                results[index] += _condition_episodes(job)
                bar.update(1)
        else:
            # maxtasksperchild=1: every episode starts in a fresh interpreter.
            with multiprocessing.get_context("spawn").Pool(workers, maxtasksperchild=1) as pool:
                done = pool.imap(_condition_episodes, [job for _, job in jobs])
                for (index, _), episode_results in zip(jobs, done):
                    results[index] += episode_results
                    bar.update(1)
    for index, condition in enumerate(suite.conditions):
        summary = ConditionSummary.of(condition, results[index])
        report["conditions"].append(dict(condition=condition.describe(),
                                          summary=summary.__dict__,
                                          episodes=[r.to_dict() for r in results[index]]))
    return report


def markdown_table(report: dict[str, Any]) -> str:
    """The report's summaries as a markdown table."""
    lines = [f"Suite `{report['suite']['name']}`, policy `{report['policy']}`, "
             f"{report['episodes_per_condition']} episodes per condition"
             + (f", cut at {report['max_steps']} steps" if report["max_steps"] else "")
             + (f", ended {report['stop_after_give_up_s']:g} s after the policy gave up"
                if report.get("stop_after_give_up_s") is not None else "") + ".",
             "",
             "| condition | success | 95% CI | rungs | s/rung | falls | servo-offs | "
             "grasp losses | peak torque | energy [J] | RTF |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for entry in report["conditions"]:
        s = entry["summary"]
        low, high = s["success_ci95"]
        per_rung = "-" if s["seconds_per_rung_mean"] is None else f"{s['seconds_per_rung_mean']:.1f}"
        rtf = "-" if s["real_time_factor_mean"] is None else f"{s['real_time_factor_mean']:.2f}"
        lines.append(
            f"| {s['name']} | {100 * s['success_rate']:.0f}% | {100 * low:.0f}-{100 * high:.0f}% "
            f"| {s['rungs_climbed_mean']:.2f} | {per_rung} | {s['falls']} | {s['servo_offs']} "
            f"| {s['grasp_losses']} | {100 * s['peak_torque_fraction_max']:.0f}% "
            f"| {s['energy_j_mean']:.0f} | {rtf} |")
    failures = [f"- {e['summary']['name']}: " + ", ".join(f"{k} x{v}" for k, v in
                                                           e["summary"]["failures"].items())
                for e in report["conditions"] if e["summary"]["failures"]]
    if failures:
        lines += ["", "Why episodes failed:", *failures]
    switched_off = [f"- {e['summary']['name']}: " + ", ".join(
        f"{joint} x{count}" for joint, count in e["summary"]["servo_off_joints"].items())
        for e in report["conditions"] if e["summary"].get("servo_off_joints")]
    if switched_off:
        lines += ["", "Servos switched off (episodes per joint):", *switched_off]
    lines += ["", "Episodes:", "", "| condition | seed | success | rungs | simulated [s] | end |",
              "|---|---|---|---|---|---|"]
    for entry in report["conditions"]:
        for episode in entry["episodes"]:
            lines.append(f"| {entry['summary']['name']} | {episode['seed']} "
                         f"| {'yes' if episode['success'] else 'no'} "
                         f"| {episode['rungs_climbed']} | {episode['simulated_s']:.1f} "
                         f"| {_episode_end_cell(episode)} |")
    return "\n".join(lines) + "\n"


EPISODE_END_CHARS = 120  # a policy's reason cut to this in the markdown (whole in the JSON)


def end_reason(failure: str, policy_failure: str, truncated: bool) -> str:
    """Why an episode that did not succeed ended: the environment's failure (a fall, a
    servo-off), else the policy's reason for giving up ("policy: ..."), else "time_limit",
    else "none" (the harness's cut)."""
    if failure != "none":
        return failure
    if policy_failure:
        return f"policy: {policy_failure}"
    return "time_limit" if truncated else "none"


def _episode_end_cell(episode: dict[str, Any]) -> str:
    """How an episode ended, for a markdown cell: "success" or its :func:`end_reason`."""
    if episode["success"]:
        return "success"
    reason = end_reason(episode["failure"], episode["policy_failure"], episode["truncated"])
    reason = reason.replace("|", "/")
    return reason if len(reason) <= EPISODE_END_CHARS else reason[:EPISODE_END_CHARS] + "..."


def plot_success_against_ladder(report: dict[str, Any], path: Path) -> None:
    """Success against rung pitch and clear width, one marker per episode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for entry in report["conditions"]:
        episodes = entry["episodes"]
        success = np.array([e["success"] for e in episodes], float)
        jitter = np.linspace(-0.03, 0.03, len(episodes))
        for axis, key, unit in ((axes[0], "pitch", "rung pitch [m]"),
                                (axes[1], "clear_width", "clear width [m]")):
            axis.scatter([e["ladder"][key] for e in episodes], success + jitter, s=12,
                         label=entry["summary"]["name"], alpha=0.7)
            axis.set_xlabel(unit)
    axes[0].set_ylabel("success (1) / failure (0)")
    axes[0].set_yticks([0, 1])
    axes[1].legend(fontsize=7, loc="center right")
    figure.suptitle(f"{report['suite']['name']}: {report['policy']}")
    figure.tight_layout()
    write_atomically(path, lambda tmp: figure.savefig(tmp, dpi=100, format=path.suffix[1:]))
    plt.close(figure)


def write_report(report: dict[str, Any], out_dir: Path) -> dict[str, Path]:
    """Writes results.json, results.md and success_vs_ladder.png into ``out_dir``."""
    out_dir = Path(out_dir)
    paths = dict(json=out_dir / "results.json", markdown=out_dir / "results.md",
                 plot=out_dir / "success_vs_ladder.png")
    write_atomically(paths["json"], lambda tmp: tmp.write_text(
        json.dumps(report, indent=1, default=_jsonable)))
    write_atomically(paths["markdown"], lambda tmp: tmp.write_text(markdown_table(report)))
    plot_success_against_ladder(report, paths["plot"])
    return paths


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return repr(value)
