"""An independent check of a plan's postures (issue 4): written from the ladder's and the
robot's geometry, sharing no code with the posture generator's constraint functions.

For each stance, and for the transition posture into it (``PlannedStance.transition``, whose
checks are named "transition:..."), at its posture q and its point forces:

* joint limits: every body joint inside its range;
* contact placement: each contact's points on its surface within ``position_tol_m`` (a sole's
  points on the floor, the landing, a round rung's surface or a flat rung's top face; a clamp's
  bar inside its cavity), the sole or bar axis aligned within ``angle_tol_rad``, and the stored
  frame placement equal to q's; a clamp's bar fitting its shut cavity at the clamp's turn (a
  square bar only near face-on), within ``position_tol_m``;
* static equilibrium, by Newton-Euler on the whole robot: sum F + m g = 0 and
  sum (p - c) x F = 0 about the CoM c, within ``equilibrium_tol``;
* torque limits: tau = g(q) - sum_p J_p^T F_p inside the effort limits on every body joint;
* friction cones: each point force in its exact Coulomb cone (the planner's linearized cones
  lie inside it);
* collision margins: every robot geom at least ``margin_m`` (less ``distance_tol_m``) from
  every ladder shape and the floor (a sole from a stringer ``sole_stringer_margin_m``), but a
  contact's own geoms from the surface it touches; a sole of a neighbouring stance's contact,
  free in this posture, may rest on its surface but not sink into it;
* consecutive postures (stance i - 1, the transition into stance i, stance i): a contact both
  share is at the same placement in both (on a round rung it may turn about the rung).

Frames and units: world, z up; m, rad, N, N m. Never imports mujoco.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from expert.collision_geometry import CollisionGeometry
from expert.plan import Plan, PlannedContact, PlannedStance
from expert.robot_model import RobotModel
from expert.stance_problem import SOLE_STRINGER_CLEARANCE_M, is_sole_stringer_pair
from expert.stances import rung_index
from models.hrp2 import gripper as clamp
from models.ladder_spec import FLOOR, LANDING, LadderSpec

__all__ = ["CheckFailure", "PlanCheckReport", "check_plan"]

GRAVITY = np.array([0.0, 0.0, -9.81])
# A contact's own robot geoms, by limb kind: they touch the surface by design.
_OWN_GEOMS = {"foot": ("{s}_sole",),
              "hand": ("{s}_palm", "{s}_clamp_wall_front", "{s}_clamp_wall_back",
                       "{s}_clamp_jaw")}


@dataclass(frozen=True)
class CheckFailure:
    """One check that failed: where, what, by how much."""

    stance_index: int
    check: str
    value: float
    limit: float
    detail: str = ""

    def __str__(self) -> str:
        return (f"stance {self.stance_index}: {self.check} = {self.value:.4g} (limit "
                f"{self.limit:.4g}) {self.detail}").rstrip()


@dataclass
class PlanCheckReport:
    """The checker's verdict: every failure, and per stance the worst value of each check."""

    failures: list[CheckFailure] = field(default_factory=list)
    worst: list[dict[str, float]] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures

    def __str__(self) -> str:
        if self.passed:
            return f"plan passes every check ({len(self.worst)} stances)"
        shown = "; ".join(str(f) for f in self.failures[:5])
        more = f" (+{len(self.failures) - 5} more)" if len(self.failures) > 5 else ""
        return f"{len(self.failures)} check(s) failed: {shown}{more}"


@dataclass(frozen=True)
class _Tolerances:
    position_m: float
    angle_rad: float
    equilibrium: float
    margin_m: float
    distance_m: float
    force_n: float
    sole_stringer_margin_m: float


def _world_points(contact: PlannedContact, placement: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    points = contact.points_in_frame @ placement.rotation.T + placement.translation
    normals = contact.normals_in_frame @ placement.rotation.T
    return points, normals


def _axis_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle [rad] between the lines of unit vectors a and b (sign-free)."""
    return float(np.arccos(np.clip(abs(a @ b), 0.0, 1.0)))


def _tilt(a: np.ndarray, b: np.ndarray) -> float:
    """Angle [rad] between unit vectors a and b."""
    return float(np.arccos(np.clip(a @ b, -1.0, 1.0)))


def _placement_errors(ladder: LadderSpec, contact: PlannedContact, placement: pin.SE3,
                      jaw_stop_rad: float) -> tuple[float, float]:
    """(position error [m], angle error [rad]) of a contact against its surface."""
    points, _ = _world_points(contact, placement)
    rotation = placement.rotation
    up = np.array([0.0, 0.0, 1.0])
    rung = rung_index(contact.surface)
    if contact.surface in (FLOOR, LANDING):
        height = 0.0 if contact.surface == FLOOR else ladder.landing_height
        position = float(np.max(np.abs(points[:, 2] - height)))
        if contact.surface == LANDING:
            front = ladder.landing_front_x
            outside_x = np.maximum(front - points[:, 0], 0.0) + np.maximum(
                points[:, 0] - front - ladder.landing_depth, 0.0)
            outside_y = np.maximum(np.abs(points[:, 1]) - ladder.landing_width / 2, 0.0)
            position = max(position, float(np.max(outside_x + outside_y)))
        return position, _tilt(rotation[:, 2], up)
    centre = ladder.rung_center(rung)
    half_length = ladder.clear_width / 2
    outside_y = float(np.max(np.maximum(np.abs(points[:, 1]) - half_length, 0.0)))
    bar_axis = np.array([0.0, 1.0, 0.0])
    if contact.kind == "clamp_on_bar":
        # The bar, in the clamp frame (x across the cavity, z from the lip to the palm).
        inverse = placement.inverse()
        centre_local = inverse.act(centre)
        radius = ladder.rung_vertical_size / 2
        lip_gap = clamp.CAVITY_BASE_DEPTH / 2 + clamp.JAW_LEVER_M * np.sin(jaw_stop_rad)
        across = max(abs(centre_local[0]) + ladder.rung_step_depth / 2
                     - clamp.CAVITY_HALF_WIDTH, 0.0)
        palm = max(centre_local[2] + radius - clamp.CAVITY_BASE_DEPTH / 2, 0.0)
        lip = max(-lip_gap - (centre_local[2] - radius), 0.0)
        lateral = max(abs(placement.translation[1]) + clamp.HAND_HALF_LENGTH_Y - half_length,
                      0.0)
        return max(across, palm, lip, lateral), _axis_angle(rotation[:, 1], bar_axis)
    if ladder.rung_profile == "round":
        radius = ladder.rung_diameter / 2
        offsets = points - centre
        distance_to_axis = np.linalg.norm(offsets[:, [0, 2]], axis=1)
        on_surface = float(np.max(np.abs(distance_to_axis - radius)))
        below = float(np.max(np.maximum(centre[2] - points[:, 2], 0.0)))  # on top of it
        return max(on_surface, below, outside_y), _axis_angle(rotation[:, 1], bar_axis)
    top = ladder.rung_top_z(rung)
    on_top = float(np.max(np.abs(points[:, 2] - top)))
    half_depth = ladder.rung_step_depth / 2
    off_step = float(np.max(np.maximum(np.abs(points[:, 0] - centre[0]) - half_depth, 0.0)))
    return max(on_top, off_step, outside_y), _tilt(rotation[:, 2], up)


def _bar_excess_in_cavity(ladder: LadderSpec, clamp_rotation: np.ndarray,
                          jaw_stop_rad: float) -> float:
    """[m] by how much the rung's section, seen in the clamp's axes (x across the cavity, z
    from the lip to the palm), is wider or deeper than the shut cavity (0 when it fits): a
    square bar held aslant fills it corner to corner."""
    if ladder.rung_profile == "round":
        across = along = ladder.rung_diameter
    else:
        half_x, half_z = ladder.rung_step_depth / 2, ladder.rung_vertical_size / 2
        corners = np.array([[sx * half_x, 0.0, sz * half_z] for sx in (-1, 1) for sz in (-1, 1)])
        local = corners @ clamp_rotation  # rows: the corners in the clamp's axes
        across = float(np.ptp(local[:, 0]))
        along = float(np.ptp(local[:, 2]))
    cavity_across, cavity_along = clamp.shut_cavity_size_m(jaw_stop_rad)
    return max(across - cavity_across, along - cavity_along, 0.0)


def _touching(plan: Plan, index: int) -> list[tuple[str, str]]:
    """The (limb, surface) pairs of the neighbours of stance ``index``: a contact just
    removed leaves from its surface, one about to be added goes down to it (a plan read
    backwards, the descent, swaps the two)."""
    touching = []
    for neighbour in (index - 1, index + 1):
        if 0 <= neighbour < len(plan.stances):
            touching += [(c.limb, c.surface) for c in plan.stances[neighbour].contacts]
    return touching


def _clearance_pairs(collision: CollisionGeometry, held: list[tuple[str, str]],
                     touching: list[tuple[str, str]]) -> list[tuple[str, str, bool]]:
    """The pairs to keep apart, (robot geom, shape, resting): not a held contact's own geoms
    against its surface; a neighbour's clamp's own geoms not against its surface either, a
    neighbour's sole's with ``resting`` (it may rest on its surface, not sink into it)."""
    own: dict[str, set[str]] = {}
    resting: dict[str, set[str]] = {}
    for limb, surface in held + touching:
        foot = limb.endswith("foot")
        kept = resting if foot and (limb, surface) not in held else own
        kept.setdefault(surface, set()).update(
            g.format(s=limb[0]) for g in _OWN_GEOMS["foot" if foot else "hand"])
    return [(r, s, r in resting.get(s, ())) for r in collision.robot_names
            for s in collision.ladder_names if r not in own.get(s, ())]


def _check_stance(robot: RobotModel, collision: CollisionGeometry, plan: Plan, index: int,
                  tol: _Tolerances) -> tuple[dict[str, float], list[CheckFailure]]:
    """Stance ``index``'s posture and, under "transition:" names, its transition posture."""
    planned = plan.stances[index]
    touching = _touching(plan, index)
    worst, failures = _check_posture(robot, collision, plan, planned, index, touching, tol)
    if planned.transition is not None:
        t_worst, t_failures = _check_posture(robot, collision, plan, planned.transition, index,
                                             touching, tol, "transition:")
        worst.update(t_worst)
        failures += t_failures
    elif index > 0:
        failures.append(CheckFailure(index, "transition:missing", 1.0, 0.0,
                                     "no transition posture into this stance"))
    return worst, failures


def _check_posture(robot: RobotModel, collision: CollisionGeometry, plan: Plan,
                   planned: PlannedStance, index: int, touching: list[tuple[str, str]],
                   tol: _Tolerances, prefix: str = ""
                   ) -> tuple[dict[str, float], list[CheckFailure]]:
    model, data = robot.model, robot.model.createData()
    q = planned.q
    failures: list[CheckFailure] = []
    worst: dict[str, float] = {}

    def record(check: str, value: float, limit: float, detail: str = "") -> None:
        check = prefix + check
        worst[check] = max(worst.get(check, -np.inf), value)
        if not value <= limit:
            failures.append(CheckFailure(index, check, value, limit, detail))

    if q.shape != (model.nq,) or not np.all(np.isfinite(q)):
        record("q_finite", 1.0, 0.0, f"q has shape {q.shape} or non-finite values")
        return worst, failures
    below = model.lowerPositionLimit[7:] - q[7:]
    above = q[7:] - model.upperPositionLimit[7:]
    record("joint_limit_rad", float(max(below.max(), above.max(), 0.0)), 1e-6)

    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    mass = pin.computeTotalMass(model)
    com = pin.centerOfMass(model, data, q, False)
    tau = pin.computeGeneralizedGravity(model, data, q).copy()
    force_sum = mass * GRAVITY
    moment_sum = np.zeros(3)
    for contact in planned.contacts:
        frame = model.getFrameId(contact.frame)
        placement = data.oMf[frame]
        stored = pin.SE3(contact.placement_world)
        record("stored_placement_m", float(np.linalg.norm(
            stored.translation - placement.translation)), 1e-6, contact.limb)
        position, angle = _placement_errors(plan.ladder, contact, placement, plan.jaw_stop_rad)
        record("contact_position_m", position, tol.position_m, f"{contact.limb} on "
               f"{contact.surface}")
        record("contact_angle_rad", angle, tol.angle_rad, f"{contact.limb} on {contact.surface}")
        if contact.kind == "clamp_on_bar":
            record("clamp_fit_m", _bar_excess_in_cavity(plan.ladder, placement.rotation,
                                                        plan.jaw_stop_rad),
                   tol.position_m, f"{contact.limb} on {contact.surface}")
        points, normals = _world_points(contact, placement)
        jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        for point, normal, force in zip(points, normals, contact.forces_world):
            normal_force = float(force @ normal)
            tangential = float(np.linalg.norm(force - normal_force * normal))
            record("cone_excess_n", max(-normal_force, tangential
                                        - contact.friction * normal_force), tol.force_n,
                   contact.limb)
            force_sum = force_sum + force
            moment_sum = moment_sum + np.cross(point - com, force)
            lever = point - placement.translation
            point_jacobian = jacobian[:3] - pin.skew(lever) @ jacobian[3:]
            tau -= point_jacobian.T @ force
    record("equilibrium_force_n", float(np.max(np.abs(force_sum))), tol.equilibrium)
    record("equilibrium_moment_nm", float(np.max(np.abs(moment_sum))), tol.equilibrium)
    effort = model.effortLimit[6:]
    record("torque_over_limit_nm", float(np.max(np.abs(tau[6:]) - effort)), 1e-6)

    held = [(c.limb, c.surface) for c in planned.contacts]
    for robot_geom, ladder_geom, resting in _clearance_pairs(collision, held, touching):
        distance = collision.distance(data, robot_geom, ladder_geom).distance
        margin = (0.0 if resting else tol.sole_stringer_margin_m
                  if is_sole_stringer_pair(robot_geom, ladder_geom) else tol.margin_m)
        record("clearance_deficit_m", margin - distance, tol.distance_m,
               f"{robot_geom} - {ladder_geom}")
    return worst, failures


def _distance_off_bar(ladder: LadderSpec, surface: str, a: pin.SE3, b: pin.SE3) -> float:
    """How far [m] frame placement b is from a turned about the bar of ``surface`` (a rung,
    along world y through its centre): 0 when b is a about the bar."""
    centre = ladder.rung_center(rung_index(surface))
    offset_a, offset_b = a.translation - centre, b.translation - centre
    along = abs(offset_a[1] - offset_b[1])
    radial = abs(np.hypot(offset_a[0], offset_a[2]) - np.hypot(offset_b[0], offset_b[2]))
    return float(np.hypot(along, radial))


def _check_shared(plan: Plan, tol: _Tolerances, held_turn_rad: float) -> list[CheckFailure]:
    """Each contact shared by consecutive postures (stance i - 1, the transition into i,
    stance i) kept in place; failures are named after stance i."""
    failures = []
    pairs = []
    for index, (before, after) in enumerate(zip(plan.stances, plan.stances[1:])):
        if after.transition is None:
            pairs.append((index, before, after))
        else:
            pairs += [(index, before, after.transition), (index, after.transition, after)]
    for index, before, after in pairs:
        for contact in after.contacts:
            if before.stance.surface(contact.limb) != contact.surface:
                continue
            a = pin.SE3(before.contact(contact.limb).placement_world)
            b = pin.SE3(contact.placement_world)
            moved = float(np.linalg.norm(a.translation - b.translation))
            turned = float(np.linalg.norm(pin.log3(a.rotation.T @ b.rotation)))
            if contact.model == "cylindrical":
                # On a round bar the frame may turn about the bar (its y axis) in place, by
                # up to held_turn_rad; its origin, off the axis, moves on a circle about it.
                moved = _distance_off_bar(plan.ladder, contact.surface, a, b)
                if turned > tol.angle_rad + held_turn_rad:
                    failures.append(CheckFailure(index + 1, "shared_contact_turned_rad",
                                                 turned, held_turn_rad, contact.limb))
                turned = _axis_angle(a.rotation[:, 1], b.rotation[:, 1])
            if moved > tol.position_m or turned > tol.angle_rad:
                failures.append(CheckFailure(index + 1, "shared_contact_moved_m", moved,
                                             tol.position_m, f"{contact.limb} "
                                             f"(turned {turned:.3g} rad)"))
    return failures


def check_plan(plan: Plan, robot: RobotModel | None = None, *, position_tol_m: float = 1e-3,
               angle_tol_rad: float = np.deg2rad(1.0), equilibrium_tol: float = 1e-2,
               margin_m: float = 0.01, distance_tol_m: float = 1e-3,
               force_tol_n: float = 1e-3, held_turn_rad: float = 1.0,
               sole_stringer_margin_m: float = SOLE_STRINGER_CLEARANCE_M) -> PlanCheckReport:
    """Checks every stance of ``plan`` (see the module's docstring).

    Args:
        plan: the plan.
        robot: the rigid model (loaded if None).
        position_tol_m / angle_tol_rad: contact placement tolerances (1 mm, 1 degree).
        equilibrium_tol: largest |sum F + m g| [N] and |sum (p - c) x F| [N m].
        margin_m / distance_tol_m: the clearance every non-contact pair keeps, less the
            tolerance.
        force_tol_n: how far a point force may lie outside its cone [N].
        held_turn_rad: how far a contact on a round rung may turn about it between two
            stances that share it.
        sole_stringer_margin_m: the clearance a sole keeps from a stringer, in place of
            ``margin_m`` (the planner's, less than a sole's edge margin on its rung).
    """
    robot = robot or RobotModel.load()
    collision = CollisionGeometry(plan.ladder, robot.model, floor=True)
    collision.set_jaw_angles([plan.jaw_stop_rad, plan.jaw_stop_rad])
    tol = _Tolerances(position_tol_m, angle_tol_rad, equilibrium_tol, margin_m,
                      distance_tol_m, force_tol_n, sole_stringer_margin_m)
    report = PlanCheckReport()
    names = [robot.model.names[j] for j in range(2, robot.model.njoints)]
    if plan.joint_names != names:
        report.failures.append(CheckFailure(-1, "joint_names", 1.0, 0.0,
                                            "the plan's joints are not the model's"))
        return report
    for index in range(len(plan.stances)):
        worst, failures = _check_stance(robot, collision, plan, index, tol)
        report.worst.append(worst)
        report.failures += failures
    report.failures += _check_shared(plan, tol, held_turn_rad)
    return report
