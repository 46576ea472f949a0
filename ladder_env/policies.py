"""The policy interface the tools (demo, collect, bench) drive, and the policies they know.

A policy has ``reset(observation, info)`` (at each episode's start) and
``act(observation) -> action``. Any callable ``f(observation) -> action`` is adapted, and so is
a stable-baselines3 model (its deterministic ``predict``).

``load_policy(spec, env)`` understands:

- ``"expert"``: the seed paper's expert (:class:`expert.policy.ExpertPolicy`);
- ``"hold"``: every servo keeps its target from the episode's first observation;
- ``"random"``: uniform actions, seeded from the episode's reset;
- a path to a stable-baselines3 ``.zip`` model;
- ``"package.module:factory"``: ``factory(env)`` returns a policy or a callable.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from models.errors import InvalidEnvOptionError

SB3_ALGORITHMS = ("PPO", "SAC", "TD3", "A2C", "DDPG")
BUILTIN_POLICIES = ("expert", "hold", "random")


@runtime_checkable
class Policy(Protocol):
    def reset(self, observation: np.ndarray, info: dict) -> None: ...

    def act(self, observation: np.ndarray) -> np.ndarray: ...


class CallablePolicy:
    """A callable ``f(observation) -> action`` as a policy (its reset does nothing)."""

    def __init__(self, function: Callable[[np.ndarray], np.ndarray], name: str = "callable"):
        self.function = function
        self.name = name

    def reset(self, observation: np.ndarray, info: dict) -> None:
        reset = getattr(self.function, "reset", None)
        if callable(reset):
            reset(observation, info)

    def act(self, observation: np.ndarray) -> np.ndarray:
        return np.asarray(self.function(observation))


class HoldPolicy:
    """Keeps every servo at the target it had when the episode started."""

    name = "hold"

    def __init__(self, env) -> None:
        self.sim = env.unwrapped
        self.action = None

    def reset(self, observation: np.ndarray, info: dict) -> None:
        self.action = self.sim.action_mapping.to_action(self.sim.data.ctrl.copy())

    def act(self, observation: np.ndarray) -> np.ndarray:
        return self.action


class RandomPolicy:
    """Uniform random actions in the action space, drawn from a generator seeded by the
    episode's reset (the environment's own generator is left alone)."""

    name = "random"

    def __init__(self, env) -> None:
        self.space = env.action_space
        self.sim = env.unwrapped
        self.rng = np.random.default_rng(0)

    def reset(self, observation: np.ndarray, info: dict) -> None:
        self.rng = np.random.default_rng(self.sim.np_random.integers(2**63))

    def act(self, observation: np.ndarray) -> np.ndarray:
        low, high = self.space.low, self.space.high
        return self.rng.uniform(low, high).astype(self.space.dtype)


class StableBaselinesPolicy:
    """A stable-baselines3 model's deterministic action."""

    def __init__(self, model: Any, name: str) -> None:
        self.model = model
        self.name = name

    def reset(self, observation: np.ndarray, info: dict) -> None:
        pass

    def act(self, observation: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(observation, deterministic=True)
        return action


def load_stable_baselines(path: Path, algorithm: str | None = None):
    """Loads a stable-baselines3 model file, with ``algorithm`` or the first that loads it."""
    import stable_baselines3

    names = (algorithm,) if algorithm else SB3_ALGORITHMS
    errors = []
    for name in names:
        if not hasattr(stable_baselines3, name):
            raise InvalidEnvOptionError(f"algorithm {name!r}; allowed: {SB3_ALGORITHMS}")
        try:
            return getattr(stable_baselines3, name).load(path, device="cpu")
        except Exception as error:  # noqa: BLE001 (a model of another algorithm)
            errors.append(f"{name}: {error}")
    raise InvalidEnvOptionError(f"{path}: not a stable-baselines3 model of "
                                f"{list(names)}:\n" + "\n".join(errors))


def as_policy(candidate: Any, name: str = "callable") -> Policy:
    """A policy object, an SB3 model or a callable -> a policy."""
    if isinstance(candidate, Policy):
        return candidate
    if hasattr(candidate, "predict") and hasattr(candidate, "policy"):
        return StableBaselinesPolicy(candidate, name)
    if callable(candidate):
        return CallablePolicy(candidate, name)
    raise InvalidEnvOptionError(f"{candidate!r} is not a policy: it needs act(observation) "
                                "and reset(observation, info), or to be callable")


def load_policy(spec: str, env, *, algorithm: str | None = None, **expert_options) -> Policy:
    """The policy ``spec`` names, for ``env`` (see the module's docstring)."""
    if spec == "expert":
        from expert.policy import ExpertPolicy

        return ExpertPolicy(env, **expert_options)
    if spec == "hold":
        return HoldPolicy(env)
    if spec == "random":
        return RandomPolicy(env)
    path = Path(spec)
    if path.suffix == ".zip" or path.exists():
        if not path.exists():
            raise InvalidEnvOptionError(f"policy file {spec!r} does not exist")
        return StableBaselinesPolicy(load_stable_baselines(path, algorithm), path.stem)
    if ":" in spec:
        module_name, _, attribute = spec.partition(":")
        try:
            factory = getattr(importlib.import_module(module_name), attribute)
        except (ImportError, AttributeError) as error:
            raise InvalidEnvOptionError(f"policy {spec!r}: {error}") from None
        return as_policy(factory(env), name=spec)
    raise InvalidEnvOptionError(
        f"policy {spec!r}; allowed: {BUILTIN_POLICIES}, a stable-baselines3 .zip file, or "
        "'module:factory'")
