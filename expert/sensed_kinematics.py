"""Where the real robot's frames are, from what it senses (the closed kinematic chain).

The controller's model is where the servos are told to be; the real robot is elsewhere, by the
servos' sag under load (position-controlled, stiff but not rigid: a holding arm sags several
mrad per joint), by the rubber bushes at its ankles and wrists, and by the bars moving in the
loose clamps. On the ladder, hanging from one clamp, the free clamp ends 5-8 cm from the
model's. What the robot senses closes the chain (seed paper, III-B: "the encoders, the IMU and
the closed kinematic chain between contacts"):

* every servo joint from its encoder;
* each bush hinge's deflection from its force sensor, which sits just past the hinge: the
  sensed moment about the hinge axis over the bush's stiffness (statics: the spring carries
  the moment; its damping and the hand's inertia are neglected). The stiffness is the nominal
  one until :meth:`SensedKinematics.set_bush_stiffness` gives an estimate (the ankles':
  :mod:`expert.ankle_stiffness_estimation`);
* the waist's attitude from the chest IMU, through the sensed chest joints;
* the waist's position such that the contacts' frames are, on average, where the controller's
  model holds them (the QP's no-motion constraints keep them where the contacts were made).

The estimate is the full pinocchio model of the shared MJCF (compliance hinges and jaws
included). Frames: world, as the controller's model. Never reads the simulator's state.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from models.errors import ControllerError
from models.hrp2 import (
    ANKLE_COMPLIANCE_JOINTS,
    SERVO_JOINTS,
    WRIST_COMPLIANCE_JOINTS,
    pinocchio_model,
)
from models.hrp2 import spec as hrp2_spec

# Each force sensor's observation field, site, and the bush hinges just before it (roll about
# the sensor's x, then pitch about its y), with their nominal stiffness [N m/rad].
BUSH_SENSORS = (
    ("wrench_right_ankle", "r_ankle_ft", ANKLE_COMPLIANCE_JOINTS[:2],
     hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD),
    ("wrench_left_ankle", "l_ankle_ft", ANKLE_COMPLIANCE_JOINTS[2:],
     hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD),
    ("wrench_right_wrist", "r_wrist_ft", WRIST_COMPLIANCE_JOINTS[:2],
     hrp2_spec.WRIST_STIFFNESS_NM_PER_RAD),
    ("wrench_left_wrist", "l_wrist_ft", WRIST_COMPLIANCE_JOINTS[2:],
     hrp2_spec.WRIST_STIFFNESS_NM_PER_RAD),
)
# Beyond this the "deflection" is a collision or a sensor fault, not the bush: the MJCF's
# hinge range.
MAX_BUSH_DEFLECTION_RAD = 0.2


def waist_rotation_from_imu(imu_orientation_wxyz: np.ndarray,
                            imu_rotation_waist: np.ndarray) -> np.ndarray:
    """(3, 3) the waist's world rotation from the chest IMU's sensed orientation (w, x, y, z;
    normalized here) and the IMU frame's rotation in the waist's axes (the sensed chest
    joints')."""
    w, x, y, z = imu_orientation_wxyz
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix() @ imu_rotation_waist.T


class SensedKinematics:
    """The sensed configuration of the full model, and its frames' placements.

    Args:
        yaw_from_anchors: the waist's yaw fitted to the anchors' spread rather than the IMU's.
    """

    def __init__(self, yaw_from_anchors: bool = False) -> None:
        self.yaw_from_anchors = yaw_from_anchors
        self.model = pinocchio_model(wrist_compliance=True)
        self.data = self.model.createData()
        model = self.model
        # The servo joints' entries of q, in the order of the sensed joint_position.
        self.servo_q = np.array([model.idx_qs[model.getJointId(n)] for n in SERVO_JOINTS])
        self._imu_frame = model.getFrameId("imu")
        self._bushes = []
        for field_name, site, hinges, stiffness in BUSH_SENSORS:
            frame = model.frames[model.getFrameId(site)]
            # The sensor's origin from the hinges' (both hinges sit at the roll hinge's
            # origin), in the sensor's axes.
            lever = frame.placement.rotation.T @ frame.placement.translation
            q_index = [model.idx_qs[model.getJointId(h)] for h in hinges]
            self._bushes.append((field_name, lever, q_index))
        self._bush_q = np.array([i for _, _, q_index in self._bushes for i in q_index])
        # Per bush hinge (roll, pitch of each sensor), its stiffness [N m/rad].
        self._bush_stiffness = np.repeat([float(k) for *_, k in BUSH_SENSORS], 2)
        self._hinge_moments = np.zeros(len(self._bush_q))
        self._bush_angles = np.zeros(len(self._bush_q))
        self.q = pin.neutral(model)
        self.base_world = pin.SE3.Identity()  # the waist's sensed placement, world
        self._frame_ids: dict[str, int] = {}

    def frame_id(self, name: str) -> int:
        frame = self._frame_ids.get(name)
        if frame is None:
            if not self.model.existFrame(name):
                raise ControllerError(f"no frame named {name!r} in the robot model")
            frame = self._frame_ids[name] = self.model.getFrameId(name)
        return frame

    def set_bush_stiffness(self, field_name: str, stiffness_nm_per_rad: float) -> None:
        """The stiffness [N m/rad] of both hinges of the bush before sensor ``field_name``
        (one of BUSH_SENSORS', "wrench_right_ankle" for instance)."""
        i = self.bush_index(field_name)
        if not (np.isfinite(stiffness_nm_per_rad) and stiffness_nm_per_rad > 0.0):
            raise ControllerError(f"bush stiffness {stiffness_nm_per_rad!r} N m/rad of "
                                  f"{field_name!r} must be finite and > 0")
        self._bush_stiffness[2 * i:2 * i + 2] = stiffness_nm_per_rad

    def bush_index(self, field_name: str) -> int:
        """The index in BUSH_SENSORS of the bush before sensor ``field_name``; its hinges are
        entries 2 i (roll) and 2 i + 1 (pitch) of hinge_moments_nm()."""
        names = [name for name, *_ in self._bushes]
        if field_name not in names:
            raise ControllerError(f"no bush before a sensor named {field_name!r}; the bushes' "
                                  f"sensors are {names}")
        return names.index(field_name)

    def bush_stiffness_nm_per_rad(self, field_name: str) -> float:
        """The stiffness [N m/rad] the bush before sensor ``field_name`` is read with."""
        return float(self._bush_stiffness[2 * self.bush_index(field_name)])

    def hinge_moments_nm(self, sensed: dict[str, np.ndarray]) -> np.ndarray:
        """(8,) [N m] the moment of each sensor's wrench about its bush's hinges (roll, pitch
        of each of BUSH_SENSORS in turn), sensor axes: torque + lever x force."""
        moments = self._hinge_moments
        for i, (field_name, lever, _) in enumerate(self._bushes):
            fx, fy, fz, tx, ty, _ = sensed[field_name]
            moments[2 * i] = tx + lever[1] * fz - lever[2] * fy
            moments[2 * i + 1] = ty + lever[2] * fx - lever[0] * fz
        return moments

    def bush_deflections_rad(self, sensed: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """(q indices, angles [rad]) of the bush hinges, from their force sensors' readings:
        the moment of the sensed wrench about the hinges over their stiffness."""
        angles = np.divide(self.hinge_moments_nm(sensed), self._bush_stiffness,
                           out=self._bush_angles)
        return self._bush_q, np.clip(angles, -MAX_BUSH_DEFLECTION_RAD, MAX_BUSH_DEFLECTION_RAD)

    def update(self, sensed: dict[str, np.ndarray],
               anchors_world: dict[str, np.ndarray]) -> np.ndarray:
        """The sensed configuration (full model's nq) from ``sensed`` (the parsed observation),
        placed so that the mean of the ``anchors_world`` frames (name -> where the controller
        holds it [m], world) is where they are on average. frame_position() then reads it."""
        if not anchors_world:
            raise ControllerError("the sensed kinematics needs at least one anchor frame")
        model, data, q = self.model, self.data, self.q
        q[self.servo_q] = sensed["joint_position"]
        indices, angles = self.bush_deflections_rad(sensed)
        q[indices] = angles
        # One pass of the kinematics, the waist at the origin; the waist's world placement
        # then carries every frame (base_world).
        q[:7] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        pin.framesForwardKinematics(model, data, q)
        waist = waist_rotation_from_imu(sensed["imu_orientation"],
                                        data.oMf[self._imu_frame].rotation)
        frames = list(anchors_world)
        held = np.array([anchors_world[f] for f in frames], dtype=float)
        local = np.array([data.oMf[self.frame_id(f)].translation for f in frames])
        if self.yaw_from_anchors and len(frames) > 1:
            # The yaw that best turns the anchors' horizontal spread onto the held one (a
            # real IMU's yaw drifts; its roll and pitch do not).
            here = local @ waist.T
            a, b = here[:, :2] - here[:, :2].mean(axis=0), held[:, :2] - held[:, :2].mean(axis=0)
            yaw = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]), np.sum(a * b))
            waist = pin.utils.rpyToMatrix(0.0, 0.0, yaw) @ waist
        position = held.mean(axis=0) - (local @ waist.T).mean(axis=0)
        self.base_world = pin.SE3(waist, position)
        q[:3] = position
        q[3:7] = pin.Quaternion(waist).coeffs()
        return q.copy()

    def frame_position(self, name: str) -> np.ndarray:
        """(3,) [m] world position of frame ``name`` at the last update()."""
        return self.base_world.act(self.data.oMf[self.frame_id(name)].translation)

    def frame_placement(self, name: str) -> pin.SE3:
        """The world placement of frame ``name`` at the last update()."""
        return self.base_world * self.data.oMf[self.frame_id(name)]

    def translate(self, offset_world: np.ndarray) -> None:
        """Moves the whole sensed chain by ``offset_world`` (3,) [m] (a better fix of where it
        is than its anchors', :mod:`expert.clamp_localization`), until the next update()."""
        self.base_world = pin.SE3(self.base_world.rotation,
                                  self.base_world.translation + np.asarray(offset_world))
        self.q[:3] = self.base_world.translation
