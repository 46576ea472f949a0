"""A planned posture placed in the MuJoCo scene and held by the servos alone (issue 4's check
of the planner against the compliant robot): how far each contact moves, and what touches the
floor.

The posture's joint angles become both the initial state and the servo targets, the clamps
shut at their stop; nothing closes the loop (no QP, no force control), so what moves is the
gap between the planner's rigid model and the simulated robot: the ankle bushes, the servos'
finite stiffness, the clamps' gaps, a sole creeping on a round rung.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ladder_env.initial_posture import planned_qpos
from models.hrp2 import GRIPPER_JOINTS
from models.ladder_spec import FLOOR, LADDER_BODY

# The MuJoCo site of each limb's contact frame (the plan's contact points are in it).
CONTACT_SITES = {"right_foot": "r_sole", "left_foot": "l_sole", "right_hand": "r_gripper",
                 "left_hand": "l_gripper"}
SOLE_GEOMS = {"right_foot": "r_sole", "left_foot": "l_sole"}  # the soles' MuJoCo geoms


@dataclass(frozen=True)
class HoldResult:
    """What holding one posture did.

    Attributes:
        moved_m: per contact limb, the largest displacement [m] of its planned contact points
            (world) between the start and the end of the hold.
        cone_excess_n: the largest |f_t| - mu_ladder f_n [N] of the robot-ladder contacts over
            the hold, mu_ladder the ladder's friction (the planner's), not MuJoCo's mixed one.
        floor_geoms: robot geoms touching the floor at the start (placed), but the soles the
            posture stands on it with.
    """

    moved_m: dict[str, float]
    cone_excess_n: float
    floor_geoms: tuple[str, ...]


def contact_points_world(model: mujoco.MjModel, data: mujoco.MjData, posture) -> dict:
    """limb -> (k, 3) [m] the posture's planned contact points where the sim's frames are."""
    points = {}
    for contact in posture.contacts:
        site = model.site(CONTACT_SITES[contact.limb]).id
        rotation = data.site_xmat[site].reshape(3, 3)
        points[contact.limb] = contact.points_in_frame @ rotation.T + data.site_xpos[site]
    return points


def hold_planned_posture(model: mujoco.MjModel, plan, posture, seconds: float = 2.0
                         ) -> HoldResult:
    """Places ``posture`` (a PlannedStance of ``plan``, or a transition posture) in a fresh
    MjData of ``model`` (a scene of ``plan.ladder``), its servos commanded to its joints and the
    clamps shut, and simulates ``seconds``."""
    data = mujoco.MjData(model)
    data.qpos[:] = planned_qpos(model, plan.joint_names, posture.q, plan.jaw_stop_rad)
    data.ctrl[:] = data.qpos[model.jnt_qposadr[model.actuator_trnid[:, 0]]]
    for name in GRIPPER_JOINTS:
        actuator = model.actuator(name).id
        data.ctrl[actuator] = model.actuator_ctrlrange[actuator, 0]
    mujoco.mj_forward(model, data)
    floor = model.geom(FLOOR).id
    on_floor = {SOLE_GEOMS[c.limb] for c in posture.contacts if c.surface == FLOOR}
    touching = set()
    for contact in data.contact[:data.ncon]:
        if floor in (contact.geom1, contact.geom2):
            other = model.geom(contact.geom2 if contact.geom1 == floor else contact.geom1).name
            if other not in on_floor:
                touching.add(other)
    ladder = model.body(LADDER_BODY).id
    on_ladder = model.body_rootid[model.geom_bodyid] == ladder
    friction = plan.ladder.friction
    start = contact_points_world(model, data, posture)
    excess, force = -np.inf, np.zeros(6)
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
        for i, contact in enumerate(data.contact[:data.ncon]):
            if on_ladder[contact.geom1] == on_ladder[contact.geom2]:
                continue
            mujoco.mj_contactForce(model, data, i, force)
            excess = max(excess, float(np.linalg.norm(force[1:3]) - friction * force[0]))
    end = contact_points_world(model, data, posture)
    moved = {limb: float(np.max(np.linalg.norm(end[limb] - start[limb], axis=1)))
             for limb in start}
    return HoldResult(moved, excess, tuple(sorted(touching)))
