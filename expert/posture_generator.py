"""Posture generator (seed paper, II-A/II-B): a statically stable posture for one stance.

Given the contacts of one stance, :func:`generate_posture` seeks a configuration q and contact
forces lambda (cone-edge weights) such that

* each contact frame meets its contact model (seed paper II-A):
    - "fixed": the frame's placement equals the target (6 equalities);
    - "planar": the frame's z axis along the plane's normal N (2), its origin on the plane (1),
      free in yaw (or within ``yaw_range``), its origin inside a rectangle of the plane (4
      inequalities);
    - "cylindrical": a point of the frame on the bar's axis (2), the frame's bar axis along the
      bar's axis T (2), free to rotate about the bar and to slide along it within
      [w_min, w_max] (2 inequalities), and optionally to turn about it only within a range
      (``turn_range``: a sole rocking on a rung, a held clamp);
* static equilibrium with torque bounds: tau = g(q) - sum_c J_c(q)^T W_c lambda_c with the
  free-flyer rows of tau zero and |tau_actuated| <= effortLimit (J_c the contact frame's LOCAL
  Jacobian, W_c the contact's ``wrench_basis``: forces in the friction cones, lambda >= 0);
* joint limits; clearances between chosen (robot geom, ladder geom) pairs >= their margins;

while minimizing w_q ||q - q_ref||^2 + w_f ||lambda||^2 + w_t sum_p (M . (r_p x F_p))^2, the
last term the clamp-motor torque of each clamp contact's jaw points (seed paper's C_i).

Method: a sequential QP. Each iteration linearizes everything at (q_k, lambda_k) and solves one
proxsuite QP in x = (dq [tangent, nv], lambda [N]):

* contact rows: value + A dq within [lower, upper] (hard; while a contact error is larger than
  the step limit allows, those rows go into the cost with a large weight instead, so that the QP
  stays feasible far from the solution);
* equilibrium: the static torque S(q, lambda) = g(q) - sum J^T W lambda is linear in lambda and
  nonlinear in q. Its linearization is S(q_k + dq, lambda) ~ g(q_k) - sum J^T W lambda
  + dS/dq(q_k, lambda_k) dq, with dS/dq from pinocchio's ``computeStaticTorqueDerivatives``
  called with the contact wrenches W lambda_k as external forces held constant in each joint's
  LOCAL frame -- exactly our model, whose cone edges are fixed in the contact frames. (The
  neglected term is the product dq x (lambda - lambda_k).)
* clearances: d + n^T J_p dq >= margin, with coal's signed distance d, its normal n (ladder to
  robot) and J_p the Jacobian of the robot witness point; against the floor, one row
  z_p + e_z^T J_p dq >= margin per lowest point p of the geom
  (:meth:`CollisionGeometry.floor_points`);
* bounds: joint limits and a step limit on dq; lambda >= 0.

Convergence: every residual (contacts [m, rad], free-flyer equilibrium [N, N m], torque-limit
excess [N m], clearance deficit [m], step size) below ``tolerance``. This module never imports
mujoco.

Frames and units: world frame z up; lengths in m, angles in rad, forces in N, torques in N m.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from models.deterministic_proxsuite import proxsuite

from expert.collision_geometry import CollisionGeometry
from expert.constraints.constraint import INFINITY
from expert.contacts import Contact, jaw_motor_torque, jaw_torque_rows
from expert.robot_model import RobotModel
from models.errors import ControllerError
from models.ladder_spec import FLOOR

__all__ = [
    "CONTACT_MODELS",
    "ClearancePair",
    "ContactTarget",
    "PostureProblem",
    "PostureResult",
    "PostureWeights",
    "clearance_pairs_for",
    "generate_posture",
    "jaw_motor_torque",
    "normal_to_bar_in_frame",
    "posture_cost",
    "static_torque",
    "turn_about_bar",
]

CONTACT_MODELS = ("fixed", "planar", "cylindrical")
# proxsuite settings of every SQP step. Bounded: proxsuite can stall on degenerate (redundant)
# rows; an unsolved step is retried with the contacts as penalties or reported as not
# converged, never waited on (the steps that solve take tens of iterations).
QP_EPS_ABS = 1e-8
QP_MAX_ITER = 300
QP_MAX_ITER_IN = 100


@dataclass
class ContactTarget:
    """One contact of the stance, its world target and its contact model.

    Attributes:
        contact: the :class:`Contact` (frame, points, cones).
        model: "fixed", "planar" or "cylindrical".
        placement: world placement of the environment's surface frame [T, B, N columns]:
            fixed: the target placement of the contact frame itself;
            planar: origin on the plane, N (z column) the plane's normal, T/B spanning it;
            cylindrical: origin on the bar's axis, T (x column) along the bar.
        rectangle: planar only: (t_min, t_max, b_min, b_max) [m], where the frame's origin may
            lie, in the plane's (T, B) coordinates from its origin.
        yaw_range: planar only: (min, max) [rad] of the frame's x axis's angle about N from
            T, or None (free in yaw): a sole on a narrow step stays square to it, else its
            patch reaches past the step's edges.
        slide_range: cylindrical only: (w_min, w_max) [m] of the frame point along T.
        point_in_frame: cylindrical only: (3,) the frame's point [m] held on the bar's axis.
        bar_axis_in_frame: cylindrical only: (3,) the frame's axis held along the bar's.
        turn_range: cylindrical only: (min, max) [rad] of the frame's turn about the bar from
            ``turn_reference``, or None (free to turn).
        turn_reference: cylindrical only: (3,) world direction, normal to the bar, that the
            frame's first axis normal to ``bar_axis_in_frame`` points along at turn 0.
        fit_turns: a clamp on a rectangular bar only: the turns [rad] from ``turn_reference``
            at which the bar fits the shut cavity (intervals, :func:`models.hrp2.gripper.
            box_bar_fit_turns`), or None (any turn: a round bar). Not a constraint of the
            problem (its turns are not an interval): the planner bounds ``turn_range`` to one
            of them, and a held clamp keeps within the one it holds (``held_target``).
        turn_weight: cylindrical with a ``turn_range`` only: cost per rad^2 of the turn from
            ``turn_reference`` (a held clamp drawn back to where it was held, not swung to the
            range's bound and back between consecutive postures).
        carries_force: False for a contact placed but not loaded (its forces held at 0): the
            limb about to leave, or just touching down, in a transition posture.
    """

    contact: Contact
    model: str
    placement: pin.SE3
    rectangle: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    yaw_range: tuple[float, float] | None = None
    slide_range: tuple[float, float] = (0.0, 0.0)
    point_in_frame: np.ndarray = field(default_factory=lambda: np.zeros(3))
    bar_axis_in_frame: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    turn_range: tuple[float, float] | None = None
    turn_reference: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    turn_weight: float = 0.0
    carries_force: bool = True
    fit_turns: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.model not in CONTACT_MODELS:
            raise ControllerError(f"contact {self.contact.name}: model {self.model!r}; "
                                  f"allowed: {CONTACT_MODELS}")
        if not isinstance(self.placement, pin.SE3):
            raise ControllerError(f"contact {self.contact.name}: placement must be a pin.SE3")
        self.point_in_frame = np.asarray(self.point_in_frame, dtype=float).reshape(3)
        axis = np.asarray(self.bar_axis_in_frame, dtype=float).reshape(3)
        if not np.isclose(np.linalg.norm(axis), 1.0, atol=1e-6):
            raise ControllerError(f"contact {self.contact.name}: bar_axis_in_frame not unit")
        self.bar_axis_in_frame = axis
        t_min, t_max, b_min, b_max = self.rectangle
        w_min, w_max = self.slide_range
        if t_min > t_max or b_min > b_max or w_min > w_max:
            raise ControllerError(f"contact {self.contact.name}: empty rectangle or slide range")
        if self.yaw_range is not None and not self.yaw_range[0] <= self.yaw_range[1]:
            raise ControllerError(f"contact {self.contact.name}: empty yaw range "
                                  f"{self.yaw_range}")
        if not self.turn_weight >= 0.0:
            raise ControllerError(f"contact {self.contact.name}: turn_weight "
                                  f"{self.turn_weight} must be >= 0")
        if self.turn_weight > 0.0 and (self.model != "cylindrical" or self.turn_range is None):
            raise ControllerError(f"contact {self.contact.name}: a turn_weight needs the "
                                  f"cylindrical model with a turn_range")


@dataclass(frozen=True)
class ClearancePair:
    """A (robot geom, other geom) pair kept at least ``margin_m`` [m] apart."""

    robot_geom: str
    other_geom: str
    margin_m: float = 0.01


@dataclass
class PostureWeights:
    """Cost weights. posture: per rad^2 of joint error; base: per m^2 of the free flyer's
    translation error; base_orientation: per rad^2 of its rotation error about the waist's x, y
    and z axes (roll, pitch, yaw: the waist's attitude against the reference's); force: per N^2
    of lambda; clamp_torque: per (N m)^2 of jaw-point motor torque; damping: per unit^2 of dq
    (Levenberg damping, no effect on the solution); contact_penalty: per m^2/rad^2 of contact
    error while the contacts are far (penalty mode); com_centering: per m^2 of horizontal
    distance between the CoM and the mean of the ``PostureProblem.com_over_frames`` (a standing
    robot's CoM kept over its feet: the rigid model stands at the edge of its soles, the
    compliant robot then tips over); held_turn: per rad^2 of a held clamp's turn about its bar
    from where it was held (the planner's ``held_target`` puts it on the target's
    ``turn_weight``); joint_limit_margin: per rad^2 of an actuated joint's depth inside its
    band of ``PostureProblem.joint_limit_margin_rad`` at either limit (the whole-body QP's
    joint dampers slow a joint there, and a posture at its limit leaves the controller no
    room to move it the other way); clamp_force: per N^2 of a clamp's lambda, in place of
    ``force`` (None: ``force``). Where the soles could carry the robot alone (standing), the
    rigid model's load split between soles and clamps is free and the force weight decides
    it: a clamp's 32 cone-edge weights spread a load more cheaply than a sole's 8 or 16, so at
    one weight for all the clamps carry 100-140 N each while the robot stands on the floor (a
    weight for the clamps 100 times the soles' leaves them 9-19 N)."""

    posture: float = 1.0
    base: float = 1e-3
    base_orientation: tuple[float, float, float] = (1e-3, 1e-3, 1e-3)
    force: float = 1e-6
    clamp_torque: float = 0.0
    damping: float = 1e-3
    contact_penalty: float = 1e4
    com_centering: float = 100.0
    held_turn: float = 0.0
    joint_limit_margin: float = 0.0
    clamp_force: float | None = None

    def contact_force_weight(self, kind: str) -> float:
        """The weight per N^2 of a contact of ``kind``'s lambda: ``clamp_force`` for a clamp
        (when set), else ``force``."""
        if kind == "clamp_on_bar" and self.clamp_force is not None:
            return self.clamp_force
        return self.force


@dataclass
class PostureProblem:
    """One stance's posture problem.

    Attributes:
        robot: the rigid model (``RobotModel.load()``).
        contacts: the stance's contacts with their targets and models.
        q_ref: (nq,) the reference posture.
        weights: the cost weights.
        collision: the collision geometry (with its ladder) for the clearance pairs, or None.
        clearance_pairs: the pairs to keep apart (need ``collision``).
        clearance_activation_m: pairs farther than margin + this are left out of an iteration.
        max_step: largest |dq| component per iteration [rad or m].
        max_iterations / tolerance: the stopping rule.
        torque_fraction: the fraction of the effort limits the posture's static torques may
            use, (0, 1]: a margin for what the rigid model misses on the real robot (the ankle
            bushes, servo sag, clamp gaps), which loads the joints beyond the model's torques.
        joint_torque_fractions: joint name -> its own fraction, in place of
            ``torque_fraction``, for joints whose real load the model misses most (a wrist,
            whose torque is the hand's force times where the bar sits in the loose clamp).
        com_over_frames: frames whose mean the CoM is drawn over, horizontally, with the
            weight ``weights.com_centering`` (e.g. both soles of a standing stance).
        joint_limit_margin_rad: the band at each joint limit [rad] that the weight
            ``weights.joint_limit_margin`` keeps postures out of (softly: a posture that
            needs a joint there still has it).
    """

    robot: RobotModel
    contacts: list[ContactTarget]
    q_ref: np.ndarray
    weights: PostureWeights = field(default_factory=PostureWeights)
    collision: CollisionGeometry | None = None
    clearance_pairs: list[ClearancePair] = field(default_factory=list)
    clearance_activation_m: float = 0.08
    max_step: float = 0.1
    max_iterations: int = 200
    tolerance: float = 1e-4
    torque_fraction: float = 1.0
    joint_torque_fractions: dict[str, float] = field(default_factory=dict)
    com_over_frames: tuple[str, ...] = ()
    joint_limit_margin_rad: float = 0.1

    def joint_limit_band_depths(self, q: np.ndarray) -> np.ndarray:
        """(nv - 6,) how far [rad] each actuated joint of ``q`` lies inside the band of
        ``joint_limit_margin_rad`` at its lower limit (> 0), at its upper one (< 0), or 0:
        the joint motion that takes it out of the band."""
        model = self.robot.model
        margin = self.joint_limit_margin_rad
        low = model.lowerPositionLimit[7:] + margin - q[7:]
        high = q[7:] - (model.upperPositionLimit[7:] - margin)
        return np.maximum(low, 0.0) - np.maximum(high, 0.0)

    def effort_limit(self) -> np.ndarray:
        """(nv - 6,) the actuated joints' torque bounds the posture keeps [N m]."""
        model = self.robot.model
        fractions = np.full(model.nv - 6, self.torque_fraction)
        for name, fraction in self.joint_torque_fractions.items():
            fractions[model.idx_vs[model.getJointId(name)] - 6] = fraction
        return fractions * model.effortLimit[6:]


@dataclass
class PostureResult:
    """The generator's answer.

    Attributes:
        q: (nq,) the posture.
        forces: per contact name, the (k, 3) point forces [N] in WORLD axes (F_p = G lambda).
        lambdas: per contact name, the cone-edge weights (n_lambda,).
        status: "converged" or "not_converged: <residual> = <value>, ..." (every residual
            above tolerance, worst first; units differ: m, rad, N, N m).
        residuals: per residual name, its final value.
        tau: (nv,) the static torque g - J^T f of the posture [N, N m] (free flyer first).
        iterations: SQP iterations made; solve_time_ms: wall time [ms].
    """

    q: np.ndarray
    forces: dict[str, np.ndarray]
    lambdas: dict[str, np.ndarray]
    status: str
    residuals: dict[str, float]
    tau: np.ndarray
    iterations: int
    solve_time_ms: float

    @property
    def converged(self) -> bool:
        return self.status == "converged"


# -- contact rows --------------------------------------------------------------------------------

@dataclass
class _Rows:
    """Linear rows ``lower <= value + jacobian @ dq <= upper`` (equalities: lower == upper)."""

    jacobian: np.ndarray  # (m, nv)
    value: np.ndarray  # (m,)
    lower: np.ndarray
    upper: np.ndarray

    def violation(self) -> np.ndarray:
        return np.maximum(self.lower - self.value, 0.0) + np.maximum(self.value - self.upper, 0.0)


def _frame_jacobian_world(robot: RobotModel, frame: int) -> np.ndarray:
    """(6, nv) frame Jacobian, LOCAL_WORLD_ALIGNED (linear velocity of the frame's origin)."""
    return pin.getFrameJacobian(robot.model, robot.data, frame, pin.LOCAL_WORLD_ALIGNED)


def _alignment_rows(axis_world: np.ndarray, directions: list[np.ndarray],
                    angular_jacobian: np.ndarray) -> tuple[list, list]:
    """Rows of a . d = 0 for each d: d(a . d) = (a x d) . omega."""
    return ([np.cross(axis_world, d) @ angular_jacobian for d in directions],
            [axis_world @ d for d in directions])


def _contact_rows(robot: RobotModel, target: ContactTarget) -> _Rows:
    frame = robot.frame_id(target.contact.frame)
    placement = robot.data.oMf[frame]
    surface = target.placement
    T, B, N = surface.rotation.T
    jacobian = _frame_jacobian_world(robot, frame)
    if target.model == "fixed":
        error = surface.actInv(placement)
        local = pin.getFrameJacobian(robot.model, robot.data, frame, pin.LOCAL)
        rows = pin.Jlog6(error) @ local
        value = pin.log6(error).vector
        zeros = np.zeros(6)
        return _Rows(rows, value, zeros, zeros)
    if target.model == "planar":
        z_axis = placement.rotation[:, 2]
        rows, values = _alignment_rows(z_axis, [T, B], jacobian[3:])
        offset = placement.translation - surface.translation
        for direction in (N, T, B):
            rows.append(direction @ jacobian[:3])
            values.append(direction @ offset)
        t_min, t_max, b_min, b_max = target.rectangle
        lower, upper = [0, 0, 0, t_min, b_min], [0, 0, 0, t_max, b_max]
        if target.yaw_range is not None:
            x_axis = placement.rotation[:, 0]
            rows.append(N @ jacobian[3:])  # d(yaw)/dt = omega . N
            values.append(float(np.arctan2(x_axis @ B, x_axis @ T)))
            lower.append(target.yaw_range[0])
            upper.append(target.yaw_range[1])
        return _Rows(np.array(rows), np.array(values), np.array(lower, dtype=float),
                     np.array(upper, dtype=float))
    # cylindrical
    point_offset = placement.rotation @ target.point_in_frame
    point = placement.translation + point_offset
    point_jacobian = jacobian[:3] - pin.skew(point_offset) @ jacobian[3:]
    axis = placement.rotation @ target.bar_axis_in_frame
    rows, values = _alignment_rows(axis, [B, N], jacobian[3:])
    offset = point - surface.translation
    for direction in (B, N, T):
        rows.append(direction @ point_jacobian)
        values.append(direction @ offset)
    w_min, w_max = target.slide_range
    lower, upper = [0, 0, 0, 0, w_min], [0, 0, 0, 0, w_max]
    if target.turn_range is not None:
        rows.append(T @ jacobian[3:])  # d(turn)/dt = omega . T
        values.append(turn_about_bar(target, placement.rotation))
        lower.append(target.turn_range[0])
        upper.append(target.turn_range[1])
    return _Rows(np.array(rows), np.array(values), np.array(lower, dtype=float),
                 np.array(upper, dtype=float))


def _turn_terms(robot: RobotModel, target: ContactTarget) -> tuple[float, np.ndarray]:
    """A cylindrical target's turn about its bar [rad] and its (nv,) Jacobian row, at the
    robot's current kinematics."""
    frame = robot.frame_id(target.contact.frame)
    rotation = robot.data.oMf[frame].rotation
    row = target.placement.rotation[:, 0] @ _frame_jacobian_world(robot, frame)[3:]
    return turn_about_bar(target, rotation), row


def normal_to_bar_in_frame(target: ContactTarget) -> np.ndarray:
    """The frame's first unit axis (x, else z) normal to ``bar_axis_in_frame``."""
    for axis in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])):
        normal = axis - (axis @ target.bar_axis_in_frame) * target.bar_axis_in_frame
        if np.linalg.norm(normal) > 0.5:
            return normal / np.linalg.norm(normal)
    raise ControllerError(f"contact {target.contact.name}: no frame axis normal to the bar")


def turn_about_bar(target: ContactTarget, rotation: np.ndarray) -> float:
    """The frame's turn [rad] about the bar's axis T from ``target.turn_reference``, in
    (-pi, pi], positive about T."""
    axis_t = target.placement.rotation[:, 0]
    direction = rotation @ normal_to_bar_in_frame(target)
    reference = target.turn_reference
    return float(np.arctan2(np.cross(reference, direction) @ axis_t, reference @ direction))


# -- equilibrium ---------------------------------------------------------------------------------

def _external_forces(robot: RobotModel, targets: list[ContactTarget],
                     lambdas: list[np.ndarray]) -> list[pin.Force]:
    """Per joint, the contacts' wrenches W lambda expressed in the joint's LOCAL frame."""
    model = robot.model
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    for target, lam in zip(targets, lambdas):
        frame = model.frames[robot.frame_id(target.contact.frame)]
        wrench_frame = pin.Force(target.contact.wrench_basis @ lam)
        fext[frame.parentJoint] += frame.placement.act(wrench_frame)
    return fext


def check_joint_torque_fractions(robot: RobotModel, fractions: dict[str, float],
                                 error: type[Exception]) -> None:
    """Raises ``error`` naming a joint of ``fractions`` that is not an actuated joint of
    ``robot``, or a fraction outside (0, 1]."""
    model = robot.model
    actuated = [model.names[j] for j in range(2, model.njoints)]  # after universe and base
    for name, fraction in fractions.items():
        if name not in actuated:
            raise error(f"joint_torque_fractions: unknown joint {name!r}; the actuated joints "
                        f"are {actuated}")
        if not 0.0 < fraction <= 1.0:
            raise error(f"joint_torque_fractions[{name!r}] = {fraction} must be in (0, 1]")


def static_torque(robot: RobotModel, q: np.ndarray, targets: list[ContactTarget],
                  lambdas: list[np.ndarray]) -> np.ndarray:
    """(nv,) g(q) - sum J_c^T W_c lambda_c [N, N m]: zero free-flyer rows mean equilibrium."""
    fext = _external_forces(robot, targets, lambdas)
    return pin.computeStaticTorque(robot.model, robot.data, q, fext).copy()


def _contact_force_maps(robot: RobotModel, targets: list[ContactTarget]) -> np.ndarray:
    """(nv, n_lambda) generalized force of lambda: [J_c,local^T W_c ...] (kinematics current)."""
    blocks = []
    for target in targets:
        frame = robot.frame_id(target.contact.frame)
        local = pin.getFrameJacobian(robot.model, robot.data, frame, pin.LOCAL)
        blocks.append(local.T @ target.contact.wrench_basis)
    return np.hstack(blocks) if blocks else np.zeros((robot.nv, 0))


# -- clamp motor torque --------------------------------------------------------------------------

def posture_cost(problem: PostureProblem, q: np.ndarray, lambdas: dict[str, np.ndarray]) -> float:
    """The generator's cost at (q, lambda): w_q ||q - q_ref||^2 (the free flyer's translation
    at w_base, its rotation at w_base_orientation) + w_f ||lambda||^2 + w_t sum over the
    clamps' jaw points of (M . (r_p x F_p))^2 + each contact's turn_weight times its turn
    about its bar squared (+ the CoM centering); the same terms the SQP's Hessian holds
    (without the Levenberg damping), so costs of one problem compare across solutions."""
    w = problem.weights
    error = pin.difference(problem.robot.model, q, problem.q_ref)
    cost = (w.base * float(error[:3] @ error[:3])
            + float(np.asarray(w.base_orientation) @ error[3:6] ** 2)
            + w.posture * float(error[6:] @ error[6:]))
    for target in problem.contacts:
        lam = lambdas[target.contact.name]
        cost += w.contact_force_weight(target.contact.kind) * float(lam @ lam)
        if target.contact.kind == "clamp_on_bar" and w.clamp_torque > 0:
            torques = jaw_torque_rows(target.contact) @ lam
            cost += w.clamp_torque * float(torques @ torques)
    robot = problem.robot
    turning = [target for target in problem.contacts if target.turn_weight > 0]
    if turning or (problem.com_over_frames and w.com_centering > 0):
        _update_kinematics(robot, q)
    for target in turning:
        turn, _ = _turn_terms(robot, target)
        cost += target.turn_weight * turn ** 2
    if problem.com_over_frames and w.com_centering > 0:
        offset, _ = _com_offset_terms(problem)
        cost += w.com_centering * float(offset @ offset)
    return cost


def _com_offset_terms(problem: PostureProblem) -> tuple[np.ndarray, np.ndarray]:
    """(2,) the CoM's horizontal offset from the mean of ``com_over_frames`` [m] and its
    (2, nv) Jacobian, at the model's last kinematics update."""
    robot = problem.robot
    model, data = robot.model, robot.data
    jacobian = pin.jacobianCenterOfMass(model, data, False)[:2].copy()  # also sets data.com[0]
    offset = data.com[0][:2].copy()
    frames = problem.com_over_frames
    for frame in frames:
        frame_id = robot.frame_id(frame)
        offset -= data.oMf[frame_id].translation[:2] / len(frames)
        jacobian -= pin.getFrameJacobian(model, data, frame_id,
                                         pin.LOCAL_WORLD_ALIGNED)[:2] / len(frames)
    return offset, jacobian


# -- clearances ----------------------------------------------------------------------------------

def clearance_pairs_for(collision: CollisionGeometry, targets: list[ContactTarget],
                        margin_m: float = 0.01) -> list[ClearancePair]:
    """Every robot geom against every ladder geom, except each contact's own pairs: a sole's
    geom (``r_sole``/``l_sole``) with the bar it stands on, and a clamp's palm, walls and jaw
    with the bar it holds (the cylindrical contact already puts that bar inside the cavity; a
    shut clamp could only reach it through its walls). The bar a contact holds is the ladder
    geom nearest to its target's origin."""
    own: dict[str, set[str]] = {}
    for target in targets:
        if not collision.ladder_names:
            break
        surface = min(collision.ladder_names, key=lambda name: collision.point_distance(
            target.placement.translation, name, None).distance)
        side = target.contact.frame[0]
        if target.contact.kind == "clamp_on_bar":
            geoms = {f"{side}_palm", f"{side}_clamp_wall_front", f"{side}_clamp_wall_back",
                     f"{side}_clamp_jaw"}
        else:
            geoms = {f"{side}_sole"}
        own.setdefault(surface, set()).update(geoms)
    return [ClearancePair(robot_geom, ladder_geom, margin_m)
            for robot_geom in collision.robot_names for ladder_geom in collision.ladder_names
            if robot_geom not in own.get(ladder_geom, ())]


def _point_jacobian(robot: RobotModel, collision: CollisionGeometry, robot_geom: str,
                    point: np.ndarray) -> np.ndarray:
    """(3, nv) the world Jacobian of ``point`` [m, world] fixed to ``robot_geom``'s joint."""
    joint = collision.parent_joint(robot_geom)
    jacobian = pin.getJointJacobian(robot.model, robot.data, joint, pin.LOCAL_WORLD_ALIGNED)
    lever = point - robot.data.oMi[joint].translation
    return jacobian[:3] - pin.skew(lever) @ jacobian[3:]


def _clearance_rows(problem: PostureProblem, activation_m: float) -> tuple[_Rows, list[float]]:
    """Rows d + n^T J_p dq >= margin for the pairs within margin + activation; and every
    listed pair's deficit max(margin - d, 0)."""
    robot, collision = problem.robot, problem.collision
    rows, values, lower, deficits = [], [], [], []
    bounds = collision.distance_lower_bounds(robot.data)
    for pair in problem.clearance_pairs:
        j = collision.ladder_index.get(pair.other_geom)
        i = collision.robot_geometry_index[pair.robot_geom]
        if j is not None and bounds[i, j] > pair.margin_m + activation_m:
            deficits.append(0.0)  # farther than the bound: no row, no deficit
            continue
        if pair.other_geom == FLOOR:  # a row per lowest point (floor_points)
            points = collision.floor_points(robot.data, pair.robot_geom)
            deficits.append(max(pair.margin_m - float(points[:, 2].min()), 0.0))
            for point in points[points[:, 2] <= pair.margin_m + activation_m]:
                rows.append(_point_jacobian(robot, collision, pair.robot_geom, point)[2])
                values.append(float(point[2]))
                lower.append(pair.margin_m)
            continue
        result = collision.distance(robot.data, pair.robot_geom, pair.other_geom)
        deficits.append(max(pair.margin_m - result.distance, 0.0))
        if result.distance > pair.margin_m + activation_m:
            continue
        rows.append(result.normal @ _point_jacobian(robot, collision, pair.robot_geom,
                                                    result.point))
        values.append(result.distance)
        lower.append(pair.margin_m)
    nv = robot.nv
    return (_Rows(np.array(rows).reshape(-1, nv), np.array(values), np.array(lower),
                  np.full(len(rows), np.inf)), deficits)


# -- the SQP -------------------------------------------------------------------------------------

def _check_problem(problem: PostureProblem, q_init: np.ndarray) -> None:
    robot = problem.robot
    for name, vector in (("q_init", q_init), ("q_ref", problem.q_ref)):
        vector = np.asarray(vector, dtype=float)
        if vector.shape != (robot.nq,) or not np.all(np.isfinite(vector)):
            raise ControllerError(f"{name} must be {robot.nq} finite values, got shape "
                                  f"{vector.shape}")
    if not problem.contacts:
        raise ControllerError("a posture problem needs at least one contact")
    if not 0.0 < problem.torque_fraction <= 1.0:
        raise ControllerError(f"torque_fraction {problem.torque_fraction} must be in (0, 1]")
    check_joint_torque_fractions(robot, problem.joint_torque_fractions, ControllerError)
    if not (problem.joint_limit_margin_rad >= 0 and problem.weights.joint_limit_margin >= 0):
        raise ControllerError(
            f"joint_limit_margin_rad {problem.joint_limit_margin_rad!r} and weights."
            f"joint_limit_margin {problem.weights.joint_limit_margin!r} must be >= 0")
    names = [t.contact.name for t in problem.contacts]
    if len(set(names)) != len(names):
        raise ControllerError(f"contact names must be unique, got {names}")
    for target in problem.contacts:
        robot.frame_id(target.contact.frame)  # raises on an unknown frame
    if problem.clearance_pairs and problem.collision is None:
        raise ControllerError("clearance pairs need a CollisionGeometry")
    for pair in problem.clearance_pairs:
        problem.collision.check_name(pair.robot_geom, robot_only=True)
        problem.collision.check_name(pair.other_geom)
    w = problem.weights
    if len(w.base_orientation) != 3:
        raise ControllerError(f"base_orientation must hold 3 weights (roll, pitch, yaw), got "
                              f"{w.base_orientation!r}")
    if min(w.posture, w.base, *w.base_orientation, w.force, w.clamp_torque, w.damping,
           w.contact_penalty, w.held_turn) < 0:
        raise ControllerError(f"weights must be >= 0, got {w}")
    if w.clamp_force is not None and not w.clamp_force >= 0:
        raise ControllerError(f"weights.clamp_force {w.clamp_force!r} must be >= 0 (or None: "
                              f"the force weight)")
    if not (problem.max_step > 0 and problem.max_iterations >= 1 and problem.tolerance > 0):
        raise ControllerError("max_step and tolerance must be > 0, max_iterations >= 1")


def _update_kinematics(robot: RobotModel, q: np.ndarray) -> None:
    pin.computeJointJacobians(robot.model, robot.data, q)  # also the joint placements
    pin.updateFramePlacements(robot.model, robot.data)


def _loaded_mask(targets: list[ContactTarget]) -> np.ndarray:
    """(n_lambda,) bool: the cone weights of the contacts that carry force."""
    return np.concatenate([np.full(t.contact.n_lambda, t.carries_force) for t in targets]
                          ) if targets else np.zeros(0, dtype=bool)


def _split(lam: np.ndarray, targets: list[ContactTarget]) -> list[np.ndarray]:
    sizes = np.cumsum([t.contact.n_lambda for t in targets])[:-1]
    return np.split(lam, sizes)


def _residuals(problem: PostureProblem, q: np.ndarray, lam: np.ndarray,
               step: float) -> tuple[dict[str, float], np.ndarray]:
    """The residuals at (q, lambda) [m, rad, N, N m] and the static torque."""
    robot, targets = problem.robot, problem.contacts
    _update_kinematics(robot, q)
    residuals = {}
    for target in targets:
        residuals[f"contact:{target.contact.name}"] = float(
            np.max(_contact_rows(robot, target).violation()))
    tau = static_torque(robot, q, targets, _split(lam, targets))
    residuals["equilibrium"] = float(np.max(np.abs(tau[:6])))
    effort = problem.effort_limit()
    residuals["torque_limit"] = float(max(np.max(np.abs(tau[6:]) - effort), 0.0))
    if problem.clearance_pairs:
        _update_kinematics(robot, q)
        _, deficits = _clearance_rows(problem, 0.0)
        residuals["clearance"] = float(max(deficits))
    model = robot.model
    residuals["joint_limit"] = float(max(np.max(model.lowerPositionLimit[7:] - q[7:]),
                                         np.max(q[7:] - model.upperPositionLimit[7:]), 0.0))
    residuals["step"] = step
    return residuals, tau


@dataclass
class _Block:
    """One stance's QP in its own x_i = (dq_i, lambda_i)."""

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    c_lower: np.ndarray
    c_upper: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def _stance_block(problem: PostureProblem, q: np.ndarray, lam: np.ndarray,
                  penalty_only: bool, step_limit: float | None = None,
                  soft_clearances: bool = False) -> _Block:
    """One stance's linearized QP at (q, lambda): cost, contact rows (hard when the step
    limit can reach them, else penalties; all penalties with ``penalty_only``), static
    equilibrium with torque bounds, clearances and bounds (step, joint limits, lambda >= 0).
    :func:`_qp_step` solves it alone; the global mode stacks several. ``step_limit`` is the
    trust region's radius (default ``problem.max_step``); ``soft_clearances`` puts the rows of
    the clearances already inside their margins in the cost (the rows of several such pairs,
    a shin straddling a rung, can conflict)."""
    robot, targets, w = problem.robot, problem.contacts, problem.weights
    step_limit = problem.max_step if step_limit is None else step_limit
    model, nv = robot.model, robot.nv
    n_lambda = lam.size
    n = nv + n_lambda
    _update_kinematics(robot, q)

    H = np.zeros((n, n))
    g = np.zeros(n)
    posture_weight = np.concatenate([np.full(3, w.base), w.base_orientation,
                                     np.full(nv - 6, w.posture)])
    posture_error = pin.difference(model, q, problem.q_ref)
    H[:nv, :nv] += np.diag(posture_weight + w.damping)
    g[:nv] -= posture_weight * posture_error
    if problem.com_over_frames and w.com_centering > 0:
        offset, jacobian = _com_offset_terms(problem)
        H[:nv, :nv] += w.com_centering * jacobian.T @ jacobian
        g[:nv] += w.com_centering * jacobian.T @ offset
    if w.joint_limit_margin > 0:
        depth = problem.joint_limit_band_depths(q)
        banded = np.flatnonzero(depth)
        H[6 + banded, 6 + banded] += w.joint_limit_margin
        g[6 + banded] -= w.joint_limit_margin * depth[banded]
    for target in targets:
        if target.turn_weight > 0:
            turn, row = _turn_terms(robot, target)
            H[:nv, :nv] += target.turn_weight * np.outer(row, row)
            g[:nv] += target.turn_weight * turn * row
    start = nv
    for target in targets:
        size = target.contact.n_lambda
        block = H[start:start + size, start:start + size]
        block += w.contact_force_weight(target.contact.kind) * np.eye(size)
        if target.contact.kind == "clamp_on_bar" and w.clamp_torque > 0:
            rows = jaw_torque_rows(target.contact)
            block += w.clamp_torque * rows.T @ rows
        start += size

    eq_rows, eq_rhs, in_rows, in_lower, in_upper = [], [], [], [], []
    reach = 0.5 * step_limit
    for target in targets:
        rows = _contact_rows(robot, target)
        lower, upper = rows.lower - rows.value, rows.upper - rows.value
        if penalty_only or np.max(rows.violation()) > reach:
            wanted = np.clip(rows.value, rows.lower, rows.upper) - rows.value
            active = rows.violation() > 0
            A = rows.jacobian[active]
            H[:nv, :nv] += w.contact_penalty * A.T @ A
            g[:nv] -= w.contact_penalty * A.T @ wanted[active]
            continue
        for row, lo, hi in zip(rows.jacobian, lower, upper):
            full = np.concatenate([row, np.zeros(n_lambda)])
            if lo == hi:
                eq_rows.append(full)
                eq_rhs.append(lo)
            else:
                in_rows.append(full)
                in_lower.append(lo)
                in_upper.append(hi)

    fext = _external_forces(robot, targets, _split(lam, targets))
    gravity = pin.computeGeneralizedGravity(model, robot.data, q).copy()
    derivative = pin.computeStaticTorqueDerivatives(model, robot.data, q, fext).copy()
    _update_kinematics(robot, q)
    force_map = _contact_force_maps(robot, targets)
    equilibrium = np.hstack([derivative, -force_map])
    eq_rows += list(equilibrium[:6])
    eq_rhs += list(-gravity[:6])
    effort = problem.effort_limit()
    in_rows += list(equilibrium[6:])
    in_lower += list(-effort - gravity[6:])
    in_upper += list(effort - gravity[6:])

    if problem.clearance_pairs:
        rows, _ = _clearance_rows(problem, problem.clearance_activation_m)
        for row, value, margin in zip(rows.jacobian, rows.value, rows.lower):
            wanted = min(margin - value, reach)
            if soft_clearances and value < margin:
                H[:nv, :nv] += w.contact_penalty * np.outer(row, row)
                g[:nv] -= w.contact_penalty * wanted * row
                continue
            in_rows.append(np.concatenate([row, np.zeros(n_lambda)]))
            in_lower.append(wanted)
            in_upper.append(INFINITY)

    lower = np.concatenate([np.full(nv, -step_limit), np.zeros(n_lambda)])
    upper = np.concatenate([np.full(nv, step_limit),
                            np.where(_loaded_mask(targets), INFINITY, 0.0)])
    lower[6:nv] = np.maximum(lower[6:nv], model.lowerPositionLimit[7:] - q[7:])
    upper[6:nv] = np.minimum(upper[6:nv], model.upperPositionLimit[7:] - q[7:])
    lower[6:nv] = np.minimum(lower[6:nv], 0.0)
    upper[6:nv] = np.maximum(upper[6:nv], 0.0)
    return _Block(H, g, np.array(eq_rows).reshape(-1, n), np.array(eq_rhs),
                  np.array(in_rows).reshape(-1, n), np.array(in_lower), np.array(in_upper),
                  lower, upper)


def _qp_step(problem: PostureProblem, q: np.ndarray, lam: np.ndarray, penalty_only: bool = False,
             step_limit: float | None = None, soft_clearances: bool = False
             ) -> tuple[np.ndarray, np.ndarray] | None:
    """One linearized QP at (q, lambda): returns (dq, new lambda), or None if it failed.
    ``penalty_only`` puts every contact's rows in the cost; ``soft_clearances`` also the rows
    of the clearances inside their margins (a QP then feasible but for the equilibrium)."""
    block = _stance_block(problem, q, lam, penalty_only, step_limit, soft_clearances)
    n = block.H.shape[0]
    qp = proxsuite.proxqp.dense.QP(n, block.A.shape[0], block.C.shape[0], True)
    qp.settings.eps_abs = QP_EPS_ABS
    qp.settings.max_iter = QP_MAX_ITER
    qp.settings.max_iter_in = QP_MAX_ITER_IN
    qp.settings.verbose = False
    qp.init(block.H, block.g, block.A, block.b, block.C, block.c_lower, block.c_upper,
            block.lower, block.upper)
    qp.solve()
    if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        return None
    x = qp.results.x
    nv = problem.robot.nv
    return x[:nv].copy(), np.maximum(x[nv:], 0.0)


def _posture_result(problem: PostureProblem, q: np.ndarray, lam: np.ndarray, step: float,
                    iterations: int, elapsed_ms: float, failure: str | None = None
                    ) -> PostureResult:
    """The result at (q, lambda): residuals, status (the worst residual first), point forces."""
    robot, targets = problem.robot, problem.contacts
    residuals, tau = _residuals(problem, q, lam, step)
    worst = max(residuals, key=residuals.get)
    if failure:
        status = f"not_converged: {failure} at iteration {iterations}; worst residual " \
                 f"{worst} = {residuals[worst]:.3g}"
    elif residuals[worst] < problem.tolerance:
        status = "converged"
    else:  # every residual above tolerance, the worst first
        failing = sorted((k for k, v in residuals.items() if v >= problem.tolerance),
                         key=residuals.get, reverse=True)
        status = "not_converged: " + ", ".join(f"{k} = {residuals[k]:.3g}" for k in failing)
    _update_kinematics(robot, q)
    forces, lambdas = {}, {}
    for target, part in zip(targets, _split(lam, targets)):
        rotation = robot.data.oMf[robot.frame_id(target.contact.frame)].rotation
        forces[target.contact.name] = target.contact.point_forces(part, rotation)
        lambdas[target.contact.name] = part
    return PostureResult(q=q, forces=forces, lambdas=lambdas, status=status,
                         residuals=residuals, tau=tau, iterations=iterations,
                         solve_time_ms=elapsed_ms)


class TrustRegion:
    """The SQP's step limit: halved when a step turns back on the previous one (the
    linearization flips between two active sets: an oscillation about a weakly determined
    direction, such as a sole's yaw on the floor), grown back while steps agree. It collapses
    below ``smallest`` (half the tolerance, so that an oscillation ends as a converged step)."""

    SHRINK, GROW = 0.5, 1.5

    def __init__(self, largest: float, smallest: float) -> None:
        self.largest, self.smallest = largest, smallest
        self.radius = largest
        self._previous: np.ndarray | None = None

    def update(self, dq: np.ndarray) -> None:
        previous, self._previous = self._previous, dq
        if previous is None:
            return
        norm = np.linalg.norm(dq) * np.linalg.norm(previous)
        if norm <= 0.0:
            return
        cosine = float(dq @ previous) / norm
        if cosine < 0.0:
            self.radius = max(self.SHRINK * self.radius, self.smallest)
        elif cosine > 0.5:
            self.radius = min(self.GROW * self.radius, self.largest)


def generate_posture(problem: PostureProblem, q_init: np.ndarray,
                     lambda_init: np.ndarray | None = None) -> PostureResult:
    """Solves ``problem`` from ``q_init`` (nq,) by SQP; see the module's docstring.
    ``lambda_init`` (the contacts' cone weights, in contact order) warm-starts the forces;
    zero by default.

    Never raises on non-convergence (the status says so and names the worst residual).

    Raises:
        ControllerError: on bad input (shapes, unknown frames or geoms, negative weights).
    """
    q_init = np.asarray(q_init, dtype=float)
    _check_problem(problem, q_init)
    started = time.perf_counter()
    robot, targets = problem.robot, problem.contacts
    q = pin.normalize(robot.model, q_init.copy())
    n_lambda = sum(t.contact.n_lambda for t in targets)
    lam = np.zeros(n_lambda)
    if lambda_init is not None:
        lambda_init = np.asarray(lambda_init, dtype=float)
        if lambda_init.shape != (n_lambda,) or not np.all(np.isfinite(lambda_init)):
            raise ControllerError(f"lambda_init must be {n_lambda} finite values, got shape "
                                  f"{lambda_init.shape}")
        lam = np.maximum(lambda_init, 0.0)
    lam[~_loaded_mask(targets)] = 0.0
    step = np.inf
    failure = ""
    iterations = 0
    trust = TrustRegion(problem.max_step, 0.5 * problem.tolerance)
    for iterations in range(1, problem.max_iterations + 1):
        solution = _qp_step(problem, q, lam, step_limit=trust.radius)
        if solution is None:  # the linearized contacts conflict with the bounds: relax them
            solution = _qp_step(problem, q, lam, penalty_only=True, step_limit=trust.radius)
        if solution is None:  # and the clearances, between themselves
            solution = _qp_step(problem, q, lam, penalty_only=True, step_limit=trust.radius,
                                soft_clearances=True)
        if solution is None:
            failure = "qp_failed"
            break
        dq, lam = solution
        trust.update(dq)
        q = pin.integrate(robot.model, q, dq)
        step = float(np.max(np.abs(dq)))
        residuals, _ = _residuals(problem, q, lam, step)
        if max(residuals.values()) < problem.tolerance:
            break
    return _posture_result(problem, q, lam, step, iterations,
                           1e3 * (time.perf_counter() - started), failure)
