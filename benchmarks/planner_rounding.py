"""How much the expert's plan depends on the last bits of its start posture.

    python benchmarks/planner_rounding.py [--env LadderClimb-v0] [--starts 4] [--eps 1e-9]
                                          [--target-rung N] [--budget N]

The expert plans from half-sitting. Another machine's vectorized loops round differently, so
its plan starts from a posture that differs in the last bits. This script plans the task's
default ladder (firm clamps, the expert's settings) from half-sitting and from ``--starts``
postures moved by about ``--eps`` rad (Gaussian, body joints only), each in a fresh process
(`expert.plan_process`), and prints per start: the outcome, the SQP iterations as the budget
counts them (`Plan.sqp_iterations`), the wall time and the largest posture difference from
the unmoved plan. A healthy plan spends the same iterations from every start and its postures
differ by about the solver's tolerance; a plan that hangs on a degenerate constraint needs
repairs whose cost and outcome change with the start (before the soles' stringer clearance
was set apart from their edge margin, the climb to rung 2 spent 1716 to 2577 iterations and
one machine ran out of its 5000).

``--budget`` replaces the expert's budget of SQP iterations (0: none), to see how far a
failing plan would go.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import ladder_env  # noqa: F401
from expert.plan_process import plan_climb_in_fresh_process
from expert.policy import ExpertPolicy
from models.errors import LadderClimbError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="LadderClimb-v0", help="registered environment id")
    parser.add_argument("--starts", type=int, default=4, help="moved starts besides the unmoved")
    parser.add_argument("--eps", type=float, default=1e-9, help="start posture noise [rad]")
    parser.add_argument("--target-rung", type=int, default=None,
                        help="rung the feet climb to (default: the task's)")
    parser.add_argument("--budget", type=int, default=None,
                        help="SQP iteration budget in place of the expert's (0: none)")
    args = parser.parse_args()
    if args.starts < 1 or not args.eps > 0:
        parser.error(f"--starts {args.starts} must be >= 1 and --eps {args.eps} > 0")

    env = gym.make(args.env, gripper="firm")
    _, info = env.reset(seed=0)
    ladder = info["ladder"]
    request = ExpertPolicy(env).planning_request(ladder, args.target_rung)
    env.close()
    if args.budget is not None:
        request["settings"] = dataclasses.replace(
            request["settings"], max_total_iterations=args.budget or None)
    q_start = request["q_start"]
    rng = np.random.default_rng(0)
    body = np.arange(q_start.size) >= 7
    starts = [q_start] + [q_start + args.eps * rng.standard_normal(q_start.size) * body
                          for _ in range(args.starts)]

    print(f"{args.env}, default ladder, firm clamps, target rung "
          f"{request['target_rung'] or 'the landing'}; starts moved by {args.eps:g} rad")
    rows, reference = [], None
    for index, start in enumerate(tqdm(starts, desc="plans", unit="plan")):
        began = time.perf_counter()
        try:
            plan = plan_climb_in_fresh_process(ladder=ladder, **{**request, "q_start": start})
        except LadderClimbError as error:
            rows.append((index, f"failed: {type(error).__name__}: {str(error)[:90]}", None,
                         time.perf_counter() - began, None))
            continue
        wall = time.perf_counter() - began
        if index == 0:
            reference = plan
        difference = None
        if reference is not None and len(plan) == len(reference):
            difference = max(float(np.max(np.abs(a.q - b.q)))
                             for a, b in zip(plan.stances, reference.stances))
        rows.append((index, f"planned, {len(plan)} stances", plan.sqp_iterations, wall,
                     difference))

    print("\n| start | outcome | SQP iterations | wall [s] | largest difference from start 0 |")
    print("|---|---|---|---|---|")
    for index, outcome, iterations, wall, difference in rows:
        print(f"| {'unmoved' if index == 0 else index} | {outcome} | "
              f"{'-' if iterations is None else iterations} | {wall:.1f} | "
              f"{'-' if difference is None else f'{difference:.1e}'} |")
    spent = [row[2] for row in rows if row[2] is not None]
    if spent:
        print(f"\nSQP iterations: {min(spent)} to {max(spent)} over {len(spent)} plans "
              f"(largest / smallest {max(spent) / min(spent):.2f}); "
              f"{len(rows) - len(spent)} of {len(rows)} starts failed")


if __name__ == "__main__":
    main()
