"""The expert's success rates on the suite, against the targets of issue 5, with its climbing
speed and the real-time factor of whole episodes (expert included).

    python benchmarks/expert_success.py [--suite tasks-v0] [--episodes 50] [--workers 2]
                                        [--plan-cache out/plans] [--out out/expert_success]

It runs the benchmark harness (``ladder-climb bench --policy expert``) and prints, per
condition: success rate with its 95 % Wilson interval, the target, rungs climbed, seconds per
rung, the real-time factor (simulated seconds per wall-clock second), and why episodes failed.
The targets: >= 95 % on every task with the firm grippers, >= 80 % with hrp2_2014, >= 90 % on
LadderClimb-v0 over the iso14122 distribution (suite iso14122-v0).
"""

from __future__ import annotations

import argparse
import os
import pathlib

from ladder_env.benchmark import evaluate, markdown_table, write_report
from ladder_env.suites import get_suite

# An expert in its safe hold can no longer succeed: its episode ends this long after it gave
# up (a fall or servo-off meanwhile still counts) instead of at the climbing tasks' 360-900 s
# time limits, which took a held episode 8 minutes of wall time.
STOP_AFTER_GIVE_UP_S = 10.0


def target(suite_name: str, condition) -> float:
    """The issue's success target for a condition."""
    if suite_name.startswith("iso14122-v0"):
        return 0.90
    return 0.95 if condition.options.get("gripper") == "firm" else 0.80


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--suite", default="tasks-v0")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--plan-cache", default="out/plans")
    parser.add_argument("--max-steps", type=int, default=None)
    parser.add_argument("--only", default=None,
                        help="the condition of this name, else those whose name contains this")
    parser.add_argument("--stop-after-give-up", type=float, default=STOP_AFTER_GIVE_UP_S,
                        metavar="S", help="end an episode S seconds after the expert gave up "
                        "(its safe hold; a negative value: run to the time limit)")
    parser.add_argument("--out", default="out/expert_success")
    args = parser.parse_args()
    suite = get_suite(args.suite)
    if args.only is not None:
        suite = suite.only(args.only)
    stop = args.stop_after_give_up if args.stop_after_give_up >= 0 else None
    report = evaluate("expert", suite, args.episodes, workers=args.workers,
                      plan_cache_dir=args.plan_cache, max_steps=args.max_steps,
                      stop_after_give_up_s=stop)
    write_report(report, pathlib.Path(args.out))
    print(markdown_table(report))
    print("| condition | success | target | met | s/rung | RTF |")
    print("|---|---|---|---|---|---|")
    for condition, entry in zip(suite.conditions, report["conditions"]):
        s = entry["summary"]
        goal = target(suite.name, condition)
        per_rung = "-" if s["seconds_per_rung_mean"] is None else f"{s['seconds_per_rung_mean']:.1f}"
        rtf = "-" if s["real_time_factor_mean"] is None else f"{s['real_time_factor_mean']:.2f}"
        print(f"| {s['name']} | {100 * s['success_rate']:.0f}% | {100 * goal:.0f}% | "
              f"{'yes' if s['success_rate'] >= goal else 'no'} | {per_rung} | {rtf} |")
    print(f"report: {args.out}/results.json, results.md, success_vs_ladder.png")


if __name__ == "__main__":
    main()
