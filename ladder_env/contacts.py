"""Which part of the robot touches which part of the world, read from MuJoCo's contact list.

Limbs: the two feet (sole plate and ankle block) and the two clamps (palm, walls, jaw). World
parts: ``floor``, ``rung_<i>``, ``landing``, and the rest of the ladder (stringers, rails, cage).
A clamp *grasps* a bar when its jaw is shut (within ``JAW_SHUT_TOLERANCE_RAD`` of its stop) and
the bar is in it: one of the clamp's geoms touches the bar, or the bar's axis (a rung's or a
stringer's) runs through the shut cavity, where the loose clamp lets it float without touching.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from models.hrp2 import gripper as clamp
from models.ladder import FLOOR, LANDING, LEFT_STRINGER, RIGHT_STRINGER, RUNG_PREFIX, LadderSpec

LIMBS = ("right_foot", "left_foot", "right_hand", "left_hand")
LIMB_GEOMS = {
    "right_foot": ("r_sole", "r_ankle"),
    "left_foot": ("l_sole", "l_ankle"),
    "right_hand": ("r_palm", "r_clamp_wall_front", "r_clamp_wall_back", "r_clamp_jaw"),
    "left_hand": ("l_palm", "l_clamp_wall_front", "l_clamp_wall_back", "l_clamp_jaw"),
}
HAND_JAW_JOINTS = {"right_hand": "RARM_JOINT6", "left_hand": "LARM_JOINT6"}
HAND_BODIES = {"right_hand": "r_hand", "left_hand": "l_hand"}
JAW_SHUT_TOLERANCE_RAD = 0.15
# Horizontal distance [m] from the rung-axis plane beyond which a hand can hold no bar (the hand
# frame is 0.12 m from the cavity; stringers are at most 0.2 m deep).
FAR_FROM_LADDER_M = 0.5

# Codes of world parts in ``level`` arrays: 0 floor, i for rung_i, n_rungs + 1 for the landing.
NO_CONTACT = -2
OTHER_LADDER_PART = -1


@dataclass(frozen=True)
class ContactReport:
    """The contacts of one instant.

    Attributes:
        limb_parts: for each limb, the names of the world geoms it touches (sorted).
        other: (robot geom, world geom) pairs of robot parts other than the limbs touching the
            world (a knee cover on a rung, a hip on the floor, ...).
        grasped: for each hand, the bar it grasps ("" if none).
        limb_levels: (4,) int array, per limb in LIMBS order, the highest level it touches (or,
            for a hand, grasps):
            0 floor, i rung i, n_rungs + 1 landing, -1 another ladder part only, -2 nothing.
        non_limb_on_floor: a robot part other than a foot or a clamp touches the floor.
    """

    limb_parts: dict[str, tuple[str, ...]]
    other: tuple[tuple[str, str], ...]
    grasped: dict[str, str]
    limb_levels: np.ndarray
    non_limb_on_floor: bool

    def as_info(self) -> dict:
        return {**{limb: self.limb_parts[limb] for limb in LIMBS}, "other": self.other}


class ContactClassifier:
    """Precomputes, for a compiled scene, what each geom is; then classifies contacts."""

    def __init__(self, model: mujoco.MjModel, ladder: LadderSpec) -> None:
        self.model = model
        robot_root = model.body("waist").id
        is_robot_body = np.zeros(model.nbody, dtype=bool)
        for body in range(model.nbody):
            b = body
            while b not in (0, robot_root):
                b = model.body_parentid[b]
            is_robot_body[body] = b == robot_root
        self.robot_bodies = np.flatnonzero(is_robot_body)
        self.is_robot_geom = is_robot_body[model.geom_bodyid]
        self.geom_limb = np.full(model.ngeom, -1, dtype=np.int64)
        for index, limb in enumerate(LIMBS):
            for name in LIMB_GEOMS[limb]:
                self.geom_limb[model.geom(name).id] = index
        # Level of each world geom (see ContactReport.limb_levels).
        self.geom_level = np.full(model.ngeom, OTHER_LADDER_PART, dtype=np.int64)
        self.geom_level[model.geom(FLOOR).id] = 0
        for i in range(1, ladder.n_rungs + 1):
            self.geom_level[model.geom(f"{RUNG_PREFIX}{i}").id] = i
        if ladder.landing:
            self.geom_level[model.geom(LANDING).id] = ladder.n_rungs + 1
        self.geom_names = [model.geom(g).name for g in range(model.ngeom)]
        self.jaw_qpos = {hand: model.jnt_qposadr[model.joint(joint).id]
                         for hand, joint in HAND_JAW_JOINTS.items()}
        self.jaw_stop = {hand: model.jnt_range[model.joint(joint).id, 0]
                         for hand, joint in HAND_JAW_JOINTS.items()}
        self.hand_body = {hand: model.body(name).id for hand, name in HAND_BODIES.items()}
        # Bar axes, world frame: a point and a unit direction of each rung and stringer.
        along_stringer = np.array([ladder.cot_angle, 0.0, 1.0]) / np.hypot(ladder.cot_angle, 1.0)
        self.bar_names = [f"{RUNG_PREFIX}{i}" for i in range(1, ladder.n_rungs + 1)]
        self.bar_names += [LEFT_STRINGER, RIGHT_STRINGER]
        self.bar_points = np.array(
            [ladder.rung_center(i) for i in range(1, ladder.n_rungs + 1)]
            + [[ladder.base_distance, side * ladder.stringer_y, 0.0] for side in (1.0, -1.0)])
        self.ladder_base_x, self.ladder_cot = ladder.base_distance, ladder.cot_angle
        self.bar_directions = np.array([[0.0, 1.0, 0.0]] * ladder.n_rungs + [along_stringer] * 2)

    def bar_in_cavity(self, data: mujoco.MjData, hand: str) -> str:
        """The bar whose axis runs through the hand's cavity (between palm, walls and the shut
        lip, within the clamp's length), or ""."""
        body = self.hand_body[hand]
        x, _, z = data.xpos[body]
        if abs(x - (self.ladder_base_x + z * self.ladder_cot)) > FAR_FROM_LADDER_M:
            return ""  # a quick exit: this hand is nowhere near a bar
        rotation = data.xmat[body].reshape(3, 3)  # hand -> world
        points = (self.bar_points - data.xpos[body]) @ rotation  # (nbars, 3), hand frame
        directions = self.bar_directions @ rotation  # (nbars, 3), hand frame
        across = np.abs(directions[:, 1]) >= 0.5  # the bar runs along the clamp's y axis
        scale = np.where(across, points[:, 1] / np.where(across, directions[:, 1], 1.0), 0.0)
        crossing = points - scale[:, None] * directions  # where each axis meets y = 0
        depth = clamp.CAVITY_BASE_DEPTH + clamp.JAW_LEVER_M * np.sin(self.jaw_stop[hand])
        inside = (across & (np.abs(crossing[:, 0]) <= clamp.CAVITY_HALF_WIDTH)
                  & (crossing[:, 2] >= clamp.PALM_FACE_Z - depth)
                  & (crossing[:, 2] <= clamp.PALM_FACE_Z))
        hits = np.flatnonzero(inside)
        return self.bar_names[hits[0]] if hits.size else ""

    def refresh_jaw_stops(self) -> None:
        """Re-reads the jaw stops (after a gripper preset changed the joint ranges)."""
        for hand, joint in HAND_JAW_JOINTS.items():
            self.jaw_stop[hand] = self.model.jnt_range[self.model.joint(joint).id, 0]

    def pairs(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(robot geom ids, world geom ids) of the current robot-world contacts."""
        geoms = data.contact.geom[: data.ncon]  # (ncon, 2)
        if geoms.shape[0] == 0:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty
        robot_first = self.is_robot_geom[geoms[:, 0]] & ~self.is_robot_geom[geoms[:, 1]]
        robot_second = self.is_robot_geom[geoms[:, 1]] & ~self.is_robot_geom[geoms[:, 0]]
        robot = np.concatenate([geoms[robot_first, 0], geoms[robot_second, 1]])
        world = np.concatenate([geoms[robot_first, 1], geoms[robot_second, 0]])
        return robot, world

    def report(self, data: mujoco.MjData) -> ContactReport:
        robot, world = self.pairs(data)
        limb_parts: dict[str, set[str]] = {limb: set() for limb in LIMBS}
        levels = np.full(len(LIMBS), NO_CONTACT, dtype=np.int64)
        other = set()
        for r, w in zip(robot.tolist(), world.tolist()):
            limb = self.geom_limb[r]
            if limb < 0:
                other.add((self.geom_names[r], self.geom_names[w]))
                continue
            limb_parts[LIMBS[limb]].add(self.geom_names[w])
            levels[limb] = max(levels[limb], self.geom_level[w])
        grasped = {}
        for hand in ("right_hand", "left_hand"):
            shut = data.qpos[self.jaw_qpos[hand]] < self.jaw_stop[hand] + JAW_SHUT_TOLERANCE_RAD
            # Rungs before stringers and rails: a clamp on a rung may brush a stringer.
            bars = sorted((p for p in limb_parts[hand] if p != FLOOR and p != LANDING),
                          key=lambda p: (not p.startswith(RUNG_PREFIX), p))
            if not shut:
                grasped[hand] = ""
                continue
            # The bar through the cavity first (a clamp on a rung may brush a stringer), else a
            # bar the clamp touches.
            grasped[hand] = self.bar_in_cavity(data, hand) or (bars[0] if bars else "")
            if grasped[hand].startswith(RUNG_PREFIX):  # a held rung is reached, touching or not
                index = LIMBS.index(hand)
                levels[index] = max(levels[index], int(grasped[hand][len(RUNG_PREFIX):]))
        return ContactReport(
            limb_parts={limb: tuple(sorted(parts)) for limb, parts in limb_parts.items()},
            other=tuple(sorted(other)),
            grasped=grasped,
            limb_levels=levels,
            non_limb_on_floor=bool(np.any((self.geom_limb[robot] < 0)
                                          & (self.geom_level[world] == 0))),
        )
