"""How far a plan's postures move in MuJoCo when only the servos hold them.

    python benchmarks/plan_hold_in_mujoco.py [--seconds 2] [--plan PLAN.json]

Each posture of a plan (default: the iso14122 climb to rung 4 with the firm grippers), or with
``--transitions`` each transition posture (a limb placed but unloaded), is placed
in LadderClimb-v0's scene (firm grippers, no randomization) with its servos commanded to its
joint angles and the clamps shut, and simulated for ``--seconds``. Printed per stance: the
largest displacement [mm] of each contact's points (the plan's points on the sole or clamp) and,
over all stances, the largest friction-cone excess |f_t| - mu f_n [N] of the robot-ladder
contacts. The issue's target is under 5 mm for every contact; this measures the gap between
the planner's rigid model and the compliant robot (ankle bushes, servo sag, clamp gaps) before
any feedback.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import mujoco
import numpy as np

import ladder_env  # noqa: F401
from expert.plan import Plan
from expert.planner import plan_climb
from ladder_env.initial_posture import planned_qpos
from models.hrp2 import GRIPPER_JOINTS, GRIPPER_PRESETS
from models.ladder_spec import LADDER_BODY, ladder_preset

FRAME_SITES = {"right_foot": "r_sole", "left_foot": "l_sole", "right_hand": "r_gripper",
               "left_hand": "l_gripper"}


def contact_points(model, data, stance):
    points = {}
    for contact in stance.contacts:
        site = model.site(FRAME_SITES[contact.limb]).id
        rotation = data.site_xmat[site].reshape(3, 3)
        points[contact.limb] = contact.points_in_frame @ rotation.T + data.site_xpos[site]
    return points


def hold(model, plan, stance, seconds):
    data = mujoco.MjData(model)
    data.qpos[:] = planned_qpos(model, plan.joint_names, stance.q, plan.jaw_stop_rad)
    data.ctrl[:] = data.qpos[model.jnt_qposadr[model.actuator_trnid[:, 0]]]
    for name in GRIPPER_JOINTS:
        actuator = model.actuator(name).id
        data.ctrl[actuator] = model.actuator_ctrlrange[actuator, 0]
    mujoco.mj_forward(model, data)
    ladder = model.body(LADDER_BODY).id
    on_ladder = model.body_rootid[model.geom_bodyid] == ladder
    start = contact_points(model, data, stance)
    excess, force = -np.inf, np.zeros(6)
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
        for i, contact in enumerate(data.contact[:data.ncon]):
            if on_ladder[contact.geom1] == on_ladder[contact.geom2]:
                continue
            mujoco.mj_contactForce(model, data, i, force)
            excess = max(excess, float(np.linalg.norm(force[1:3]) - contact.friction[0] * force[0]))
    end = contact_points(model, data, stance)
    moved = {limb: float(np.max(np.linalg.norm(end[limb] - start[limb], axis=1)))
             for limb in start}
    return moved, excess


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
    for index, stance in [(i, s) for i, s in postures if s is not None]:
        moved, excess = hold(model, plan, stance, args.seconds)
        excesses.append(excess)
        worst.setdefault(len(stance.contacts), []).append(max(moved.values()))
        print(f"{index:3d} [{stance.stance}]: " + ", ".join(
            f"{limb} {value * 1e3:.1f}" for limb, value in moved.items()) + " mm")
    for count, values in sorted(worst.items()):
        if values:
            print(f"{count} contacts: {len(values)} stances, largest contact motion median "
                  f"{np.median(values) * 1e3:.1f} mm, max {np.max(values) * 1e3:.1f} mm; "
                  f"under 5 mm: {np.mean(np.array(values) < 5e-3):.0%}")
    print(f"largest cone excess over all contacts: {max(excesses):.2e} N")
    env.close()


if __name__ == "__main__":
    main()
