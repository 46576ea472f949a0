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
and the handrails are not modelled.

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


def ladder_shapes(spec: LadderSpec) -> dict[str, LadderShape]:
    """The ladder's collision shapes by name (world placements), matching ``models.ladder``."""
    shapes: dict[str, LadderShape] = {}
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
    """

    def __init__(self, ladder: LadderSpec | None = None, robot_model: pin.Model | None = None
                 ) -> None:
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
        self.ladder_shapes = ladder_shapes(ladder) if ladder is not None else {}
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True
        self._ladder_transforms = {name: s.transform for name, s in self.ladder_shapes.items()}
        # Column of each ladder shape in distance_lower_bounds (rows: robot_geometry_index).
        self.ladder_index = {name: j for j, name in enumerate(self.ladder_shapes)}
        self._point = coal.Sphere(0.0)
        # Per reduced-model joint, a world translation [m] of its geoms: where the real
        # robot's are, off the model's (set_sensed_shift).
        self._sensed_shifts: dict[int, np.ndarray] = {}
        capsules = [_bounding_capsule(shape) for shape in self.ladder_shapes.values()]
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
            # Broad phase: a bounding sphere per robot geom (centre in its joint's frame), a
            # bounding capsule (segment and radius, world) per ladder shape.
            self._local_spheres = [_bounding_sphere(obj.geometry) for obj in objects]
            self._sphere_joints = [int(obj.parentJoint) for obj in objects]
            self._sphere_centres = np.zeros((len(objects), 3))
            self._sphere_radii = np.array([radius for _, radius in self._local_spheres])
            indices = range(len(objects))
        for index in indices:
            obj = objects[index]
            self._robot_entries[obj.name] = (obj.geometry, obj.parentJoint,
                                             obj.placement.copy())
            self._sphere_centres[index] = obj.placement.act(self._local_spheres[index][0])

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
        (``robot_geometry_index``) and each ladder shape (``ladder_index``), from bounding
        spheres and capsules: a pair whose bound exceeds a threshold is that far apart at
        least, without a coal query."""
        if not self.ladder_shapes:
            return np.zeros((len(self._sphere_radii), 0))
        centres = np.array([self._joint_placement(data, joint).act(centre) for joint, centre
                            in zip(self._sphere_joints, self._sphere_centres)])
        starts, ends, radii = self._ladder_capsules
        segment = ends - starts  # (m, 3)
        offsets = centres[:, None, :] - starts[None, :, :]  # (n, m, 3)
        length2 = np.maximum(np.sum(segment * segment, axis=1), 1e-12)
        t = np.clip(np.einsum("nmk,mk->nm", offsets, segment) / length2, 0.0, 1.0)
        closest = starts[None] + t[..., None] * segment[None]
        gaps = np.linalg.norm(centres[:, None, :] - closest, axis=2)
        return gaps - self._sphere_radii[:, None] - radii[None, :]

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
        result = coal.DistanceResult()
        # coal's normal points from its first object to its second: pass the obstacle first.
        distance = coal.distance(shape2, tf2, shape1, tf1, self._request, result)
        other, point = result.getNearestPoint1(), result.getNearestPoint2()
        normal = np.array(result.normal, dtype=float)
        norm = np.linalg.norm(normal)
        if norm > 0.0:
            normal /= norm
        return PairDistance(float(distance), np.array(point), np.array(other), normal)

    def point_distance(self, point: np.ndarray, second: str, data: pin.Data) -> PairDistance:
        """Signed distance from the world point ``point`` to geom ``second``."""
        shape2, tf2 = self._shape_and_transform(data, second)
        result = coal.DistanceResult()
        distance = coal.distance(shape2, tf2, self._point, coal.Transform3s(np.eye(3), point),
                                 self._request, result)
        normal = np.array(result.normal, dtype=float)
        norm = np.linalg.norm(normal)
        if norm > 0.0:
            normal /= norm
        return PairDistance(float(distance), np.array(point, dtype=float),
                            np.array(result.getNearestPoint1()), normal)

    def extreme_witnesses(self, data: pin.Data, first: str, second: str, closest: PairDistance,
                          tilt_rad: float = 0.1, below: float = np.inf) -> list[PairDistance]:
        """Distances from robot points to geom ``second`` at the ends of a near-degenerate
        contact: where a box face or edge, or a capsule, lies (nearly) parallel to the other
        shape, the closest points form a segment or a polygon and coal returns one of them,
        which jumps from end to end between configurations. Tilting geom ``first`` by
        ``tilt_rad`` about its closest point, around two tangent axes both ways, moves coal's
        witness to the extreme points of that set; each, taken back onto the untilted geom,
        is a point of ``first`` whose distance to ``second`` (>= the pair's) is returned if
        below ``below`` [m] and not within 1 mm of ``closest.point``."""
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
        results = []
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


def _bounding_sphere(shape: coal.ShapeBase) -> tuple[np.ndarray, float]:
    """(centre in the shape's frame, radius) of a sphere around the shape."""
    centre, half = _local_box(shape)
    return centre, float(np.linalg.norm(half))


def _bounding_capsule(shape: LadderShape) -> tuple[np.ndarray, np.ndarray, float]:
    """(start, end, radius), world: a capsule around the shape, along its longest axis."""
    centre, half = _local_box(shape.shape)
    axis = int(np.argmax(half))
    along = np.zeros(3)
    along[axis] = half[axis]
    radius = float(np.linalg.norm(np.delete(half, axis)))
    return (shape.placement.act(centre - along), shape.placement.act(centre + along), radius)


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
