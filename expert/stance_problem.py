"""A stance on the known ladder, as the posture generator's problem (seed paper, II-A).

:func:`contact_target` turns one limb contact into a :class:`ContactTarget` with the paper's
contact models, from the ladder model only:

* a sole on the floor or the landing: planar, its site inside the standable rectangle;
* a sole on a round rung: cylindrical, the contact line ``RUNG_AHEAD_OF_ANKLE_M`` ahead of the
  ankle on the rung's top line, free to slide along the rung within the sole's side of the
  ladder and to rock on it by up to ``SOLE_ROCK_RAD`` from level;
* a sole on a square or flat rung: planar on the rung's top face, the contact patch within the
  step's depth;
* a clamp on a round or square rung: cylindrical, the bar against the shut lip, free to turn
  about the bar and to slide along it on the hand's side, clear of the stringer.

:func:`stance_problem` adds the clearance pairs (every robot geom against every ladder shape but
each contact's own pair) and the reference posture. Frames: world, z up, the ladder along +x in
front of the robot (:mod:`models.ladder_spec`); lengths in m.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from expert.collision_geometry import CollisionGeometry
from expert.contacts import SOLE_SUPPORT_MARGIN_M, clamp_on_bar, sole_on_plane, sole_on_rung
from expert.posture_generator import (
    ClearancePair,
    ContactTarget,
    PostureProblem,
    PostureWeights,
)
from expert.robot_model import RobotModel
from expert.stances import LimbContact, Stance, rung_index
from models.errors import PlanningError
from models.hrp2 import gripper as clamp
from models.hrp2 import spec as hrp2_spec
from models.ladder_spec import FLOOR, LANDING, LadderSpec
from models.stance_geometry import (
    CLIMBING_REFERENCE,
    RUNG_AHEAD_OF_ANKLE_M,
    climbing_foot_half_spacing,
)

__all__ = [
    "CLAMP_CLEARANCE_TO_STRINGER_M",
    "CLEARANCE_MARGIN_M",
    "contact_target",
    "nominal_lateral_position",
    "reference_posture",
    "stance_problem",
]

# A bar frame: T (x column) along the rung (world y), B = world z, N = world x.
BAR_ROTATION = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
CLEARANCE_MARGIN_M = 0.01  # robot-ladder clearance of every non-contact pair
CLAMP_CLEARANCE_TO_STRINGER_M = 0.06  # clamp centre to stringer: the clamp is 0.06 m long
HAND_MIN_Y_M = 0.05  # a clamp stays on its own side of the ladder's centre line
SOLE_MIN_Y_M = 0.03
SOLE_ROCK_RAD = 0.35  # a sole on a round rung stays within this of level (toes up or down)
STANDING_CLAMP_TURN_RAD = 0.8
SOLE_EDGE_MARGIN_M = 0.01  # a sole's contact points stay this far inside the surface's edges
# A sole's clearance from the stringers, less than its edge margin: a sole at the end of its
# range on a rung (its edge SOLE_EDGE_MARGIN_M inside the stringer) would otherwise sit exactly
# on its clearance margin, a row the held contact's rows leave no room to move, and whether such
# a linearized QP was feasible came down to rounding (stance 17 of the 0.50 m climb: the right
# sole held at the end of rung 2, repaired in 440 to 1700 SQP iterations here with the start
# moved by 1e-9 rad, over the 5000-iteration budget on another machine).
SOLE_STRINGER_CLEARANCE_M = 0.5 * SOLE_EDGE_MARGIN_M
FLOOR_TOE_CLEARANCE_M = 0.03  # toes behind the ladder's front on the floor
FLOOR_STAND_DEPTH_M = 0.30  # how far back from the ladder a sole may stand on the floor
FLOOR_FEET_MAX_Y_M = 0.20
# The contact geoms of each limb: left out of the clearance pairs against its own surface.
_OWN_GEOMS = {"foot": ("{s}_sole",),
              "hand": ("{s}_palm", "{s}_clamp_wall_front", "{s}_clamp_wall_back",
                       "{s}_clamp_jaw")}


def _sole_y_range(limb: LimbContact, outer: float) -> tuple[float, float]:
    """The sole site's y range on a rung: on its own side, the sole clear of the centre line
    (where the other sole may stand) and ``outer`` [m] at most from it."""
    inner = hrp2_spec.SOLE_HALF_WIDTH_M + SOLE_EDGE_MARGIN_M / 2
    return (-outer, -inner) if limb.side == "r" else (inner, outer)


def _plane_target(contact, rotation: np.ndarray, origin: np.ndarray,
                  rectangle: tuple[float, float, float, float],
                  yaw_range: tuple[float, float] | None = None) -> ContactTarget:
    return ContactTarget(contact, "planar", pin.SE3(rotation, origin), rectangle=rectangle,
                         yaw_range=yaw_range)


def _band(low: float, high: float, nominal: float, band_m: float | None) -> tuple[float, float]:
    """[low, high] narrowed to ``nominal`` +- ``band_m`` (None: left as it is)."""
    if band_m is None:
        return low, high
    nominal = float(np.clip(nominal, low, high))
    return max(low, nominal - band_m), min(high, nominal + band_m)


def nominal_lateral_position(ladder: LadderSpec, limb: LimbContact) -> float:
    """|y| [m] a sole takes on a rung by default: :func:`climbing_foot_half_spacing` (nearly
    under its clamp). (The clamps have none: where HRP-2's arms reach a rung depends on the
    stance.)"""
    if not limb.is_foot:
        raise PlanningError(f"{limb.limb}: only the soles have a nominal lateral position")
    return climbing_foot_half_spacing(ladder)


def contact_target(ladder: LadderSpec, limb: LimbContact, jaw_stop_rad: float,
                   lateral_band_m: float | None = None,
                   hand_band: tuple[float, float] | None = None,
                   standing: bool = False,
                   clamp_turn_rad: float | None = None) -> ContactTarget:
    """The contact target of ``limb`` on ``ladder`` (see the module's docstring). With
    ``lateral_band_m``, a sole on a rung may slide only that far [m] either side of its
    :func:`nominal_lateral_position` (the planner's one-by-one mode: a contact placed at the
    side of its range would leave the next stances no room). With ``hand_band`` (|y|, band)
    [m], a clamp on a rung stays within band of |y| from the ladder's centre line. ``standing``
    (no foot on a rung yet): a clamp's mouth faces the ladder within STANDING_CLAMP_TURN_RAD
    of horizontal; on the ladder, within ``clamp_turn_rad`` of it (None: any turn).

    Raises:
        PlanningError: for a surface the ladder lacks, or a contact the robot cannot make
            (a clamp on a flat step too deep for its cavity, a clamp on a stringer).
    """
    limb.check_on(ladder)
    side = limb.side
    name = limb.limb
    friction = ladder.friction
    half_width = ladder.clear_width / 2
    rung = rung_index(limb.surface)
    if limb.is_foot:
        sole_edge = hrp2_spec.SOLE_HALF_WIDTH_M + SOLE_EDGE_MARGIN_M
        if limb.surface == FLOOR:
            toe_x = (ladder.axis_x(0.0) - max(ladder.stringer_depth, ladder.rung_step_depth) / 2
                     - FLOOR_TOE_CLEARANCE_M)
            x_max = toe_x - hrp2_spec.SOLE_FRONT_M
            low, high = (-FLOOR_FEET_MAX_Y_M, -SOLE_MIN_Y_M - sole_edge) if side == "r" else (
                SOLE_MIN_Y_M + sole_edge, FLOOR_FEET_MAX_Y_M)
            return _plane_target(sole_on_plane(name, side, friction, SOLE_SUPPORT_MARGIN_M), np.eye(3), np.zeros(3),
                                 (x_max - FLOOR_STAND_DEPTH_M, x_max, low, high))
        if limb.surface == LANDING:
            front = ladder.landing_front_x
            x_min = front + hrp2_spec.SOLE_REAR_M + SOLE_EDGE_MARGIN_M
            x_max = front + ladder.landing_depth - hrp2_spec.SOLE_FRONT_M - SOLE_EDGE_MARGIN_M
            reach = ladder.passage_width / 2 - sole_edge
            low, high = (-reach, -SOLE_MIN_Y_M - sole_edge) if side == "r" else (
                SOLE_MIN_Y_M + sole_edge, reach)
            return _plane_target(sole_on_plane(name, side, friction, SOLE_SUPPORT_MARGIN_M), np.eye(3),
                                 np.array([0.0, 0.0, ladder.landing_height]),
                                 (x_min, x_max, low, high))
        low, high = _sole_y_range(limb, half_width - sole_edge)
        sign = -1.0 if side == "r" else 1.0
        low, high = _band(low, high, sign * nominal_lateral_position(ladder, limb),
                          lateral_band_m)
        centre = ladder.rung_center(rung)
        if ladder.rung_profile == "round":
            contact = sole_on_rung(name, side, friction, RUNG_AHEAD_OF_ANKLE_M, half_width)
            return ContactTarget(contact, "cylindrical", pin.SE3(BAR_ROTATION, centre),
                                 slide_range=(low, high),
                                 point_in_frame=[RUNG_AHEAD_OF_ANKLE_M, 0.0,
                                                 -ladder.rung_diameter / 2],
                                 turn_range=(-SOLE_ROCK_RAD, SOLE_ROCK_RAD),
                                 turn_reference=np.array([1.0, 0.0, 0.0]))
        # Square or flat: the sole level on the top face and square to the rung, its patch
        # within the step's depth (free in yaw, a sole on the iso14122 ladder's 29 mm step
        # turned 0.2 rad and its patch reached 3.6 mm past the step's edge).
        half_depth = max(ladder.rung_step_depth / 2 - SOLE_EDGE_MARGIN_M, 0.0)
        contact = sole_on_rung(name, side, friction, RUNG_AHEAD_OF_ANKLE_M, half_width,
                               half_depth_m=half_depth)
        top = np.array([centre[0] - RUNG_AHEAD_OF_ANKLE_M, 0.0, ladder.rung_top_z(rung)])
        slack = max(ladder.rung_step_depth / 2 - half_depth - SOLE_EDGE_MARGIN_M, 0.0)
        return _plane_target(contact, np.eye(3), top, (-slack, slack, low, high),
                             yaw_range=(0.0, 0.0))
    if rung is None:
        raise PlanningError(f"{name} on {limb.surface}: clamp grasps of stringers are not "
                            "modelled; hands grasp rungs")
    if ladder.rung_step_depth > 2 * clamp.CAVITY_HALF_WIDTH:
        raise PlanningError(f"{name} on {limb.surface}: a {ladder.rung_step_depth * 1e3:.0f} mm "
                            f"deep rung does not fit the clamp's "
                            f"{2e3 * clamp.CAVITY_HALF_WIDTH:.0f} mm cavity")
    rest = max(clamp.shut_lip_gap_m(jaw_stop_rad) - ladder.rung_vertical_size / 2, 0.0)  # the bar against the shut lip
    reach = half_width - CLAMP_CLEARANCE_TO_STRINGER_M
    low, high = (-reach, -HAND_MIN_Y_M) if side == "r" else (HAND_MIN_Y_M, reach)
    if hand_band is not None:
        sign = -1.0 if side == "r" else 1.0
        low, high = _band(low, high, sign * min(hand_band[0], reach), hand_band[1])
    # Grasped from the floor, a clamp's mouth faces the ladder within STANDING_CLAMP_TURN_RAD
    # of horizontal: the standing robot reaches the rung from behind it, not from below.
    turn = (-STANDING_CLAMP_TURN_RAD, STANDING_CLAMP_TURN_RAD) if standing else None
    if turn is None and clamp_turn_rad is not None:
        turn = (-clamp_turn_rad, clamp_turn_rad)
    return ContactTarget(clamp_on_bar(name, side, friction), "cylindrical",
                         pin.SE3(BAR_ROTATION, ladder.rung_center(rung)),
                         slide_range=(low, high), point_in_frame=[0.0, 0.0, -rest],
                         turn_range=turn, turn_reference=np.array([0.0, 0.0, 1.0]),
                         fit_turns=clamp_fit_turns(ladder, jaw_stop_rad))


def clamp_fit_turns(ladder: LadderSpec, jaw_stop_rad: float
                    ) -> tuple[tuple[float, float], ...] | None:
    """The shut clamp's turns [rad] about ``ladder``'s rungs (from mouth-level, the turn
    reference of :func:`contact_target`) at which a rung fits its cavity, the jaw at
    ``jaw_stop_rad``: None for a round rung (it fits at any turn, or not at all: the ladder's
    rungs are within the cavity's size), else :func:`models.hrp2.gripper.box_bar_fit_turns`
    of the rung's section."""
    if ladder.rung_profile == "round":
        return None
    return clamp.box_bar_fit_turns(jaw_stop_rad, ladder.rung_step_depth,
                                   ladder.rung_vertical_size)


def contact_geoms(limb: LimbContact) -> tuple[str, ...]:
    """The robot geoms with which ``limb`` touches its surface: a sole, or a clamp's palm,
    walls and jaw."""
    return tuple(g.format(s=limb.side) for g in _OWN_GEOMS["foot" if limb.is_foot else "hand"])


def clearance_pairs(collision: CollisionGeometry, stance: Stance,
                    margin_m: float = CLEARANCE_MARGIN_M,
                    released: LimbContact | None = None,
                    also_touching: tuple[LimbContact, ...] = ()) -> list[ClearancePair]:
    """Every robot geom against every ladder shape (the floor among them where ``collision``
    has it), but each contact's own geoms against the surface it touches, and those of the
    contact just ``released`` (a limb unloaded at its surface: it leaves from there, the
    transfer is the state machine's) and of ``also_touching`` (limbs touching a surface
    outside the stance: one leaving it, or coming down onto it). A released sole may rest on
    its surface but not sink into it: its pair keeps a clearance of 0 (free of the floor, a
    lifted foot's sole had tilted 43 mm into it in the iso14122 climb's plan)."""
    own: dict[str, set[str]] = {}
    for limb in stance.contacts + tuple(also_touching):
        own.setdefault(limb.surface, set()).update(contact_geoms(limb))
    resting: dict[str, set[str]] = {}
    if released is not None:
        kept = own if not released.is_foot else resting
        kept.setdefault(released.surface, set()).update(contact_geoms(released))
    pairs = []
    for robot_geom in collision.robot_names:
        for ladder_geom in collision.ladder_names:
            if robot_geom in own.get(ladder_geom, ()):
                continue
            margin = 0.0 if robot_geom in resting.get(ladder_geom, ()) else _pair_margin(
                robot_geom, ladder_geom, margin_m)
            pairs.append(ClearancePair(robot_geom, ladder_geom, margin))
    return pairs


def is_sole_stringer_pair(robot_geom: str, ladder_geom: str) -> bool:
    """Whether the pair is a sole and a stringer (its clearance is SOLE_STRINGER_CLEARANCE_M)."""
    return robot_geom.endswith("_sole") and ladder_geom.endswith("_stringer")


def _pair_margin(robot_geom: str, ladder_geom: str, margin_m: float) -> float:
    """The clearance [m] kept between the two geoms: ``margin_m``, but a sole's from a
    stringer at most SOLE_STRINGER_CLEARANCE_M."""
    if is_sole_stringer_pair(robot_geom, ladder_geom):
        return min(margin_m, SOLE_STRINGER_CLEARANCE_M)
    return margin_m


def reference_posture(robot: RobotModel, ladder: LadderSpec, stance: Stance) -> np.ndarray:
    """(nq,) the posture the generator stays close to: half-sitting behind the ladder while
    both feet are on the floor, else crouched (``CLIMBING_REFERENCE``: arms forward, legs
    folded) with the waist 0.45 m behind and 0.65 m above the lower foot's rung."""
    q = robot.half_sitting()
    feet = [s for s in (stance.surface("right_foot"), stance.surface("left_foot")) if s]
    rungs = [rung_index(s) for s in feet if rung_index(s) is not None]
    if not rungs and LANDING not in feet:
        target = contact_target(ladder, LimbContact("right_foot", FLOOR), 0.0)
        q[0] += target.rectangle[1] - 0.02
        return q
    if rungs:
        lower = ladder.rung_center(min(rungs))
    else:
        lower = np.array([ladder.landing_front_x + 0.2, 0.0, ladder.landing_height])
    q[0:3] = [lower[0] - 0.45, 0.0, lower[2] + 0.65]
    model = robot.model
    for name, value in CLIMBING_REFERENCE.items():
        q[model.idx_qs[model.getJointId(name)]] = value
    return q


def stance_problem(robot: RobotModel, collision: CollisionGeometry, ladder: LadderSpec,
                   stance: Stance, jaw_stop_rad: float, weights: PostureWeights | None = None,
                   q_ref: np.ndarray | None = None, released: LimbContact | None = None,
                   lateral_band_m: float | None = None,
                   standing_hand_band: tuple[float, float] | None = None,
                   clamp_turn_rad: float | None = None) -> PostureProblem:
    """The posture problem of ``stance`` on ``ladder``: its contact targets, clearances against
    ``collision`` (made for ``ladder``, jaws at ``jaw_stop_rad``; the contact just ``released``
    may stay on its surface, see :func:`clearance_pairs`) and the reference posture;
    ``lateral_band_m`` as in :func:`contact_target`; ``standing_hand_band`` is its
    ``hand_band`` while no foot is on a rung (the mount); ``clamp_turn_rad`` as in
    :func:`contact_target`."""
    if not stance.contacts:
        raise PlanningError("a stance needs at least one contact")
    standing = not any(rung_index(c.surface) is not None for c in stance.contacts if c.is_foot)
    hand_band = standing_hand_band if standing else None
    targets = [contact_target(ladder, limb, jaw_stop_rad, lateral_band_m, hand_band, standing,
                              clamp_turn_rad)
               for limb in stance.contacts]
    reference = reference_posture(robot, ladder, stance) if q_ref is None else q_ref
    # Standing on both soles, the CoM is drawn over them (PostureWeights.com_centering).
    return PostureProblem(robot, targets, reference, weights=weights or PostureWeights(),
                          com_over_frames=("r_sole", "l_sole") if stance.stands_on_ground else (),
                          collision=collision,
                          clearance_pairs=clearance_pairs(collision, stance,
                                                          released=released))
