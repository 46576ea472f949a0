"""Collision avoidance as velocity dampers (seed paper, III-A, constraint 5):

    d(delta)/dt + T d2(delta)/dt2 >= min(-xi (delta - delta_s) / (delta_i - delta_s), 0)

for every pair of geoms closer than the influence distance delta_i; delta_s is the security
distance never entered and xi [m/s] the damping (the approach speed allowed at delta_i). A pair
found inside delta_s (a tick's overshoot) is held from coming closer, not pushed out. With p
the robot's closest point, rigidly attached to its geom's joint, J_p its world point Jacobian
and n the unit normal from the other geom towards the robot's:

    d(delta)/dt = n^T J_p v,    d2(delta)/dt2 = n^T (J_p qdd + Jdot_p v)  (+ ndot^T J_p v)

so each pair gives one row over qdd:

    T n^T J_p qdd >= -xi (delta - delta_s) / (delta_i - delta_s) - n^T J_p v - T n^T Jdot_p v

Jdot_p v is the point's classical acceleration at qdd = 0. The ndot term is NEGLECTED (the
paper differentiates the normal numerically instead): n is unit, so ndot is tangential, and for
convex shapes a tangential relative motion only makes the distance grow (the distance along a
straight relative path is convex), so leaving it out makes the bound conservative, and needs no
memory of the previous tick. A self-collision pair (two robot geoms a, b) uses the relative
Jacobian J_pa - J_pb and the relative drift.

Besides its closest points, each active pair bounds the distances of the robot points at the
ends of a near-degenerate contact (a box face or a capsule parallel to a rung: coal's closest
point jumps between them from tick to tick, see ``tilt_rad``); such a point's distance is never
below the pair's, so these rows are conservative.

Distances come from coal on the controller's model (see :mod:`expert.collision_geometry`); the
clamp jaws' geoms follow ``geometry.set_jaw_angles`` (the reduced model locks the jaws).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import pinocchio as pin

from expert.collision_geometry import CollisionGeometry, PairDistance, check_same_structure
from expert.constraints.constraint import INFINITY, Constraint, LinearRows
from models.errors import ControllerError
from models.ladder_spec import LadderSpec

# A pair's extreme points are found again after this many ticks (15 ms at 200 Hz; the limbs
# move a few millimetres in that time).
EXTREME_POINTS_REFRESH_TICKS = 3


class CollisionConstraint(Constraint):
    """Velocity-damper rows keeping geom pairs at least ``security_m`` apart.

    Args:
        pairs: (first, second) geom names: first a robot geom (``r_palm``, ``r_shin``, ...),
            second a ladder geom (``rung_3``, ``left_stringer``, ...) or another robot geom
            (self-collision). A (ladder, robot) pair is swapped. Unknown names raise
            ControllerError listing the existing ones.
        influence_m: delta_i [m], the distance below which a pair's row is active.
        security_m: delta_s [m], the distance never entered.
        security_by_geom: robot geom name -> its own delta_s [m] against everything, where
            larger than ``security_m`` (each pair takes the larger of its geoms'); its
            influence distance grows by as much, so its damper acts over the same band.
        damping: xi [m/s]. Over a period T the distance shrinks at most by
            T xi (delta - delta_s) / (delta_i - delta_s): keep T xi < delta_i - delta_s.
        ladder: the ladder (LadderSpec) the shapes are built from, if ``geometry`` is None.
        geometry: a CollisionGeometry to share (its jaw angles, its ladder).
        tilt_rad: > 0 also bounds, for every active pair, the distances of the robot points
            at the ends of a near-degenerate contact (CollisionGeometry.extreme_points_local,
            found by tilting the robot geom this much): where a box face or edge or a capsule
            lies parallel to a rung, coal's closest point jumps between the ends of the
            contact segment from tick to tick, and a row on the closest point alone lets the
            other end creep in (measured: 1.5 mm into delta_s within 0.15 s). 0 disables.
    """

    def __init__(self, pairs: Iterable[tuple[str, str]], influence_m: float = 0.05,
                 security_m: float = 0.005, damping: float = 0.5, *,
                 ladder: LadderSpec | None = None,
                 geometry: CollisionGeometry | None = None, tilt_rad: float = 0.1,
                 security_by_geom: Mapping[str, float] | None = None) -> None:
        if not (0.0 <= security_m < influence_m):
            raise ControllerError(f"CollisionConstraint needs 0 <= security_m < influence_m, "
                                  f"got {security_m} and {influence_m}")
        if not damping > 0.0:
            raise ControllerError(f"CollisionConstraint: damping must be > 0, got {damping}")
        self.geometry = geometry if geometry is not None else CollisionGeometry(ladder)
        self.influence = float(influence_m)
        self.security = float(security_m)
        self.damping = float(damping)
        self.tilt_rad = float(tilt_rad)
        self.security_by_geom: dict[str, float] = {}
        for name, security in (security_by_geom or {}).items():
            self.geometry.check_name(name)
            if not self.geometry.is_robot(name):
                raise ControllerError(f"security_by_geom: {name!r} is not a robot geom; robot "
                                      f"geoms: {self.geometry.robot_names}")
            if not (np.isfinite(security) and security >= 0.0):
                raise ControllerError(f"security_by_geom[{name!r}] = {security}: must be a "
                                      "finite distance >= 0 [m]")
            self.security_by_geom[name] = float(security)
        # Per robot geom with its own security, its pairs' delta_i (the broad phase runs over
        # every pair each tick: one lookup, not a pair_security call).
        self._influence_by_geom = {name: self.pair_security(name, name)[1]
                                   for name in self.security_by_geom}
        self.pairs: list[tuple[str, str]] = []
        for pair in pairs:
            first, second = pair
            for name in (first, second):
                self.geometry.check_name(name)
            if not self.geometry.is_robot(first):
                first, second = second, first
            if not self.geometry.is_robot(first):
                raise ControllerError(f"collision pair {pair!r} has no robot geom; robot geoms: "
                                      f"{self.geometry.robot_names}")
            self.pairs.append((first, second))
        # The pairs the last compute_rows measured (those the broad phase kept).
        self.distances: dict[tuple[str, str], PairDistance] = {}
        self._checked_model = None
        self._tick = 0  # compute_rows calls
        # pair -> (the tick they were found, the extreme points in the robot geom's frame)
        self._extreme_points_found: dict[tuple[str, str], tuple[int, list[np.ndarray]]] = {}

    def pair_security(self, first: str, second: str) -> tuple[float, float]:
        """(delta_s, delta_i) [m] of the pair: ``security_m`` and ``influence_m``, both raised
        by the larger of its geoms' ``security_by_geom`` excess."""
        security = max(self.security, self.security_by_geom.get(first, 0.0),
                       self.security_by_geom.get(second, 0.0))
        return security, self.influence + security - self.security

    def pair_distances(self, robot) -> dict[tuple[str, str], PairDistance]:
        """Every pair's distance at the model's last update()."""
        return {pair: self.geometry.distance(robot.data, *pair) for pair in self.pairs}

    def near_pair_distances(self, robot) -> dict[tuple[str, str], PairDistance]:
        """The distances of the pairs that may lie within the influence distance; a robot-ladder
        pair whose bounding spheres and capsules are farther apart (the broad phase,
        ``CollisionGeometry.distance_lower_bounds``) is left out without a coal query."""
        geometry = self.geometry
        bounds = geometry.distance_lower_bounds(robot.data)
        near = {}
        for first, second in self.pairs:
            column = geometry.ladder_index.get(second)
            if (column is not None and bounds[geometry.robot_geometry_index[first], column]
                    >= self._influence_by_geom.get(first, self.influence)):
                continue
            near[(first, second)] = geometry.distance(robot.data, first, second)
        return near

    def witness_terms(self, robot, first: str, second: str, witness: PairDistance,
                      cache: dict | None = None) -> tuple[np.ndarray, float]:
        """(nv,) d(delta)/dv = n^T J (J the relative point Jacobian for a robot-robot pair)
        and the drift n^T Jdot v at qdd = 0 of one witness of the pair (first, second)."""
        cache = {} if cache is None else cache
        n = witness.normal
        row, drift = self._normal_terms(robot, cache, first, witness.point, n)
        if self.geometry.is_robot(second):
            other_row, other_drift = self._normal_terms(robot, cache, second,
                                                        witness.other_point, n)
            row, drift = row - other_row, drift - other_drift
        return row, drift

    def _normal_terms(self, robot, cache: dict, name: str, point: np.ndarray, n: np.ndarray
                      ) -> tuple[np.ndarray, float]:
        """n^T J_p (nv,) and n^T Jdot_p v for the point ``point`` (world) rigidly attached to
        robot geom ``name``'s joint: J_p its world Jacobian, Jdot_p v its classical
        acceleration at qdd = 0 (robot.update computes the joint accelerations at qdd = 0)."""
        joint = self.geometry.parent_joint(name)
        terms = cache.get(joint)
        if terms is None:
            data = robot.data
            jacobian = pin.getJointJacobian(robot.model, data, joint, pin.LOCAL_WORLD_ALIGNED)
            placement = data.oMi[joint]
            rotation = placement.rotation
            # The joint origin's velocity and spatial acceleration, world axes (as Python
            # floats: the few products below cost less than numpy's calls on 3-vectors).
            terms = (jacobian, placement.translation.copy(),
                     (rotation @ data.v[joint].linear).tolist(),
                     (rotation @ data.v[joint].angular).tolist(),
                     (rotation @ data.a[joint].linear).tolist(),
                     (rotation @ data.a[joint].angular).tolist())
            cache[joint] = terms
        jacobian, origin, velocity, omega, acceleration, alpha = terms
        r = point - origin
        shift = self.geometry.shift_of(joint)
        if shift is not None:  # a witness on a geom placed where the real robot's is
            r = r - shift
        rx, ry, rz = r.tolist()
        nx, ny, nz = n.tolist()
        # v_p = v_o + w x r;  n . (w x r) = (r x n) . w: one product with the 6D Jacobian.
        row = np.array([nx, ny, nz, ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx]
                       ) @ jacobian
        # Classical acceleration: a_o + alpha x r + w x (v_o + w x r), a_o the spatial one.
        wx, wy, wz = omega
        px = velocity[0] + wy * rz - wz * ry
        py = velocity[1] + wz * rx - wx * rz
        pz = velocity[2] + wx * ry - wy * rx
        ax, ay, az = alpha
        drift = (nx * (acceleration[0] + ay * rz - az * ry + wy * pz - wz * py)
                 + ny * (acceleration[1] + az * rx - ax * rz + wz * px - wx * pz)
                 + nz * (acceleration[2] + ax * ry - ay * rx + wx * py - wy * px))
        return row, drift

    def _extreme_points(self, robot, first: str, second: str, closest: PairDistance
                        ) -> list[np.ndarray]:
        """The pair's extreme points (``CollisionGeometry.extreme_points_local``), found anew
        every EXTREME_POINTS_REFRESH_TICKS calls: the four tilted coal queries cost more than
        the rest of a pair's rows, and the points are points of the robot geom, so a row on
        one found a few ticks ago still bounds a real point's distance (only the choice of
        points ages)."""
        pair = (first, second)
        found = self._extreme_points_found.get(pair)
        if found is None or self._tick - found[0] >= EXTREME_POINTS_REFRESH_TICKS:
            found = (self._tick, self.geometry.extreme_points_local(
                robot.data, first, second, closest, self.tilt_rad))
            self._extreme_points_found[pair] = found
        return found[1]

    def compute_rows(self, context) -> LinearRows:
        self._tick += 1
        robot = context.robot
        if self._checked_model is not robot.model:
            check_same_structure(self.geometry.model, robot.model)
            self._checked_model = robot.model
        nv, dt = robot.nv, context.dt
        self.distances = self.near_pair_distances(robot)
        rows, lower, cache = [], [], {}
        for (first, second), result in self.distances.items():
            security, influence = self.pair_security(first, second)
            if result.distance >= influence:
                continue
            scale = self.damping / (influence - security)
            witnesses = [result]
            if self.tilt_rad > 0.0:
                witnesses += self.geometry.witnesses_at(
                    robot.data, first, second,
                    self._extreme_points(robot, first, second, result), result,
                    below=influence)
            for witness in witnesses:
                row, drift = self.witness_terms(robot, first, second, witness, cache)
                rows.append(dt * row)
                # Inside delta_s a pair is held from coming closer, not pushed out: along a
                # held limb (a forearm along its stringer, its clamp held) the points near the
                # clamp cannot move away, and the QP had no solution (proxsuite spent seconds
                # a tick finding none); pushing only the closest point out switched the wrist
                # pitch's servo off (LadderClimb-v0, 0.60 m, firm, seed 0, 58.5 s).
                speed = min(-scale * (witness.distance - security), 0.0)
                lower.append(speed + (-row @ robot.v - dt * drift))
        A = np.zeros((len(rows), context.n_x))
        if rows:
            A[:, :nv] = np.vstack(rows)
        return LinearRows(A, np.array(lower, dtype=float), np.full(len(rows), INFINITY))
