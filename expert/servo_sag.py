"""Servo sag feed-forward: each body servo's target leads the model's angle by the angle its
P loop gives up under the joint's torque.

A position servo settles where kp (target - q) balances the joint's load, so a joint
carrying torque tau rests tau / kp behind its target: 0.01-0.05 rad for HRP-2's legs, chest
and shoulders on the ladder (the MJCF's gains; 0.05 rad is a knee at its torque limit). Over a
chain from the soles to the clamps these add up to the 4-8 cm by which the real clamps ran
behind the model's on LadderClimb-v0 (tasks-v0, firm, seed 1009). The QP's solution gives the
torque every joint needs for the model's motion with its contact forces, so sending
q_model + tau / kp puts the real joint where the model is, as far as the model's torques are
the real ones. The torques are low-passed: the QP's acceleration terms change from tick to
tick, and a servo cannot follow a 5 ms step of a few milliradians anyway.

Measured: standing, the largest joint error falls from 0.0075 to 3e-5 rad
(tests/test_servo_sag.py); on that climb the model's lead over the real clamps halves (mean
31 / 19 mm to 16 / 12 mm over its first 60 s), but over tasks-v0's ten climbs it did not
climb more (0 of 10, 1.1 rungs against 1 of 10, 1.2), so the expert leaves it off
(``ExpertConfig.sag_feedforward``).
"""

from __future__ import annotations

import numpy as np

from models.errors import ControllerError
from models.hrp2 import servo_gains

# [s] the feed-forward's first-order filter: a few ticks, well under the tasks' time constants
# (a stiffness of 100 1/s^2 settles in about 0.2 s).
DEFAULT_FILTER_TIME_S = 0.02


class ServoSagFeedForward:
    """The servo targets' lead over the model's angles, tau / kp per body servo.

    Args:
        servos: the indices (SERVO_JOINTS order) of the body servos, in the order of the
            torques it is given.
        tick_s: the control period [s].
        filter_time_s: the low-pass filter's time constant [s] (0: the torques unfiltered).
        fraction: of tau / kp that is sent, in [0, 1] (1: the whole sag).
    """

    def __init__(self, servos: np.ndarray, tick_s: float,
                 filter_time_s: float = DEFAULT_FILTER_TIME_S, fraction: float = 1.0) -> None:
        if not tick_s > 0.0 or not filter_time_s >= 0.0 or not 0.0 <= fraction <= 1.0:
            raise ControllerError(
                f"servo sag feed-forward: tick_s {tick_s!r} must be > 0 s, filter_time_s "
                f"{filter_time_s!r} >= 0 s and fraction {fraction!r} in [0, 1]")
        kp, _, _ = servo_gains()
        self.compliance_rad_per_nm = fraction / kp[np.asarray(servos, dtype=int)]
        self.smoothing = tick_s / (tick_s + filter_time_s)  # the filter's step, in (0, 1]
        self.torque_nm: np.ndarray | None = None  # the filtered torques (None before the first)

    def reset(self) -> None:
        """Forgets the filtered torques (the next update starts from its torques)."""
        self.torque_nm = None

    def update(self, torque_nm: np.ndarray) -> None:
        """Filters in one tick's joint torques [N m] (the QP's solution)."""
        torque_nm = np.asarray(torque_nm, dtype=float)
        if self.torque_nm is None:
            self.torque_nm = torque_nm.copy()
        else:
            self.torque_nm += self.smoothing * (torque_nm - self.torque_nm)

    def lead_rad(self) -> np.ndarray:
        """The targets' lead over the model's angles [rad]: filtered tau / kp (zeros before
        the first update)."""
        if self.torque_nm is None:
            return np.zeros_like(self.compliance_rad_per_nm)
        return self.compliance_rad_per_nm * self.torque_nm
