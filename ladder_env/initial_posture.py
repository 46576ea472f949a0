"""Initial postures: half-sitting on the floor, and standing on the ladder with both hands grasping.

The on-ladder posture is found by inverse kinematics on the pinocchio model (the same MJCF the
simulator loads): the soles flat on their rungs, each clamp's frame on a rung's axis with the
fingers pointing at the ladder, the rest as close as possible to a reference climbing posture.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
from models.deterministic_proxsuite import proxsuite

from models.errors import LadderClimbError
from models.hrp2 import GRIPPER_JOINTS, pinocchio_model
from models.ladder import LadderSpec
from models.stance_geometry import (
    CLIMBING_REFERENCE,
    HAND_ON_RUNG_ROTATION,
    LadderStance,
    clamp_on_rung_position,
    descend_start_foot_rung,
    foot_half_spacing,
    sole_on_rung_position,
)

HAND_REACH_ABOVE_FOOT_M = 1.35  # hands on the highest rung at most this high above the lower foot
MAX_STEP = 0.2  # [rad] or [m] per IK iteration
MAX_ITERATIONS = 600
POLISH_AFTER_ITERATIONS = 250
CONTACT_TOLERANCE = 2e-3  # [m] and [rad], all contact errors together
CONTACT_WEIGHT = 30.0  # of the contact objectives, against 1 for balance
BALANCE_WEIGHT = 0.3  # of the CoM and waist-attitude objectives
COM_BEHIND_FEET_M = 0.05
HAND_INSET_FROM_STRINGER_M = 0.08  # preferred
CLAMP_CLEARANCE_TO_STRINGER_M = 0.06  # least: the clamp is 0.06 m long along the bar


class PostureNotFoundError(LadderClimbError):
    """Inverse kinematics found no posture reaching the requested contacts."""


def descend_stance_candidates(ladder: LadderSpec) -> list[LadderStance]:
    """Stances to start a descent from, best first: feet staggered on two rungs from
    :func:`models.stance_geometry.descend_start_foot_rung` (the task's known start, which a
    controller needs: from its contacts alone a robot on a ladder of even rungs cannot tell
    one rung from the next), hands on the highest rung at most HAND_REACH_ABOVE_FOOT_M above
    the lower foot (or one rung lower or higher), then both feet on one rung."""
    lowest = descend_start_foot_rung(ladder)
    if lowest < 1:
        raise PostureNotFoundError(f"a ladder of {ladder.n_rungs} rungs is too short to start on")
    heights = ladder.rung_heights
    hand = int(np.searchsorted(heights, heights[lowest - 1] + HAND_REACH_ABOVE_FOOT_M, side="right"))
    hands = [h for h in (hand, hand - 1, hand + 1) if lowest + 2 <= h <= ladder.n_rungs]
    candidates = [LadderStance(lowest, lowest + 1, h, h) for h in hands]
    candidates += [LadderStance(lowest + 1, lowest, h, h) for h in hands]
    candidates += [LadderStance(lowest, lowest, h, h) for h in hands]
    return candidates


def descend_start_qpos(model: mujoco.MjModel, ladder: LadderSpec, *, wrist_compliance: bool,
                       jaw_stop_rad: float) -> tuple[np.ndarray, LadderStance]:
    """The first candidate stance that inverse kinematics reaches, and its qpos."""
    failures = []
    for stance in descend_stance_candidates(ladder):
        try:
            qpos = on_ladder_qpos(model, ladder, stance, wrist_compliance=wrist_compliance,
                                  jaw_stop_rad=jaw_stop_rad)
            return qpos, stance
        except PostureNotFoundError as error:
            failures.append(str(error))
    raise PostureNotFoundError("no starting posture on this ladder:\n" + "\n".join(failures))


def mujoco_qpos_from_names(model: mujoco.MjModel, joint_values: dict[str, float],
                           base_position, base_quat_wxyz) -> np.ndarray:
    """A qpos with the free joint at the given pose and the named hinges set (others 0)."""
    qpos = np.zeros(model.nq)
    qpos[0:3] = base_position
    qpos[3:7] = base_quat_wxyz
    for name, value in joint_values.items():
        qpos[model.jnt_qposadr[model.joint(name).id]] = value
    return qpos


def half_sitting_qpos(model: mujoco.MjModel) -> np.ndarray:
    """The half-sitting keyframe's qpos (waist at 0.6487 m above the origin)."""
    return model.key("half_sitting").qpos.copy()


# Robot segments kept clear of the rungs and stringers: (start frame, end frame, end offset in
# the end frame [m], radius [m]); a segment starts at its start frame's origin.
LIMB_SEGMENTS = tuple(
    seg
    for leg, arm in (("RLEG", "RARM"), ("LLEG", "LARM"))
    for seg in (
        (f"{leg}_LINK2", f"{leg}_LINK3", (0.0, 0.0, 0.0), 0.055),  # thigh
        (f"{leg}_LINK3", f"{leg}_LINK4", (0.0, 0.0, 0.0), 0.05),  # shin
        (f"{leg}_LINK3", f"{leg}_LINK3", (0.08, 0.0, -0.02), 0.03),  # knee cover
        (f"{arm}_LINK0", f"{arm}_LINK3", (0.0, 0.0, 0.0), 0.045),  # upper arm
        (f"{arm}_LINK3", f"{arm}_LINK4", (0.0, 0.0, 0.0), 0.04),  # forearm
    )
) + (("HEAD_LINK1", "HEAD_LINK1", (0.02, 0.0, 0.12), 0.1),)  # head, from its joint up
# Torso points kept behind the ladder's climbing face: (frame, offset in frame [m]).
TORSO_POINTS = tuple(
    ("CHEST_LINK1", (0.10, y, z)) for y in (-0.17, 0.17) for z in (-0.03, 0.27)
) + tuple(("waist", (0.09, y, z)) for y in (-0.12, 0.12) for z in (0.03, 0.25)) + (
    ("HEAD_LINK1", (0.11, 0.0, 0.04)), ("HEAD_LINK1", (0.11, 0.0, 0.187)))
COLLISION_MARGIN_M = 0.015


def _point_jacobian(robot, data, frame: int, offset_world: np.ndarray) -> np.ndarray:
    """(3, nv) Jacobian of a point rigidly attached to ``frame``, world axes."""
    jacobian = pin.getFrameJacobian(robot, data, frame, pin.LOCAL_WORLD_ALIGNED)
    return jacobian[:3] - pin.skew(offset_world) @ jacobian[3:]


def _ladder_bars(ladder: LadderSpec) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """The rungs and stringers as capsule-like lines: (point, unit direction, radius [m])."""
    rung_radius = max(ladder.rung_vertical_size, ladder.rung_step_depth) / 2
    bars = [(ladder.rung_center(i), np.array([0.0, 1.0, 0.0]), rung_radius)
            for i in range(1, ladder.n_rungs + 1)]
    along = np.array([ladder.cot_angle, 0.0, 1.0]) / np.hypot(ladder.cot_angle, 1.0)
    stringer_radius = max(ladder.stringer_depth, ladder.stringer_thickness) / 2
    for side in (1.0, -1.0):
        point = np.array([ladder.base_distance, side * ladder.stringer_y, 0.0])
        bars.append((point, along, stringer_radius))
    return bars


def _segment_line_closest(a: np.ndarray, b: np.ndarray, point: np.ndarray,
                          direction: np.ndarray) -> tuple[float, np.ndarray]:
    """Parameter t in [0, 1] of the segment ab's point closest to a line, and the line's point."""
    ab = b - a
    # Remove the line's direction: the closest approach is in the plane normal to it.
    ab_normal = ab - (ab @ direction) * direction
    ap = a - point
    ap_normal = ap - (ap @ direction) * direction
    denominator = ab_normal @ ab_normal
    t = 0.0 if denominator < 1e-12 else float(np.clip(-(ap_normal @ ab_normal) / denominator, 0, 1))
    on_segment = a + t * ab
    on_line = point + ((on_segment - point) @ direction) * direction
    return t, on_line


def _collision_rows(robot, data, ladder: LadderSpec) -> tuple[np.ndarray, np.ndarray]:
    """Linearized clearance constraints ``rows @ dq >= bounds`` for the current posture."""
    rows, bounds = [], []
    bars = _ladder_bars(ladder)
    for start_name, end_name, end_offset, radius in LIMB_SEGMENTS:
        start_frame = robot.getFrameId(start_name, pin.BODY)
        end_frame = robot.getFrameId(end_name, pin.BODY)
        a = data.oMf[start_frame].translation
        end = data.oMf[end_frame]
        offset = end.rotation @ np.asarray(end_offset)
        b = end.translation + offset
        jac_a = _point_jacobian(robot, data, start_frame, np.zeros(3))
        jac_b = _point_jacobian(robot, data, end_frame, offset)
        for point, direction, bar_radius in bars:
            t, on_line = _segment_line_closest(a, b, point, direction)
            on_segment = a + t * (b - a)
            distance = np.linalg.norm(on_segment - on_line)
            clearance = radius + bar_radius + COLLISION_MARGIN_M
            if distance > clearance + 0.2:
                continue
            normal = (on_segment - on_line) / max(distance, 1e-9)
            rows.append(normal @ ((1 - t) * jac_a + t * jac_b))
            bounds.append(clearance - distance)
    # Torso behind the ladder's climbing face: x <= x_face(z), i.e. -x + z * cot >= ... .
    face_offset = max(ladder.stringer_depth, ladder.rung_step_depth) / 2 + COLLISION_MARGIN_M
    for frame_name, offset_local in TORSO_POINTS:
        frame = robot.getFrameId(frame_name, pin.BODY)
        placement = data.oMf[frame]
        offset = placement.rotation @ np.asarray(offset_local)
        point = placement.translation + offset
        jacobian = _point_jacobian(robot, data, frame, offset)
        direction = np.array([-1.0, 0.0, ladder.cot_angle])
        face = ladder.base_distance - face_offset
        rows.append(direction @ jacobian)
        bounds.append(-face - direction @ point)
    return np.array(rows), np.array(bounds)


def on_ladder_qpos(model: mujoco.MjModel, ladder: LadderSpec, stance: LadderStance,
                   *, wrist_compliance: bool, jaw_stop_rad: float) -> np.ndarray:
    """A MuJoCo qpos with the robot on ``stance``'s rungs, clamps shut at ``jaw_stop_rad``.

    Raises:
        PostureNotFoundError: when no posture meets the contacts and clearances.
    """
    robot = pinocchio_model(wrist_compliance=wrist_compliance)
    data = robot.createData()
    frames = {name: robot.getFrameId(name, pin.OP_FRAME)
              for name in ("r_sole", "l_sole", "r_gripper", "l_gripper")}
    half_width = ladder.clear_width / 2
    foot_y = foot_half_spacing(ladder)
    hand_y = half_width - HAND_INSET_FROM_STRINGER_M
    hand_y_range = {"r_gripper": (-half_width + CLAMP_CLEARANCE_TO_STRINGER_M, -0.05),
                    "l_gripper": (0.05, half_width - CLAMP_CLEARANCE_TO_STRINGER_M)}

    def sole_target(rung: int, y: float) -> pin.SE3:
        return pin.SE3(np.eye(3), sole_on_rung_position(ladder, rung, y))

    def hand_target(rung: int, y: float) -> pin.SE3:
        return pin.SE3(HAND_ON_RUNG_ROTATION,
                       clamp_on_rung_position(ladder, rung, y, jaw_stop_rad))

    targets = {
        "r_sole": sole_target(stance.right_foot, -foot_y),
        "l_sole": sole_target(stance.left_foot, foot_y),
        "r_gripper": hand_target(stance.right_hand, -hand_y),
        "l_gripper": hand_target(stance.left_hand, hand_y),
    }
    waist_frame = robot.getFrameId("waist", pin.BODY)
    feet_x = (targets["r_sole"].translation[0] + targets["l_sole"].translation[0]) / 2
    com_target = np.array([feet_x - COM_BEHIND_FEET_M, 0.0])
    q = pin.neutral(robot)
    lower_foot = ladder.rung_center(min(stance.right_foot, stance.left_foot))
    q[0:3] = [lower_foot[0] - 0.45, 0.0, lower_foot[2] + 0.65]
    reference = q.copy()
    for name, value in CLIMBING_REFERENCE.items():
        q[robot.idx_qs[robot.getJointId(name)]] = value
        reference[robot.idx_qs[robot.getJointId(name)]] = value
    # Only servo joints move: compliance hinges stay at rest, jaws are set afterwards.
    movable = np.zeros(robot.nv, dtype=bool)
    movable[:6] = True
    for joint_id in range(2, robot.njoints):
        name = robot.names[joint_id]
        if "COMPLIANCE" not in name and name not in GRIPPER_JOINTS:
            movable[robot.idx_vs[joint_id]] = True
    n_movable = int(movable.sum())
    hinge_q = np.flatnonzero(movable)[6:] + 1  # revolute joints: q index = v index + 1
    joint_lower = np.concatenate([np.full(6, -np.inf), robot.lowerPositionLimit[hinge_q]])
    joint_upper = np.concatenate([np.full(6, np.inf), robot.upperPositionLimit[hinge_q]])

    for iteration in range(MAX_ITERATIONS):
        regularization = 1e-3
        # Balance shapes the posture first; then a polish meets the contacts exactly.
        balance = BALANCE_WEIGHT if iteration < POLISH_AFTER_ITERATIONS else 0.03 * BALANCE_WEIGHT
        pin.computeJointJacobians(robot, data, q)
        pin.framesForwardKinematics(robot, data, q)
        errors, jacobians = [], []
        for name, frame in frames.items():
            current = data.oMf[frame]
            jacobian = pin.getFrameJacobian(robot, data, frame, pin.LOCAL_WORLD_ALIGNED)
            position_error = targets[name].translation - current.translation
            if name.endswith("sole"):  # planar contact, flat: the full pose
                rotation_error = pin.log3(targets[name].rotation @ current.rotation.T)
                errors += [position_error, rotation_error]
                jacobians += [jacobian[:3], jacobian[3:]]
            else:  # clamp on a bar: on its axis, anywhere along it, free to turn about it
                y = current.translation[1]
                position_error[1] = np.clip(y, *hand_y_range[name]) - y
                bar_axis = targets[name].rotation[:, 1]
                hand_axis = current.rotation[:, 1]
                errors += [position_error, -np.cross(hand_axis, bar_axis)]
                jacobians += [jacobian[:3],
                              pin.skew(bar_axis) @ pin.skew(hand_axis) @ jacobian[3:]]
        # Balance: the centre of mass above the feet's rungs, a little behind their axes, so the
        # clamps need not hold the robot up; the waist upright.
        com = pin.centerOfMass(robot, data, q)
        com_jacobian = pin.jacobianCenterOfMass(robot, data, q)
        errors.append(balance * (com_target - com[:2]))
        jacobians.append(balance * com_jacobian[:2])
        waist = data.oMf[waist_frame]
        waist_jacobian = pin.getFrameJacobian(robot, data, waist_frame, pin.LOCAL_WORLD_ALIGNED)
        errors.append(balance * pin.log3(waist.rotation.T)[:2])
        jacobians.append(balance * waist_jacobian[3:5])
        contact_error = np.concatenate(errors[:-2])
        error = np.concatenate(errors)
        collision_rows, collision_bounds = _collision_rows(robot, data, ladder)
        collisions_clear = bool(np.all(collision_bounds <= 1e-4))
        if np.linalg.norm(contact_error) < CONTACT_TOLERANCE and collisions_clear:
            break
        # One Gauss-Newton step as a QP: contacts (weighted far above balance and posture) in
        # the objective, joint limits and clearances as constraints.
        weights = np.concatenate([np.full(contact_error.size, CONTACT_WEIGHT),
                                  np.ones(error.size - contact_error.size)])
        jacobian = weights[:, None] * np.vstack(jacobians)[:, movable]
        weighted_error = weights * error
        posture_error = pin.difference(robot, q, reference)[movable]
        hessian = jacobian.T @ jacobian + regularization * np.eye(n_movable)
        gradient = -(jacobian.T @ weighted_error + regularization * posture_error)
        q_movable = np.concatenate([np.zeros(6), q[hinge_q]])
        lower = np.maximum(-MAX_STEP, joint_lower - q_movable)
        upper = np.minimum(MAX_STEP, joint_upper - q_movable)
        rows = collision_rows[:, movable]
        solver = proxsuite.proxqp.dense.QP(n_movable, 0, rows.shape[0], True)
        solver.init(hessian, gradient, None, None, rows, collision_bounds,
                    np.full(rows.shape[0], 1e20), lower, upper)
        solver.solve()
        dq = np.zeros(robot.nv)
        dq[movable] = solver.results.x
        q = pin.integrate(robot, q, dq)
    residual = np.linalg.norm(contact_error)
    if residual > CONTACT_TOLERANCE or not collisions_clear:
        raise PostureNotFoundError(
            f"no posture on rungs {stance} of ladder {ladder.name!r}: contact residual "
            f"{residual:.4f}, worst penetration {max(collision_bounds.max(), 0):.4f} m")
    qpos = np.empty(model.nq)
    qpos[0:3] = q[0:3]
    qpos[3:7] = q[[6, 3, 4, 5]]
    qpos[7:] = q[7:]
    for name in GRIPPER_JOINTS:
        qpos[model.jnt_qposadr[model.joint(name).id]] = jaw_stop_rad
    return qpos


def planned_qpos(model: mujoco.MjModel, joint_names: list[str], q: np.ndarray,
                 jaw_stop_rad: float) -> np.ndarray:
    """The MuJoCo qpos of a planned posture (``expert.plan.PlannedStance.q``: pinocchio's
    rigid model, free flyer [x, y, z, qx, qy, qz, qw], then ``joint_names``): the compliance
    hinges at rest, the jaws shut at ``jaw_stop_rad``."""
    q = np.asarray(q, dtype=float)
    values = dict(zip(joint_names, q[7:]))
    values.update({name: jaw_stop_rad for name in GRIPPER_JOINTS})
    return mujoco_qpos_from_names(model, values, q[0:3], q[[6, 3, 4, 5]])
