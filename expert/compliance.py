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


class ComplianceEstimator:
    """q_estimate from q_model, the measured IMU attitude and the contacts' frames."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self.imu_frame = robot.frame_id("imu")

    def estimate(self, imu_quaternion_wxyz: np.ndarray, contact_frames: list[str]) -> np.ndarray:
        """The estimated configuration (nq,), from the model's last update()."""
        robot = self.robot
        q = robot.q.copy()
        if not contact_frames:
            return q
        data = robot.data
        w, x, y, z = imu_quaternion_wxyz
        measured = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        model = data.oMf[self.imu_frame].rotation
        tilt = pin.log3(measured @ model.T)  # world-frame rotation vector, model to measured
        tilt[2] = 0.0  # keep roll and pitch: a real IMU's yaw drifts
        angle = np.linalg.norm(tilt)
        if angle > MAX_TILT_CORRECTION_RAD:
            tilt *= MAX_TILT_CORRECTION_RAD / angle
        rotation = pin.exp3(tilt)
        pivot = np.mean([data.oMf[robot.frame_id(f)].translation for f in contact_frames], axis=0)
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
        self.estimate_robot = dataclasses.replace(robot, data=robot.model.createData())
        self.integral_gains: dict[str, float] = {}
        self.max_offset = max_offset
        self.enabled = True
        self.q_estimate: np.ndarray | None = None

    def compensate(self, name: str, integral_gain: float) -> None:
        """Compensates the task ``name`` with K_i / K_p = ``integral_gain`` [1/s]."""
        self.integral_gains[name] = float(integral_gain)

    def update(self, tasks: dict[str, Task], imu_quaternion_wxyz: np.ndarray,
               contact_frames: list[str], dt: float) -> None:
        if not (self.enabled and self.integral_gains):
            return
        self.q_estimate = self.estimator.estimate(imu_quaternion_wxyz, contact_frames)
        self.estimate_robot.update_kinematics(self.q_estimate)
        for name, gain in self.integral_gains.items():
            task = tasks.get(name)
            if task is None:
                continue
            error = task.compute_error(self.estimate_robot)
            offset = task.error_offset + gain * dt * error
            task.error_offset = np.clip(offset, -self.max_offset, self.max_offset)
