"""A frame's Jacobian and drift (J̇ v) rows, world-aligned axes: shared by the frame tasks."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from expert.robot_model import RobotModel

LINEAR, ANGULAR = slice(0, 3), slice(3, 6)


def frame_jacobian_rows(robot: RobotModel, frame_id: int, part: slice,
                        axes: np.ndarray) -> np.ndarray:
    """(len(axes), nv): rows of the frame's LOCAL_WORLD_ALIGNED Jacobian (LINEAR or ANGULAR)."""
    jacobian = pin.getFrameJacobian(robot.model, robot.data, frame_id, pin.LOCAL_WORLD_ALIGNED)
    return jacobian[part][axes]


def frame_drift_rows(robot: RobotModel, frame_id: int, part: slice,
                     axes: np.ndarray) -> np.ndarray:
    """(len(axes),): the frame origin's classical acceleration at zero qdd (LINEAR or ANGULAR)."""
    acceleration = pin.getFrameClassicalAcceleration(robot.model, robot.data, frame_id,
                                                     pin.LOCAL_WORLD_ALIGNED)
    return acceleration.vector[part][axes]
