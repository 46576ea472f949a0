"""Policies the tool tests load by name ("policies_for_tests:factory")."""

from __future__ import annotations

import numpy as np

from ladder_env.policies import HoldPolicy

INTERRUPT_AFTER_STEPS = 30


class InterruptingPolicy:
    """Holds the start posture, then raises KeyboardInterrupt (a user's Ctrl-C) mid-episode."""

    def __init__(self, env) -> None:
        self.sim = env.unwrapped
        self.steps = 0

    def reset(self, observation: np.ndarray, info: dict) -> None:
        self.hold = self.sim.action_mapping.to_action(self.sim.data.ctrl.copy())

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.steps += 1
        if self.steps > INTERRUPT_AFTER_STEPS:
            raise KeyboardInterrupt
        return self.hold


def interrupting(env) -> InterruptingPolicy:
    return InterruptingPolicy(env)


def zeros(env):
    """A plain callable: the zero action (every servo at its range's centre)."""
    return lambda observation: np.zeros(env.action_space.shape, env.action_space.dtype)


_episodes_in_this_process = 0


class EpisodeCountingPolicy(HoldPolicy):
    """Holds the start posture and gives up at once, its ``failure`` naming how many episodes
    its process has started (any policy object's): which episodes shared a process."""

    def __init__(self, env) -> None:
        super().__init__(env)
        self.failure = ""

    def reset(self, observation: np.ndarray, info: dict) -> None:
        global _episodes_in_this_process
        _episodes_in_this_process += 1
        self.failure = f"episode {_episodes_in_this_process} of its process"
        super().reset(observation, info)


def episode_counting(env) -> EpisodeCountingPolicy:
    return EpisodeCountingPolicy(env)
