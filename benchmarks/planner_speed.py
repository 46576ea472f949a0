"""Time of the multi-contact planner: per posture and for the whole plan of an 8-rung climb,
in the one-by-one and the global modes.

    python benchmarks/planner_speed.py [--rungs 8] [--no-global]

The ladder is the iso14122 preset's middle (pitch 0.2625 m, width 0.50 m, round 27 mm rungs),
made 4 rungs longer than the climb so the hands can hold above the feet; the plan goes from
standing on the floor until both feet stand on rung ``--rungs``, with the firm grippers' jaw
stop. Printed: the number of stances, the whole plan's wall time, the median and largest time
per posture and SQP iterations (one-by-one), the same for the transition postures (both
stances' contacts placed, the changed one unloaded), the checker's time, and for the global mode its
time and total cost against the one-by-one plan's (same run). Goal: a whole 8-rung plan in
under 10 s on this project's 2-core machine.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from expert.plan_checker import check_plan
from expert.planner import plan_climb
from expert.robot_model import RobotModel
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rungs", type=int, default=8, help="rung the feet climb to")
    parser.add_argument("--no-global", action="store_true", help="skip the global mode")
    args = parser.parse_args()
    ladder = ladder_preset("iso14122").replace(n_rungs=args.rungs + 4)
    jaw_stop = GRIPPER_PRESETS["firm"].jaw_stop_rad
    robot = RobotModel.load()

    started = time.perf_counter()
    plan = plan_climb(ladder, jaw_stop_rad=jaw_stop, target_rung=args.rungs, robot=robot)
    whole = time.perf_counter() - started
    per_posture = np.array([s.solve_time_ms for s in plan.stances])
    iterations = np.array([s.iterations for s in plan.stances])
    transitions = [s.transition for s in plan.stances if s.transition is not None]
    per_transition = np.array([t.solve_time_ms for t in transitions])
    started = time.perf_counter()
    report = check_plan(plan, robot)
    checking = time.perf_counter() - started
    print(f"{args.rungs}-rung climb on iso14122 (pitch {ladder.pitch} m): {len(plan)} stances")
    print(f"one-by-one: whole plan {whole:.2f} s (goal < 10 s); per posture median "
          f"{np.median(per_posture):.0f} ms, max {per_posture.max():.0f} ms; SQP iterations "
          f"median {np.median(iterations):.0f}, max {iterations.max()}; cost "
          f"{plan.total_cost:.3f}; checker {checking:.2f} s ({'passed' if report.passed else report})")
    print(f"  of which {len(transitions)} transition postures: median {np.median(per_transition):.0f}"
          f" ms, max {per_transition.max():.0f} ms, {per_transition.sum() / 1e3:.2f} s in all")
    if args.no_global:
        return
    started = time.perf_counter()
    global_plan = plan_climb(ladder, jaw_stop_rad=jaw_stop, target_rung=args.rungs,
                             mode="global", robot=robot)
    global_time = time.perf_counter() - started
    print(f"global (windows of 3, from the one-by-one plan): whole plan {global_time:.2f} s "
          f"({global_time / whole:.1f} x one-by-one); cost {global_plan.total_cost:.3f} "
          f"({global_plan.total_cost / plan.total_cost:.3f} x one-by-one)")


if __name__ == "__main__":
    main()
