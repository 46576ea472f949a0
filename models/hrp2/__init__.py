"""The HRP-2 model: one MJCF file (``hrp2.xml``) that MuJoCo and pinocchio both load.

Public API:
    mjcf_path()             path of the MJCF file
    pinocchio_model(...)    the pinocchio model built from that same file
    SERVO_JOINTS            the 30 actuated joints, in actuator (and action) order
    servo_gains()           each servo's P and D gains and torque limit
    ANKLE_COMPLIANCE_JOINTS, WRIST_COMPLIANCE_JOINTS   the passive hinges
    GripperPreset, GRIPPER_PRESETS, gripper_preset      clamp variants
This package never imports mujoco at import time, so the expert can use it.
"""

from models.hrp2.gripper import DEFAULT_GRIPPER, GRIPPER_PRESETS, GripperPreset, gripper_preset
from models.hrp2.model_files import (
    ANKLE_COMPLIANCE_JOINTS,
    FORCE_SENSOR_SITES,
    GRIPPER_JOINTS,
    GRIPPER_SITES,
    SERVO_JOINTS,
    SOLE_SITES,
    WRIST_COMPLIANCE_JOINTS,
    mjcf_path,
    servo_command_ranges,
    servo_gains,
    velocity_limits,
)
from models.hrp2.pinocchio_loader import pinocchio_model

__all__ = [
    "ANKLE_COMPLIANCE_JOINTS",
    "DEFAULT_GRIPPER",
    "FORCE_SENSOR_SITES",
    "GRIPPER_JOINTS",
    "GRIPPER_PRESETS",
    "GRIPPER_SITES",
    "GripperPreset",
    "SERVO_JOINTS",
    "SOLE_SITES",
    "WRIST_COMPLIANCE_JOINTS",
    "gripper_preset",
    "mjcf_path",
    "pinocchio_model",
    "servo_command_ranges",
    "servo_gains",
    "velocity_limits",
]
