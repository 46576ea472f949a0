"""The climbing tasks: where each starts, what progress means, and when it succeeds.

A task sees a :class:`Snapshot` of the simulation after each control step. Progress is a
potential in metres; the dense reward is its change (see ladder_env.rewards), so reward
shaping cannot be farmed by going up and down.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ladder_env.contacts import ContactReport
from ladder_env.initial_posture import descend_start_qpos, half_sitting_qpos
from models.ladder import FLOOR, LadderSpec

DEFAULT_TARGET_RUNG = 4
UPRIGHT_TILT_RAD = 0.35  # standing on a platform: waist within 20 deg of upright
STILL_SPEED_M_S = 0.2  # standing on a platform: CoM slower than this


@dataclass(frozen=True)
class Snapshot:
    """What tasks read after a control step (simulator state: for rewards and termination).

    Attributes:
        contacts: the contact report.
        com: (3,) centre of mass [m], world.
        com_velocity: (3,) [m/s], world.
        sole_heights: (2,) right and left sole heights [m] above the floor.
        gripper_positions: (2, 3) right and left clamp-frame positions [m], world.
        waist_tilt_rad: angle between the waist's z axis and the world's.
    """

    contacts: ContactReport
    com: np.ndarray
    com_velocity: np.ndarray
    sole_heights: np.ndarray
    gripper_positions: np.ndarray
    waist_tilt_rad: float


class Task:
    """Base class: a task starts on the floor in half-sitting."""

    name = "task"
    default_ladder = "iso14122"
    starts_on_ladder = False

    def __init__(self, target_rung: int | None = None) -> None:
        self.target_rung_option = target_rung

    def target_level(self, ladder: LadderSpec) -> int:
        """Level the task aims at: 0 floor, i rung i, n_rungs + 1 the landing."""
        return 0

    def initial_qpos(self, model: mujoco.MjModel, ladder: LadderSpec, *, wrist_compliance: bool,
                     jaw_stop_rad: float) -> np.ndarray:
        return half_sitting_qpos(model)

    def progress(self, ladder: LadderSpec, snapshot: Snapshot) -> float:
        raise NotImplementedError

    def is_success(self, ladder: LadderSpec, snapshot: Snapshot) -> bool:
        raise NotImplementedError


def _level_height(ladder: LadderSpec, level: int) -> float:
    """Height [m] of a level's stepping surface."""
    if level <= 0:
        return 0.0
    if level > ladder.n_rungs:
        return ladder.landing_height
    return ladder.rung_top_z(level)


def _feet_at_or_above(snapshot: Snapshot, level: int) -> bool:
    feet = snapshot.contacts.limb_levels[:2]
    return bool(np.all(feet >= level))


class ClimbTask(Task):
    """From standing in front of the ladder, climb until both feet stand on the target rung or
    higher (or on the landing, when the ladder has one)."""

    name = "climb"

    def target_level(self, ladder: LadderSpec) -> int:
        if self.target_rung_option is None and ladder.landing:
            return ladder.n_rungs + 1
        rung = DEFAULT_TARGET_RUNG if self.target_rung_option is None else self.target_rung_option
        return min(rung, ladder.n_rungs)

    def progress(self, ladder: LadderSpec, snapshot: Snapshot) -> float:
        goal = _level_height(ladder, self.target_level(ladder))
        return float(np.mean(np.minimum(snapshot.sole_heights, goal)))

    def is_success(self, ladder: LadderSpec, snapshot: Snapshot) -> bool:
        return _feet_at_or_above(snapshot, self.target_level(ladder))


class ToScaffoldTask(ClimbTask):
    """Climb, step onto the platform and stand on it: both feet on the landing, hands free of
    the ladder, the waist upright and the robot still."""

    name = "to_scaffold"
    default_ladder = "scaffold"

    def target_level(self, ladder: LadderSpec) -> int:
        # -1 (no target: the environment rejects the ladder) when there is no platform.
        return ladder.n_rungs + 1 if ladder.landing else -1

    def progress(self, ladder: LadderSpec, snapshot: Snapshot) -> float:
        height = super().progress(ladder, snapshot)
        # Then onto the platform: the CoM moving past the platform's front edge.
        onto = np.clip(snapshot.com[0] - ladder.landing_front_x, 0.0, 0.3)
        return height + float(onto)

    def is_success(self, ladder: LadderSpec, snapshot: Snapshot) -> bool:
        contacts = snapshot.contacts
        on_landing = bool(np.all(contacts.limb_levels[:2] == ladder.n_rungs + 1))
        hands_free = not any(contacts.grasped.values())
        upright = snapshot.waist_tilt_rad < UPRIGHT_TILT_RAD
        still = float(np.linalg.norm(snapshot.com_velocity)) < STILL_SPEED_M_S
        return on_landing and hands_free and upright and still


class MountTask(Task):
    """From standing, grasp the ladder with both hands and put a foot on the first rung."""

    name = "mount"

    def target_level(self, ladder: LadderSpec) -> int:
        return 1

    def progress(self, ladder: LadderSpec, snapshot: Snapshot) -> float:
        # Each clamp's distance to the nearest rung axis, and the nearer sole's to rung 1's top.
        rungs = np.array([ladder.rung_center(i) for i in range(1, ladder.n_rungs + 1)])
        half = ladder.clear_width / 2
        hand_distance = 0.0
        for hand, position in zip(("right_hand", "left_hand"), snapshot.gripper_positions):
            nearest = rungs.copy()
            nearest[:, 1] = np.clip(position[1], -half, half)
            distance = float(np.min(np.linalg.norm(nearest - position, axis=1)))
            hand_distance += 0.0 if snapshot.contacts.grasped[hand] else distance
        foot_gap = max(ladder.rung_top_z(1) - float(np.max(snapshot.sole_heights)), 0.0)
        foot_done = 0.0 if "rung_1" in _foot_parts(snapshot) else foot_gap + 0.05
        return -(hand_distance + foot_done)

    def is_success(self, ladder: LadderSpec, snapshot: Snapshot) -> bool:
        both_grasp = all(snapshot.contacts.grasped.values())
        return both_grasp and "rung_1" in _foot_parts(snapshot)


def _foot_parts(snapshot: Snapshot) -> set[str]:
    parts = snapshot.contacts.limb_parts
    return set(parts["right_foot"]) | set(parts["left_foot"])


class DescendTask(Task):
    """From standing on a high rung with both hands grasping, climb down to the floor: both feet
    on the floor."""

    name = "descend"
    starts_on_ladder = True

    def initial_qpos(self, model, ladder, *, wrist_compliance, jaw_stop_rad):
        return _cached_descend_start(model, ladder, wrist_compliance, jaw_stop_rad)

    def progress(self, ladder: LadderSpec, snapshot: Snapshot) -> float:
        return -float(np.mean(snapshot.sole_heights))

    def is_success(self, ladder: LadderSpec, snapshot: Snapshot) -> bool:
        parts = snapshot.contacts.limb_parts
        return (parts["right_foot"] == (FLOOR,) and parts["left_foot"] == (FLOOR,))


_DESCEND_CACHE: dict[tuple, np.ndarray] = {}


def _cached_descend_start(model, ladder, wrist_compliance, jaw_stop_rad) -> np.ndarray:
    # The inverse kinematics takes about 0.1 s: a fixed ladder solves it once per process.
    key = (ladder, wrist_compliance, round(float(jaw_stop_rad), 9), model.nq)
    cached = _DESCEND_CACHE.get(key)
    if cached is None:
        qpos, _ = descend_start_qpos(model, ladder, wrist_compliance=wrist_compliance,
                                     jaw_stop_rad=jaw_stop_rad)
        if len(_DESCEND_CACHE) >= 64:
            _DESCEND_CACHE.pop(next(iter(_DESCEND_CACHE)))
        _DESCEND_CACHE[key] = cached = qpos
    return cached.copy()

TASKS = {
    "climb": ClimbTask,
    "descend": DescendTask,
    "mount": MountTask,
    "to_scaffold": ToScaffoldTask,
}
