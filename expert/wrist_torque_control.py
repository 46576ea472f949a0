"""Wrist torque control of a held clamp: the clamp turned about its bar until the wrist pitch
carries no torque from it.

HRP-2's wrist pitch (16 N m) turns its hand about an axis parallel to a held bar. Its load is
the bar's force on the hand times the force's lever about that axis, from the wrist to the
bar (0.138 m): the plan keeps the force nearly along that lever, but the real force's direction
follows the servos' strain, not the plan. On LadderMount-v0's 0.50 m ladder, as the right hand
let go of rung 4, the left clamp's force turned 94 N across its lever and the left wrist
pitch's servo switched off at its limit. Planning the wrists and shoulder yaws at 50 % of their
limits instead of 75 % only moved the wrist's servo-off later.

The wrist's torque is read from the wrist's force sensor (the sensor is beyond the joint: the
torque is the joint's column of the sensor frame's Jacobian times the wrench, both in the sensor
frame, whatever the model's world placement). Turning the clamp (and with it the wrist) about
the bar by dtheta changes that torque by -(d . F) dtheta, d the lever and F the force, so

    theta += rate tau / (d . F) dt,   |theta| <= max

brings the torque to zero at ``rate`` [1/s], whether the arm pulls on the bar (d . F > 0) or
pushes it. The clamp's contact leaves the turn about its bar free (the paper's cylindrical
contact) and an orientation task holds the model's clamp at its start turned by theta.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from expert.contacts import held_contact, turning_about_bar
from expert.tasks import FrameOrientationTask
from models.errors import ControllerError
from models.stance_geometry import HAND_ON_RUNG_ROTATION

BAR_AXIS_LOCAL = 1  # a clamp frame's y: its bar's axis
WRIST_PITCH_JOINT = {"right": "RARM_JOINT5", "left": "LARM_JOINT5"}
SENSOR_FRAME = {"right": "r_wrist_ft", "left": "l_wrist_ft"}


class WristTorqueControl:
    """The turn about its bar of one clamp held in the QP, against its wrist pitch's torque.

    Args:
        controller: the expert.controller.Controller the contact belongs to.
        contact_name: the clamp's contact (kind "clamp_on_bar").
        hand: "right" or "left" (which wrist and sensor).
        rate_per_s: how fast the torque is brought to zero [1/s].
        max_turn_rad: the farthest the model's clamp turns from where it was at the start.
        turn_window_rad: (low, high) [rad] the clamp's turn from its start, planned and
            controlled together, stays within: where its square or flat bar fits the shut
            cavity (:func:`fit_turn_window`); None: only ``max_turn_rad``.
        min_lever_nm: the smallest |d . F| [N m] the update divides by: a bar that barely
            loads the clamp does not turn it fast.
        weight, stiffness: of the orientation task.
    """

    def __init__(self, controller, contact_name: str, hand: str, rate_per_s: float = 2.0,
                 max_turn_rad: float = 0.35, min_lever_nm: float = 5.0,
                 weight: float = 100.0, stiffness: float = 100.0,
                 turn_window_rad: tuple[float, float] | None = None) -> None:
        if hand not in WRIST_PITCH_JOINT:
            raise ControllerError(f"hand must be 'right' or 'left', got {hand!r}")
        contact = held_contact(controller, contact_name, "clamp_on_bar", "clamp")
        if not (rate_per_s >= 0 and max_turn_rad >= 0 and min_lever_nm > 0):
            raise ControllerError(f"wrist torque control of {contact_name}: rate {rate_per_s} "
                                  f"and max turn {max_turn_rad} must be >= 0, min lever "
                                  f"{min_lever_nm} > 0")
        self.controller, self.contact = controller, contact
        self.field = f"wrench_{hand}_wrist"
        self.rate, self.max_turn, self.min_lever = rate_per_s, max_turn_rad, min_lever_nm
        self.turn_window = turn_window_rad
        robot = controller.robot
        model, data = robot.model, robot.data
        joint = model.getJointId(WRIST_PITCH_JOINT[hand])
        sensor = robot.frame_id(SENSOR_FRAME[hand])
        # All in the sensor's frame, fixed on the wrist pitch's link: the joint's twist of the
        # sensor frame (its torque from a wrench there), the lever from the joint's axis to the
        # clamp, and the bar's axis against the joint's (the turn's sign).
        world_from_sensor = data.oMf[sensor]
        jacobian = pin.computeFrameJacobian(model, data, controller.q, sensor, pin.LOCAL)
        self.torque_row = jacobian[:, model.idx_vs[joint]].copy()
        clamp = data.oMf[robot.frame_id(contact.frame)]
        axis = self.torque_row[3:] / np.linalg.norm(self.torque_row[3:])
        lever = world_from_sensor.rotation.T @ (clamp.translation - data.oMi[joint].translation)
        self.lever_m = lever - axis * (axis @ lever)
        bar_axis = world_from_sensor.rotation.T @ clamp.rotation[:, BAR_AXIS_LOCAL]
        self.turn_sign = 1.0 if axis @ bar_axis >= 0 else -1.0
        self.start = clamp.rotation.copy()
        self.turn_rad = 0.0
        self.planned_turn_rad = 0.0  # the plan's turn about the bar (ShiftPosture ramps it)
        self.torque_nm = 0.0
        turning_about_bar(contact, np.zeros(3))
        self.task_name = f"{contact_name}_wrist_torque"
        self.task = FrameOrientationTask(robot, contact.frame, self.start, weight=weight,
                                         stiffness=stiffness)
        controller.add_task(self.task_name, self.task)

    def update(self, sensed: dict[str, np.ndarray]) -> None:
        """Reads the wrist's wrench and turns the model clamp's target (before the QP)."""
        wrench = sensed[self.field]
        self.torque_nm = float(self.torque_row @ wrench)
        along = float(self.lever_m @ wrench[:3])
        along = np.copysign(max(abs(along), self.min_lever), along)
        turn = self.turn_rad + self.turn_sign * self.rate * self.torque_nm / along \
            * self.controller.dt
        turn = min(max(turn, -self.max_turn), self.max_turn)
        if self.turn_window is not None:
            low, high = self.turn_window
            turn = min(max(turn, low - self.planned_turn_rad), high - self.planned_turn_rad)
        self.turn_rad = float(turn)
        self.task.set_target(self.start @ pin.exp3(
            np.array([0.0, self.planned_turn_rad + self.turn_rad, 0.0])))

    def turn_to(self, rotation_world: np.ndarray) -> float:
        """The turn [rad] about the bar from where the control started to a clamp rotation
        (a planned placement of this clamp on the same bar)."""
        return float(pin.log3(self.start.T @ np.asarray(rotation_world))[BAR_AXIS_LOCAL])

    def release(self) -> None:
        """Ends the control: its task is removed and the clamp's turn about its bar held again
        where the model's clamp is."""
        self.controller.remove_task(self.task_name)
        self.contact.free_twists = np.zeros((0, 6))


def fit_turn_window(fit_turns: tuple[tuple[float, float], ...] | None,
                    clamp_rotation_world: np.ndarray) -> tuple[float, float] | None:
    """(low, high) [rad] the turns about its bar, from a clamp's rotation
    ``clamp_rotation_world`` (3, 3) on a rung, at which the rung fits its shut cavity: of
    ``fit_turns`` (turns from mouth-level, :func:`models.hrp2.gripper.box_bar_fit_turns`),
    the interval holding the clamp's turn, else the nearest. None where every turn fits.

    The turn a wrist torque control asks of a clamp on a square bar beyond that window is not
    made: the bar's corners push the jaw open instead (tasks-v0 seed 1008, firm, a 34.7 mm
    square rung that fits within 0.1 rad of face-on: the left control turned the model's
    clamp to its 0.35 rad bound, 0.4 rad from face-on, and the real jaw opened to 0.14 rad, a
    grasp lost)."""
    if fit_turns is None:
        return None
    if not fit_turns:
        return (0.0, 0.0)  # no turn fits: hold the clamp as it is
    from_mouth_level = HAND_ON_RUNG_ROTATION.T @ np.asarray(clamp_rotation_world)
    turn = float(pin.log3(from_mouth_level)[BAR_AXIS_LOCAL])
    low, high = min(fit_turns, key=lambda w: max(w[0] - turn, turn - w[1], 0.0))
    return low - turn, high - turn
