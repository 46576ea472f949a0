"""Where on the known ladder the robot is, from what it senses: which rung each limb holds.

A task that starts the robot on the ladder (``LadderDescend-v0``) leaves it to the controller to
find its stance, as a real robot's would: its posture from the encoders and the IMU (the waist's
attitude; :meth:`expert.controller.Controller.sensed_posture`), then the translation that puts
each limb's rung, as the limb holds it, on a rung of the known ladder with the least misfit, over
every way the four limbs could hold rungs. A limb's rung "as it holds it" is a fixed point of its
frame: the rung's axis under a sole standing on it (RUNG_AHEAD_OF_ANKLE_M ahead of the site, at
the rung's top), or in a shut clamp (against the shut lip); a fixed point of the frame, so a sole
rocked or a clamp turned on a round rung moves it little.

The robot's lateral place on the rungs is not in its contacts (a rung is the same along its
length): the robot is taken as centred on the ladder, its four limbs' rung points symmetric
about the ladder's mid-plane, as the environments start it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from expert.robot_model import RobotModel
from expert.stances import FEET, HANDS, LimbContact, Stance
from expert.stances import rung_surface as rung
from models.errors import ControllerError
from models.ladder_spec import LadderSpec
from models.stance_geometry import (
    HAND_ON_RUNG_ROTATION,
    clamp_on_rung_position,
    sole_on_rung_position,
)

LIMB_FRAMES = {"right_foot": "r_sole", "left_foot": "l_sole", "right_hand": "r_gripper",
               "left_hand": "l_gripper"}
# A limb whose rung point is farther than this [m] from the rung it is found on holds none (a
# quarter of the shortest pitch, 0.225 m: no neighbouring rung is that near): the
# located stance is refused (the robot is not on the ladder, or not as the ladder is known).
MAX_MISFIT_M = 0.06
MAX_FEET_SPREAD_RUNGS = 2  # rungs between the feet, and between the hands, in a stance
MIN_HANDS_ABOVE_FEET_RUNGS = 1


@dataclass(frozen=True)
class LocatedStance:
    """The stance the robot holds and its posture on the ladder.

    Attributes:
        stance: which rung each limb holds.
        q: (nq,) the controller model's configuration, world frame: the sensed posture placed
            on those rungs.
        misfit_m: limb -> distance [m] from its rung point to its rung's axis (x, z).
    """

    stance: Stance
    q: np.ndarray
    misfit_m: dict[str, float]


def rung_points_in_frames(ladder: LadderSpec, jaw_stop_rad: float) -> dict[str, np.ndarray]:
    """limb -> (3,) [m] where its rung's axis lies in its frame when it holds a rung as the
    environments place it (a sole flat on the rung, a clamp shut at ``jaw_stop_rad``, the bar
    against the lip)."""
    centre = ladder.rung_center(1)
    points = {}
    for limb in FEET:
        site = sole_on_rung_position(ladder, 1, 0.0)
        points[limb] = centre - site  # the sole level: its axes are the world's
    for limb in HANDS:
        frame = clamp_on_rung_position(ladder, 1, 0.0, jaw_stop_rad)
        points[limb] = HAND_ON_RUNG_ROTATION.T @ (centre - frame)
    return points


def locate_on_ladder(robot: RobotModel, ladder: LadderSpec, q_sensed: np.ndarray,
                     jaw_stop_rad: float, lower_foot_rung: int) -> LocatedStance:
    """The stance on ``ladder`` the robot in posture ``q_sensed`` (nq, the waist anywhere:
    only its attitude and joint angles count) holds, its lower foot on rung
    ``lower_foot_rung``, and that posture placed there.

    The lower foot's rung is the task's to say: on a ladder of even rungs the same stance one
    rung higher fits the contacts as well (an operator knows where the robot was put, a
    climbing robot counts the rungs it climbed). Every stance is tried whose lower foot is
    there, the other within MAX_FEET_SPREAD_RUNGS rungs, the hands too, the hands at least
    MIN_HANDS_ABOVE_FEET_RUNGS above the feet; the translation
    that best puts the limbs' rung points (:func:`rung_points_in_frames`) on those rungs'
    axes (least squares in x and z) places the robot; the stance with the least summed misfit
    wins.

    Raises:
        ControllerError: a limb farther than MAX_MISFIT_M from its rung in the best stance
            (naming the limb and its misfit), or a limb beyond the rungs' ends.
    """
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_sensed)
    limbs = (*FEET, *HANDS)
    in_frames = rung_points_in_frames(ladder, jaw_stop_rad)
    points = np.array([data.oMf[robot.frame_id(LIMB_FRAMES[limb])].act(in_frames[limb])
                       for limb in limbs])
    axes = np.array([ladder.rung_center(i)[[0, 2]] for i in range(1, ladder.n_rungs + 1)])
    rungs = range(1, ladder.n_rungs + 1)
    pairs = [(a, b) for a, b in itertools.product(rungs, rungs)
             if abs(a - b) <= MAX_FEET_SPREAD_RUNGS]
    combos = np.array([(*feet, *hands) for feet in pairs for hands in pairs
                       if min(feet) == lower_foot_rung
                       and min(hands) >= max(feet) + MIN_HANDS_ABOVE_FEET_RUNGS], dtype=int)
    if combos.size == 0:
        raise ControllerError(f"no stance with the lower foot on rung {lower_foot_rung} and the "
                              f"hands above the feet on ladder {ladder.name!r} of "
                              f"{ladder.n_rungs} rungs")
    targets = axes[combos - 1]  # (combos, limbs, 2): the rungs' axes (x, z)
    offsets = targets - points[None, :, [0, 2]]
    translation = offsets.mean(axis=1, keepdims=True)
    misfits = np.linalg.norm(offsets - translation, axis=2)  # (combos, limbs)
    best = int(np.argmin((misfits ** 2).sum(axis=1)))
    misfit = dict(zip(limbs, misfits[best].tolist()))
    stance = Stance(tuple(LimbContact(limb, rung(int(r))) for limb, r in zip(limbs, combos[best])))
    worst = max(misfit, key=misfit.get)
    if misfit[worst] > MAX_MISFIT_M:
        raise ControllerError(
            f"the robot holds no stance of ladder {ladder.name!r}: at the best fit ({stance}) "
            f"its {worst} is {misfit[worst] * 1e3:.0f} mm from its rung (at most "
            f"{MAX_MISFIT_M * 1e3:.0f} mm)")
    q = np.array(q_sensed, dtype=float)
    # Pressed on its stop, a sensed joint reads past it by a few 1e-4 rad (MuJoCo's soft
    # limits); a plan starting there fails its own checker.
    q[7:] = np.clip(q[7:], model.lowerPositionLimit[7:], model.upperPositionLimit[7:])
    q[0] += translation[best, 0, 0]
    q[2] += translation[best, 0, 1]
    q[1] -= points[:, 1].mean()  # centred on the ladder's mid-plane
    half_length = ladder.clear_width / 2
    for limb, y in zip(limbs, points[:, 1] - points[:, 1].mean()):
        if abs(y) > half_length:
            raise ControllerError(f"the robot's {limb} is {abs(y):.3f} m from the ladder's "
                                  f"mid-plane, beyond its rungs' ends at {half_length:.3f} m")
    return LocatedStance(stance, q, misfit)
