"""The planner's output (seed paper, II): a sequence of stances, each with its posture and
contact forces, saved to and loaded from JSON.

Conventions: ``q`` is pinocchio's configuration of the controller's rigid model
(:class:`expert.robot_model.RobotModel`: free flyer [x, y, z, qx, qy, qz, qw] in the world frame,
then the body joints in ``joint_names`` order) [m, rad]. Per contact: the contact frame's name,
its points and normals in that frame (as :mod:`expert.contacts` defines them), the point forces
in WORLD axes [N] and the frame's world placement (4x4) at ``q``. Every array is plain lists in
the JSON file.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from expert.stances import Stance
from ladder_env.files import write_atomically
from models.errors import PlanningError
from models.ladder_spec import LadderSpec

__all__ = ["PLAN_FORMAT_VERSION", "Plan", "PlannedContact", "PlannedStance"]

PLAN_FORMAT_VERSION = 2  # 2: the transition postures


@dataclass
class PlannedContact:
    """One contact of a planned stance.

    Attributes:
        limb: "right_foot", ...; surface: "rung_4", "floor", ...
        kind: the contact kind (``expert.contacts.CONTACT_KINDS``); model: "planar" /
            "cylindrical" / "fixed" (the posture generator's contact model).
        frame: the robot frame in contact (``r_sole``, ``l_gripper``, ...).
        points_in_frame: (k, 3) contact points [m]; normals_in_frame: (k, 3) unit normals,
            from the environment into the robot.
        forces_world: (k, 3) the point forces [N], world axes.
        placement_world: (4, 4) the frame's world placement at the stance's q.
        friction: the friction coefficient used.
    """

    limb: str
    surface: str
    kind: str
    model: str
    frame: str
    points_in_frame: np.ndarray
    normals_in_frame: np.ndarray
    forces_world: np.ndarray
    placement_world: np.ndarray
    friction: float

    def to_dict(self) -> dict[str, Any]:
        return {"limb": self.limb, "surface": self.surface, "kind": self.kind,
                "model": self.model, "frame": self.frame, "friction": self.friction,
                "points_in_frame": self.points_in_frame.tolist(),
                "normals_in_frame": self.normals_in_frame.tolist(),
                "forces_world": self.forces_world.tolist(),
                "placement_world": self.placement_world.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PlannedContact:
        def array(key, shape):
            value = np.asarray(data[key], dtype=float)
            if value.ndim != len(shape) or any(s not in (-1, n) for s, n in
                                               zip(shape, value.shape)):
                raise PlanningError(f"plan contact {data.get('limb')!r}: {key} has shape "
                                    f"{value.shape}, expected {shape}")
            return value
        return cls(str(data["limb"]), str(data["surface"]), str(data["kind"]),
                   str(data["model"]), str(data["frame"]),
                   array("points_in_frame", (-1, 3)), array("normals_in_frame", (-1, 3)),
                   array("forces_world", (-1, 3)), array("placement_world", (4, 4)),
                   float(data["friction"]))


@dataclass
class PlannedStance:
    """One stance of the plan, its posture, its contacts and how it was found.

    Attributes:
        stance: which limb touches which surface.
        q: (nq,) the posture [m, rad].
        contacts: its contacts, in the stance's limb order.
        tau: (nv,) the static joint torques of the posture [N, N m] (free flyer first, ~0).
        cost: the posture generator's cost at the solution.
        residuals: the generator's residuals at the solution.
        iterations / solve_time_ms: the SQP iterations and wall time spent on it.
        transition: the posture of the change into this stance (None for the first): the
            contacts of this stance and of the one before all placed, but forces only on the
            contacts both share (the limb about to leave, or just touching down, unloaded). Its
            ``stance`` is that union. A controller lifts a limb off, or puts it down, there:
            the change then moves no other limb and loads no contact the real robot lacks.
    """

    stance: Stance
    q: np.ndarray
    contacts: list[PlannedContact]
    tau: np.ndarray
    cost: float
    residuals: dict[str, float] = field(default_factory=dict)
    iterations: int = 0
    solve_time_ms: float = 0.0
    transition: PlannedStance | None = None

    def contact(self, limb: str) -> PlannedContact:
        for contact in self.contacts:
            if contact.limb == limb:
                return contact
        raise PlanningError(f"stance ({self.stance}) has no {limb} contact")

    def to_dict(self) -> dict[str, Any]:
        return {"stance": self.stance.to_list(), "q": self.q.tolist(),
                "contacts": [c.to_dict() for c in self.contacts], "tau": self.tau.tolist(),
                "cost": self.cost, "residuals": self.residuals,
                "iterations": self.iterations, "solve_time_ms": self.solve_time_ms,
                "transition": None if self.transition is None else self.transition.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PlannedStance:
        transition = data.get("transition")
        return cls(Stance.from_list(data["stance"]), np.asarray(data["q"], dtype=float),
                   [PlannedContact.from_dict(c) for c in data["contacts"]],
                   np.asarray(data["tau"], dtype=float), float(data["cost"]),
                   {str(k): float(v) for k, v in data.get("residuals", {}).items()},
                   int(data.get("iterations", 0)), float(data.get("solve_time_ms", 0.0)),
                   None if transition is None else cls.from_dict(transition))


@dataclass
class Plan:
    """A contact plan on one ladder.

    Attributes:
        ladder: the ladder spec the plan was made for.
        jaw_stop_rad: the shut clamps' jaw angle the plan assumed (the gripper preset's).
        direction: "up" or "down".
        mode: "sequential" (stance by stance) or "global" (stances solved together).
        joint_names: the body joints of ``q`` after the free flyer, in order.
        stances: the stances, each one contact change from the next.
        pattern: the climbing pattern's record (``ClimbingPattern.to_dict``), or None for a
            user-specified sequence.
        planning_time_s: wall time the planner spent.
        sequential_cost: in the global mode, the total cost of the one-by-one plan it
            started from (the global plan's is never higher); None otherwise.
        sqp_iterations: the SQP iterations the planner spent, as its budget
            (``PlannerSettings.max_total_iterations``) counts them: a repair's times its
            stances squared. A plan that needed repairs costs several times one that did not.
    """

    ladder: LadderSpec
    jaw_stop_rad: float
    direction: str
    mode: str
    joint_names: list[str]
    stances: list[PlannedStance]
    pattern: dict[str, Any] | None = None
    planning_time_s: float = 0.0
    sequential_cost: float | None = None
    sqp_iterations: int = 0

    def __post_init__(self) -> None:
        if self.direction not in ("up", "down"):
            raise PlanningError(f"plan direction {self.direction!r}; allowed: 'up', 'down'")
        for before, after in zip(self.stances, self.stances[1:]):
            before.stance.change_to(after.stance)  # raises unless one change apart

    def __len__(self) -> int:
        return len(self.stances)

    @property
    def total_cost(self) -> float:
        return float(sum(s.cost for s in self.stances))

    def changes(self):
        """The contact changes between consecutive stances."""
        return [a.stance.change_to(b.stance) for a, b in zip(self.stances, self.stances[1:])]

    def reversed(self) -> Plan:
        """The reverse plan (climbing down the way this plan climbs up, or up from a descent):
        the same postures in the opposite order. A transition posture serves both ways (its
        contacts are the union of the two stances', its forces on their intersection), so
        the change between stances i and i + 1 keeps it."""
        backwards = list(reversed(self.stances))
        following = [None] + [self.stances[len(self.stances) - j].transition
                              for j in range(1, len(backwards))]
        stances = [replace(stance, transition=transition)
                   for stance, transition in zip(backwards, following)]
        return Plan(self.ladder, self.jaw_stop_rad, "down" if self.direction == "up" else "up",
                    self.mode, list(self.joint_names), stances, self.pattern,
                    self.planning_time_s, self.sequential_cost, self.sqp_iterations)

    # -- JSON ------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {"format_version": PLAN_FORMAT_VERSION, "ladder": self.ladder.to_dict(),
                "jaw_stop_rad": self.jaw_stop_rad, "direction": self.direction,
                "mode": self.mode, "joint_names": self.joint_names, "pattern": self.pattern,
                "planning_time_s": self.planning_time_s,
                "sequential_cost": self.sequential_cost,
                "sqp_iterations": self.sqp_iterations,
                "stances": [s.to_dict() for s in self.stances]}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Plan:
        version = data.get("format_version")
        if version != PLAN_FORMAT_VERSION:
            raise PlanningError(f"plan format version {version!r}; this version reads "
                                f"{PLAN_FORMAT_VERSION}")
        try:
            return cls(LadderSpec.from_dict(data["ladder"]), float(data["jaw_stop_rad"]),
                       str(data["direction"]), str(data["mode"]),
                       [str(n) for n in data["joint_names"]],
                       [PlannedStance.from_dict(s) for s in data["stances"]],
                       data.get("pattern"), float(data.get("planning_time_s", 0.0)),
                       data.get("sequential_cost"), int(data.get("sqp_iterations", 0)))
        except KeyError as missing:
            raise PlanningError(f"plan file lacks the field {missing}") from None

    def save(self, path: str | os.PathLike) -> Path:
        """Writes the plan as JSON, atomically (a temporary file renamed over ``path``)."""
        path = Path(path)
        text = json.dumps(self.to_dict(), indent=1)
        write_atomically(path, lambda temporary: temporary.write_text(text))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Plan:
        try:
            with open(path) as stream:
                data = json.load(stream)
        except json.JSONDecodeError as error:
            raise PlanningError(f"plan file {path}: not JSON ({error})") from None
        return cls.from_dict(data)
