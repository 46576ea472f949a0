"""Contacts of the whole-body QP: where a robot frame touches the world, and its friction cone.

A contact holds a robot frame still (the no-motion constraint, with a selection of free axes)
and lets the world push on a few points of it. The force on each point lies in a linearized
friction cone: f = G lambda with lambda >= 0, G's columns the cone's edges (seed paper, III-A).

Contact kinds (``CONTACT_KINDS``): a sole on the floor or on the landing (the sole's four
corners, normal: the sole's z axis); a sole on a rung (two points across the rung, under the
foot); a clamp on a rung or on a stringer (the bar pressed on the palm, the walls and the lip:
two points per face along the bar, each face's normal pointing into the cavity).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from models.errors import ControllerError
from models.hrp2 import gripper as clamp
from models.hrp2 import spec as hrp2_spec

CONTACT_KINDS = ("sole_on_plane", "sole_on_rung", "clamp_on_bar")
SOLE_THICKNESS_BELOW_SITE_M = 0.0  # the sole sites are on the sole's surface
# A flat sole's contact points lie this far inside its edges, in the planner and the QP: the
# centre of pressure then keeps a margin, where a small model error would tip the real foot.
SOLE_SUPPORT_MARGIN_M = 0.03


@dataclass
class Contact:
    """One contact.

    Attributes:
        name: a unique name (e.g. "right_foot").
        frame: the robot frame in contact (a site of the MJCF: r_sole, l_gripper, ...).
        kind: one of CONTACT_KINDS.
        points: (k, 3) contact points [m] in the frame.
        normals: (k, 3) unit normals [-] in the frame, pointing from the world into the robot.
        friction: the friction coefficient mu [-].
        n_edges: edges of each point's linearized cone.
        free_axes: axes of the frame's 6D velocity (vx, vy, vz, wx, wy, wz, LOCAL frame) the
            no-motion constraint leaves free (the selection matrix S of the paper's eq. 2).
        free_twists: (m, 6) further free motions, as twists (v, w) of the frame [m/s, rad/s],
            LOCAL frame: a clamp turning about its bar (:func:`turning_about_bar`).
        frictionless_points: indices of points whose force is along their normal only: one
            edge each instead of ``n_edges`` (a clamp's walls in the QP:
            :func:`with_frictionless_walls`).

    The edges of all points are stored flat, point after point: edge e belongs to point
    ``edge_point[e]``, and lambda's entries follow the same order.
    """

    name: str
    frame: str
    kind: str
    points: np.ndarray
    normals: np.ndarray
    friction: float
    n_edges: int = 4
    free_axes: tuple[int, ...] = field(default_factory=tuple)
    free_twists: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    frictionless_points: tuple[int, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.kind not in CONTACT_KINDS:
            raise ControllerError(f"contact kind {self.kind!r}; allowed: {CONTACT_KINDS}")
        self.points = np.asarray(self.points, dtype=float).reshape(-1, 3)
        self.normals = np.asarray(self.normals, dtype=float).reshape(-1, 3)
        if self.points.shape != self.normals.shape:
            raise ControllerError(f"contact {self.name}: one normal per point, got "
                                  f"{self.points.shape} and {self.normals.shape}")
        if not (0 < self.friction <= 3):
            raise ControllerError(f"contact {self.name}: friction {self.friction} not in (0, 3]")
        self.normals /= np.linalg.norm(self.normals, axis=1, keepdims=True)
        k = self.points.shape[0]
        self.frictionless_points = tuple(int(p) for p in self.frictionless_points)
        if any(not 0 <= p < k for p in self.frictionless_points):
            raise ControllerError(f"contact {self.name}: frictionless_points "
                                  f"{self.frictionless_points} must index its {k} points")
        self._edges_local, self.edge_point = self._compute_edges_local()
        # Sums the edges' forces point by point: (k, n_lambda) of 0 and 1.
        self._point_sum = (self.edge_point[None, :] == np.arange(k)[:, None]).astype(float)
        # The wrench, in the contact frame, of unit cone-edge weights: force e, moment p x e
        # about the frame's origin. Constant in the frame: the QP's force map is J_local^T of it.
        edges = self._edges_local  # (n_lambda, 3)
        moments = np.cross(self.points[self.edge_point], edges)
        self.wrench_basis = np.vstack([edges.T, moments.T])

    def selection(self) -> np.ndarray:
        """S (6 - m, 6): orthonormal rows spanning the twists the no-motion constraint holds,
        the complement of ``free_axes`` and ``free_twists`` (LOCAL frame)."""
        twists = np.asarray(self.free_twists, dtype=float).reshape(-1, 6)
        key = (tuple(self.free_axes), twists.tobytes())
        if getattr(self, "_selection_key", None) != key:
            free = np.vstack([np.eye(6)[list(self.free_axes)], twists])
            if twists.shape[0] == 0:  # the unit rows of the kept axes
                selection = np.eye(6)[[a for a in range(6) if a not in self.free_axes]]
            else:
                _, singular, vt = np.linalg.svd(free)
                rank = int(np.sum(singular > 1e-9 * max(1.0, singular[0])))
                selection = vt[rank:]
            self._selection_key, self._selection = key, selection
        return self._selection

    @property
    def n_lambda(self) -> int:
        return self.edge_point.size

    @property
    def edges_local(self) -> np.ndarray:
        """(n_lambda, 3) the cones' unit edges in the contact frame, point after point."""
        return self._edges_local

    def point_edges(self, point: int) -> np.ndarray:
        """Indices into lambda (and the edges) of point ``point``'s edges."""
        return np.flatnonzero(self.edge_point == point)

    def cone_edges(self, rotation_frame_to_world: np.ndarray) -> np.ndarray:
        """(n_lambda, 3) unit edges of the points' cones [-], world frame."""
        return self._edges_local @ rotation_frame_to_world.T

    def point_forces(self, lam: np.ndarray, rotation_frame_to_world: np.ndarray) -> np.ndarray:
        """(k, 3) each point's force [N], world frame, of this contact's ``lam`` (n_lambda,)."""
        return self._point_sum @ (np.asarray(lam)[:, None]
                                  * self.cone_edges(rotation_frame_to_world))

    def _compute_edges_local(self) -> tuple[np.ndarray, np.ndarray]:
        """((n_lambda, 3) the cones' unit edges in the contact frame (fixed in it), point after
        point; (n_lambda,) the point of each edge)."""
        edges, owners = [], []
        angles = 2 * np.pi * np.arange(self.n_edges) / self.n_edges
        for i, normal in enumerate(self.normals):
            if i in self.frictionless_points:
                edges.append(normal)
                owners.append(i)
                continue
            owners += [i] * self.n_edges
            tangent = np.cross(normal, [1.0, 0.0, 0.0])
            if np.linalg.norm(tangent) < 1e-6:
                tangent = np.cross(normal, [0.0, 1.0, 0.0])
            tangent /= np.linalg.norm(tangent)
            bitangent = np.cross(normal, tangent)
            for angle in angles:
                edge = normal + self.friction * (np.cos(angle) * tangent
                                                 + np.sin(angle) * bitangent)
                edges.append(edge / np.linalg.norm(edge))
        return np.array(edges).reshape(-1, 3), np.array(owners, dtype=int)


def sole_on_plane(name: str, side: str, friction: float,
                  margin_m: float = 0.0) -> Contact:
    """A sole flat on the floor or the landing: the corners of its support rectangle shrunk
    by ``margin_m`` [m] on every side (a margin keeps the QP's centre of pressure off the edges,
    where a small model error tips the real foot), normal along the sole's z."""
    front, rear = hrp2_spec.SOLE_FRONT_M - margin_m, hrp2_spec.SOLE_REAR_M - margin_m
    half_width = hrp2_spec.SOLE_HALF_WIDTH_M - margin_m
    corners = [(front, half_width, 0.0), (front, -half_width, 0.0),
               (-rear, half_width, 0.0), (-rear, -half_width, 0.0)]
    return Contact(name, f"{side}_sole", "sole_on_plane", corners, [(0, 0, 1)] * 4, friction)


def sole_on_rung(name: str, side: str, friction: float, rung_ahead_of_ankle_m: float,
                 rung_half_length_m: float, half_depth_m: float = 0.0) -> Contact:
    """A sole on a rung: two points along the rung under the sole (a round rung's line), or
    with ``half_depth_m`` > 0 four, the patch ``half_depth_m`` [m] either side of that line (a
    flat step's top face); normals along the sole's z."""
    half = min(hrp2_spec.SOLE_HALF_WIDTH_M, rung_half_length_m)
    offsets = (0.0,) if half_depth_m <= 0 else (half_depth_m, -half_depth_m)
    points = [(rung_ahead_of_ankle_m + dx, y, 0.0) for dx in offsets for y in (half, -half)]
    return Contact(name, f"{side}_sole", "sole_on_rung", points, [(0, 0, 1)] * len(points),
                   friction)


def clamp_on_bar(name: str, side: str, friction: float) -> Contact:
    """A shut clamp around a bar along the clamp frame's y axis: the bar may press on the palm
    (normal -z, towards the fingertips), either wall (normals -x / +x) or the lip (normal +z), at
    two points along the bar each."""
    y = clamp.HAND_HALF_LENGTH_Y * 0.8
    half_depth = clamp.CAVITY_BASE_DEPTH / 2
    faces = [((0.0, 0.0, half_depth), (0.0, 0.0, -1.0)),  # palm, pushing the bar away
             ((clamp.CAVITY_HALF_WIDTH, 0.0, 0.0), (-1.0, 0.0, 0.0)),  # front wall
             ((-clamp.CAVITY_HALF_WIDTH, 0.0, 0.0), (1.0, 0.0, 0.0)),  # back wall
             ((0.0, 0.0, -half_depth), (0.0, 0.0, 1.0))]  # the lip
    points, normals = [], []
    for (x, _, z), normal in faces:
        for sign in (1.0, -1.0):
            points.append((x, sign * y, z))
            normals.append(normal)
    # Normals point from the world (the bar) into the robot: opposite to the face's push on it.
    return Contact(name, f"{side}_gripper", "clamp_on_bar", points,
                   -np.asarray(normals), friction)


# The jaw's hinge in the clamp frame (the gripper site, at GRIP_SITE_Z in the hand frame, axes
# parallel to the hand's); the motor axis is the clamp frame's -y axis.
JAW_HINGE_IN_CLAMP_M = np.array([clamp.JAW_HINGE_X, 0.0, clamp.JAW_HINGE_Z - clamp.GRIP_SITE_Z])
JAW_MOTOR_AXIS_IN_CLAMP = np.array([0.0, -1.0, 0.0])


def jaw_points(contact: Contact) -> np.ndarray:
    """Indices of the clamp contact's points on the moving jaw (the lip, below the centre)."""
    return np.flatnonzero(contact.points[:, 2] < -1e-9)


def jaw_torque_rows(contact: Contact) -> np.ndarray:
    """(n_jaw_points, n_lambda): row p maps lambda to M . (r_p x F_p) [N m], clamp frame."""
    edges = contact.edges_local  # (n_lambda, 3), fixed in the clamp frame
    rows = []
    for p in jaw_points(contact):
        lever = contact.points[p] - JAW_HINGE_IN_CLAMP_M
        row = np.zeros(contact.n_lambda)
        # M . (r x F) = F . (M x r), F = sum_e edge_e lambda_e
        own = contact.point_edges(p)
        row[own] = edges[own] @ np.cross(JAW_MOTOR_AXIS_IN_CLAMP, lever)
        rows.append(row)
    return np.array(rows).reshape(-1, contact.n_lambda)


def jaw_motor_torque(contact: Contact, lam: np.ndarray) -> float:
    """The jaw motor's torque [N m] (positive opens): sum over the jaw's points of
    M . (r_p x F_p), r_p from the jaw hinge, M the clamp frame's -y axis."""
    if contact.kind != "clamp_on_bar":
        return 0.0
    return float(np.sum(jaw_torque_rows(contact) @ lam))


def clamp_wall_points(contact: Contact) -> np.ndarray:
    """Indices of the clamp contact's points on its walls (normals across the bar, along the
    clamp frame's x axis)."""
    return np.flatnonzero(np.abs(contact.normals[:, 0]) > 0.99)


def with_frictionless_walls(contact: Contact) -> Contact:
    """A copy of ``contact`` (a clamp) whose wall points push along their normals only: the
    whole-body QP's clamp.

    The shut hand leaves a gap around the bar: the bar rests on one face at a time and is not
    squeezed, so friction needs the bar's own push on a face. The full clamp's cones (32
    weights) span every wrench through such squeezes (palm against lip, wall against wall),
    and the lambda regularization spreads a load over all of them. Without the walls'
    friction the clamp still spans every wrench: the walls push across the bar, the palm's and
    the lip's cones give the force along the bar and the moment about it (which need their
    friction). 20 weights instead of 32: the QP's solve time grows with the cube of its size
    (with 4 contacts, 82 unknowns instead of 106; ``benchmarks/controller_speed.py``). The
    planner keeps the full cones."""
    if contact.kind != "clamp_on_bar":
        raise ControllerError(f"contact {contact.name}: only a clamp has walls, not a "
                              f"{contact.kind}")
    walls = tuple(int(p) for p in clamp_wall_points(contact))
    return replace(contact, frictionless_points=walls)


def turning_about_bar(contact: Contact, axis_point_local: np.ndarray) -> Contact:
    """``contact`` (a clamp, its bar along the frame's y axis) left free to turn about the bar's
    axis, which passes through ``axis_point_local`` [m] (frame coordinates): the paper's
    cylindrical contact, whose rotation about the rung is not constrained. Returns it."""
    if contact.kind != "clamp_on_bar":
        raise ControllerError(f"contact {contact.name}: only a clamp turns about its bar, "
                              f"not a {contact.kind}")
    c = np.asarray(axis_point_local, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ControllerError(f"contact {contact.name}: axis point must be 3 finite values, "
                              f"got {axis_point_local!r}")
    # The frame's velocity when it turns at 1 rad/s about y through c: v = c x w.
    turn = np.concatenate([np.cross(c, [0.0, 1.0, 0.0]), [0.0, 1.0, 0.0]])
    contact.free_twists = turn[None, :]
    return contact


def held_contact(controller, name: str, kind_prefix: str, what: str) -> Contact:
    """The contact ``name`` the controller's QP holds, if its kind starts with
    ``kind_prefix``; else a ControllerError saying it is not a ``what`` contact."""
    contact = controller.qp.contacts.get(name)
    if contact is None or not contact.kind.startswith(kind_prefix):
        raise ControllerError(f"{name!r} is not a {what} contact of this controller")
    return contact
