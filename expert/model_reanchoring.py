"""The controller's model turned onto the robot's sensed attitude when a contact is made.

The controller's model holds each contact where its frame was when the contact was made and
integrates the QP's accelerations: nothing brings its free flyer back to where the real robot
is. On the ladder the real body turns about its contacts (the ankle bushes bend, the bars move
in the loose clamps, the servos sag) and the model's waist drifts from the real one. On the
default climb (LadderClimb-v0, 0.50 m, firm, seed 0), by the right foot's step to rung 2, the
model's waist was pitched 0.10 rad off the real one and its held clamps 10 cm off the real
ones; the right sole, carried where the model thought it was, stuck against the stringer 131 mm
short of its rung.

So before a contact is made, the model's free flyer is turned about its held soles onto the
waist's sensed attitude (the chest IMU through the sensed joints and bushes,
:class:`expert.sensed_kinematics.SensedKinematics`). The joints, which the servos follow, stay
as they are: the real robot is not moved by it. The model's contacts then lie about where the
real ones are, up to the servos' sag, the new contact is made there, and the world-frame
targets that follow (the CoM, the waist's attitude, the next limb's path) are the real
robot's. The soles pivot because a sole does not move on its surface, where a bar moves
centimetres in a loose clamp.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from expert.robot_model import RobotModel
from models.errors import ControllerError


class Reanchoring(NamedTuple):
    q: np.ndarray  # (nq,) the turned configuration
    turn_rad: float  # the angle of the turn


def reanchored_configuration(robot: RobotModel, q: np.ndarray, waist_rotation_world: np.ndarray,
                             pivot_frames: list[str]) -> Reanchoring:
    """``q`` with its free flyer turned about the mean position of ``pivot_frames`` (at q) so
    that the waist's world rotation is ``waist_rotation_world`` (3, 3); its joints unchanged.
    Leaves ``robot``'s frames at ``q``: the caller updates the model at the result."""
    if not pivot_frames:
        raise ControllerError("reanchoring the model needs at least one pivot frame")
    rotation = np.asarray(waist_rotation_world, dtype=float)
    if rotation.shape != (3, 3) or not np.isfinite(rotation).all():
        raise ControllerError(f"waist rotation must be a finite (3, 3) matrix, got {rotation}")
    model, data = robot.model, robot.data
    pin.framesForwardKinematics(model, data, q)
    waist = data.oMf[robot.frame_id("waist")].rotation
    turn = rotation @ waist.T
    pivot = np.mean([data.oMf[robot.frame_id(f)].translation for f in pivot_frames], axis=0)
    base = pin.XYZQUATToSE3(q[:7])
    turned = pin.SE3(turn @ base.rotation, pivot + turn @ (base.translation - pivot))
    result = np.array(q, dtype=float)
    result[:7] = pin.SE3ToXYZQUAT(turned)
    return Reanchoring(result, float(np.linalg.norm(pin.log3(turn))))
