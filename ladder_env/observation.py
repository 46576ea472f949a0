"""Builds the observation vector (layout and units: :mod:`ladder_env.observation_layout`)."""

from __future__ import annotations

import mujoco
import numpy as np

from ladder_env.observation_layout import (  # noqa: F401  (re-exported)
    N_SERVOS,
    PRIVILEGED_FIELDS,
    SENSED_FIELDS,
    SENSOR_NOISE_STD,
    TASK_FIELDS,
    observation_fields,
    observation_structure,
)
from models.hrp2 import ANKLE_COMPLIANCE_JOINTS, WRIST_COMPLIANCE_JOINTS

FORCE_SENSORS = (
    ("wrench_right_ankle", "r_ankle_ft"),
    ("wrench_left_ankle", "l_ankle_ft"),
    ("wrench_right_wrist", "r_wrist_ft"),
    ("wrench_left_wrist", "l_wrist_ft"),
)


class ObservationBuilder:
    """Fills the observation vector from a compiled scene's data."""

    def __init__(self, model: mujoco.MjModel, privileged: bool) -> None:
        self.privileged = privileged
        self.structure = observation_structure(privileged)
        self.size = sum(size for _, size in observation_fields(privileged))
        self.sensor_slices = {}

        def sensor_slice(name: str) -> slice:
            sensor = model.sensor(name)
            return slice(sensor.adr[0], sensor.adr[0] + sensor.dim[0])

        servo_joints = [model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu)]
        self.encoder_idx = np.concatenate(
            [np.arange(sensor_slice(f"encoder:{j}").start, sensor_slice(f"encoder:{j}").stop)
             for j in servo_joints])
        self.velocity_idx = np.concatenate(
            [np.arange(sensor_slice(f"velocity:{j}").start, sensor_slice(f"velocity:{j}").stop)
             for j in servo_joints])
        self.imu = {
            "imu_orientation": sensor_slice("imu:orientation"),
            "imu_gyro": sensor_slice("imu:gyro"),
            "imu_accelerometer": sensor_slice("imu:accelerometer"),
        }
        self.wrench = {
            field: (sensor_slice(f"{site}:force"), sensor_slice(f"{site}:torque"))
            for field, site in FORCE_SENSORS
        }
        self.compliance_qpos = np.array([
            model.jnt_qposadr[model.joint(name).id] if _has_joint(model, name) else -1
            for name in ANKLE_COMPLIANCE_JOINTS + WRIST_COMPLIANCE_JOINTS
        ])
        self.noise_std = {field: np.broadcast_to(np.asarray(std, dtype=np.float64),
                                                 (self.structure[field].stop
                                                  - self.structure[field].start,))
                          for field, std in SENSOR_NOISE_STD.items()}

    def build(self, data: mujoco.MjData, servo_on: np.ndarray, target_rung: int,
              ladder_vector: np.ndarray, contact_levels: np.ndarray,
              noise_rng: np.random.Generator | None) -> np.ndarray:
        obs = np.empty(self.size, dtype=np.float64)
        s = self.structure
        sensordata = data.sensordata
        obs[s["joint_position"]] = sensordata[self.encoder_idx]
        obs[s["joint_velocity"]] = sensordata[self.velocity_idx]
        for field, sl in self.imu.items():
            obs[s[field]] = sensordata[sl]
        for field, (force, torque) in self.wrench.items():
            # MuJoCo reports what the parent (leg, forearm) exerts on the child; real F/T
            # sensors report the reaction, which is what the controllers expect.
            out = s[field]
            obs[out.start:out.start + 3] = -sensordata[force]
            obs[out.start + 3:out.stop] = -sensordata[torque]
        obs[s["servo_on"]] = servo_on
        obs[s["target_rung"]] = target_rung
        obs[s["ladder"]] = ladder_vector
        if noise_rng is not None:
            for field, std in self.noise_std.items():
                sl = s[field]
                obs[sl] += noise_rng.normal(0.0, 1.0, sl.stop - sl.start) * std
            quat = obs[s["imu_orientation"]]
            obs[s["imu_orientation"]] = quat / np.linalg.norm(quat)
        if self.privileged:
            obs[s["base_position"]] = data.qpos[0:3]
            obs[s["base_orientation"]] = data.qpos[3:7]
            obs[s["base_linear_velocity"]] = data.qvel[0:3]
            obs[s["base_angular_velocity"]] = data.qvel[3:6]
            angles = np.where(self.compliance_qpos >= 0, data.qpos[self.compliance_qpos], 0.0)
            obs[s["compliance_angle"]] = angles
            obs[s["contact_level"]] = contact_levels
        return obs


def _has_joint(model: mujoco.MjModel, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name) >= 0
