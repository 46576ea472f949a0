"""Ankle compliance compensation (seed paper, III-B).

The rubber bushes at the ankles (and the servos' sag, and a sole rolling on its edge) tilt the
real robot about its support, which the controller's rigid model does not see. The estimator
turns the model's configuration about the centre of the contacts until its chest IMU frame has
the attitude the IMU measures (roll and pitch: the IMU's yaw drifts on a real robot): that is
q_estimate beside q_model. Compensated tasks then use the error

    K_p T(q_model) + K_i * integral over the task's lifetime of T(q_estimate) dt,   K_p >> K_i,

(the set point's stiffness is K_p; ``integral_gain`` is K_i / K_p [1/s]): the model slowly
leans so that the *real* robot reaches the task's target, without fighting the compliance's
fast dynamics (the paper found that using q_estimate directly made the robot oscillate or fall).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from expert.robot_model import RobotModel
from expert.tasks import Task

MAX_TILT_CORRECTION_RAD = 0.3  # beyond this the estimate is not a compliance but a fall
# The rocking damping's CoM velocity is filtered (the servos' lag behind the model during a fast
# arm motion reads as rocking too) and its set-point shift bounded: unbounded, or at 10 mm, the
# stiff-ankled mount drove a servo to its torque limit; 5 mm damps 420 N m/rad bushes as well.
ROCKING_FILTER_S = 0.05
ROCKING_MAX_OFFSET_M = 0.005
# Softer bushes need more: on tasks-v0's climb seed 1016 (firm, 412 N m/rad drawn) the robot
# rocked with a growing 2.5 s period under the 5 mm bound and fell in its first hand's transfer
# (4.6 s); at 20 mm it stood and climbed. So the bound grows as the estimated compliance
# below ROCKING_SOFT_STIFFNESS_NM_PER_RAD, up to ROCKING_SOFT_MAX_OFFSET_M (rocking_max_offset_m).
ROCKING_SOFT_STIFFNESS_NM_PER_RAD = 1500.0
ROCKING_SOFT_MAX_OFFSET_M = 0.02


def rocking_max_offset_m(ankle_stiffness_nm_per_rad: float) -> float:
    """The rocking damping's bound [m] for ankle bushes of this stiffness [N m/rad]:
    ROCKING_MAX_OFFSET_M at ROCKING_SOFT_STIFFNESS_NM_PER_RAD and above, growing as the
    compliance below it, at most ROCKING_SOFT_MAX_OFFSET_M (18 mm at 412 N m/rad)."""
    scale = ROCKING_SOFT_STIFFNESS_NM_PER_RAD / float(ankle_stiffness_nm_per_rad)
    # Plain floats, not np.clip: it runs every control tick.
    return min(max(ROCKING_MAX_OFFSET_M * scale, ROCKING_MAX_OFFSET_M), ROCKING_SOFT_MAX_OFFSET_M)


class ComplianceEstimator:
    """q_estimate from q_model, the measured IMU attitude and the contacts' frames."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self.imu_frame = robot.frame_id("imu")
        # The last estimate's turn of the model: its rotation vector [rad] (world axes) and the
        # point [m] it turns about.
        self.tilt_rad = np.zeros(3)
        self.pivot_m = np.zeros(3)
        self.measured_rotation = np.eye(3)  # the IMU's attitude, world axes

    def estimate(self, imu_quaternion_wxyz: np.ndarray, contact_frames: list[str]) -> np.ndarray:
        """The estimated configuration (nq,), from the model's last update()."""
        robot = self.robot
        q = robot.q.copy()
        w, x, y, z = imu_quaternion_wxyz
        self.measured_rotation = measured = pin.Quaternion(w, x, y, z).normalized(
        ).toRotationMatrix()
        if not contact_frames:
            self.tilt_rad = np.zeros(3)
            return q
        data = robot.data
        model = data.oMf[self.imu_frame].rotation
        tilt = pin.log3(measured @ model.T)  # world-frame rotation vector, model to measured
        tilt[2] = 0.0  # keep roll and pitch: a real IMU's yaw drifts
        angle = np.linalg.norm(tilt)
        if angle > MAX_TILT_CORRECTION_RAD:
            tilt *= MAX_TILT_CORRECTION_RAD / angle
        rotation = pin.exp3(tilt)
        pivot = np.mean([data.oMf[robot.frame_id(f)].translation for f in contact_frames], axis=0)
        self.tilt_rad, self.pivot_m = tilt, pivot
        base = pin.XYZQUATToSE3(q[:7])
        turned = pin.SE3(rotation @ base.rotation, pivot + rotation @ (base.translation - pivot))
        q[:7] = pin.SE3ToXYZQUAT(turned)
        return q


class ComplianceCompensation:
    """Integrates compensated tasks' errors at q_estimate into their error offsets.

    Args:
        robot: the controller's model (its pinocchio model is shared; the estimate gets its own
            data).
        max_offset: bound of each offset component [task units], so a wrong estimate cannot run
            the model away.
    """

    def __init__(self, robot: RobotModel, max_offset: float = 0.05) -> None:
        self.estimator = ComplianceEstimator(robot)
        self.robot = robot
        self.com_damping_s = 0.0
        self.rocking_max_offset_m = ROCKING_MAX_OFFSET_M  # the caller sets it per bush stiffness
        self._damping_offsets: dict[str, np.ndarray] = {}  # the part of error_offset it set
        self._rocking_velocity = np.zeros(3)  # filtered [m/s]
        self.estimate_robot = dataclasses.replace(robot, data=robot.model.createData())
        self.integral_gains: dict[str, float] = {}
        self.max_offset = max_offset
        self.enabled = True
        self.q_estimate: np.ndarray | None = None

    def compensate(self, name: str, integral_gain: float) -> None:
        """Compensates the task ``name`` with K_i / K_p = ``integral_gain`` [1/s]."""
        self.integral_gains[name] = float(integral_gain)

    def damp_com(self, damping_s: float) -> None:
        """Damps the robot's rocking on its compliance through the compensated task "com":
        its set point moves by -``damping_s`` [s] times the CoM velocity [m/s] that the turn
        of the robot about its supports adds (the IMU's gyro less the model's chest angular
        velocity, about the supports), filtered over ROCKING_FILTER_S and bounded by
        ``rocking_max_offset_m`` (:func:`rocking_max_offset_m` of the bushes' stiffness). The
        integral term alone lags the rocking and, on the softest bushes of the reference's
        range (400-500 N m/rad), lets it grow until the robot falls; the rate term gives the
        gravity torque the damping the bushes lack."""
        self.com_damping_s = float(damping_s)

    def reset(self) -> None:
        """No task compensated, no damping (the tasks' error offsets are the caller's)."""
        self.integral_gains.clear()
        self.com_damping_s = 0.0
        self._damping_offsets.clear()
        self._rocking_velocity = np.zeros(3)

    def update(self, tasks: dict[str, Task], imu_quaternion_wxyz: np.ndarray,
               contact_frames: list[str], dt: float,
               imu_gyro_rad_s: np.ndarray | None = None) -> None:
        """One tick, after the model's update(): the estimate, the offsets of the compensated
        tasks, the CoM's damping (``imu_gyro_rad_s``: the gyro, IMU frame)."""
        if not (self.enabled and self.integral_gains):
            return
        self.q_estimate = self.estimator.estimate(imu_quaternion_wxyz, contact_frames)
        self.estimate_robot.update_kinematics(self.q_estimate)
        for name, gain in self.integral_gains.items():
            task = tasks.get(name)
            if task is None:
                continue
            error = task.compute_error(self.estimate_robot)
            integral = task.error_offset - self._damping_offsets.get(name, 0.0)
            integral = np.clip(integral + gain * dt * error, -self.max_offset, self.max_offset)
            damping = 0.0
            if name == "com" and self.com_damping_s > 0.0 and imu_gyro_rad_s is not None:
                velocity = self._rocking_com_velocity(imu_gyro_rad_s)
                a = min(1.0, dt / ROCKING_FILTER_S)
                self._rocking_velocity += a * (velocity - self._rocking_velocity)
                damping = np.clip(-self.com_damping_s * self._rocking_velocity,
                                  -self.rocking_max_offset_m, self.rocking_max_offset_m)
            self._damping_offsets[name] = damping
            task.error_offset = integral + damping

    def _rocking_com_velocity(self, imu_gyro_rad_s: np.ndarray) -> np.ndarray:
        """(3,) [m/s] the CoM velocity the real robot's turn about its supports adds to the
        model's: the turn's rate (roll and pitch: the measured chest angular velocity, world
        axes, less the model's) crossed with the CoM's lever about the pivot (the estimate's
        of this tick)."""
        robot = self.robot
        measured = self.estimator.measured_rotation
        model_rate = pin.getFrameVelocity(robot.model, robot.data, self.estimator.imu_frame,
                                          pin.LOCAL_WORLD_ALIGNED).angular
        rate = measured @ np.asarray(imu_gyro_rad_s, dtype=float) - model_rate
        rate[2] = 0.0
        return np.cross(rate, robot.data.com[0] - self.estimator.pivot_m)
