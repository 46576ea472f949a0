"""The action space: joint position targets of the 30 servos, normalized to [-1, 1].

Mapping, per servo i (actuator order = ``models.hrp2.SERVO_JOINTS``):

    target_i [rad] = center_i + action_i * half_range_i
    center_i = (low_i + high_i) / 2,  half_range_i = (high_i - low_i) / 2

where [low_i, high_i] is the servo's command range (``model.actuator_ctrlrange``): the joint's
limits for the 28 body joints; for the two gripper jaws, from 0.4 rad below the closing stop's
lowest setting (a command that presses the jaw shut with its full, force-limited torque) to fully
open. Actions outside [-1, 1] are clipped, as the servos' command range would.
"""

from __future__ import annotations

import numpy as np

from models.errors import InvalidActionError


class ActionMapping:
    """Converts normalized actions to servo targets [rad] and back.

    Args:
        ctrl_range: (n_servos, 2) command range [rad] of each servo.
    """

    def __init__(self, ctrl_range: np.ndarray) -> None:
        ctrl_range = np.asarray(ctrl_range, dtype=np.float64)
        self.center = ctrl_range.mean(axis=1)  # (n,)
        self.half_range = (ctrl_range[:, 1] - ctrl_range[:, 0]) / 2  # (n,)
        self.size = ctrl_range.shape[0]

    def to_joint_targets(self, action: np.ndarray) -> np.ndarray:
        """Normalized action (n,) -> servo targets (n,) [rad]; clips to [-1, 1] first."""
        action = validate_action(action, self.size)
        return self.center + np.clip(action, -1.0, 1.0) * self.half_range

    def to_action(self, joint_targets: np.ndarray) -> np.ndarray:
        """Servo targets (n,) [rad] -> normalized action (n,) float32, clipped to [-1, 1]."""
        joint_targets = validate_action(joint_targets, self.size, what="joint targets")
        action = (joint_targets - self.center) / self.half_range
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def validate_action(action, size: int, what: str = "action") -> np.ndarray:
    """Returns ``action`` as a float64 array, or raises InvalidActionError naming the problem."""
    array = np.asarray(action, dtype=np.float64)
    if array.shape != (size,):
        raise InvalidActionError(f"{what} must have shape ({size},), got {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = np.flatnonzero(~np.isfinite(array))
        raise InvalidActionError(
            f"{what} must be finite; entries {bad.tolist()} are {array[bad].tolist()}"
        )
    return array
