"""Perturbations an evaluation applies on top of an environment: pushes on the waist.

The other perturbations of the suites (sensor noise, weaker grips, stiffer or softer ankles)
are environment options (``randomize=Randomization(...)``, ``ankle_stiffness=``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from models.errors import InvalidEnvOptionError


@dataclass(frozen=True)
class Push:
    """A horizontal force on the waist, constant over ``duration_s`` from ``start_s``.

    The direction in the horizontal plane is drawn per episode from the reset's seed (uniform
    over the circle), so a seed gives the same push every time.

    Attributes:
        force_n: its magnitude [N].
        start_s: when it starts [s of simulated time after the reset].
        duration_s: how long it lasts [s].
    """

    force_n: float
    start_s: float = 2.0
    duration_s: float = 0.2

    def __post_init__(self) -> None:
        for name in ("force_n", "start_s", "duration_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidEnvOptionError(f"Push.{name} = {value!r} must be finite and >= 0")


class PushWrapper(gym.Wrapper):
    """Applies a :class:`Push` to the waist body (MuJoCo's ``xfrc_applied``, world frame)."""

    def __init__(self, env: gym.Env, push: Push) -> None:
        super().__init__(env)
        self.push = push
        self._waist = env.unwrapped.model.body("waist").id
        self.direction = np.array([1.0, 0.0, 0.0])

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        # A generator of its own: the environment's stream stays what it is without the push.
        rng = np.random.default_rng(None if seed is None else [seed, 0x9054])
        angle = rng.uniform(0.0, 2.0 * np.pi)
        self.direction = np.array([np.cos(angle), np.sin(angle), 0.0])
        self.env.unwrapped.data.xfrc_applied[self._waist] = 0.0
        info["push_direction"] = self.direction.copy()
        return obs, info

    def step(self, action):
        sim = self.env.unwrapped
        t = sim.data.time
        active = self.push.start_s <= t < self.push.start_s + self.push.duration_s
        sim.data.xfrc_applied[self._waist, :3] = self.push.force_n * self.direction * active
        obs, reward, terminated, truncated, info = self.env.step(action)
        info["push_active"] = bool(active)
        return obs, reward, terminated, truncated, info
