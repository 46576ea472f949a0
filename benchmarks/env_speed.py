"""Steps per second of LadderClimb-v0 against Gymnasium's Humanoid-v5, measured in the same run.

    python benchmarks/env_speed.py [--steps 3000] [--repeats 3]

Both environments are stepped through ``gym.make`` (wrappers included) with a constant action
(LadderClimb: the half-sitting targets; Humanoid: zeros) and with random actions drawn from the
action space. An episode that ends is reset, and resets are not timed. Prints each figure (the best
of ``--repeats`` runs) and the ratio LadderClimb / Humanoid. Goal: a ratio of at least 0.5.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import ladder_env  # noqa: E402,F401


def steps_per_second(env: gym.Env, actions, n_steps: int, seed: int) -> float:
    env.reset(seed=seed)
    elapsed = 0.0
    for i in range(n_steps):
        action = actions(i)
        start = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(action)
        elapsed += time.perf_counter() - start
        if terminated or truncated:
            env.reset()
    return n_steps / elapsed


def measure(env_id: str, constant_action: np.ndarray, n_steps: int, repeats: int) -> dict:
    env = gym.make(env_id)
    env.action_space.seed(0)
    random_actions = [env.action_space.sample() for _ in range(n_steps)]
    results = {}
    for label, actions in (("constant", lambda i: constant_action),
                           ("random", lambda i: random_actions[i])):
        results[label] = max(steps_per_second(env, actions, n_steps, seed=r)
                             for r in range(repeats))
    env.close()
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    ladder = gym.make("LadderClimb-v0")
    ladder.reset(seed=0)
    hold = ladder.unwrapped.action_mapping.to_action(ladder.unwrapped.data.ctrl.copy())
    ladder.close()
    humanoid = gym.make("Humanoid-v5")
    zeros = np.zeros(humanoid.action_space.shape, dtype=humanoid.action_space.dtype)
    humanoid.close()

    ours = measure("LadderClimb-v0", hold, args.steps, args.repeats)
    theirs = measure("Humanoid-v5", zeros, args.steps, args.repeats)
    print(f"{'action':<10}{'LadderClimb-v0 [steps/s]':>26}{'Humanoid-v5 [steps/s]':>24}{'ratio':>8}")
    for label in ("constant", "random"):
        print(f"{label:<10}{ours[label]:>26.0f}{theirs[label]:>24.0f}"
              f"{ours[label] / theirs[label]:>8.2f}")
    print("LadderClimb-v0: one step = 5 ms of control (5 physics steps of 1 ms); "
          "Humanoid-v5: one step = 15 ms (5 physics steps of 3 ms).")


if __name__ == "__main__":
    main()
