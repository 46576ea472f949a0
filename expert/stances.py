"""Contact stances (seed paper, II): which surface of the known environment each limb touches.

A stance is a set of limb contacts; consecutive stances of a plan differ by one contact added or
removed (a :class:`ContactChange`). Surfaces are named as the ladder model names its geoms
(:mod:`models.ladder_spec`): ``"floor"``, ``"rung_<i>"`` (1 = lowest), ``"landing"``,
``"left_stringer"``, ``"right_stringer"``. Feet stand on the floor, a rung or the landing; hands
clamp a rung or a stringer.

This module is plain data (numpy-free, JSON-safe); :mod:`expert.stance_problem` turns a stance
into the posture generator's contact targets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from models.errors import PlanningError
from models.ladder_spec import (
    FLOOR,
    LANDING,
    LEFT_STRINGER,
    RIGHT_STRINGER,
    RUNG_PREFIX,
    LadderSpec,
)

__all__ = [
    "FEET",
    "HANDS",
    "LIMBS",
    "LIMB_JOINT_PREFIX",
    "ContactChange",
    "LimbContact",
    "Stance",
    "rung_index",
    "rung_surface",
]

FEET = ("right_foot", "left_foot")
HANDS = ("right_hand", "left_hand")
LIMBS = FEET + HANDS
# The joints of each limb's chain, by name prefix (models.hrp2's joint names).
LIMB_JOINT_PREFIX = {"right_foot": "RLEG_", "left_foot": "LLEG_", "right_hand": "RARM_",
                     "left_hand": "LARM_"}
FOOT_SURFACES = (FLOOR, LANDING)  # besides rungs
HAND_SURFACES = (LEFT_STRINGER, RIGHT_STRINGER)  # besides rungs
CHANGE_KINDS = ("add", "remove")


def rung_surface(rung: int) -> str:
    """The surface name of rung ``rung`` (1-indexed)."""
    return f"{RUNG_PREFIX}{int(rung)}"


def rung_index(surface: str) -> int | None:
    """The rung number of a ``"rung_<i>"`` surface, or None for any other surface."""
    if surface.startswith(RUNG_PREFIX) and surface[len(RUNG_PREFIX):].isdigit():
        return int(surface[len(RUNG_PREFIX):])
    return None


@dataclass(frozen=True)
class LimbContact:
    """One limb on one surface."""

    limb: str
    surface: str

    def __post_init__(self) -> None:
        if self.limb not in LIMBS:
            raise PlanningError(f"unknown limb {self.limb!r}; allowed: {LIMBS}")
        allowed = FOOT_SURFACES if self.is_foot else HAND_SURFACES
        if rung_index(self.surface) is None and self.surface not in allowed:
            raise PlanningError(f"{self.limb} cannot touch {self.surface!r}; allowed: "
                                f"'rung_<i>' or one of {allowed}")

    @property
    def is_foot(self) -> bool:
        return self.limb in FEET

    @property
    def side(self) -> str:
        """"r" or "l"."""
        return self.limb[0]

    def check_on(self, ladder: LadderSpec) -> None:
        """Raises :class:`PlanningError` if the surface is not on ``ladder``."""
        rung = rung_index(self.surface)
        if rung is not None and not 1 <= rung <= ladder.n_rungs:
            raise PlanningError(f"{self.limb} on {self.surface}: the ladder has rungs "
                                f"1..{ladder.n_rungs}")
        if self.surface == LANDING and not ladder.landing:
            raise PlanningError(f"{self.limb} on the landing: the ladder has none")

    def to_dict(self) -> dict[str, str]:
        return {"limb": self.limb, "surface": self.surface}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LimbContact:
        return cls(str(data["limb"]), str(data["surface"]))


@dataclass(frozen=True)
class ContactChange:
    """One step of a contact sequence: a limb's contact added or removed."""

    kind: str
    contact: LimbContact

    def __post_init__(self) -> None:
        if self.kind not in CHANGE_KINDS:
            raise PlanningError(f"contact change {self.kind!r}; allowed: {CHANGE_KINDS}")

    def __str__(self) -> str:
        return f"{self.kind} {self.contact.limb} {'on' if self.kind == 'add' else 'from'} " \
               f"{self.contact.surface}"


@dataclass(frozen=True)
class Stance:
    """A set of limb contacts, at most one per limb, in :data:`LIMBS` order."""

    contacts: tuple[LimbContact, ...]

    def __post_init__(self) -> None:
        limbs = [c.limb for c in self.contacts]
        if len(set(limbs)) != len(limbs):
            raise PlanningError(f"a stance has one contact per limb at most, got {limbs}")
        ordered = tuple(sorted(self.contacts, key=lambda c: LIMBS.index(c.limb)))
        object.__setattr__(self, "contacts", ordered)

    @classmethod
    def of(cls, **surfaces: str | None) -> Stance:
        """``Stance.of(right_foot="floor", left_hand="rung_4", ...)``; None or absent: free."""
        return cls(tuple(LimbContact(limb, surface) for limb, surface in surfaces.items()
                         if surface is not None))

    def surface(self, limb: str) -> str | None:
        """The surface ``limb`` touches, or None when it is free."""
        return next((c.surface for c in self.contacts if c.limb == limb), None)

    @property
    def limbs(self) -> tuple[str, ...]:
        return tuple(c.limb for c in self.contacts)

    @property
    def stands_on_ground(self) -> bool:
        """Both soles on the floor or the landing, whatever the hands hold."""
        return all(self.surface(foot) in FOOT_SURFACES for foot in FEET)

    def apply(self, change: ContactChange) -> Stance:
        """The stance after ``change``; raises :class:`PlanningError` if it does not apply."""
        current = self.surface(change.contact.limb)
        if change.kind == "add":
            if current is not None:
                raise PlanningError(f"cannot {change}: {change.contact.limb} is on {current}")
            return Stance(self.contacts + (change.contact,))
        if current != change.contact.surface:
            raise PlanningError(f"cannot {change}: {change.contact.limb} is on {current}")
        return Stance(tuple(c for c in self.contacts if c.limb != change.contact.limb))

    def change_to(self, other: Stance) -> ContactChange:
        """The one contact change from this stance to ``other``; raises if they differ by more
        or by nothing."""
        added = set(other.contacts) - set(self.contacts)
        removed = set(self.contacts) - set(other.contacts)
        if len(added) + len(removed) != 1:
            raise PlanningError(f"stances {self} and {other} differ by {len(added)} added and "
                                f"{len(removed)} removed contacts; consecutive stances differ "
                                "by one")
        return ContactChange("add", added.pop()) if added else ContactChange("remove",
                                                                             removed.pop())

    def __str__(self) -> str:
        return ", ".join(f"{c.limb}: {c.surface}" for c in self.contacts) or "(no contact)"

    def to_list(self) -> list[dict[str, str]]:
        return [c.to_dict() for c in self.contacts]

    @classmethod
    def from_list(cls, data: list[dict[str, Any]]) -> Stance:
        return cls(tuple(LimbContact.from_dict(item) for item in data))
