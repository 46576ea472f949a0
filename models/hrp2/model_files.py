"""Where the HRP-2 MJCF lives and what it declares, read from the file itself (no mujoco import)."""

from __future__ import annotations

import functools
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

_MJCF_PATH = pathlib.Path(__file__).with_name("hrp2.xml")


def mjcf_path() -> pathlib.Path:
    """Path of the HRP-2 MJCF file, the one model that MuJoCo and pinocchio both load."""
    return _MJCF_PATH


@functools.lru_cache(maxsize=1)
def _tree() -> ET.Element:
    return ET.parse(_MJCF_PATH).getroot()


def _servo_joints() -> tuple[str, ...]:
    return tuple(a.get("joint") for a in _tree().find("actuator").iter("position"))


def velocity_limits() -> dict[str, float]:
    """Velocity limit [rad/s] of each servo joint, from the MJCF's ``velocity_limit:`` numerics."""
    prefix = "velocity_limit:"
    return {
        n.get("name")[len(prefix):]: float(n.get("data"))
        for n in _tree().find("custom").iter("numeric")
        if n.get("name").startswith(prefix)
    }


SERVO_JOINTS: tuple[str, ...] = _servo_joints()  # actuator order = action order
GRIPPER_JOINTS = ("RARM_JOINT6", "LARM_JOINT6")
ANKLE_COMPLIANCE_JOINTS = (
    "R_ANKLE_COMPLIANCE_ROLL",
    "R_ANKLE_COMPLIANCE_PITCH",
    "L_ANKLE_COMPLIANCE_ROLL",
    "L_ANKLE_COMPLIANCE_PITCH",
)
WRIST_COMPLIANCE_JOINTS = (
    "R_WRIST_COMPLIANCE_ROLL",
    "R_WRIST_COMPLIANCE_PITCH",
    "L_WRIST_COMPLIANCE_ROLL",
    "L_WRIST_COMPLIANCE_PITCH",
)
# Sites, in the order the observation lists them.
FORCE_SENSOR_SITES = ("r_ankle_ft", "l_ankle_ft", "r_wrist_ft", "l_wrist_ft")
SOLE_SITES = ("r_sole", "l_sole")
GRIPPER_SITES = ("r_gripper", "l_gripper")


def servo_gains() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each servo's P gain [N m/rad], D gain [N m s/rad] and torque limit [N m], SERVO_JOINTS
    order (the MJCF's position actuators: torque = kp (target - q) - kv qdot, clipped to the
    limit)."""
    servos = list(_tree().find("actuator").iter("position"))
    kp = np.array([float(a.get("kp")) for a in servos])
    kv = np.array([float(a.get("kv", "0")) for a in servos])
    limit = np.array([float(a.get("forcerange").split()[1]) for a in servos])
    return kp, kv, limit


def servo_command_ranges() -> np.ndarray:
    """(30, 2) command range [rad] of each servo, SERVO_JOINTS order (the MJCF's ctrlrange)."""
    return np.array([[float(v) for v in a.get("ctrlrange").split()]
                     for a in _tree().find("actuator").iter("position")])
