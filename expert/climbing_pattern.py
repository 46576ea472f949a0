"""Contact sequences (seed paper, II): automatic from a climbing pattern, or given by the user.

A sequence is a list of stances, each differing from the next by one contact added or removed.

* :func:`climbing_sequence` builds one automatically from a :class:`ClimbingPattern` (which limb
  moves next and how many rungs it advances): from standing on the floor, the hands grasp a rung
  at reaching height (the planner picks one of :func:`grasp_rung_candidates` that both clamps
  reach) and the feet step onto rung 1 (or rungs 1 and 2 when two soles do not fit
  on one), then the pattern's moves repeat until
  both feet stand on the target rung or higher; with ``to_landing``, the feet then step onto the
  landing. Each move of a limb is two changes: remove its contact, add it higher.
* :func:`user_sequence` checks a user's list of contact changes (teleoperation) from a start
  stance and returns the stances it goes through.
* :func:`reverse_sequence` is the descent: the same stances in the opposite order.
* :func:`descending_sequence` is the descent from a stance on the ladder that no climb passes
  through (``LadderDescend-v0`` starts with the feet staggered on two rungs, a stance the
  ``one_rung`` pattern never takes): the fewest moves, each limb one rung down, to a stance of
  the climb, then the climb's stances from there in reverse.

Rules the automatic sequence keeps (a move that would break one is skipped): no two feet on one
rung of a ladder too narrow for two soles side by side (the seed paper's Fig. 1); hands at most on
the top rung; a hand moves up only as far as the most of ``hand_above_foot_m`` above every foot,
a foot only as far as the least of it below every hand.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace

import numpy as np

from expert.stances import FEET, HANDS, LIMBS, ContactChange, LimbContact, Stance, rung_index
from expert.stances import rung_surface as rung
from models.errors import PlanningError
from models.hrp2 import spec as hrp2_spec
from models.ladder_spec import FLOOR, LANDING, LadderSpec

__all__ = [
    "CLIMBING_PATTERNS",
    "FALLBACK_PATTERNS",
    "ClimbingPattern",
    "candidate_patterns",
    "climbing_sequence",
    "default_pattern",
    "descending_sequence",
    "grasp_rung_candidates",
    "hand_above_foot_window",
    "highest_foot_rung",
    "resolve_pattern",
    "reverse_sequence",
    "user_sequence",
]

HAND_GRASP_HEIGHT_M = 1.0  # standing on the floor, the hands grasp the rung nearest this height
# ... or, where both clamps do not reach that one, another within these heights [m]: on the
# tasks-v0 ladders, from the floor, a 0.40 m wide ladder's rung at 1.08 m (shoulder height) is
# out of reach for both clamps at once, each shoulder's roll at its inward limit; the rung above
# it, at 1.36 m, is not. On a 0.56 m wide ladder of 0.248 m pitch (tasks-v0 seed 1012) both
# clamps stay 4-9 mm off rungs 4 and 5 (0.99 and 1.24 m: the chest leaning back and both
# shoulder rolls at their limits) and reach rung 6 at 1.49 m, above the 1.45 m this was.
GRASP_HEIGHT_RANGE_M = (0.8, 1.5)
MAX_SEQUENCE_LENGTH = 400  # stances: a pattern that does not climb is stopped there


@dataclass(frozen=True)
class ClimbingPattern:
    """Which limb moves next and how many rungs it advances.

    Attributes:
        moves: the cycle of (limb, rungs advanced) repeated up the ladder; over one cycle every
            limb must advance by the same number of rungs, or the body would stretch.
        hand_above_foot_m: (least, most) height [m] of a hand's rung above a foot's: a hand
            moves up to at most the most above the feet, a foot to at least the least below
            the hands.
        name: for the plan's record.
    """

    moves: tuple[tuple[str, int], ...]
    hand_above_foot_m: tuple[float, float] = (1.0, 1.35)
    name: str = "custom"

    def __post_init__(self) -> None:
        if not self.moves:
            raise PlanningError("a climbing pattern needs at least one move")
        rise = dict.fromkeys(LIMBS, 0)
        for limb, rungs in self.moves:
            if limb not in LIMBS:
                raise PlanningError(f"climbing pattern: unknown limb {limb!r}; allowed: {LIMBS}")
            if not isinstance(rungs, (int, np.integer)) or not 1 <= rungs <= 3:
                raise PlanningError(f"climbing pattern: {limb} advances {rungs!r} rungs; "
                                    "allowed: 1, 2 or 3")
            rise[limb] += int(rungs)
        if len(set(rise.values())) != 1:
            raise PlanningError(f"climbing pattern: over one cycle every limb must rise as much, "
                                f"got {rise}")
        low, high = self.hand_above_foot_m
        if not 0.0 < low < high:
            raise PlanningError(f"hand_above_foot_m {self.hand_above_foot_m}: needs "
                                "0 < least < most [m]")

    def to_dict(self) -> dict:
        return {"name": self.name, "moves": [list(m) for m in self.moves],
                "hand_above_foot_m": list(self.hand_above_foot_m)}

    @classmethod
    def from_dict(cls, data: dict) -> ClimbingPattern:
        return cls(tuple((str(limb), int(rungs)) for limb, rungs in data["moves"]),
                   tuple(float(x) for x in data["hand_above_foot_m"]),
                   str(data.get("name", "custom")))


CLIMBING_PATTERNS: dict[str, ClimbingPattern] = {
    # Each limb in turn, one rung at a time, the feet side by side on one rung every other
    # step: short reaches, the body upright (for ladders wide enough for two soles).
    "one_rung": ClimbingPattern((("right_hand", 1), ("left_hand", 1), ("right_foot", 1),
                                 ("left_foot", 1)), hand_above_foot_m=(0.85, 1.35),
                                name="one_rung"),
    # The hands one rung at a time, both before each foot; the feet staggered on two rungs,
    # stepping two at a time (for ladders too narrow for two soles on a rung).
    "hands_first": ClimbingPattern((("right_hand", 1), ("left_hand", 1), ("right_foot", 2),
                                    ("right_hand", 1), ("left_hand", 1), ("left_foot", 2)),
                                   hand_above_foot_m=(0.6, 1.5), name="hands_first"),
}

# one_rung with the feet following the hands closer: a foot moves up once it ends 0.65 m
# below the hands, not 0.85 m, so the hands rise to 3 and 4 rungs above the feet on
# pitches of 0.22-0.28 m instead of 4 and 5 (up to 1.36 m). The planner's fallback
# (candidate_patterns): on tasks-v0's climb seeds 1004 and 1019 (pitches 0.225 and 0.241
# m; 1019's square rungs fit the clamp only within 0.2 rad of face-on) one_rung's right
# hand, 5 rungs above the feet, stayed 6-18 mm short of rung 6 after every repair; with
# this pattern both plan (44 s, 78 s). Seed 1001's (0.40 m wide) still runs out of budget.
CLIMBING_PATTERNS["one_rung_crouched"] = replace(
    CLIMBING_PATTERNS["one_rung"], hand_above_foot_m=(0.65, 1.35), name="one_rung_crouched")

# Pattern -> the pattern the planner tries next on a ladder where it finds no plan.
FALLBACK_PATTERNS = {"one_rung": "one_rung_crouched"}


def default_pattern(ladder: LadderSpec) -> ClimbingPattern:
    """"one_rung" where two soles fit side by side on a rung, else "hands_first"."""
    return CLIMBING_PATTERNS["one_rung" if _feet_share_rungs(ladder) else "hands_first"]


def candidate_patterns(ladder: LadderSpec) -> list[ClimbingPattern]:
    """The patterns the planner tries in turn when none is asked for: the ladder's
    :func:`default_pattern`, then its :data:`FALLBACK_PATTERNS` chain."""
    patterns = [default_pattern(ladder)]
    while patterns[-1].name in FALLBACK_PATTERNS:
        patterns.append(CLIMBING_PATTERNS[FALLBACK_PATTERNS[patterns[-1].name]])
    return patterns


def highest_foot_rung(ladder: LadderSpec, pattern: ClimbingPattern) -> int:
    """The highest rung (1-based; 0 for none) the feet may climb to with the top rung at
    least ``pattern.hand_above_foot_m[0]`` above it for the hands."""
    top = float(ladder.rung_center(ladder.n_rungs)[2])
    reachable = [i for i in range(1, ladder.n_rungs + 1)
                 if top - ladder.rung_center(i)[2] >= pattern.hand_above_foot_m[0]]
    return max(reachable, default=0)


def resolve_pattern(ladder: LadderSpec, pattern: ClimbingPattern | str | None
                    ) -> ClimbingPattern:
    """``pattern`` itself, the named one of :data:`CLIMBING_PATTERNS`, or (None) the ladder's
    :func:`default_pattern`; an unknown name raises :class:`PlanningError` listing them."""
    if pattern is None:
        return default_pattern(ladder)
    if isinstance(pattern, str):
        if pattern not in CLIMBING_PATTERNS:
            raise PlanningError(f"unknown climbing pattern {pattern!r}; known: "
                                f"{sorted(CLIMBING_PATTERNS)}")
        return CLIMBING_PATTERNS[pattern]
    return pattern


def _feet_share_rungs(ladder: LadderSpec) -> bool:
    """Two soles side by side fit between the stringers, with 2 cm to spare."""
    return ladder.clear_width >= 4 * hrp2_spec.SOLE_HALF_WIDTH_M + 0.04


def grasp_rung_candidates(ladder: LadderSpec) -> list[int]:
    """The rungs (1-based) the hands may grasp from the floor, the nearest to
    ``HAND_GRASP_HEIGHT_M`` first, then the others within ``GRASP_HEIGHT_RANGE_M`` by their
    distance from it (the nearest alone when none is within the range)."""
    heights = np.asarray(ladder.rung_heights)
    order = np.argsort(np.abs(heights - HAND_GRASP_HEIGHT_M), kind="stable")
    low, high = GRASP_HEIGHT_RANGE_M
    rest = [int(i) + 1 for i in order[1:] if low <= heights[i] <= high]
    return [int(order[0]) + 1, *rest]


def _move(stances: list[Stance], limb: str, surface: str) -> None:
    """Appends the two stances of moving ``limb`` to ``surface``: without it, then on it."""
    current = stances[-1]
    old = current.surface(limb)
    lifted = current.apply(ContactChange("remove", LimbContact(limb, old)))
    stances += [lifted, lifted.apply(ContactChange("add", LimbContact(limb, surface)))]


def _level(surface: str | None) -> int:
    if surface is None or surface == FLOOR:
        return 0
    index = rung_index(surface)
    return index if index is not None else 10**6  # the landing: above every rung


def _height(ladder: LadderSpec, surface: str | None) -> float:
    """Height [m] of a surface: the floor 0, a rung its centre, the landing its top."""
    level = _level(surface)
    if level == 0:
        return 0.0
    return ladder.landing_height if surface == LANDING else float(ladder.rung_center(level)[2])


def hand_above_foot_window(ladder: LadderSpec, pattern: ClimbingPattern) -> tuple[float, float]:
    """``pattern.hand_above_foot_m`` with its most raised, where needed, to the least plus a
    hand's and a foot's step (rungs times the pitch). On a narrower window some pitches let
    neither move: with ``one_rung``'s (0.85, 1.35) m at a pitch of 0.28 m, hands 4 rungs above
    the feet may not go up (5 rungs, 1.40 m) nor the feet (3 rungs, 0.84 m), and the sequence
    stalled after the mount (tasks-v0 seed 1001's ladder, at 0.271 m, the same)."""
    hand_step = max(rungs for limb, rungs in pattern.moves if limb in HANDS)
    foot_step = max(rungs for limb, rungs in pattern.moves if limb in FEET)
    low, high = pattern.hand_above_foot_m
    return low, max(high, low + (hand_step + foot_step) * ladder.pitch + 1e-9)


def _reaches(ladder: LadderSpec, pattern: ClimbingPattern, stance: Stance, limb: str,
             up: bool = True) -> bool:
    """Whether ``limb``, just moved ``up`` (or down), keeps to ``pattern.hand_above_foot_m``,
    the window as wide as :func:`hand_above_foot_window` makes it on ``ladder``. Up: a hand at
    most the most above every foot, a foot at least the least below every hand (the hands
    lead, the feet follow: a move that closes on the window from outside is fine). Down, the
    mirror: a hand at least the least above every foot, a foot at most the most below every
    hand."""
    low, high = hand_above_foot_window(ladder, pattern)
    others = FEET if limb in HANDS else HANDS
    mine = _height(ladder, stance.surface(limb))
    gaps = [mine - _height(ladder, stance.surface(o)) if limb in HANDS
            else _height(ladder, stance.surface(o)) - mine
            for o in others if stance.surface(o)]  # hand above foot, each pair
    if (limb in HANDS) == up:
        return all(gap <= high for gap in gaps)
    return all(gap >= low for gap in gaps)


def climbing_sequence(ladder: LadderSpec, pattern: ClimbingPattern | str | None = None,
                      target_rung: int | None = None, to_landing: bool = False,
                      grasp_rung: int | None = None) -> list[Stance]:
    """The stances of climbing ``ladder`` from the floor (see the module's docstring).

    Args:
        ladder: the known ladder.
        pattern: a :class:`ClimbingPattern`, the name of one of :data:`CLIMBING_PATTERNS`, or
            None for :func:`default_pattern`.
        target_rung: the feet climb until both stand on this rung or higher (default: as high
            as the hands can still hold above them).
        to_landing: then step onto the landing (the ladder must have one); the hands stay on
            the rungs.
        grasp_rung: the rung both hands grasp from the floor (default: the first of
            :func:`grasp_rung_candidates`).

    Raises:
        PlanningError: an unknown pattern, a target the ladder lacks or the hands cannot hold
            above, no landing, a grasp rung the ladder lacks, or a pattern that gets no
            higher.
    """
    pattern = resolve_pattern(ladder, pattern)
    if to_landing and not ladder.landing:
        raise PlanningError(f"to_landing: ladder {ladder.name!r} has no landing")
    highest_foot = highest_foot_rung(ladder, pattern)
    if target_rung is None:
        target_rung = ladder.n_rungs if to_landing else highest_foot
    if not 1 <= target_rung <= highest_foot and not to_landing:
        raise PlanningError(f"target rung {target_rung}: with the hands at least "
                            f"{pattern.hand_above_foot_m[0]} m above the feet, ladder "
                            f"{ladder.name!r} allows rungs 1..{highest_foot}")
    grasp = grasp_rung_candidates(ladder)[0] if grasp_rung is None else int(grasp_rung)
    if not 1 <= grasp <= ladder.n_rungs:
        raise PlanningError(f"grasp rung {grasp_rung}: ladder {ladder.name!r} has rungs 1.."
                            f"{ladder.n_rungs}")
    stances = [Stance.of(right_foot=FLOOR, left_foot=FLOOR)]
    for hand in HANDS:  # the mount: both hands on a rung, then one foot after the other
        stances.append(stances[-1].apply(ContactChange("add", LimbContact(hand, rung(grasp)))))
    share = _feet_share_rungs(ladder)
    _move(stances, FEET[0], rung(1))
    _move(stances, FEET[1], rung(1 if share else 2))

    def feet_level() -> int:
        return min(_level(stances[-1].surface(f)) for f in FEET)

    cycle, stalled = 0, 0
    while feet_level() < min(target_rung, highest_foot):
        limb, rungs = pattern.moves[cycle % len(pattern.moves)]
        cycle += 1
        stance = stances[-1]
        level = _level(stance.surface(limb)) + rungs
        if stance.surface(limb) == FLOOR:  # off the floor: onto the rung above the other foot
            level = min(rungs, _level(stance.surface(FEET[1 - FEET.index(limb)])) + 1)
        moved = Stance(tuple(c for c in stance.contacts if c.limb != limb)
                       + (LimbContact(limb, rung(min(level, ladder.n_rungs))),))
        ok = level <= ladder.n_rungs and _reaches(ladder, pattern, moved, limb)
        if limb in FEET:
            other = FEET[1 - FEET.index(limb)]
            ok = ok and (share or level != _level(stance.surface(other)))
        if ok:
            _move(stances, limb, rung(level))
            stalled = 0
        else:
            stalled += 1
        if stalled > len(pattern.moves) or len(stances) > MAX_SEQUENCE_LENGTH:
            raise PlanningError(f"pattern {pattern.name!r} gets no higher than {stances[-1]} "
                                f"on ladder {ladder.name!r} (target rung {target_rung})")
    if to_landing:
        for foot in sorted(FEET, key=lambda f: _level(stances[-1].surface(f)), reverse=True):
            _move(stances, foot, LANDING)
    return stances


def user_sequence(start: Stance, changes: list[ContactChange | tuple[str, str, str]],
                  ladder: LadderSpec | None = None) -> list[Stance]:
    """The stances a user's contact changes go through from ``start`` (teleoperation).

    ``changes`` are :class:`ContactChange` or ``(kind, limb, surface)`` tuples such as
    ``("remove", "right_hand", "rung_4")``. With ``ladder``, every surface is checked on it.

    Raises:
        PlanningError: naming the first change that does not apply (a limb added where it
            already touches, removed from a surface it does not touch, a surface the ladder
            lacks).
    """
    stances = [start]
    for index, change in enumerate(changes):
        if not isinstance(change, ContactChange):
            kind, limb, surface = change
            change = ContactChange(kind, LimbContact(limb, surface))
        if ladder is not None:
            change.contact.check_on(ladder)
        try:
            stances.append(stances[-1].apply(change))
        except PlanningError as error:
            raise PlanningError(f"contact change {index} ({change}): {error}") from None
        if not stances[-1].contacts:
            raise PlanningError(f"contact change {index} ({change}) leaves no contact")
    return stances


def reverse_sequence(stances: list[Stance]) -> list[Stance]:
    """The descent: the climb's stances in the opposite order (each still one change apart)."""
    return list(reversed(stances))


# Climbing down, a hand leaves its rung as far above the feet as the pattern's window lets it;
# reversed, the one_rung climb's (0.85, 1.35) m lets it leave 1.31 m above them (iso14122), the
# body hanging from it, and its unload failed (LadderDescend-v0, firm, seed 0: 37 N left on the
# left clamp after 4 s, the model's clamp 9 cm into its bar). The climb's hands leave 1.05 m
# above the feet; a descent keeps them at (0.6, 1.1) m, so that its hands do too.
DESCENT_HAND_ABOVE_FOOT_M = (0.6, 1.1)


def descending_sequence(ladder: LadderSpec, start: Stance,
                        pattern: ClimbingPattern | str | None = None,
                        grasp_rung: int | None = None,
                        hand_above_foot_m: tuple[float, float] | None = DESCENT_HAND_ABOVE_FOOT_M
                        ) -> list[Stance]:
    """The stances of climbing down ``ladder`` from ``start`` (all four limbs on rungs) to the
    floor: the fewest moves, each taking one limb one rung down or up, to a stance of the climb
    (:func:`climbing_sequence` with ``pattern`` and ``grasp_rung``, until both feet are as
    high as the start's higher foot), then the climb's stances from there back to the floor.

    The moves keep the climb's rules, mirrored going down: no two feet on one rung of a ladder
    too narrow for two soles; a hand goes down only as far as the least of
    :func:`hand_above_foot_window` above every foot, a foot only as far as the most below
    every hand. A move up may be the first: LadderDescend-v0 starts with the hands 1.31 m
    above the lower foot (iso14122), and a hand leaving from there hangs the body from the
    other one (see DESCENT_HAND_ABOVE_FOOT_M); that foot first steps up beside the other.

    Raises:
        PlanningError: a start with a limb off the ladder's rungs, or none of the climb's
            stances within reach of it.
    """
    pattern = resolve_pattern(ladder, pattern)
    if hand_above_foot_m is not None:
        pattern = replace(pattern, hand_above_foot_m=tuple(hand_above_foot_m))
    for limb in LIMBS:
        surface = start.surface(limb)
        if rung_index(surface) is None or rung_index(surface) > ladder.n_rungs:
            raise PlanningError(f"descent from {start}: {limb} on {surface!r}; a descent "
                                f"starts with every limb on one of the {ladder.n_rungs} rungs")
    # The climb until both feet are as high as the start's higher foot: past the start's
    # height (climbed to the top, a pattern may stall below it).
    top_foot = max(_level(start.surface(foot)) for foot in FEET)
    climb = climbing_sequence(ladder, pattern, target_rung=top_foot, grasp_rung=grasp_rung)
    on_climb = {_surfaces(stance): index for index, stance in enumerate(climb)}
    share = _feet_share_rungs(ladder)
    # Breadth first over one-rung moves: the first climb stances found are the nearest.
    paths: dict[tuple, list[Stance]] = {_surfaces(start): [start]}
    frontier = [start]
    while frontier:
        reached = [s for s in frontier if _surfaces(s) in on_climb]
        if reached:
            best = max(reached, key=lambda s: on_climb[_surfaces(s)])  # the highest: fewest after
            index = on_climb[_surfaces(best)]
            return paths[_surfaces(best)] + reverse_sequence(climb[:index])
        following = []
        for stance in frontier:
            for limb, step in itertools.product(LIMBS, (-1, 1)):
                level = _level(stance.surface(limb)) + step
                if not 1 <= level <= ladder.n_rungs:
                    continue
                moved = Stance(tuple(c for c in stance.contacts if c.limb != limb)
                               + (LimbContact(limb, rung(level)),))
                if not _reaches(ladder, pattern, moved, limb, up=step > 0):
                    continue
                if limb in FEET and not share:
                    other = FEET[1 - FEET.index(limb)]
                    if level == _level(stance.surface(other)):
                        continue
                key = _surfaces(moved)
                if key in paths:
                    continue
                path = list(paths[_surfaces(stance)])
                _move(path, limb, rung(level))
                paths[key] = path
                following.append(moved)
        frontier = following
    raise PlanningError(f"descent from {start}: no stance of the {pattern.name!r} climb on "
                        f"ladder {ladder.name!r} is within reach, a limb one rung at a time")


def _surfaces(stance: Stance) -> tuple[str | None, ...]:
    return tuple(stance.surface(limb) for limb in LIMBS)
