"""Load control of a held sole on the ladder: its real load brought to the one it should carry.

The QP's contact forces are the rigid model's. The servos are position-controlled, so how the
real weight spreads over the contacts is set by the strain the model lacks (the ankle bushes,
servo sag, the clamps' gaps), not by the QP. On a vertical ladder a sole on a round rung is a
line contact: a sole that carries little is held by little friction, and the leg drags it as
the body moves. When a hand lets go of its rung, the body hanging from the other swings onto
the sole on that side; the other sole's load fell from 359 N to 50 N (the QP's: 145 N) and the
sole slid 3 cm back on its rung.

As the gripper force control does for a clamp's insertion axis (seed paper, III-C), the sole's
contact frees its normal axis (the sole frame's z) and a high-weight position task holds the
model's sole at

    start - offset n,   offset += admittance (f_target - f_measured)_z dt,   |offset| <= max

n the sole's normal, z the world's vertical: the model's sole goes into its surface while the
real one carries less weight than its target and comes out of it while it carries more, and the
legs' strain carries the load. The load is the vertical force, not the normal one: the rung
pushes a sole 100-250 N along the ladder's depth, and a sole a few degrees off level would read
that as load.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from expert.contacts import held_contact
from expert.tasks import FramePositionTask
from models.errors import ControllerError

NORMAL_AXIS_LOCAL = 2  # the sole frame's z: its LOCAL velocity axis freed in the contact


class SoleLoadControl:
    """The admittance along its normal of one sole held in the QP.

    Args:
        controller: the expert.controller.Controller the contact belongs to.
        contact_name: the sole's contact (a "sole_on_rung" or "sole_on_plane" contact).
        measured_force_n: sensed -> (3,) the force [N, world] the world exerts on the sole
            (its ankle sensor's reading, less the foot's weight beyond the sensor).
        target_force_n: sensed -> (3,) the force [N, world] it should carry, or None (then
            the offset holds).
        admittance_m_per_ns: [m/(N s)] the offset's rate per N of vertical-load error: at 1e-4,
            100 N off moves the model's sole 1 cm/s.
        max_offset_m: the farthest [m] the model's sole goes from where it was when the
            control started.
        weight, stiffness: of the position task.
    """

    def __init__(self, controller, contact_name: str,
                 measured_force_n: Callable[[dict], np.ndarray],
                 target_force_n: Callable[[dict], np.ndarray | None],
                 admittance_m_per_ns: float = 1e-4, max_offset_m: float = 0.02,
                 weight: float = 1000.0, stiffness: float = 100.0) -> None:
        contact = held_contact(controller, contact_name, "sole_", "sole")
        if not (admittance_m_per_ns >= 0 and max_offset_m >= 0):
            raise ControllerError(f"sole load control of {contact_name}: admittance "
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
        placement = robot.data.oMf[robot.frame_id(contact.frame)]
        self.start = placement.translation.copy()
        self.normal = placement.rotation[:, NORMAL_AXIS_LOCAL].copy()
        self.offset_m = 0.0
        self.error_n = 0.0
        self._held_free_axes = tuple(contact.free_axes)
        contact.free_axes = tuple(sorted(set(self._held_free_axes) | {NORMAL_AXIS_LOCAL}))
        self.task = FramePositionTask(robot, contact.frame, self.start, weight=weight,
                                      stiffness=stiffness)
        controller.add_task(self.task_name, self.task)

    def update(self, sensed: dict[str, np.ndarray]) -> None:
        """Reads the sole's load and moves the model sole's target (before the QP)."""
        target = self.target_force_n(sensed)
        if target is None:
            return
        measured = self.measured_force_n(sensed)
        self.error_n = float(target[2] - measured[2])
        offset = self.offset_m + self.admittance * self.error_n * self.controller.dt
        self.offset_m = float(np.clip(offset, -self.max_offset, self.max_offset))
        self.task.set_target(self.start - self.offset_m * self.normal)

    def release(self) -> None:
        """Ends the control (the sole is about to leave its surface, or the robot stands): its
        task is removed and the contact's normal axis held again where the model's sole is."""
        self.controller.remove_task(self.task_name)
        self.contact.free_axes = self._held_free_axes
