"""The servos' torque guard: no joint target asks its servo for more than a fraction of its
torque limit.

HRP-2's servos are stiff position loops: a servo's torque is kp (target - q) - kv qdot,
clipped to its limit, and a servo held at its limit switches off (the environment's servo
protection, as on the real robot). On the ladder the controller's model and the real robot
differ by centimetres at the contacts, so a target the model reaches freely can strain a
real joint against a held bar: on LadderClimb-v0 (firm, randomize) the left wrist pitch
(16 N m) switched off as the left foot left the floor (seed 1002), the left wrist yaw
(13.9 N m) as the right hand left its rung (seed 1006). The guard bounds each body servo's
target to where, by the known gains (the MJCF's) and the sensed joint angle and velocity,
its torque stays within ``fraction`` of the limit: a strained joint yields, as a
torque-limited servo would, instead of switching off. The controller's model is not
changed: the guard acts on the targets sent, and the jaws (pressed shut on their stops by
design) are left alone.
"""

from __future__ import annotations

import numpy as np

from models.errors import ControllerError
from models.hrp2 import servo_gains

# Just under the servo protection's saturation level (0.99 of the limit): the guard keeps a
# servo out of the band that trips it and takes nothing else from it. At 0.9, on tasks-v0's
# LadderClimb-v0/firm (10 seeds), the climb got 0.8 rungs on average against 1.1 at 0.98.
DEFAULT_TORQUE_FRACTION = 0.98


class ServoTorqueGuard:
    """Bounds the body servos' targets by their torque limits.

    Args:
        servos: the indices (SERVO_JOINTS order) of the servos it guards.
        fraction: of each servo's torque limit a target may ask for, in (0, 1].
        tick_s: the control period [s]: the bound holds at the tick's end, where the joint
            has moved on at its sensed velocity (the protection reads the torques then). From
            the tick's start alone, a wrist the load kept moving was at its limit again by
            each tick's end and switched off (smoke-v0's climb, 98.8 s).
    """

    def __init__(self, servos: np.ndarray, fraction: float = DEFAULT_TORQUE_FRACTION,
                 tick_s: float = 0.005) -> None:
        if not 0.0 < fraction <= 1.0 or not tick_s >= 0.0:
            raise ControllerError(f"servo torque guard: fraction {fraction!r} must be in (0, 1] "
                                  f"and tick_s {tick_s!r} >= 0 s")
        kp, kv, limit = servo_gains()
        self.servos = np.asarray(servos, dtype=int)
        self.kp, self.kv = kp[self.servos], kv[self.servos]
        self.fraction, self.tick_s = float(fraction), float(tick_s)
        self.reach_rad = self.fraction * limit[self.servos] / self.kp  # the largest P error
        # [s] how far ahead of the sensed angle, at the sensed velocity, the band's centre
        # lies: to the tick's end, plus the damping's share of the torque.
        self.lead_s = self.tick_s + self.kv / self.kp
        self.bounded = np.zeros(self.servos.size, dtype=bool)  # which the last call bounded

    def bound(self, targets_rad: np.ndarray, q_sensed_rad: np.ndarray,
              qdot_sensed_rad_s: np.ndarray) -> np.ndarray:
        """The guarded servos' targets (their order), each within the band where
        kp (target - q_end) - kv qdot stays within fraction x its limit, q_end = q + qdot
        tick_s the joint at the tick's end."""
        centre = q_sensed_rad + qdot_sensed_rad_s * self.lead_s
        low, high = centre - self.reach_rad, centre + self.reach_rad
        self.bounded = (targets_rad < low) | (targets_rad > high)
        return np.clip(targets_rad, low, high)
