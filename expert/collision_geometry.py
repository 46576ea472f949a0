"""Collision shapes of the controller's world: HRP-2's, from the shared MJCF, and the ladder's,
from its :class:`LadderSpec`, with the signed distance between two of them (coal).

Robot: ``pin.buildGeomFromMJCF`` reads the MJCF's collision geoms (29 primitives, named as in
the MJCF: ``r_knee_cover``, ``r_shin``, ``r_palm``, ``chest``, ...) onto the full pinocchio
model; ``pin.buildReducedModel`` then locks exactly the joints :meth:`RobotModel.load` locks
(ankle and wrist compliance hinges, clamp jaws, at ``pin.neutral``), so each geom hangs from its
joint of the REDUCED model (joint ids and placements re-expressed there). The reduced model
locks the clamp jaws at 0, outside their range, so the jaw boxes ride on the wrist at the angles
given to :meth:`CollisionGeometry.set_jaw_angles` (fully open, 1.6 rad, until told).

Ladder: the same shapes the MuJoCo scene builds (``models.ladder``): a round rung is a capsule
along y whose end caps touch the stringers' inner faces, a square/flat rung an axis-aligned box,
each stringer a box along the incline, the landing a box. Names: ``rung_1`` ... ``rung_n``,
``left_stringer``, ``right_stringer``, ``landing`` (if any). The landing's guard rails, the cage
and the handrails are not modelled. With ``floor=True`` the floor is a shape too, ``floor``, the
half-space below z = 0 (the planner keeps a free sole out of it; the controller leaves the
floor to its contacts).

Distances: :meth:`CollisionGeometry.distance` gives, for a robot geom and a second geom (ladder
or robot) at the placements of ``robot.data`` (``robot.update`` must have run), the signed
distance [m] (negative in penetration, by coal's EPA), the closest points and the unit normal
pointing from the second geom towards the first, with ``p_first - p_second = distance * n``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from models.errors import ControllerError
from models.hrp2 import (
    ANKLE_COMPLIANCE_JOINTS,
    GRIPPER_JOINTS,
    WRIST_COMPLIANCE_JOINTS,
    mjcf_path,
    pinocchio_model,
)
from models.ladder_spec import (
    FLOOR,
    LANDING,
    LEFT_STRINGER,
    RIGHT_STRINGER,
    RUNG_PREFIX,
    LadderSpec,
)

__all__ = ["CollisionGeometry", "LadderShape", "PairDistance", "ladder_shapes",
           "reduced_robot_geometry"]

DUPLICATE_WITNESS_M = 1e-3  # extreme witnesses closer than this to another one are dropped
# Rotation turning a capsule's local z axis onto world +y (-90 deg about x), as models.ladder.
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class LadderShape:
    """A fixed ladder shape: the coal geometry and its world placement."""

    name: str
    shape: coal.ShapeBase
    placement: pin.SE3

    @property
    def transform(self) -> coal.Transform3s:
        return coal.Transform3s(self.placement.rotation, self.placement.translation)


@dataclass(frozen=True)
class PairDistance:
    """Signed distance between two geoms and its witnesses, world frame.

    Attributes:
        distance: signed distance [m], negative when the shapes overlap.
        point: (3,) closest point on the first geom [m].
        other_point: (3,) closest point on the second geom [m].
        normal: (3,) unit vector from the second geom towards the first.
    """

    distance: float
    point: np.ndarray
    other_point: np.ndarray
    normal: np.ndarray


def reduced_robot_geometry() -> tuple[pin.Model, pin.GeometryModel]:
    """The reduced model of :meth:`RobotModel.load` and its collision geometry model."""
    model, geometry, _, _ = _robot_geometries()
    return model, geometry


def _robot_geometries():
    full = pinocchio_model(wrist_compliance=True)
    full_geometry = pin.buildGeomFromMJCF(full, str(mjcf_path()), pin.COLLISION)
    locked = [full.getJointId(name) for name in
              ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS + GRIPPER_JOINTS]
    model, geometry = pin.buildReducedModel(full, full_geometry, locked, pin.neutral(full))
    return model, geometry, full, full_geometry


def _axis_box(name, half_sizes, center, rotation=None) -> LadderShape:
    sizes = 2.0 * np.asarray(half_sizes, dtype=float)
    rotation = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    return LadderShape(name, coal.Box(*sizes), pin.SE3(rotation, np.asarray(center, float)))


def ladder_shapes(spec: LadderSpec, floor: bool = False) -> dict[str, LadderShape]:
    """The ladder's collision shapes by name (world placements), matching ``models.ladder``;
    with ``floor``, also the floor, ``floor``: the half-space z <= 0."""
    shapes: dict[str, LadderShape] = {}
    if floor:
        shapes[FLOOR] = LadderShape(FLOOR, coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0),
                                    pin.SE3.Identity())
    for i in range(1, spec.n_rungs + 1):
        name = f"{RUNG_PREFIX}{i}"
        center = spec.rung_center(i)
        if spec.rung_profile == "round":
            radius = 0.5 * spec.rung_diameter
            # coal's capsule length is the full cylinder length (MuJoCo's size[1] is half of it).
            shapes[name] = LadderShape(name, coal.Capsule(radius, spec.clear_width - 2 * radius),
                                       pin.SE3(_Z_TO_Y, center))
        else:
            shapes[name] = _axis_box(name, [0.5 * spec.rung_depth, 0.5 * spec.clear_width,
                                            0.5 * spec.rung_thickness], center)
    # Stringers: boxes rotated about y by (90 deg - angle), local z along the incline.
    a = spec.angle_rad
    tilt = math.pi / 2.0 - a
    rotation = np.array([[math.cos(tilt), 0.0, math.sin(tilt)], [0.0, 1.0, 0.0],
                         [-math.sin(tilt), 0.0, math.cos(tilt)]])
    zc = 0.5 * spec.top_height
    half = [0.5 * spec.stringer_depth, 0.5 * spec.stringer_thickness,
            0.5 * spec.top_height / math.sin(a)]
    for name, sign in ((LEFT_STRINGER, 1.0), (RIGHT_STRINGER, -1.0)):
        shapes[name] = _axis_box(name, half, [spec.axis_x(zc), sign * spec.stringer_y, zc],
                                 rotation)
    if spec.landing:
        h = spec.landing_height
        shapes[LANDING] = _axis_box(
            LANDING, [0.5 * spec.landing_depth, 0.5 * spec.landing_width,
                      0.5 * spec.landing_thickness],
            [spec.landing_front_x + 0.5 * spec.landing_depth, 0.0,
             h - 0.5 * spec.landing_thickness])
    return shapes


class CollisionGeometry:
    """The robot's collision geoms (on the reduced model) and the ladder's shapes.

    Args:
        ladder: the ladder, or None for the robot alone (self-collision pairs only).
        robot_model: the controller's ``pin.Model`` (``RobotModel.model``) to check the joint
            structure against; None skips the check.
        floor: the floor is a shape too (``floor``, the half-space z <= 0; needs a ladder).
    """

    def __init__(self, ladder: LadderSpec | None = None, robot_model: pin.Model | None = None,
                 floor: bool = False) -> None:
        model, self.geometry_model, full, full_geometry = _robot_geometries()
        self.model = model  # the reduced model the geoms hang on (same joints as RobotModel's)
        if robot_model is not None:
            check_same_structure(model, robot_model)
        self.robot_geometry_index = {g.name: i for i, g in
                                     enumerate(self.geometry_model.geometryObjects)}
        # The clamp jaws are locked in the reduced model at 0, an angle outside their range:
        # their geoms are re-placed on the wrist at the jaws' actual angles (set_jaw_angles).
        self._full, self._full_data = full, full.createData()
        self._jaws = []  # (full jaw joint id, full id of the reduced parent, full placement, index)
        for obj in full_geometry.geometryObjects:
            jaw_name = full.names[obj.parentJoint]
            if jaw_name in GRIPPER_JOINTS:
                index = self.robot_geometry_index[obj.name]
                parent = model.names[self.geometry_model.geometryObjects[index].parentJoint]
                self._jaws.append((obj.parentJoint, full.getJointId(parent),
                                   obj.placement.copy(), index, GRIPPER_JOINTS.index(jaw_name)))
        self.jaw_angles = np.array([full.upperPositionLimit[full.idx_qs[full.getJointId(n)]]
                                    for n in GRIPPER_JOINTS])  # fully open until told
        self.set_jaw_angles(self.jaw_angles)
        self.ladder = ladder
        self.ladder_shapes = ladder_shapes(ladder, floor) if ladder is not None else {}
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        self._ladder_transforms = {name: s.transform for name, s in self.ladder_shapes.items()}
        # Column of each ladder shape in distance_lower_bounds (rows: robot_geometry_index).
        self.ladder_index = {name: j for j, name in enumerate(self.ladder_shapes)}
        self._point = coal.Sphere(0.0)
        # Reused by every query (their creation cost more than the queries themselves).
        self._point_transform = coal.Transform3s(np.eye(3), np.zeros(3))
        self._result = coal.DistanceResult()
        # Per reduced-model joint, a world translation [m] of its geoms: where the real
        # robot's are, off the model's (set_sensed_shift).
        self._sensed_shifts: dict[int, np.ndarray] = {}
        # The floor has no bounding capsule: its bound is the robot capsules' height.
        self._floor_column = self.ladder_index.get(FLOOR)
        capsules = [_bounding_capsule(shape) if name != FLOOR else (np.zeros(3), np.zeros(3), 0.0)
                    for name, shape in self.ladder_shapes.items()]
        self._ladder_capsules = (np.array([c[0] for c in capsules]).reshape(-1, 3),
                                 np.array([c[1] for c in capsules]).reshape(-1, 3),
                                 np.array([c[2] for c in capsules]))
        self._cache_entries()

    def _cache_entries(self, indices: list[int] | None = None) -> None:
        """(Re)builds the per-geom look-ups: all of them, or only those of the geoms at
        ``indices`` (the jaws, re-placed every tick: the other 27 geoms' entries and every
        bounding sphere's radius and local centre never change)."""
        objects = self.geometry_model.geometryObjects
        if indices is None:
            self._robot_entries = {}
            # Broad phase: a bounding capsule per robot geom (its segment's ends in its
            # joint's frame) and per ladder shape (world).
            self._local_capsules = [_bounding_capsule_local(obj.geometry) for obj in objects]
            joints = [int(obj.parentJoint) for obj in objects]
            self._bounded_joints = sorted(set(joints))  # each placed once per call
            self._capsule_joint_slot = np.array([self._bounded_joints.index(j) for j in joints])
            self._capsule_ends = np.zeros((len(objects), 2, 3))  # joint frame
            self._capsule_radii = np.array([radius for *_, radius in self._local_capsules])
            indices = range(len(objects))
        for index in indices:
            obj = objects[index]
            self._robot_entries[obj.name] = (obj.geometry, obj.parentJoint,
                                             obj.placement.copy())
            start, end, _ = self._local_capsules[index]
            self._capsule_ends[index] = (obj.placement.act(start), obj.placement.act(end))

    def set_jaw_angles(self, angles) -> None:
        """Places the jaw geoms (``r_clamp_jaw``, ``l_clamp_jaw``) at the jaw angles [rad],
        GRIPPER_JOINTS order (right, left), e.g. the controller's ``jaw_targets``."""
        angles = np.asarray(angles, dtype=float)
        if angles.shape != (len(GRIPPER_JOINTS),) or not np.all(np.isfinite(angles)):
            raise ControllerError(f"jaw angles must be {len(GRIPPER_JOINTS)} finite values, "
                                  f"got {angles!r}")
        if hasattr(self, "_robot_entries") and np.array_equal(angles, self.jaw_angles):
            return  # the jaws where they were: nothing moves
        self.jaw_angles = angles.copy()
        q = pin.neutral(self._full)
        for jaw, _, _, _, side in self._jaws:
            q[self._full.idx_qs[jaw]] = angles[side]
        pin.forwardKinematics(self._full, self._full_data, q)
        placements = self._full_data.oMi
        for jaw, parent, placement, index, _ in self._jaws:
            self.geometry_model.geometryObjects[index].placement = (
                placements[parent].actInv(placements[jaw]) * placement)
        if hasattr(self, "_robot_entries"):
            self._cache_entries([index for _, _, _, index, _ in self._jaws])

    def set_sensed_shift(self, joint: int, shift_m: np.ndarray | None) -> None:
        """Moves the geoms on the reduced model's ``joint`` by ``shift_m`` (3,) [m, world]
        from the model's placement, to where the real robot's are sensed (a free hand's
        clamp, centimetres off the model's): distances are then the real geoms'. Their
        witness points stay in the shifted world; ``shift_of`` gives what to take off them to
        put them on the model's body. None removes the shift."""
        if shift_m is None:
            self._sensed_shifts.pop(joint, None)
        else:
            self._sensed_shifts[joint] = np.asarray(shift_m, dtype=float).copy()

    def shift_of(self, joint: int) -> np.ndarray | None:
        return self._sensed_shifts.get(joint)

    def _joint_placement(self, data: pin.Data, joint: int) -> pin.SE3:
        placement = data.oMi[joint]
        shift = self._sensed_shifts.get(joint)
        if shift is None:
            return placement
        return pin.SE3(placement.rotation, placement.translation + shift)

    # -- broad phase --------------------------------------------------------------------------
    def distance_lower_bounds(self, data: pin.Data) -> np.ndarray:
        """(n_robot, n_ladder) lower bounds [m] of the distance between each robot geom
        (``robot_geometry_index``) and each ladder shape (``ladder_index``): the distances
        between their bounding capsules (a pair whose bound exceeds a threshold is that far
        apart at least, without a coal query)."""
        if not self.ladder_shapes:
            return np.zeros((len(self._capsule_radii), 0))
        placements = [self._joint_placement(data, joint) for joint in self._bounded_joints]
        rotations = np.array([p.rotation for p in placements])[self._capsule_joint_slot]
        translations = np.array([p.translation for p in placements])[self._capsule_joint_slot]
        ends = (np.einsum("gij,gej->gei", rotations, self._capsule_ends)
                + translations[:, None, :])
        starts, stops, radii = self._ladder_capsules
        gaps = _segment_distances(ends[:, 0], ends[:, 1], starts, stops)
        bounds = gaps - self._capsule_radii[:, None] - radii[None, :]
        if self._floor_column is not None:  # the capsule's lowest point above z = 0
            bounds[:, self._floor_column] = ends[:, :, 2].min(axis=1) - self._capsule_radii
        return bounds

    # -- names --------------------------------------------------------------------------------
    @property
    def robot_names(self) -> list[str]:
        return list(self.robot_geometry_index)

    @property
    def ladder_names(self) -> list[str]:
        return list(self.ladder_shapes)

    @property
    def names(self) -> list[str]:
        return self.robot_names + self.ladder_names

    def is_robot(self, name: str) -> bool:
        return name in self.robot_geometry_index

    def check_name(self, name: str, robot_only: bool = False) -> None:
        """Raises ControllerError listing the existing names if ``name`` is none of them."""
        if name in self.robot_geometry_index or (not robot_only and name in self.ladder_shapes):
            return
        what = "robot geom" if robot_only else "geom"
        known = self.robot_names if robot_only else self.names
        raise ControllerError(f"no {what} named {name!r}; {what}s: {known}")

    # -- placements ---------------------------------------------------------------------------
    def parent_joint(self, name: str) -> int:
        """The reduced model's joint carrying robot geom ``name``."""
        self.check_name(name, robot_only=True)
        return self.geometry_model.geometryObjects[self.robot_geometry_index[name]].parentJoint

    def placement(self, data: pin.Data, name: str) -> pin.SE3:
        """World placement of geom ``name`` at the joint placements ``data.oMi``."""
        index = self.robot_geometry_index.get(name)
        if index is None:
            self.check_name(name)
            return self.ladder_shapes[name].placement
        obj = self.geometry_model.geometryObjects[index]
        return self._joint_placement(data, obj.parentJoint) * obj.placement

    def _shape_and_transform(self, data: pin.Data, name: str):
        entry = self._robot_entries.get(name)
        if entry is None:
            self.check_name(name)
            return self.ladder_shapes[name].shape, self._ladder_transforms[name]
        shape, joint, local = entry
        placement = self._joint_placement(data, joint) * local
        return shape, coal.Transform3s(placement.rotation, placement.translation)

    # -- distances ----------------------------------------------------------------------------
    def distance(self, data: pin.Data, first: str, second: str) -> PairDistance:
        """Signed distance between robot geom ``first`` and geom ``second`` (ladder or robot)
        at ``data``'s joint placements; the normal points from ``second`` towards ``first``."""
        self.check_name(first, robot_only=True)
        shape1, tf1 = self._shape_and_transform(data, first)
        shape2, tf2 = self._shape_and_transform(data, second)
        result = self._result
        result.clear()
        # coal's normal points from its first object to its second: pass the obstacle first.
        distance = coal.distance(shape2, tf2, shape1, tf1, self._request, result)
        return PairDistance(float(distance), result.getNearestPoint2(),
                            result.getNearestPoint1(), _unit(result.normal))

    def point_distance(self, point: np.ndarray, second: str, data: pin.Data) -> PairDistance:
        """Signed distance from the world point ``point`` to geom ``second``."""
        shape2, tf2 = self._shape_and_transform(data, second)
        result = self._result
        result.clear()
        self._point_transform.setTranslation(point)
        distance = coal.distance(shape2, tf2, self._point, self._point_transform,
                                 self._request, result)
        return PairDistance(float(distance), np.array(point, dtype=float),
                            result.getNearestPoint1(), _unit(result.normal))

    def floor_points(self, data: pin.Data, name: str) -> np.ndarray:
        """(k, 3) [m, world] points of robot geom ``name`` (a box, capsule or sphere) whose
        lowest height is its distance from the floor: a box's corners, the bottom of a
        capsule's or sphere's end balls. Each is a point of the geom's body, so one row per
        point keeps a geom lying flat on the floor a set of smooth rows, where a single
        closest point would jump between its corners."""
        obj = self.geometry_model.geometryObjects[self.robot_geometry_index[name]]
        placement = self._joint_placement(data, obj.parentJoint) * obj.placement
        shape = obj.geometry
        if isinstance(shape, coal.Box):
            half = np.asarray(shape.halfSide, dtype=float)
            signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            return (signs * half) @ placement.rotation.T + placement.translation
        if isinstance(shape, coal.Capsule):
            ends = np.array([[0.0, 0.0, -shape.halfLength], [0.0, 0.0, shape.halfLength]])
        elif isinstance(shape, coal.Sphere):
            ends = np.zeros((1, 3))
        else:
            raise ControllerError(f"floor_points: {name!r} is a {type(shape).__name__}; boxes, "
                                  "capsules and spheres only")
        centres = ends @ placement.rotation.T + placement.translation
        return centres - np.array([0.0, 0.0, float(shape.radius)])

    def extreme_points_local(self, data: pin.Data, first: str, second: str,
                             closest: PairDistance, tilt_rad: float = 0.1) -> list[np.ndarray]:
        """The points of robot geom ``first``, in its own frame, at the ends of its
        near-degenerate contact with ``second``: where a box face or edge, or a capsule, lies
        (nearly) parallel to the other shape, the closest points form a segment or a polygon
        and coal returns one of them, which jumps from end to end between configurations
        (:meth:`witnesses_at` gives their distances). Tilting ``first`` by ``tilt_rad`` about its
        closest point, around two tangent axes both ways, moves coal's witness to the extreme
        points of the set of closest points; each is taken back onto the untilted geom.
        Duplicates (within 1 mm of the closest point or of another) are dropped."""
        self.check_name(first, robot_only=True)
        obj = self.geometry_model.geometryObjects[self.robot_geometry_index[first]]
        placement = self._joint_placement(data, obj.parentJoint) * obj.placement
        rotation, translation = placement.rotation, placement.translation
        shape2, tf2 = self._shape_and_transform(data, second)
        n, pivot = closest.normal, closest.point
        # Two unit tangents: t1 = n x e (e the axis least aligned with n), t2 = n x t1.
        e = 0 if abs(n[0]) < 0.9 else 1
        t1 = np.array([0.0, n[2], -n[1]]) if e == 0 else np.array([-n[2], 0.0, n[0]])
        t1 /= math.sqrt(t1 @ t1)
        t2 = np.array([n[1] * t1[2] - n[2] * t1[1], n[2] * t1[0] - n[0] * t1[2],
                       n[0] * t1[1] - n[1] * t1[0]])
        found = [pivot]
        points_local = []
        for axis in (t1, -t1, t2, -t2):
            tilt = _rotation(axis, tilt_rad)  # about the closest point
            tilted_rotation = tilt @ rotation
            tilted_translation = pivot + tilt @ (translation - pivot)
            result = coal.DistanceResult()
            coal.distance(shape2, tf2, obj.geometry,
                          coal.Transform3s(tilted_rotation, tilted_translation), self._request,
                          result)
            local = tilted_rotation.T @ (result.getNearestPoint2() - tilted_translation)
            point = rotation @ local + translation
            if any(((point - p) @ (point - p)) < DUPLICATE_WITNESS_M ** 2 for p in found):
                continue
            found.append(point)
            points_local.append(local)
        return points_local

    def witnesses_at(self, data: pin.Data, first: str, second: str,
                     points_local: list[np.ndarray], closest: PairDistance,
                     below: float = np.inf) -> list[PairDistance]:
        """The distances to geom ``second`` of the points ``points_local`` of robot geom
        ``first`` (in its frame), at ``data``'s placements: those below ``below`` [m] and not
        within 1 mm of ``closest.point``."""
        if not points_local:
            return []
        obj = self.geometry_model.geometryObjects[self.robot_geometry_index[first]]
        placement = self._joint_placement(data, obj.parentJoint) * obj.placement
        rotation, translation = placement.rotation, placement.translation
        results = []
        for local in points_local:
            point = rotation @ local + translation
            offset = point - closest.point
            if offset @ offset < DUPLICATE_WITNESS_M ** 2:
                continue
            witness = self.point_distance(point, second, data)
            if witness.distance < below:
                results.append(witness)
        return results


def _local_box(shape: coal.ShapeBase) -> tuple[np.ndarray, np.ndarray]:
    """(centre, half extents) of a shape's local axis-aligned bounding box."""
    shape.computeLocalAABB()
    box = shape.aabb_local
    low, high = np.array(box.min_), np.array(box.max_)
    return 0.5 * (low + high), 0.5 * (high - low)


def _bounding_capsule_local(shape: coal.ShapeBase) -> tuple[np.ndarray, np.ndarray, float]:
    """(start, end, radius), the shape's frame: a capsule around the shape (itself for a
    capsule or a sphere; along its longest axis for a box or another shape)."""
    if isinstance(shape, coal.Capsule):
        along = np.array([0.0, 0.0, shape.halfLength])
        return -along, along, float(shape.radius)
    if isinstance(shape, coal.Sphere):
        return np.zeros(3), np.zeros(3), float(shape.radius)
    centre, half = _local_box(shape)
    axis = int(np.argmax(half))
    along = np.zeros(3)
    along[axis] = half[axis]
    return centre - along, centre + along, float(np.linalg.norm(np.delete(half, axis)))


def _segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
                       ) -> np.ndarray:
    """(n, m) distances [m] between the segments [p1_i, q1_i] (n, 3) and [p2_j, q2_j]
    (m, 3): the closest points' parameters clamped to the segments (Ericson, Real-Time
    Collision Detection, 5.1.9), for all pairs at once; a segment may be a point."""
    tiny = 1e-12
    d1, d2 = q1 - p1, q2 - p2  # (n, 3), (m, 3)
    # Every product over the pairs as a matrix product (r = p1_i - p2_j is never formed).
    a = np.sum(d1 * d1, axis=1)[:, None]  # (n, 1)
    e = np.sum(d2 * d2, axis=1)[None, :]  # (1, m)
    b = d1 @ d2.T  # (n, m): d1 . d2
    c = np.sum(d1 * p1, axis=1)[:, None] - d1 @ p2.T  # d1 . r
    f = p1 @ d2.T - np.sum(d2 * p2, axis=1)[None, :]  # d2 . r
    rr = (np.sum(p1 * p1, axis=1)[:, None] + np.sum(p2 * p2, axis=1)[None, :]
          - 2.0 * (p1 @ p2.T))  # r . r
    a_safe, e_safe = np.maximum(a, tiny), np.maximum(e, tiny)
    denominator = a * e - b * b  # >= 0; 0 for parallel segments (any s is then closest)
    s = np.where(denominator > tiny,
                 np.clip((b * f - c * e) / np.maximum(denominator, tiny), 0.0, 1.0), 0.0)
    t = (b * s + f) / e_safe
    # t off the second segment: clamp it and take the first segment's closest s again.
    s = np.where(t < 0.0, np.clip(-c / a_safe, 0.0, 1.0),
                 np.where(t > 1.0, np.clip((b - c) / a_safe, 0.0, 1.0), s))
    s = np.where(a > tiny, s, 0.0)
    t = np.where(e > tiny, np.clip(t, 0.0, 1.0), 0.0)
    # |r + s d1 - t d2|^2, expanded.
    squared = rr + s * s * a + t * t * e + 2.0 * (s * c - t * f - s * t * b)
    return np.sqrt(np.maximum(squared, 0.0))


def _bounding_capsule(shape: LadderShape) -> tuple[np.ndarray, np.ndarray, float]:
    """(start, end, radius), world: a capsule around the ladder shape."""
    start, end, radius = _bounding_capsule_local(shape.shape)
    return shape.placement.act(start), shape.placement.act(end), radius


def _unit(vector) -> np.ndarray:
    """The vector (a coal normal) as a unit numpy vector; a zero one stays zero."""
    vector = np.array(vector, dtype=float)
    norm = math.sqrt(vector @ vector)
    return vector / norm if norm > 0.0 else vector


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` [rad] about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    k = 1.0 - c
    return np.array([[c + x * x * k, x * y * k - z * s, x * z * k + y * s],
                     [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
                     [z * x * k - y * s, z * y * k + x * s, c + z * z * k]])

def check_same_structure(model: pin.Model, robot_model: pin.Model) -> None:
    """Raises ControllerError unless both models have the same joints, in the same order."""
    if list(model.names) != list(robot_model.names) or model.nv != robot_model.nv:
        raise ControllerError(
            "the collision geometry's reduced model does not match the controller's model: "
            f"joints {list(model.names)} vs {list(robot_model.names)}")
