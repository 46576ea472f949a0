"""Servo protection, as on HRP-2: a servo held at its torque limit for too long switches off.

In the seed paper a knee cover caught on a rung kept the knee at its torque limit until its
servo cut out. Here a body-joint servo whose output stays within ``SATURATION_FRACTION`` of its
torque limit for longer than ``trip_after_s`` is switched off: its gains are set to zero, so the
joint goes limp (passive damping and armature remain), until the next reset. The gripper jaws
are exempt: a shut clamp presses on its stop at the full force-limited torque by design.
"""

from __future__ import annotations

import mujoco
import numpy as np

from models.hrp2 import GRIPPER_JOINTS

SATURATION_FRACTION = 0.99


class ServoProtection:
    """Watches servo torques once per control period and trips servos held at their limit.

    Args:
        model: the compiled scene; its actuator gains are zeroed for tripped servos.
        trip_after_s: how long [s] a servo may stay saturated before it switches off.
    """

    def __init__(self, model: mujoco.MjModel, trip_after_s: float) -> None:
        self.model = model
        self.trip_after_s = trip_after_s
        self.limit = model.actuator_forcerange[:, 1].copy()  # (nu,) [N m]
        self.protected = np.array(
            [model.actuator(a).name not in GRIPPER_JOINTS for a in range(model.nu)]
        )
        self.nominal_gain = model.actuator_gainprm[:, 0].copy()
        self.nominal_bias = model.actuator_biasprm[:, :3].copy()
        self.saturated_s = np.zeros(model.nu)
        self.servo_on = np.ones(model.nu, dtype=bool)

    def reset(self) -> None:
        """Switches every servo back on (the model's gains are restored)."""
        self.model.actuator_gainprm[:, 0] = self.nominal_gain
        self.model.actuator_biasprm[:, :3] = self.nominal_bias
        self.saturated_s[:] = 0.0
        self.servo_on[:] = True

    def update(self, data: mujoco.MjData, elapsed_s: float) -> np.ndarray:
        """Accounts ``elapsed_s`` [s] of the current torques; returns the servos tripped now."""
        saturated = np.abs(data.actuator_force) >= SATURATION_FRACTION * self.limit
        saturated &= self.protected & self.servo_on
        self.saturated_s = np.where(saturated, self.saturated_s + elapsed_s, 0.0)
        tripped = np.flatnonzero(self.saturated_s > self.trip_after_s)
        if tripped.size:
            self.servo_on[tripped] = False
            self.model.actuator_gainprm[tripped, 0] = 0.0
            self.model.actuator_biasprm[tripped, :3] = 0.0
        return tripped
