"""The multi-contact planner (seed paper, II): a contact sequence turned into a plan of
statically stable postures, off-line, from the known robot and ladder models.

* :func:`plan_climb` plans climbing up a ladder from the floor (the sequence from a climbing
  pattern, :func:`expert.climbing_pattern.climbing_sequence`), or down it (the reverse plan).
* :func:`plan_stances` plans any sequence (a user's, :func:`~expert.climbing_pattern.
  user_sequence`).

Two modes:

* ``"sequential"``: stance by stance. A contact a stance shares with the one before stays where
  that stance put it (:func:`held_target`: the limb does not move between the two); a new
  contact gets its surface's model (planar, cylindrical), so the generator picks where on the
  surface it goes. The guesses a stance starts from, until one converges: the same stance one
  climbing cycle lower, carried up the ladder (:func:`_periodic_guess`); for a limb added, the
  mirror image of its partner's pose (a :class:`Strategy` option) and its chain at the climbing
  reference; the previous posture; the stance's reference posture; the first guess carried to
  the contacts without clearances; for the stance with both hands on the rung grasped from the
  floor, the posture that chose that rung (:func:`plan_climb`). A stance none of them solves
  is re-planned with the stances before it (:func:`_repair`), and the whole sequence is tried
  again with the next :class:`Strategy` when that fails too.
* ``"global"``: the postures of consecutive stances solved as one problem
  (:func:`expert.global_posture_generator.generate_postures`), every contact on its surface's
  model and the contacts that consecutive stances share linked. It starts from the sequential
  plan and improves it window by window (``global_window`` stances at a time, the stances
  around a window held); a window's solution replaces the sequential one only when it
  converges at a lower cost, so the global plan never costs more.

A stance for which no posture converges stops the planner with :class:`PlanInfeasibleError`,
whose :class:`InfeasibilityReport` names the stance and the constraint that would not hold.
Every returned plan has passed :func:`expert.plan_checker.check_plan`. Never imports mujoco.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pinocchio as pin

from expert.climbing_pattern import (
    ClimbingPattern,
    candidate_patterns,
    climbing_sequence,
    grasp_rung_candidates,
    highest_foot_rung,
    resolve_pattern,
)
from expert.collision_geometry import CollisionGeometry
from expert.global_posture_generator import generate_postures
from expert.plan import Plan, PlannedContact, PlannedStance
from expert.plan_checker import check_plan
from expert.posture_generator import (
    ContactTarget,
    PostureProblem,
    PostureResult,
    PostureWeights,
    check_joint_torque_fractions,
    generate_posture,
    normal_to_bar_in_frame,
    posture_cost,
    turn_about_bar,
)
from expert.robot_model import RobotModel
from expert.stance_problem import contact_target, stance_problem
from expert.stances import (
    FEET,
    LIMB_JOINT_PREFIX,
    ContactChange,
    LimbContact,
    Stance,
    rung_index,
)
from models.errors import PlanInfeasibleError, PlanningBudgetError, PlanningError
from models.ladder_spec import LadderSpec
from models.stance_geometry import CLIMBING_REFERENCE

__all__ = [
    "MODES",
    "InfeasibilityReport",
    "PlannerSettings",
    "plan_climb",
    "plan_stances",
]

MODES = ("sequential", "global")
HELD_TURN_RAD = 1.0  # how far a held contact may turn about its bar between two stances


@dataclass(frozen=True)
class Strategy:
    """Choices of one-by-one planning.

    Attributes:
        standing_hand_band: where the clamps grasp the rung reached from the floor: (|y|,
            band) [m] from the ladder's centre line, or None for anywhere on their side.
        mirror_partner: a limb joining its partner on a surface starts from the mirror image
            of the partner's pose (before the climbing reference).
    """

    standing_hand_band: tuple[float, float] | None
    mirror_partner: bool


@dataclass(frozen=True)
class PlannerSettings:
    """Planner knobs.

    Attributes:
        weights: the posture generator's cost weights.
        max_iterations: SQP iterations per attempt at one stance.
        tolerance: the generator's convergence tolerance (m, rad, N, N m).
        lateral_band_m: in the one-by-one mode, how far [m] a new sole on a rung may slide
            either side of its nominal place (None: its whole side of the rung).
        strategies: the one-by-one strategies tried in turn until a plan is found (a
            :class:`Strategy` each). One-by-one planning is greedy: a contact stays where the
            stance that made it put it, and a choice that suits that stance can leave a later
            one without a posture; another strategy makes other choices.
        global_window: stances solved together in the global mode (>= 2).
        global_max_iterations: SQP iterations per global window.
        torque_fraction: the fraction of the effort limits a planned posture's static torques
            may use (``PostureProblem.torque_fraction``): the rest is the margin the robot's
            controller needs for what the rigid model misses.
        joint_torque_fractions: joint name -> its own fraction in place of
            ``torque_fraction`` (``PostureProblem.joint_torque_fractions``).
        max_total_iterations: the planning run's budget of SQP iterations (a global repair's
            times its stances squared): the one-by-one pass with every strategy, attempt and repair,
            and the transitions; the global mode's improvement is not counted (None: no
            limit). Counted, not timed, so a budget stops the same search at the same place on
            every run; a solve that would run past it is cut where it is spent.
        transition_force_weight: the contact forces' weight (``PostureWeights.force``) in the
            transition postures, where the limb about to leave (a removal) or about to arrive
            (an addition: the posture the body holds while that limb is carried) is unloaded
            and the others carry the robot (None: the stances' weight). The stances' default,
            1e-6, leaves the forces free: with all contacts held where the stance before put
            them, the transition then keeps that stance's posture, and on the ladder a hand
            about to leave hands the other one the whole pull of a body leaning back (277 N,
            its shoulder yaw at 64 % of its limit, on the iso14122 ladder 0.60 m wide). At
            1e-3 the body moves over the feet first (the CoM 16 cm nearer the rungs, the pull
            164 N, the shoulder yaw below 31 %); the posture the body holds while the right
            hand is carried from rung 4 to rung 5 then has the left hand pull 163 N instead of
            245 N. Off by default: in MuJoCo the four-contact shift into such a transition
            overloads a wrist pitch servo in the full climb (the real load between the held
            clamps is set by the servos' strain, not the QP's forces), where the default fails
            later, in the hand's transfer. Started in the planned four-contact stance (measured
            2026-12-17) both time out in the hand's unload, 25-33 N left on it; with the
            unload accepted at 45 N both fail in the hand's transfer, the body rolling onto
            the held hand's foot until that wrist's yaw servo switches off.
        clamp_turn_rad: a new grasp on the ladder keeps its clamp's mouth within this [rad]
            of facing the robot (horizontal; None: any turn the clamp allows); standing, the
            grasps keep STANDING_CLAMP_TURN_RAD anyway. A descent's hands come down behind the
            ladder: a clamp turned mouth-down takes its bar from below, its approach passing
            under the bar it comes down to (LadderDescend-v0, firm, seed 0: a right grasp
            turned 81 degrees, its clamp stuck under rung 8, 35 mm short).
        previous_posture_pull: in the one-by-one mode, each stance's reference posture is
            moved this fraction of the way, [0, 1), towards the posture of the stance before
            (``pin.interpolate``): the posture cost then pulls towards both, in that ratio,
            and consecutive postures differ less where the contacts leave them the choice
            (0: the stance's own reference alone). A transition posture's reference moves as
            far towards the midway posture between its two stances'. The repairs' and the
            global mode's windows keep the stances' own references.
        standing_clamp_force: in the postures that stand on both soles (on the floor or the
            landing, both loaded: not the transition that lifts or sets down a foot), the
            clamps' forces weigh this per N^2 (``PostureWeights.clamp_force``; None: the
            weights' own). The soles could carry such a robot alone, and the force weight
            decides the split: at the soles' 1e-6 the clamps' many cone edges took 100-140 N
            each, which the expert's clamp load control then pulls the real clamps to. The
            expert leaves it None: at 1e-4 it mounted no more often (see the README).
    """

    weights: PostureWeights = field(default_factory=PostureWeights)
    max_iterations: int = 80
    tolerance: float = 5e-4
    lateral_band_m: float | None = 0.015
    strategies: tuple[Strategy, ...] = (
        Strategy((0.12, 0.04), False), Strategy(None, False), Strategy((0.12, 0.04), True),
        Strategy(None, True))
    global_window: int = 3
    global_max_iterations: int = 60
    torque_fraction: float = 0.75
    joint_torque_fractions: dict[str, float] = field(default_factory=dict)
    max_total_iterations: int | None = None
    transition_force_weight: float | None = None
    clamp_turn_rad: float | None = None
    previous_posture_pull: float = 0.0
    standing_clamp_force: float | None = None

    def __post_init__(self) -> None:
        if self.max_iterations < 1 or self.global_max_iterations < 1:
            raise PlanningError("max_iterations and global_max_iterations must be >= 1")
        if not self.strategies:
            raise PlanningError("strategies needs at least one entry")
        if self.global_window < 2:
            raise PlanningError(f"global_window {self.global_window} must be >= 2")
        if not self.tolerance > 0:
            raise PlanningError(f"tolerance {self.tolerance} must be > 0")
        if not 0.0 < self.torque_fraction <= 1.0:
            raise PlanningError(f"torque_fraction {self.torque_fraction} must be in (0, 1]")
        if self.transition_force_weight is not None and not self.transition_force_weight >= 0:
            raise PlanningError(f"transition_force_weight {self.transition_force_weight} must "
                                "be >= 0 or None")
        if self.clamp_turn_rad is not None and not 0.0 < self.clamp_turn_rad <= np.pi / 2:
            raise PlanningError(f"clamp_turn_rad {self.clamp_turn_rad!r} must be None or in "
                                "(0, pi/2] rad")
        if not 0.0 <= self.previous_posture_pull < 1.0:
            raise PlanningError(f"previous_posture_pull {self.previous_posture_pull!r} must be "
                                "in [0, 1)")
        if self.max_total_iterations is not None and self.max_total_iterations < 1:
            raise PlanningError(f"max_total_iterations {self.max_total_iterations} must be "
                                ">= 1 or None")
        if self.standing_clamp_force is not None and not self.standing_clamp_force >= 0:
            raise PlanningError(f"standing_clamp_force {self.standing_clamp_force!r} must be "
                                ">= 0 or None")


@dataclass(frozen=True)
class InfeasibilityReport:
    """Why planning stopped.

    Attributes:
        stance_index: the first stance (0-based, in sequence order) without a posture.
        stance: that stance.
        change: the contact change that leads to it ("" for the first stance).
        constraint: the residual that would not hold, e.g. "contact:left_hand" (the contact
            could not be reached), "equilibrium", "torque_limit", "clearance".
        value: that residual's value at the best attempt [m, rad, N or N m].
        status: the posture generator's status of the best attempt.
    """

    stance_index: int
    stance: Stance
    change: str
    constraint: str
    value: float
    status: str

    def to_dict(self) -> dict[str, Any]:
        return {"stance_index": self.stance_index, "stance": self.stance.to_list(),
                "change": self.change, "constraint": self.constraint, "value": self.value,
                "status": self.status}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> InfeasibilityReport:
        return cls(int(data["stance_index"]), Stance.from_list(data["stance"]),
                   str(data["change"]), str(data["constraint"]), float(data["value"]),
                   str(data["status"]))

    def __str__(self) -> str:
        after = f" (after: {self.change})" if self.change else ""
        return (f"no statically stable posture for stance {self.stance_index} [{self.stance}]"
                f"{after}: {self.constraint} does not hold ({self.value:.3g}); generator: "
                f"{self.status}")


# [m] and [rad]: a start placement this near its plane stays as is. Half-sitting's soles are
# 2e-7 m above the floor: the climbs' plans, which start there, are unchanged.
ON_SURFACE_TOLERANCE = 1e-6


def onto_surface(target: ContactTarget, frame_placement: pin.SE3, into_region: bool = False
                 ) -> pin.SE3:
    """``frame_placement`` (world) of a planar ``target``'s frame put level on its plane,
    where it is on it (its place and heading in the plane kept: a robot's soles stay where it
    stands, not moved into the target's region), or with ``into_region`` the nearest such
    placement within the target's rectangle and yaw range (a sole sensed on a step is on the
    step, whose depth the rectangle is). A sensed start posture's sole lies a few mm off its
    step (on tasks-v0's descents 5-8 mm above it, on seed 1000 4.7 mm beyond its depth), and
    held there the plan failed its own checker. Other targets' placements are returned as
    they are (a contact on a bar is held by its place along it only, :func:`held_target`)."""
    if target.model != "planar":
        return frame_placement
    local = target.placement.actInv(frame_placement)
    t, b = float(local.translation[0]), float(local.translation[1])
    yaw = float(np.arctan2(local.rotation[1, 0], local.rotation[0, 0]))
    if into_region:
        t_min, t_max, b_min, b_max = target.rectangle
        t, b = float(np.clip(t, t_min, t_max)), float(np.clip(b, b_min, b_max))
        if target.yaw_range is not None:
            yaw = float(np.clip(yaw, *target.yaw_range))
    level = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, yaw), np.array([t, b, 0.0]))
    if (np.max(np.abs(level.translation - local.translation)) <= ON_SURFACE_TOLERANCE
            and np.max(np.abs(level.rotation - local.rotation)) <= ON_SURFACE_TOLERANCE):
        return frame_placement
    return target.placement * level


def held_target(target: ContactTarget, frame_placement: pin.SE3, turn_weight: float = 0.0
                ) -> ContactTarget:
    """``target`` held where a stance before put its frame (``frame_placement``, world): a
    contact on a bar keeps its place along the bar but may still turn about it by up to
    ``HELD_TURN_RAD`` (a clamp or a sole rocks on a round rung; the cylindrical model with its
    slide range shut), a clamp's turn costing ``turn_weight`` per rad^2 (from
    ``PostureWeights.held_turn``); any other contact is fixed (6 constraints)."""
    if target.model != "cylindrical":
        return ContactTarget(target.contact, "fixed", frame_placement)
    point = frame_placement.act(target.point_in_frame)
    along = float(target.placement.rotation[:, 0] @ (point - target.placement.translation))
    if target.turn_range is not None and target.contact.kind != "clamp_on_bar":
        return replace(target, slide_range=(along, along))  # a sole's rock bounds hold
    # A clamp turns about its bar from where it was (a new grasp's bounds were its own), a
    # rectangular bar's within the turns at which it fits the cavity where it is held.
    low, high, fits = -HELD_TURN_RAD, HELD_TURN_RAD, None
    if target.fit_turns is not None:
        held = turn_about_bar(target, frame_placement.rotation)
        fit_low, fit_high = min(target.fit_turns, key=lambda i: distance_to_interval(i, held))
        # Where it is held (0) stays in the range, even a hair outside the fit.
        low, high = min(max(low, fit_low - held), 0.0), max(min(high, fit_high - held), 0.0)
        fits = ((fit_low - held, fit_high - held),)
    reference = frame_placement.rotation @ normal_to_bar_in_frame(target)
    return replace(target, slide_range=(along, along), turn_range=(low, high),
                   turn_reference=reference, turn_weight=turn_weight, fit_turns=fits)


def distance_to_interval(interval: tuple[float, float], value: float) -> float:
    """How far ``value`` lies outside ``interval`` (low, high): 0 inside."""
    return max(interval[0] - value, value - interval[1], 0.0)


def apply_settings(problem: PostureProblem, settings: PlannerSettings) -> PostureProblem:
    """``problem`` (changed in place) with ``settings``' iteration limit, tolerance and torque
    fractions: how the planner solves every posture."""
    problem.max_iterations = settings.max_iterations
    problem.tolerance = settings.tolerance
    problem.torque_fraction = settings.torque_fraction
    problem.joint_torque_fractions = dict(settings.joint_torque_fractions)
    return problem


class _Context:
    """The models a planning run shares: the rigid robot, the ladder's collision geometry
    with the jaws shut."""

    def __init__(self, ladder: LadderSpec, jaw_stop_rad: float, settings: PlannerSettings,
                 robot: RobotModel | None) -> None:
        self.ladder, self.jaw_stop_rad, self.settings = ladder, jaw_stop_rad, settings
        self.strategy = settings.strategies[0]
        self.robot = robot or RobotModel.load()
        check_joint_torque_fractions(self.robot, settings.joint_torque_fractions, PlanningError)
        self.collision = CollisionGeometry(ladder, self.robot.model, floor=True)
        self.collision.set_jaw_angles([jaw_stop_rad, jaw_stop_rad])
        model = self.robot.model
        self.reference_joints = {model.idx_qs[model.getJointId(name)]: value
                                 for name, value in CLIMBING_REFERENCE.items()}
        self.limb_q_indices = {
            limb: [model.idx_qs[j] for j in range(2, model.njoints)
                   if model.names[j].startswith(prefix)]
            for limb, prefix in LIMB_JOINT_PREFIX.items()}
        self.iterations = 0  # SQP iterations spent by this run
        # The latest solve that did not converge ("<where>: <status>"): what a budget error
        # reports as the constraint that would not hold.
        self.last_failure = ""
        # The farthest stance the one-by-one passes reached (the budget's error names it: a
        # later strategy can run out at an earlier stance).
        self.farthest_stance = 0
        # Where the first stance's contacts are, when the robot stands there (q_start): held
        # by every problem of that stance, the global windows' included.
        self.start_placements: dict[str, pin.SE3] = {}
        # Postures found for stances before their turn in the sequence (the grasp from the
        # floor): that stance's last guess.
        self.guesses: dict[Stance, np.ndarray] = {}
        # (limb, surface) -> the turns [rad] its clamp keeps on that rectangular bar, chosen
        # where the bar fits the cavity (fit_grasps); a strategy chooses its own.
        self.fit_windows: dict[tuple[str, str], tuple[float, float]] = {}
        # The answers of the solves made, by problem and guess (_solve_key): the strategies and
        # the grasp rung's search pose the same problems from the same guesses again (the
        # tasks-v0 climb seed 1000: 5 of 80 solves, 238 of 1220 SQP iterations), and the
        # generator is deterministic, so an answer known is not solved nor counted again.
        self.solved: dict[str, PostureResult] = {}

    def spend(self, result, where: str, stances: int = 1):
        """Counts ``result``'s iterations against the budget, a global solve's times the square
        of its ``stances``: its iterations cost more than its stances' single ones (on the
        scaffold, 5074 repair iterations counted once per stance took 15 minutes, where a
        climb's 800 one-stance iterations take 10-30 s). Returns ``result``."""
        self.iterations += result.iterations * stances**2
        if not result.converged:
            self.last_failure = f"{where}: {result.status}"
        return result

    def solve(self, problem: PostureProblem, q_init: np.ndarray,
              lambda_init: np.ndarray | None, where: str) -> PostureResult:
        """``generate_posture`` within the budget, counted: ``problem.max_iterations`` is
        lowered to what the budget has left (never raised again, so a problem tried from
        several guesses stays within it)."""
        problem.max_iterations = self.affordable(problem.max_iterations, where)
        key = _solve_key(problem, q_init, lambda_init)
        known = self.solved.get(key)
        if known is not None:
            if not known.converged:
                self.last_failure = f"{where}: {known.status}"
            return copy.deepcopy(known)
        result = self.spend(generate_posture(problem, q_init, lambda_init), where)
        self.solved[key] = copy.deepcopy(result)
        return result

    def solve_window(self, problems: list[PostureProblem], q_inits: list[np.ndarray],
                     where: str):
        """``generate_postures`` of a window within the budget, counted (see :meth:`spend`)."""
        for problem in problems:
            problem.max_iterations = self.affordable(problem.max_iterations, where,
                                                     len(problems))
        return self.spend(generate_postures(problems, None, q_inits), where,
                          stances=len(problems))

    def affordable(self, iterations: int, where: str, stances: int = 1) -> int:
        """``iterations``, or fewer: as many as the budget has left for a solve of
        ``stances`` stances, so that a run never spends more than its budget and stops as
        soon as it is spent (on the scaffold a repair's last window once took the count from
        4724 to 8564). Raises PlanningBudgetError, naming the latest solve that did not
        converge and its worst residuals (on a ladder too narrow for the clamps, a contact
        that does not hold), when not one is left."""
        budget = self.settings.max_total_iterations
        if budget is None:
            return iterations
        left = (budget - self.iterations) // stances**2
        if left < 1:
            failed = (f"; the last solve that failed, {self.last_failure}"
                      if self.last_failure else "")
            strategy = self.settings.strategies.index(self.strategy) + 1
            raise PlanningBudgetError(
                f"planning stopped at {where} (strategy {strategy} of "
                f"{len(self.settings.strategies)}, the farthest stance reached "
                f"{self.farthest_stance}): {self.iterations} SQP iterations spent, the budget "
                f"of {budget} (PlannerSettings.max_total_iterations) left none for it{failed}")
        return min(iterations, left)

    def problem(self, stance: Stance, fixed: dict[str, pin.SE3] | None = None,
                released: LimbContact | None = None, banded: bool = True) -> PostureProblem:
        """The stance's problem; the limbs of ``fixed`` held at those frame placements (a
        contact on a bar free to turn about it, :func:`held_target`); the contact just
        ``released`` exempt from clearance against its surface; the new rung contacts within
        the lateral band (``banded``) or anywhere on their side."""
        band = self.settings.lateral_band_m if banded else None
        weights = self.settings.weights
        if stance.stands_on_ground and self.settings.standing_clamp_force is not None:
            weights = replace(weights, clamp_force=self.settings.standing_clamp_force)
        problem = stance_problem(self.robot, self.collision, self.ladder, stance,
                                 self.jaw_stop_rad, weights, released=released,
                                 lateral_band_m=band,
                                 standing_hand_band=(self.strategy.standing_hand_band
                                                     if banded else None),
                                 clamp_turn_rad=self.settings.clamp_turn_rad)
        apply_settings(problem, self.settings)
        for index, (limb, target) in enumerate(zip(stance.contacts, problem.contacts)):
            if fixed and limb.limb in fixed:
                problem.contacts[index] = held_target(target, fixed[limb.limb],
                                                      problem.weights.held_turn)
            elif (limb.limb, limb.surface) in self.fit_windows:
                low, high = self.fit_windows[limb.limb, limb.surface]
                if target.turn_range is not None:
                    low, high = max(low, target.turn_range[0]), min(high, target.turn_range[1])
                problem.contacts[index] = replace(target, turn_range=(low, max(low, high)))
        return problem

    def fit_grasps(self, stance: Stance, problem: PostureProblem, result: PostureResult,
                   fixed: dict[str, pin.SE3] | None, released: LimbContact | None,
                   where: str) -> tuple[PostureProblem, PostureResult]:
        """``stance``'s solution ``result`` with each new grasp of a rectangular bar turned to
        where the bar fits the clamp (ContactTarget.fit_turns: a square bar only near face-on):
        a grasp that converged outside re-solved from there with its turn bounded to the
        nearest fitting interval (the next nearest if that fails), the interval then kept for
        that limb on that bar (``fit_windows``) by every problem after. Returns the problem
        and result that hold (the last tried when none converges)."""
        for limb, target in zip(stance.contacts, problem.contacts):
            key = (limb.limb, limb.surface)
            if (target.fit_turns is None or key in self.fit_windows
                    or (fixed and limb.limb in fixed)):
                continue
            placements = _frame_placements(self.robot, result.q, problem, stance)
            turn = turn_about_bar(target, placements[limb.limb].rotation)
            allowed = target.turn_range or (-np.pi, np.pi)
            windows = [(max(low, allowed[0]), min(high, allowed[1]))
                       for low, high in target.fit_turns]
            windows = sorted((w for w in windows if w[0] <= w[1]),
                             key=lambda w: distance_to_interval(w, turn))
            if not windows:
                raise PlanningError(
                    f"{limb.limb} on {limb.surface}: the {self.ladder.rung_profile} rung fits "
                    f"the clamp at no turn within {allowed[0]:.2f}..{allowed[1]:.2f} rad")
            if distance_to_interval(windows[0], turn) == 0.0:
                self.fit_windows[key] = windows[0]
                continue
            for window in windows[:FIT_WINDOW_TRIES]:
                self.fit_windows[key] = window
                problem = self.problem(stance, fixed, released)
                result = self.solve(problem, result.q, None,
                                    f"{where} ({limb.limb} turned to fit {limb.surface})")
                if result.converged:
                    break
            if not result.converged:
                self.fit_windows[key] = windows[0]
                return problem, result
        return problem, result

    def mirror_partner(self, q: np.ndarray, stance: Stance, added: LimbContact
                       ) -> np.ndarray | None:
        """``q`` with the added limb's chain the mirror image of its partner's (the other
        foot or hand), when the partner touches the same surface: a limb joining the other
        on a rung takes the pose that one found. None otherwise."""
        partner = PARTNER[added.limb]
        if stance.surface(partner) != added.surface:
            return None
        q = q.copy()
        signs = MIRROR_SIGNS["RLEG_" if added.is_foot else "RARM_"]
        for mine, theirs, sign in zip(self.limb_q_indices[added.limb],
                                      self.limb_q_indices[partner], signs):
            q[mine] = np.clip(sign * q[theirs], self.robot.model.lowerPositionLimit[mine],
                              self.robot.model.upperPositionLimit[mine])
        return q

    def reset_limb(self, q: np.ndarray, limb: str) -> np.ndarray:
        """``q`` with ``limb``'s chain at the climbing reference (where it has one)."""
        q = q.copy()
        for index in self.limb_q_indices[limb]:
            if index in self.reference_joints:
                q[index] = self.reference_joints[index]
        return q


def _frame_placements(robot: RobotModel, q: np.ndarray, problem: PostureProblem,
                      stance: Stance) -> dict[str, pin.SE3]:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return {limb.limb: data.oMf[robot.frame_id(target.contact.frame)].copy()
            for limb, target in zip(stance.contacts, problem.contacts)}


def _planned_stance(ctx: _Context, stance: Stance, problem: PostureProblem,
                    result: PostureResult) -> PlannedStance:
    placements = _frame_placements(ctx.robot, result.q, problem, stance)
    contacts = []
    for limb, target in zip(stance.contacts, problem.contacts):
        contact = target.contact
        contacts.append(PlannedContact(
            limb.limb, limb.surface, contact.kind, target.model, contact.frame,
            contact.points.copy(), contact.normals.copy(), result.forces[contact.name].copy(),
            placements[limb.limb].homogeneous.copy(), contact.friction))
    return PlannedStance(stance, result.q.copy(), contacts, result.tau.copy(),
                         posture_cost(problem, result.q, result.lambdas), dict(result.residuals),
                         result.iterations, result.solve_time_ms)


def _report(index: int, stances: list[Stance], result: PostureResult) -> InfeasibilityReport:
    residuals = {k: v for k, v in result.residuals.items() if k != "step"}
    worst = max(residuals, key=residuals.get)
    change = str(stances[index - 1].change_to(stances[index])) if index > 0 else ""
    return InfeasibilityReport(index, stances[index], change, worst, residuals[worst],
                               result.status)


def _solve_key(problem: PostureProblem, q_init: np.ndarray,
               lambda_init: np.ndarray | None) -> str:
    """A digest of everything a posture solve depends on: the problem's fields (but the robot
    and the collision geometry, one per planning run) and the guess, bit for bit."""
    fields = {f.name: getattr(problem, f.name) for f in dataclasses.fields(problem)
              if f.name not in ("robot", "collision")}
    guess = (np.asarray(q_init, dtype=float).tobytes(),
             None if lambda_init is None else np.asarray(lambda_init, dtype=float).tobytes())
    return hashlib.sha256(pickle.dumps((fields, guess))).hexdigest()


def _solve_sequential(ctx: _Context, stances: list[Stance], q_start: np.ndarray | None,
                      repair: bool = True) -> list[tuple[PostureProblem, PostureResult]]:
    solved: list[tuple[PostureProblem, PostureResult]] = []
    q_previous = q_start
    for index, stance in enumerate(stances):
        ctx.farthest_stance = max(ctx.farthest_stance, index)
        fixed = None
        inits: list[np.ndarray] = []
        released = _released(stances, index)
        if solved:
            before, before_result = solved[-1][0], solved[-1][1]
            previous_stance = stances[index - 1]
            placements = _frame_placements(ctx.robot, before_result.q, before, previous_stance)
            fixed = {limb: placements[limb] for limb in stance.limbs
                     if previous_stance.surface(limb) == stance.surface(limb)}
            change = previous_stance.change_to(stance)
            periodic = _periodic_guess(ctx.ladder, stances, solved, index)
            if periodic is not None:
                inits.append(periodic)
            if change.kind == "add":
                mirrored = ctx.mirror_partner(q_previous, stance, change.contact)
                if mirrored is not None and ctx.strategy.mirror_partner:
                    inits.append(mirrored)
                inits.append(ctx.reset_limb(q_previous, change.contact.limb))
            inits.append(q_previous)
        elif q_start is not None:
            inits.append(q_start)
            problem = ctx.problem(stance)  # its contacts where the robot stands now:
            fixed = _frame_placements(ctx.robot, q_start, problem, stance)
            for limb, target in zip(stance.contacts, problem.contacts):
                fixed[limb.limb] = onto_surface(target, fixed[limb.limb],
                                                into_region=rung_index(limb.surface) is not None)
            ctx.start_placements = dict(fixed)
        problem = ctx.problem(stance, fixed, released)
        pull = ctx.settings.previous_posture_pull
        if pull > 0 and q_previous is not None:
            problem.q_ref = pin.interpolate(ctx.robot.model, problem.q_ref, q_previous, pull)
        inits.append(problem.q_ref)
        best = None
        for q_init in _initial_guesses(ctx, problem, inits, f"stance {index}",
                                       ctx.guesses.get(stance)):
            q_init, lambda_init = q_init if isinstance(q_init, tuple) else (q_init, None)
            result = ctx.solve(problem, q_init, lambda_init, f"stance {index}")
            if result.converged:
                best = result
                break
            if best is None or _badness(result) < _badness(best):
                best = result
        if best.converged:
            problem, best = ctx.fit_grasps(stance, problem, best, fixed, released,
                                           f"stance {index}")
        if best.converged:
            solved.append((problem, best))
        elif not (repair and _repair(ctx, stances, solved, index, best.q)):
            raise PlanInfeasibleError(_report(index, stances, best))
        q_previous = solved[-1][1].q
    return solved


def _solve_transition(ctx: _Context, stances: list[Stance],
                      solved: list[tuple[PostureProblem, PostureResult]],
                      transitions: dict[int, tuple[PostureProblem, PostureResult]], index: int
                      ) -> tuple[Stance, PostureProblem, PostureResult]:
    """The transition posture into stance ``index`` (``PlannedStance.transition``): the
    contacts of the larger of the two stances, held where that stance put them, the changed
    one unloaded, a clamp turning about its bar within a held turn of both stances'
    placements. Guesses: the same transition one climbing cycle lower carried up (from the
    solved ``transitions``), the two stances' postures, the reference. Raises
    PlanInfeasibleError when it has none."""
    before, after = stances[index - 1], stances[index]
    change = before.change_to(after)
    larger = index - 1 if change.kind == "remove" else index
    union = stances[larger]
    larger_problem, larger_result = solved[larger]
    placements = _frame_placements(ctx.robot, larger_result.q, larger_problem, union)
    problem = ctx.problem(union, placements)
    pull = ctx.settings.previous_posture_pull
    if pull > 0:
        model = ctx.robot.model
        between = pin.interpolate(model, solved[index - 1][1].q, solved[index][1].q, 0.5)
        problem.q_ref = pin.interpolate(model, problem.q_ref, between, pull)
    if ctx.settings.transition_force_weight is not None:
        problem.weights = replace(problem.weights, force=ctx.settings.transition_force_weight)
    if change.contact.is_foot:  # on one sole: the clamps share the load at the weights' own
        problem.weights = replace(problem.weights,
                                  clamp_force=ctx.settings.weights.clamp_force)
    smaller = index if larger == index - 1 else index - 1
    others = _frame_placements(ctx.robot, solved[smaller][1].q, solved[smaller][0],
                               stances[smaller])
    for k, limb in enumerate(union.contacts):
        target = problem.contacts[k]
        if limb == change.contact:
            problem.contacts[k] = replace(target, carries_force=False)
        elif target.turn_range is not None and target.contact.kind == "clamp_on_bar":
            # Within a held turn of both stances' placements of this clamp.
            other = turn_about_bar(target, others[limb.limb].rotation)
            low = max(target.turn_range[0], other - HELD_TURN_RAD)
            high = min(target.turn_range[1], other + HELD_TURN_RAD)
            problem.contacts[k] = replace(target, turn_range=(low, max(low, high)))
    # The larger stance's posture with its forces (the unloaded contact's are zeroed by the
    # generator) is the closest guess; the other stance's and the reference come after.
    lambdas = np.concatenate([larger_result.lambdas[t.contact.name]
                              for t in larger_problem.contacts])
    inits: list = [(larger_result.q, lambdas),
                   solved[index - 1 if larger == index else index][1].q, problem.q_ref]
    source = _period_source(stances, index)
    if source is not None and source[0] in transitions:
        inits.insert(0, _carried_up(ctx.ladder, *transitions[source[0]], source[1]))
    best = None
    for q_init in inits:
        q_init, lambda_init = q_init if isinstance(q_init, tuple) else (q_init, None)
        result = ctx.solve(problem, q_init, lambda_init, f"the transition into stance {index}")
        if result.converged:
            return union, problem, result
        if best is None or _badness(result) < _badness(best):
            best = result
    report = _report(index, stances, best)
    raise PlanInfeasibleError(replace(report, change=f"{report.change}; its transition "
                                      f"posture, {change.contact.limb} unloaded"))


def _window_problems(ctx: _Context, stances: list[Stance],
                     solved: list[tuple[PostureProblem, PostureResult]], start: int, stop: int,
                     max_iterations: int) -> list[PostureProblem]:
    """The problems of stances [start, stop) for a global solve: every contact on its
    surface's model (linked inside the window by the global generator), but the contacts
    shared with the solved stances just outside the window, held where those put them."""
    problems = []
    for index in range(start, stop):
        fixed = {}
        for neighbour in (index - 1, index + 1):
            if start <= neighbour < stop or not 0 <= neighbour < len(solved):
                continue  # inside the window (linked), or not solved (free)
            n_problem, n_result = solved[neighbour]
            placements = _frame_placements(ctx.robot, n_result.q, n_problem, stances[neighbour])
            fixed.update({limb: placements[limb] for limb in stances[index].limbs
                          if stances[neighbour].surface(limb) == stances[index].surface(limb)})
        if index == 0:
            fixed.update(ctx.start_placements)
        problem = ctx.problem(stances[index], fixed, _released(stances, index), banded=False)
        problem.max_iterations = max_iterations
        problems.append(problem)
    return problems


def _repair(ctx: _Context, stances: list[Stance],
            solved: list[tuple[PostureProblem, PostureResult]], index: int,
            q_failed: np.ndarray) -> bool:
    """Stance ``index`` has no posture with the contacts where the stances before left them
    (one-by-one planning is greedy): re-plan it together with the stances before it, the
    contacts they share free on their surfaces and linked (the global mode, on a window
    growing back to ``REPAIR_WINDOWS`` stances). Replaces those stances and appends this one
    in ``solved`` on success."""
    for window in REPAIR_WINDOWS:
        start = index - window + 1
        if start < 0:
            break
        problems = _window_problems(ctx, stances, solved, start, index + 1,
                                    ctx.settings.global_max_iterations)
        q_inits = [solved[i][1].q for i in range(start, index)] + [q_failed]
        result = ctx.solve_window(problems, q_inits, f"the repair of stance {index}")
        if result.converged:
            del solved[start:]
            solved.extend(zip(problems, result.stances))
            return True
    return False


FIT_WINDOW_TRIES = 2  # a grasp outside its bar's fitting turns: the nearest intervals tried
PERIOD_SEARCH_STANCES = 16  # how far back a climb's repeating stance is looked for
REPAIR_WINDOWS = (2, 3, 4, 6, 8)
PARTNER = {"right_foot": "left_foot", "left_foot": "right_foot", "right_hand": "left_hand",
           "left_hand": "right_hand"}
# HRP-2's legs (hip yaw, roll, pitch, knee, ankle pitch, roll) and arms (shoulder pitch, roll,
# yaw, elbow, wrist yaw, pitch): the yaw and roll joints change sign in the mirror.
MIRROR_SIGNS = {"RLEG_": (-1, -1, 1, 1, 1, -1), "RARM_": (1, -1, -1, 1, -1, 1)}


def _rung_offset(a: Stance, b: Stance) -> int | None:
    """k if every limb of ``b`` is on the rung k above its rung in ``a`` (same limbs, all on
    rungs, k != 0), else None."""
    if a.limbs != b.limbs:
        return None
    offsets = set()
    for limb in a.limbs:
        ra, rb = rung_index(a.surface(limb)), rung_index(b.surface(limb))
        if ra is None or rb is None:
            return None
        offsets.add(rb - ra)
    return offsets.pop() if len(offsets) == 1 and 0 not in offsets else None


def _periodic_guess(ladder: LadderSpec, stances: list[Stance],
                    solved: list[tuple[PostureProblem, PostureResult]], index: int
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """A climb repeats itself: stance ``index`` is an earlier stance k rungs higher, reached by
    the same change. That stance's posture carried k rungs up the ladder's axis (the ladder is
    the same there), with its forces, is then a guess (q, lambda) that converges at once."""
    source = _period_source(stances, index)
    if source is None:
        return None
    j, k = source
    return _carried_up(ladder, *solved[j], k)


def _period_source(stances: list[Stance], index: int) -> tuple[int, int] | None:
    """(j, k): the latest earlier stance j that is stance ``index`` k rungs lower, reached by
    the same change; None if there is none."""
    for j in range(index - 1, max(index - PERIOD_SEARCH_STANCES, 1) - 1, -1):
        k = _rung_offset(stances[j], stances[index])
        if k is not None and _rung_offset(stances[j - 1], stances[index - 1]) == k:
            return j, k
    return None


def _carried_up(ladder: LadderSpec, problem: PostureProblem, result: PostureResult, k: int
                ) -> tuple[np.ndarray, np.ndarray]:
    """(q, lambda): a solved posture carried k rungs up the ladder's axis, with its forces."""
    q = result.q.copy()
    q[:3] += k * ladder.pitch * np.array([ladder.cot_angle, 0.0, 1.0])
    lam = np.concatenate([result.lambdas[t.contact.name] for t in problem.contacts])
    return q, lam


def _initial_guesses(ctx: _Context, problem: PostureProblem, inits: list[np.ndarray],
                     where: str, last: np.ndarray | None = None):
    """The guesses to start ``problem`` from, lazily: each of ``inits``, then the first of
    them carried to the contacts without clearances (the clearance rows can hold a limb
    behind a rung on its way to the next one; from the contacts, they push it out), then
    ``last`` (a posture found for the stance before its turn, :attr:`_Context.guesses`:
    after the others, which carry on from the choices of the stances before)."""
    yield from inits
    free = replace(problem, clearance_pairs=[])
    first = inits[0][0] if isinstance(inits[0], tuple) else inits[0]
    result = ctx.solve(free, first, None, where)
    if result.residuals.get("equilibrium", np.inf) < 1.0:
        yield result.q
    if last is not None:
        yield last


def _released(stances: list[Stance], index: int) -> LimbContact | None:
    """The contact removed on the way into stance ``index``, if that change is a removal."""
    if index == 0:
        return None
    change: ContactChange = stances[index - 1].change_to(stances[index])
    return change.contact if change.kind == "remove" else None


def _badness(result: PostureResult) -> float:
    return max(v for k, v in result.residuals.items() if k != "step")


def _improve_globally(ctx: _Context, stances: list[Stance],
                      solved: list[tuple[PostureProblem, PostureResult]]
                      ) -> list[tuple[PostureProblem, PostureResult]]:
    """Window by window (``global_window`` stances, consecutive windows sharing a stance),
    the stances solved together (:func:`_window_problems`). A window's solution is kept only
    if it converged at a lower total cost."""
    settings = ctx.settings
    solved = list(solved)
    window = settings.global_window
    for start in range(0, len(stances) - 1, window - 1):
        stop = min(start + window, len(stances))
        problems = _window_problems(ctx, stances, solved, start, stop,
                                    settings.global_max_iterations)
        result = generate_postures(problems, None, [solved[i][1].q for i in range(start, stop)])
        if not result.converged:
            continue
        old = sum(posture_cost(solved[i][0], solved[i][1].q, solved[i][1].lambdas)
                  for i in range(start, stop))
        new = sum(posture_cost(p, r.q, r.lambdas) for p, r in zip(problems, result.stances))
        if new >= old:
            continue
        candidate = solved[:start] + list(zip(problems, result.stances)) + solved[stop:]
        if _window_passes(ctx, stances, candidate, start, stop):
            solved = candidate
    return solved


def _window_passes(ctx: _Context, stances: list[Stance],
                   solved: list[tuple[PostureProblem, PostureResult]], start: int, stop: int
                   ) -> bool:
    """The checker on stances [start - 1, stop] of ``solved``: a window linked inside may
    turn a contact about its bar farther than a held contact may, from one stance to the
    next."""
    low, high = max(start - 1, 0), min(stop + 1, len(stances))
    planned = [_planned_stance(ctx, stances[i], *solved[i]) for i in range(low, high)]
    model = ctx.robot.model
    plan = Plan(ctx.ladder, ctx.jaw_stop_rad, "up", "global",
                [model.names[j] for j in range(2, model.njoints)], planned)
    return check_plan(plan, ctx.robot, held_turn_rad=HELD_TURN_RAD).passed


def plan_stances(ladder: LadderSpec, stances: list[Stance], *, jaw_stop_rad: float,
                 mode: str = "sequential", direction: str = "up",
                 pattern: ClimbingPattern | None = None,
                 settings: PlannerSettings | None = None, robot: RobotModel | None = None,
                 q_start: np.ndarray | None = None) -> Plan:
    """The plan of the contact sequence ``stances`` on ``ladder``.

    Args:
        ladder: the known ladder.
        stances: the sequence, each one contact change from the next.
        jaw_stop_rad: the shut clamps' jaw angle (the gripper preset's ``jaw_stop_rad``).
        mode: "sequential" or "global" (see the module's docstring).
        direction: recorded in the plan ("up" or "down").
        pattern: recorded in the plan (None for a user sequence).
        settings: planner knobs; robot: the rigid model (loaded if None).
        q_start: (nq,) the robot's current posture (its model's estimate): the first
            stance's contacts are held where it puts them, and it is the first stance's first
            guess. A plan from where the robot stands, rather than where the planner likes.

    Raises:
        PlanningError: bad input (an unknown mode, stances not one change apart, surfaces the
            ladder lacks).
        PlanInfeasibleError: a stance without a statically stable posture (its report names
            the stance and the constraint).
    """
    _check_request(ladder, stances, mode, jaw_stop_rad)
    settings = settings or PlannerSettings()
    return _plan_stances(_Context(ladder, jaw_stop_rad, settings, robot), stances, mode,
                         direction, pattern, q_start, time.perf_counter())


def _check_request(ladder: LadderSpec, stances: list[Stance], mode: str,
                   jaw_stop_rad: float) -> None:
    """Raises PlanningError for an unknown mode, an empty sequence, stances not one change
    apart or a contact the robot cannot make on ``ladder``."""
    if mode not in MODES:
        raise PlanningError(f"planning mode {mode!r}; allowed: {MODES}")
    if not stances:
        raise PlanningError("a plan needs at least one stance")
    for before, after in zip(stances, stances[1:]):
        before.change_to(after)
    for stance in stances:
        for limb in stance.contacts:
            contact_target(ladder, limb, jaw_stop_rad)  # raises on a surface it cannot use


def _plan_stances(ctx: _Context, stances: list[Stance], mode: str, direction: str,
                  pattern: ClimbingPattern | None, q_start: np.ndarray | None,
                  started: float) -> Plan:
    """:func:`plan_stances` within ``ctx`` (its budget, its count of iterations spent), the
    run having started at ``started`` (``time.perf_counter()``)."""
    ladder, jaw_stop_rad, settings = ctx.ladder, ctx.jaw_stop_rad, ctx.settings
    solved = None
    reports = []
    for strategy in settings.strategies:
        ctx.strategy = strategy
        ctx.fit_windows = {}
        try:
            solved = _solve_sequential(ctx, stances, q_start)
            break
        except PlanInfeasibleError as error:
            reports.append(error.report)
    if solved is None:  # report the attempt that got farthest
        raise PlanInfeasibleError(max(reports, key=lambda r: r.stance_index))
    sequential_cost = None
    if mode == "global" and len(stances) > 1:
        sequential_cost = float(sum(posture_cost(problem, result.q, result.lambdas)
                                    for problem, result in solved))
        solved = _improve_globally(ctx, stances, solved)
    planned = [_planned_stance(ctx, stance, problem, result)
               for stance, (problem, result) in zip(stances, solved)]
    transitions: dict[int, tuple[PostureProblem, PostureResult]] = {}
    for index in range(1, len(stances)):
        union, problem, result = _solve_transition(ctx, stances, solved, transitions, index)
        transitions[index] = (problem, result)
        planned[index].transition = _planned_stance(ctx, union, problem, result)
    model = ctx.robot.model
    plan = Plan(ladder, jaw_stop_rad, direction, mode,
                [model.names[j] for j in range(2, model.njoints)], planned,
                pattern.to_dict() if pattern is not None else None,
                time.perf_counter() - started, sequential_cost, ctx.iterations)
    report = check_plan(plan, ctx.robot, held_turn_rad=HELD_TURN_RAD)
    if not report.passed:
        raise PlanningError(f"the planner's own plan fails the checker: {report}")
    return plan


def plan_climb(ladder: LadderSpec, *, jaw_stop_rad: float, direction: str = "up",
               pattern: ClimbingPattern | str | None = None, target_rung: int | None = None,
               to_landing: bool = False, mode: str = "sequential",
               settings: PlannerSettings | None = None, robot: RobotModel | None = None,
               q_start: np.ndarray | None = None) -> Plan:
    """Plans climbing ``ladder`` up from the floor to ``target_rung`` (or onto the landing),
    or, with ``direction="down"``, the reverse plan: from there down to the floor.

    ``pattern`` None: the patterns of :func:`~expert.climbing_pattern.candidate_patterns`
    in turn (the ladder's default, then its fallbacks), each with a budget of its own
    (``PlannerSettings.max_total_iterations``), until one gives a plan; the default target
    rung is the first pattern's; a pattern whose stances are those of one tried before is
    skipped. When none gives a plan, the first pattern's failure is raised, the others' in
    its notes. A pattern given is the only one tried.

    The hands grasp, from the floor, the first rung of
    :func:`~expert.climbing_pattern.grasp_rung_candidates` on which a posture holds both
    clamps with the soles where the robot stands (:func:`_grasp_rung_from_the_floor`, counted
    in the budget). See :func:`plan_stances` for the other arguments and the errors."""
    if direction not in ("up", "down"):
        raise PlanningError(f"direction {direction!r}; allowed: 'up', 'down'")
    started = time.perf_counter()
    patterns = ([resolve_pattern(ladder, pattern)] if pattern is not None
                else candidate_patterns(ladder))
    if target_rung is None and not to_landing:
        target_rung = highest_foot_rung(ladder, patterns[0])
    robot = robot or RobotModel.load()
    failures: list[tuple[str, PlanInfeasibleError | PlanningBudgetError]] = []
    sequences: list[list[list[Stance]]] = []  # per pattern tried, per grasp rung
    for candidate in patterns:
        sequence = [climbing_sequence(ladder, candidate, target_rung, to_landing, grasp_rung=g)
                    for g in grasp_rung_candidates(ladder)]
        if sequence in sequences:  # the same stances as a pattern tried: the same failure
            continue
        sequences.append(sequence)
        try:
            plan = _plan_climb_with(ladder, candidate, jaw_stop_rad, target_rung, to_landing,
                                    mode, settings, robot, q_start, started)
        except (PlanInfeasibleError, PlanningBudgetError) as error:
            failures.append((candidate.name, error))
            continue
        return plan.reversed() if direction == "down" else plan
    first = failures[0][1]
    for name, error in failures[1:]:
        first.add_note(f"the fallback pattern {name!r} failed too: {error}")
    raise first


def _plan_climb_with(ladder: LadderSpec, pattern: ClimbingPattern, jaw_stop_rad: float,
                     target_rung: int | None, to_landing: bool, mode: str,
                     settings: PlannerSettings | None, robot: RobotModel,
                     q_start: np.ndarray | None, started: float) -> Plan:
    """:func:`plan_climb` up with one ``pattern``, in a planning context (budget) of its own."""
    _check_request(ladder, climbing_sequence(ladder, pattern, target_rung, to_landing), mode,
                   jaw_stop_rad)
    ctx = _Context(ladder, jaw_stop_rad, settings or PlannerSettings(), robot)
    grasp = _grasp_rung_from_the_floor(
        ctx, q_start, lambda rung: climbing_sequence(ladder, pattern, target_rung, to_landing,
                                                     grasp_rung=rung))
    stances = climbing_sequence(ladder, pattern, target_rung, to_landing, grasp_rung=grasp)
    return _plan_stances(ctx, stances, mode, "up", pattern, q_start, started)


def _grasp_rung_from_the_floor(ctx: _Context, q_start: np.ndarray | None,
                               mount_stances: Callable[[int], list[Stance]]) -> int:
    """The first of :func:`~expert.climbing_pattern.grasp_rung_candidates` that both clamps
    reach from the floor, the soles held where ``q_start`` puts them (anywhere on the floor
    without it): the first candidate when none does (its plan then reports what does not
    hold). A rung is reached when the first stances of ``mount_stances(rung)`` (standing,
    the right clamp on it, both) converge one by one from the pass's own guesses, without
    repairs; or else when a posture with both clamps anywhere on their sides of it does.
    That posture is then the stance's last guess (``ctx.guesses``): from where the right
    clamp grasped the rung alone, on a ladder leaning back 13 degrees, no other guess
    converged (both clamps 6 cm short).

    Why: a rung out of reach for both clamps at once costs the whole search its strategies
    and repairs (100-270 s on the tasks-v0 ladders that have one) before it fails."""
    candidates = grasp_rung_candidates(ctx.ladder)
    if len(candidates) == 1:
        return candidates[0]
    for grasp in candidates:
        first = mount_stances(grasp)[:3]
        try:
            _solve_sequential(ctx, first, q_start, repair=False)
            return grasp
        except PlanInfeasibleError:
            pass
        finally:
            ctx.farthest_stance = 0
        both = first[-1]
        problem = ctx.problem(both, banded=False)
        inits: list[np.ndarray] = [problem.q_ref]
        if q_start is not None:
            placements = _frame_placements(ctx.robot, q_start, problem, both)
            problem = ctx.problem(both, {foot: placements[foot] for foot in FEET},
                                  banded=False)
            inits = [q_start, problem.q_ref]
        where = f"the grasp of rung {grasp} from the floor"
        for q_init in _initial_guesses(ctx, problem, inits, where):
            result = ctx.solve(problem, q_init, None, where)
            if result.converged:
                ctx.guesses[both] = result.q
                return grasp
    return candidates[0]
