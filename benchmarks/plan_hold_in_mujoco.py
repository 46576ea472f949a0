"""How far a plan's postures move in MuJoCo when only the servos hold them.

    python benchmarks/plan_hold_in_mujoco.py [--seconds 2] [--plan PLAN.json]

Each posture of a plan (default: the iso14122 climb to rung 4 with the firm grippers), or with
``--transitions`` each transition posture (a limb placed but unloaded), is placed
in LadderClimb-v0's scene (firm grippers, no randomization) with its servos commanded to its
joint angles and the clamps shut, and simulated for ``--seconds``. Printed per stance: the
largest displacement [mm] of each contact's points (the plan's points on the sole or clamp),
any robot geom on the floor that the posture does not stand on it with, and, over all stances,
the largest friction-cone excess |f_t| - mu f_n [N] of the robot-ladder contacts, mu the
ladder's friction (``ladder_env.posture_hold``). The issue's target is under 5 mm for every
contact; this measures the gap between the planner's rigid model and the compliant robot
(ankle bushes, servo sag, clamp gaps) before any feedback.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np

import ladder_env  # noqa: F401
from expert.plan import Plan
from expert.planner import plan_climb
from ladder_env.posture_hold import hold_planned_posture
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--plan", help="a plan JSON file (default: plan the iso14122 climb)")
    parser.add_argument("--transitions", action="store_true",
                        help="hold the transition postures instead of the stances' postures")
    args = parser.parse_args()
    jaw_stop = GRIPPER_PRESETS["firm"].jaw_stop_rad
    plan = (Plan.load(args.plan) if args.plan else
            plan_climb(ladder_preset("iso14122"), jaw_stop_rad=jaw_stop, target_rung=4))
    env = gym.make("LadderClimb-v0", gripper="firm", ladder=plan.ladder)
    env.reset(seed=0)
    model = env.unwrapped.model
    worst = {3: [], 4: []}
    excesses = []
    postures = [(i, s.transition if args.transitions else s) for i, s in enumerate(plan.stances)]
    floor_touches = 0
    for index, stance in [(i, s) for i, s in postures if s is not None]:
        result = hold_planned_posture(model, plan, stance, args.seconds)
        excesses.append(result.cone_excess_n)
        worst.setdefault(len(stance.contacts), []).append(max(result.moved_m.values()))
        floor_touches += bool(result.floor_geoms)
        print(f"{index:3d} [{stance.stance}]: " + ", ".join(
            f"{limb} {value * 1e3:.1f}" for limb, value in result.moved_m.items()) + " mm"
            + (f"; on the floor: {', '.join(result.floor_geoms)}" if result.floor_geoms else ""))
    for count, values in sorted(worst.items()):
        if values:
            print(f"{count} contacts: {len(values)} stances, largest contact motion median "
                  f"{np.median(values) * 1e3:.1f} mm, max {np.max(values) * 1e3:.1f} mm; "
                  f"under 5 mm: {np.mean(np.array(values) < 5e-3):.0%}")
    print(f"largest cone excess over all robot-ladder contacts (the ladder's friction "
          f"{plan.ladder.friction:.2f}): {max(excesses):.1f} N")
    print(f"postures with a geom on the floor that the plan does not stand on it: {floor_touches}")
    env.close()


if __name__ == "__main__":
    main()
