"""Load control of a held clamp: its real force brought to the one it should carry.

Standing, with both clamps shut on one rung, the body closes a chain from the floor through
both arms and the bar. The QP's contact forces are the rigid model's; the position servos
set the real ones by their strain, and the model's clamps are held where they were when each
was added, a few millimetres off the real ones. As the body shifts its weight to lift a foot
the two arms fight through the bar: on LadderMount-v0's 0.50 m preset the bar pushed the right
clamp 106 N down and 130 N back while it carried the left one 294 N up (the plan: 112 N and
137 N up), and the left wrist pitch's servo switched off at its 16 N m.

As the sole load control does for a sole's normal (:mod:`expert.sole_load_control`), the
clamp's contact frees its translation and a high-weight position task holds the model's clamp
at

    start + offset,   offset += admittance (f_measured - f_target) dt,   |offset| <= max

f the force the world exerts on the clamp (its wrist sensor's reading): the model's clamp gives
way to a bar that pushes it harder than the target and goes after one that pushes it less. Its
orientation stays held by the contact.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from expert.contacts import held_contact
from expert.tasks import FramePositionTask
from models.errors import ControllerError

TRANSLATION_AXES_LOCAL = (0, 1, 2)  # the clamp frame's LOCAL linear velocity axes


class ClampLoadControl:
    """The admittance in translation of one clamp held in the QP.

    Args:
        controller: the expert.controller.Controller the contact belongs to.
        contact_name: the clamp's contact (kind "clamp_on_bar").
        measured_force_n: sensed -> (3,) the force [N, world] the world exerts on the clamp
            (its wrist sensor's reading, less the hand's weight beyond the sensor).
        target_force_n: sensed -> (3,) the force [N, world] it should carry, or None (then
            the offset holds).
        admittance_m_per_ns: [m/(N s)] the offset's rate per N of force error.
        max_offset_m: the farthest [m] the model's clamp goes from where it was when the
            control started.
        weight, stiffness: of the position task.
    """

    def __init__(self, controller, contact_name: str,
                 measured_force_n: Callable[[dict], np.ndarray],
                 target_force_n: Callable[[dict], np.ndarray | None],
                 admittance_m_per_ns: float, max_offset_m: float,
                 weight: float = 1000.0, stiffness: float = 100.0) -> None:
        contact = held_contact(controller, contact_name, "clamp_on_bar", "clamp")
        if not (admittance_m_per_ns >= 0 and max_offset_m >= 0):
            raise ControllerError(f"clamp load control of {contact_name}: admittance "
                                  f"{admittance_m_per_ns} and max offset {max_offset_m} must "
                                  "be >= 0")
        self.controller = controller
        self.contact = contact
        self.measured_force_n = measured_force_n
        self.target_force_n = target_force_n
        self.admittance = admittance_m_per_ns
        self.max_offset = max_offset_m
        self.task_name = f"{contact_name}_load_control"
        robot = controller.robot
        self.start = robot.data.oMf[robot.frame_id(contact.frame)].translation.copy()
        self.offset_m = np.zeros(3)
        self.error_n = np.zeros(3)
        contact.free_axes = TRANSLATION_AXES_LOCAL
        self.task = FramePositionTask(robot, contact.frame, self.start, weight=weight,
                                      stiffness=stiffness)
        controller.add_task(self.task_name, self.task)

    def update(self, sensed: dict[str, np.ndarray]) -> None:
        """Reads the clamp's force and moves the model clamp's target (before the QP)."""
        target = self.target_force_n(sensed)
        if target is None:
            return
        self.error_n = self.measured_force_n(sensed) - target
        offset = self.offset_m + self.admittance * self.controller.dt * self.error_n
        size = float(np.linalg.norm(offset))
        if size > self.max_offset:
            offset *= self.max_offset / size
        self.offset_m = offset
        self.task.set_target(self.start + offset)

    def release(self) -> None:
        """Ends the control: its task is removed and the contact's translation held again
        where the model's clamp is."""
        self.controller.remove_task(self.task_name)
        self.contact.free_axes = ()
