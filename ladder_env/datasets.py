"""Demonstration datasets: a policy (the expert by default) run in an environment of the suite
and recorded as a Minari dataset (``minari.DataCollector``, HDF5).

    ladder-climb collect --env LadderClimb-v0 --episodes 20 --out datasets/climb-expert

What a dataset holds, beyond Minari's observations, actions, rewards, terminations and
truncations:

- per step, in ``infos``: ``policy_state`` (the expert's climbing state that chose the action,
  e.g. ``transfer_left_hand``), ``is_success``, ``failure`` and ``time`` [s];
- per episode (``dataset.storage.get_episode_metadata``): ``seed``, ``ladder`` (the episode's
  LadderSpec as JSON), ``success``, ``failure`` and ``policy_failure``;
- in the dataset's metadata: the env spec (Minari's), ``requirements`` (the exact package
  versions), and ``ladder_climb`` (JSON: the policy, the env id and options, the seeds).

Episodes run in worker processes, each recording into a private part; the parts are merged
into the final dataset (keeping only the successful episodes with ``only_successful``) in a
temporary folder that takes the output's name at the very end: an interrupted run leaves no
dataset, corrupt or partial.

A dataset loads with :func:`load_dataset` (by path), or ``minari.load_dataset(id)`` when
written under ``$MINARI_DATASETS_PATH/<id>``.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import shutil
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ladder_env.files import replace_directory_atomically
from models.errors import InvalidEnvOptionError

DATASET_NAMESPACE = "ladder"
PACKAGES = ("hrp2-ladder", "gymnasium", "mujoco", "dm-control", "pin", "proxsuite", "numpy",
            "minari")


def dataset_id_for(env_id: str, policy: str) -> str:
    """Minari's id of a dataset: ``ladder/<env name>-<policy>-v0``."""
    env_name = env_id.split("-v")[0].lower()
    policy_name = Path(policy).stem.replace(":", "-").replace(".", "-").replace("_", "-")
    return f"{DATASET_NAMESPACE}/{env_name}-{policy_name}-v0"


def requirements() -> list[str]:
    """The exact versions of the packages that make the episodes what they are."""
    found = []
    for package in PACKAGES:
        try:
            found.append(f"{package}=={metadata.version(package)}")
        except metadata.PackageNotFoundError:
            pass
    return found


@dataclass(frozen=True)
class CollectionJob:
    """What one worker records."""

    env_id: str
    env_options: dict
    policy: str
    seeds: tuple[int, ...]
    part_root: str  # the worker's MINARI_DATASETS_PATH
    progress_queue: Any = None  # receives 1 per finished episode


def _policy_state_callback(state_source: dict):
    """A StepDataCallback class recording, per step, the policy's state and the verdict (the
    DataCollector instantiates the class itself, hence the closure)."""
    from minari.data_collector.callbacks import StepDataCallback

    class PolicyStateStepData(StepDataCallback):
        def __call__(self, env, **kwargs):
            data = super().__call__(env, **kwargs)
            info = data["info"]
            policy = state_source.get("policy")
            data["info"] = dict(
                policy_state=str(getattr(policy, "state_name", "") or ""),
                is_success=bool(info["is_success"]),
                failure=str(info["failure"]),
                time=np.float64(info["time"]))
            return data

    return PolicyStateStepData


def _record_part(job: CollectionJob) -> list[dict]:
    """Worker: records ``job.seeds`` into a Minari dataset under ``job.part_root``; returns
    each episode's summary."""
    previous_root = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = job.part_root
    try:
        return _record_episodes(job)
    finally:
        if previous_root is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous_root


def _record_episodes(job: CollectionJob) -> list[dict]:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym
    from minari import DataCollector

    import ladder_env  # noqa: F401
    from ladder_env.policies import load_policy

    state_source: dict = {}
    env = DataCollector(gym.make(job.env_id, **job.env_options),
                        step_data_callback=_policy_state_callback(state_source),
                        record_infos=True)
    policy = load_policy(job.policy, env)
    state_source["policy"] = policy
    summaries = []
    for seed in job.seeds:
        obs, info = env.reset(seed=seed)
        policy.reset(obs, info)
        ladder = info["ladder"].to_dict()
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
        summaries.append(dict(seed=seed, ladder=json.dumps(ladder, sort_keys=True),
                              success=bool(info["is_success"]), failure=str(info["failure"]),
                              policy_failure=str(getattr(policy, "failure", "") or "")))
        if job.progress_queue is not None:
            job.progress_queue.put(1)
    with warnings.catch_warnings():  # a part is private: no author nor code link to give
        warnings.simplefilter("ignore", UserWarning)
        env.create_dataset(dataset_id=f"{DATASET_NAMESPACE}/part-v0", algorithm_name=job.policy,
                           eval_env=env.spec, description="one worker's part of a collection")
    env.close()
    return summaries


def _merge(part_roots: list[str], summaries: list[dict], keep: Callable[[dict], bool],
           dataset_id: str, env_spec, description: str, extra_metadata: dict,
           target: Path) -> int:
    """Writes the kept episodes of the parts as dataset ``dataset_id`` into ``target``;
    returns how many were kept."""
    from minari import MinariDataset, create_dataset_from_buffers
    from minari.data_collector import EpisodeBuffer

    buffers, kept = [], []
    summary_index = 0
    for root in part_roots:
        part = MinariDataset(Path(root) / DATASET_NAMESPACE / "part-v0" / "data")
        storage = part.storage
        indices = range(storage.total_episodes)
        for episode, episode_metadata in zip(storage.get_episodes(indices),
                                             storage.get_episode_metadata(indices)):
            summary = summaries[summary_index]
            summary_index += 1
            if episode_metadata.get("seed") != summary["seed"]:
                raise RuntimeError(f"part {root}: episode seed {episode_metadata.get('seed')} "
                                   f"is not the summary's {summary['seed']}")
            if not keep(summary):
                continue
            buffers.append(EpisodeBuffer(
                seed=summary["seed"], observations=episode["observations"],
                actions=episode["actions"], rewards=episode["rewards"],
                terminations=episode["terminations"], truncations=episode["truncations"],
                infos=episode.get("infos")))
            kept.append(summary)
    if not buffers:
        return 0
    # Seed order, whatever the workers' split: the same collection gives the same dataset.
    order = np.argsort([s["seed"] for s in kept], kind="stable")
    buffers, kept = [buffers[i] for i in order], [kept[i] for i in order]
    previous_root = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(target.parent / ".minari-root")
    try:
        with warnings.catch_warnings():
            # Minari asks for a link to the code and an e-mail; the requirements pin the code.
            warnings.filterwarnings("ignore", message=r"`(code_permalink|author_email)` is")
            dataset = create_dataset_from_buffers(
                dataset_id, buffers, env=env_spec, algorithm_name=extra_metadata["policy"],
                author=extra_metadata["author"], eval_env=env_spec, description=description,
                requirements=requirements(), data_format="hdf5")
        dataset.storage.update_metadata({"ladder_climb": json.dumps(extra_metadata)})
        dataset.storage.update_episode_metadata(
            [dict(ladder=s["ladder"], success=s["success"], failure=s["failure"],
                  policy_failure=s["policy_failure"]) for s in kept])
        source = target.parent / ".minari-root" / dataset_id
        for child in source.iterdir():
            shutil.move(str(child), target / child.name)
    finally:
        shutil.rmtree(target.parent / ".minari-root", ignore_errors=True)
        if previous_root is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous_root
    return len(kept)


def collect(env_id: str, episodes: int, out: str | os.PathLike, *, policy: str = "expert",
            env_options: dict | None = None, seed: int = 0, workers: int = 1,
            only_successful: bool = False, progress: bool = True,
            author: str | None = None) -> dict[str, Any]:
    """Records ``episodes`` episodes (seeds ``seed, seed + 1, ...``) of ``policy`` in
    ``env_id`` as a Minari dataset in the folder ``out`` (replaced if it exists).

    Returns:
        A summary: the dataset id, its path, the episodes run and kept, the successes.

    Raises:
        InvalidEnvOptionError: bad episodes, workers or env id; no episode to keep.
    """
    import gymnasium as gym
    from tqdm import tqdm

    import ladder_env

    if env_id not in ladder_env.ENV_IDS:
        raise InvalidEnvOptionError(f"env {env_id!r}; allowed: {sorted(ladder_env.ENV_IDS)}")
    for name, value in (("episodes", episodes), ("workers", workers)):
        if not isinstance(value, int) or value < 1:
            raise InvalidEnvOptionError(f"{name}={value!r} must be an integer >= 1")
    env_options = dict(env_options or {})
    probe = gym.make(env_id, **env_options)  # checks the options, and gives the env spec
    env_spec = probe.spec
    probe.close()
    out = Path(out)
    seeds = list(range(seed, seed + episodes))
    workers = min(workers, episodes)
    dataset_id = dataset_id_for(env_id, policy)
    scratch = Path(tempfile.mkdtemp(dir=out.parent if out.parent.exists() else None,
                                    prefix=f".{out.name}-parts-"))
    try:
        part_roots = [str(scratch / f"worker_{k}") for k in range(workers)]
        context = multiprocessing.get_context("spawn")
        manager = context.Manager() if workers > 1 else None
        queue = manager.Queue() if manager else None
        jobs = [CollectionJob(env_id, env_options, policy, tuple(seeds[k::workers]),
                              part_roots[k], queue) for k in range(workers)]
        with tqdm(total=episodes, desc=f"collect {env_id}", unit="episode",
                  disable=not progress) as bar:
            if workers == 1:
                results = [_run_with_bar(jobs[0], bar)]
            else:
                with context.Pool(workers) as pool:
                    pending = pool.map_async(_record_part, jobs)
                    done = 0
                    while done < episodes:
                        queue.get()
                        done += 1
                        bar.update(1)
                    results = pending.get()
                manager.shutdown()
        summaries = [s for part in results for s in part]
        keep = (lambda s: s["success"]) if only_successful else (lambda s: True)
        extra = dict(policy=policy, author=author or "hrp2-ladder's ladder-climb collect",
                     env_id=env_id, env_options=_jsonable_options(env_options),
                     seeds=seeds, only_successful=only_successful)
        description = (f"{policy} policy in {env_id} ({env_options or 'default options'}), "
                       f"seeds {seeds[0]}..{seeds[-1]}"
                       + (", successful episodes only" if only_successful else ""))
        kept = 0

        def write(target: Path) -> None:
            nonlocal kept
            kept = _merge(part_roots, summaries, keep, dataset_id, env_spec, description,
                          extra, target)
            if kept == 0:
                raise InvalidEnvOptionError(
                    f"no episode to keep: 0 of {episodes} succeeded (only_successful=True)")

        replace_directory_atomically(out, write)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return dict(dataset_id=dataset_id, path=str(out), episodes=episodes, kept=kept,
                successes=sum(s["success"] for s in summaries),
                failures=sorted({s["failure"] for s in summaries if not s["success"]}))


def _run_with_bar(job: CollectionJob, bar) -> list[dict]:
    """One worker in this process, updating ``bar`` itself."""

    class BarQueue:
        def put(self, n: int) -> None:
            bar.update(n)

    return _record_part(replace(job, progress_queue=BarQueue()))


def _jsonable_options(options: dict) -> dict:
    return {key: value if isinstance(value, (str, int, float, bool, type(None))) else repr(value)
            for key, value in options.items()}


def load_dataset(path: str | os.PathLike):
    """The Minari dataset in the folder ``path`` (written by :func:`collect`)."""
    from minari import MinariDataset

    data = Path(path) / "data"
    if not data.is_dir():
        raise InvalidEnvOptionError(f"{path}: not a dataset folder (no {data})")
    return MinariDataset(data)
