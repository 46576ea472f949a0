"""Versioned evaluation suites: which environments, options, perturbations and seeds a
benchmark runs. A suite's name ends in its version (``-v0``); changing what a suite runs means a
new version, so figures measured on one version stay comparable.

A suite is a list of :class:`Condition`; each is evaluated over the seeds
``seed_base, seed_base + 1, ...`` (as many as the benchmark's ``episodes``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym

from ladder_env.perturbations import Push, PushWrapper
from ladder_env.randomization import Randomization
from models.errors import InvalidEnvOptionError

GRIPPERS = ("firm", "hrp2_2014")
TASK_IDS = ("LadderMount-v0", "LadderClimb-v0", "LadderDescend-v0", "LadderToScaffold-v0",
            "InclinedLadderClimb-v0")

# One perturbation at a time, everything else nominal.
_NOTHING_RANDOM = Randomization(ladder=False, friction_scale=None,
                                ankle_stiffness_nm_per_rad=None, grip_strength_scale=None,
                                link_mass_scale=None, sensor_noise=False,
                                initial_posture_noise_rad=None)


@dataclass(frozen=True)
class Condition:
    """One environment set-up of a suite.

    Attributes:
        name: unique in its suite.
        env_id: a registered id.
        options: ``gym.make`` keyword arguments (gripper, randomize, ankle_stiffness, ...).
        push: a push on the waist (None: none).
        seed_base: the first seed.
    """

    name: str
    env_id: str
    options: dict[str, Any] = field(default_factory=dict)
    push: Push | None = None
    seed_base: int = 0

    def make(self, **overrides) -> gym.Env:
        import ladder_env  # noqa: F401  (registers the environments)

        env = gym.make(self.env_id, **{**self.options, **overrides})
        return PushWrapper(env, self.push) if self.push is not None else env

    def describe(self) -> dict[str, Any]:
        """A JSON-able description."""
        options = {key: (repr(value) if isinstance(value, Randomization) else value)
                   for key, value in self.options.items()}
        push = None if self.push is None else dict(force_n=self.push.force_n,
                                                   start_s=self.push.start_s,
                                                   duration_s=self.push.duration_s)
        return dict(name=self.name, env_id=self.env_id, options=options, push=push,
                    seed_base=self.seed_base)


@dataclass(frozen=True)
class Suite:
    name: str
    description: str
    conditions: tuple[Condition, ...]

    def describe(self) -> dict[str, Any]:
        return dict(name=self.name, description=self.description,
                    conditions=[c.describe() for c in self.conditions])

    def only(self, substring: str) -> Suite:
        """The condition named ``substring``, if one is; else those whose name contains it
        (``LadderClimb-v0/firm`` is one condition, not InclinedLadderClimb-v0/firm too). The
        suite's name records the choice."""
        chosen = tuple(c for c in self.conditions if substring == c.name) or tuple(
            c for c in self.conditions if substring in c.name)
        if not chosen:
            raise InvalidEnvOptionError(
                f"no condition of suite {self.name!r} matches {substring!r}; its conditions: "
                f"{[c.name for c in self.conditions]}")
        return Suite(f"{self.name}[{substring}]", self.description, chosen)


def _tasks_suite() -> Suite:
    conditions = tuple(Condition(f"{env_id}/{gripper}", env_id,
                                 dict(gripper=gripper, randomize=True), seed_base=1000)
                       for env_id in TASK_IDS for gripper in GRIPPERS)
    return Suite("tasks-v0", "every task with both gripper presets, randomize=True (the "
                 "expert's success targets)", conditions)


def _perturbed_suite() -> Suite:
    base = Condition("", "LadderClimb-v0", dict(gripper="firm"), seed_base=2000)

    def only(**perturbation) -> Randomization:
        return replace(_NOTHING_RANDOM, **perturbation)

    conditions = (
        replace(base, name="nominal"),
        replace(base, name="push_50N", push=Push(50.0)),
        replace(base, name="push_100N", push=Push(100.0)),
        replace(base, name="sensor_noise", options=dict(gripper="firm",
                                                        randomize=only(sensor_noise=True))),
        replace(base, name="weak_grip_0.6", options=dict(
            gripper="hrp2_2014", randomize=only(grip_strength_scale=(0.6, 0.6)))),
        replace(base, name="soft_ankles_400", options=dict(gripper="firm",
                                                           ankle_stiffness=400.0)),
        replace(base, name="stiff_ankles_5000", options=dict(gripper="firm",
                                                             ankle_stiffness=5000.0)),
    )
    return Suite("perturbed-v0", "LadderClimb-v0 on the nominal iso14122 ladder under one "
                 "perturbation at a time", conditions)


SUITES: dict[str, Suite] = {suite.name: suite for suite in (
    Suite("smoke-v0", "one short check of every task, firm grippers, nominal ladders",
          tuple(Condition(env_id, env_id, dict(gripper="firm")) for env_id in TASK_IDS)),
    _tasks_suite(),
    Suite("iso14122-v0", "LadderClimb-v0 over the iso14122 ladder distribution, both grippers",
          tuple(Condition(f"LadderClimb-v0/{gripper}", "LadderClimb-v0",
                          dict(gripper=gripper, randomize=True), seed_base=3000)
                for gripper in GRIPPERS)),
    _perturbed_suite(),
)}


def get_suite(name: str) -> Suite:
    try:
        return SUITES[name]
    except KeyError:
        raise InvalidEnvOptionError(f"suite {name!r}; allowed: {sorted(SUITES)}") from None
