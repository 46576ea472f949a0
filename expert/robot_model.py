"""The controller's model of HRP-2: the pinocchio model of the shared MJCF, made rigid.

The QP controls the 28 body servos and the free flyer. The passive compliance hinges (ankles,
wrists) are locked at rest, as the servos cannot move them (their deflection is estimated
separately, see compliance.py), and the two clamp jaws are locked too: they are driven apart
from the QP, as open/shut commands.

Configuration q: pinocchio's free flyer (position [m], quaternion x, y, z, w) then the 28 joints
in SERVO_JOINTS order; velocity v (nv = 34): the waist's linear and angular velocity in the
waist frame, then the joint rates [rad/s].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from models.errors import ControllerError
from models.hrp2 import (
    ANKLE_COMPLIANCE_JOINTS,
    GRIPPER_JOINTS,
    SERVO_JOINTS,
    WRIST_COMPLIANCE_JOINTS,
    pinocchio_model,
)

BODY_JOINTS = tuple(name for name in SERVO_JOINTS if name not in GRIPPER_JOINTS)
FORCE_SENSOR_SUFFIX = "_ft"  # the MJCF sites of the ankle and wrist force sensors


def masses_beyond_sensors(full: pin.Model) -> dict[str, float]:
    """The mass [kg] beyond each force sensor site of ``full``, the model with its compliance
    hinges: the subtree of the site's joint (a sensor sits on its bush, just past the
    compliance hinge). The rigid model merges the bush into the link before it, whose mass
    the sensor does not carry (0.46 kg of a wrist's 1.48 kg, 1.64 kg of an ankle's 2.17 kg)."""
    data = full.createData()
    pin.computeSubtreeMasses(full, data)
    return {frame.name: float(data.mass[frame.parentJoint]) for frame in full.frames
            if frame.type == pin.OP_FRAME and frame.name.endswith(FORCE_SENSOR_SUFFIX)}


@dataclass
class RobotModel:
    """The rigid model and the index maps between it, the servos and the observation.

    Attributes:
        model / data: pinocchio's.
        body_joint_q: (28,) q index of each body joint, BODY_JOINTS order.
        body_joint_v: (28,) v index of each body joint.
        servo_of_body_joint: (28,) index in SERVO_JOINTS of each body joint.
        gripper_servos: (2,) index in SERVO_JOINTS of the right and left jaws.
        actuated_v: (28,) the v indices the servos drive (all but the free flyer's 6).
        sensor_masses_kg: per force-sensor site (r_wrist_ft, l_ankle_ft, ...), the mass [kg]
            of the part of the robot beyond it, whose weight the sensor reads when its limb
            touches nothing.
    """

    model: pin.Model
    data: pin.Data
    body_joint_q: np.ndarray
    body_joint_v: np.ndarray
    servo_of_body_joint: np.ndarray
    gripper_servos: np.ndarray
    actuated_v: np.ndarray
    sensor_masses_kg: dict[str, float] = field(default_factory=dict)
    q: np.ndarray | None = None  # the configuration of the last update()
    v: np.ndarray | None = None
    # Per-tick look-ups made once: frame ids by name, and the mass matrix's strict lower
    # triangle (crba fills the upper one; np.tril_indices costs half of update() otherwise).
    _frame_ids: dict[str, int] = field(default_factory=dict, repr=False)
    _lower_triangle: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    @classmethod
    def load(cls) -> RobotModel:
        full = pinocchio_model(wrist_compliance=True)
        locked = [full.getJointId(name) for name in
                  ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS + GRIPPER_JOINTS]
        model = pin.buildReducedModel(full, locked, pin.neutral(full))
        limits = full.velocityLimit  # buildReducedModel does not keep pinocchio 4's signed pair
        for joint_id in range(2, model.njoints):
            v = model.idx_vs[joint_id]
            limit = limits[full.idx_vs[full.getJointId(model.names[joint_id])]]
            model.velocityLimit[v] = model.upperVelocityLimit[v] = limit
            model.lowerVelocityLimit[v] = -limit
        q_index = np.array([model.idx_qs[model.getJointId(n)] for n in BODY_JOINTS])
        v_index = np.array([model.idx_vs[model.getJointId(n)] for n in BODY_JOINTS])
        return cls(
            model=model,
            data=model.createData(),
            body_joint_q=q_index,
            body_joint_v=v_index,
            servo_of_body_joint=np.array([SERVO_JOINTS.index(n) for n in BODY_JOINTS]),
            gripper_servos=np.array([SERVO_JOINTS.index(n) for n in GRIPPER_JOINTS]),
            actuated_v=np.arange(6, model.nv),
            sensor_masses_kg=masses_beyond_sensors(full),
        )

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    def frame_id(self, name: str) -> int:
        """Id of an operational frame (an MJCF site: r_sole, l_gripper, ...) or a body."""
        frame = self._frame_ids.get(name)
        if frame is not None:
            return frame
        for frame_type in (pin.OP_FRAME, pin.BODY):
            if self.model.existFrame(name, frame_type):
                frame = self._frame_ids[name] = self.model.getFrameId(name, frame_type)
                return frame
        names = sorted({f.name for f in self.model.frames
                        if f.type in (pin.OP_FRAME, pin.BODY)})
        raise ControllerError(f"no frame named {name!r}; frames: {names}")

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Computes, for (q, v), all the quantities tasks and constraints read: placements,
        Jacobians, the mass matrix, the nonlinear effects, the CoM and its Jacobian, and the
        frames' classical accelerations at zero joint acceleration (the J̇ v terms)."""
        model, data = self.model, self.data
        self.q, self.v = q, v
        # One pass: kinematics at zero qdd (so data.a holds the drifts), joint Jacobians, the
        # mass matrix (upper triangle), nonlinear effects, CoM and its Jacobian; half the time
        # of the separate algorithms. The CoM's drift then reads the kinematics already there.
        pin.computeAllTerms(model, data, q, v)
        pin.updateFramePlacements(model, data)
        pin.centerOfMass(model, data, pin.KinematicLevel.ACCELERATION, False)
        if self._lower_triangle is None:
            self._lower_triangle = np.tril_indices(model.nv, -1)
        data.M[self._lower_triangle] = data.M.T[self._lower_triangle]

    def update_kinematics(self, q: np.ndarray) -> None:
        """Placements and the CoM only, for (q, 0): what task errors read."""
        self.q, self.v = q, np.zeros(self.model.nv)
        pin.framesForwardKinematics(self.model, self.data, q)
        pin.centerOfMass(self.model, self.data, q, False)

    def half_sitting(self) -> np.ndarray:
        """The half-sitting configuration, waist at 0.6487 m above the origin."""
        from models.hrp2 import spec as hrp2_spec

        q = pin.neutral(self.model)
        q[2] = hrp2_spec.HALF_SITTING_WAIST_HEIGHT_M
        values = {}
        for prefix in ("RLEG", "LLEG"):
            values.update({f"{prefix}_JOINT{i}": v
                           for i, v in enumerate(hrp2_spec.HALF_SITTING_LEG)})
        values.update({f"RARM_JOINT{i}": v
                       for i, v in enumerate(hrp2_spec.HALF_SITTING_RIGHT_ARM)})
        values.update({f"LARM_JOINT{i}": v
                       for i, v in enumerate(hrp2_spec.HALF_SITTING_LEFT_ARM)})
        for name, value in values.items():
            q[self.model.idx_qs[self.model.getJointId(name)]] = value
        return q
