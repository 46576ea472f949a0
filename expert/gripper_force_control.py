"""Gripper force control (seed paper, III-C).

The loose clamp can lose its rung: the ankles' compliance or a push moves the body and the bar
floats in the clamp's gap. When the force measured at the wrist drops below ``threshold_n``, the
clamp's contact frees its insertion axis (the clamp frame's z; the selection matrix S of the
contact constraint) and a high-weight position task moves the clamp frame along the insertion
direction (into the clamp, -z of the clamp frame) to

    z_target = z_init + min(kappa (f_c - f), z_max)

until the force is back above the threshold (plus ``hysteresis_n``); the no-motion constraint
then holds the clamp where it is.
"""

from __future__ import annotations

import numpy as np

from expert.contacts import held_contact
from expert.tasks import FramePositionTask
from models.errors import ControllerError

INSERTION_AXIS_LOCAL = 2  # the clamp frame's z: its LOCAL velocity axis freed in the contact


class GripperForceControl:
    """Force control of one clamp contact.

    Args:
        controller: the expert.controller.Controller the contact belongs to.
        contact_name: the clamp's contact (kind "clamp_on_bar").
        hand: "right" or "left" (which wrist sensor).
        threshold_n: f_c [N], on the norm of the wrist force (the hand's weight, ~10 N, included).
        gain_m_per_n: kappa [m/N]. The wrist never reads less than the hand's weight, so
            kappa (f_c - 10 N) is the farthest the clamp can go: 2 mm/N gives 40 mm.
        max_displacement_m: z_max [m]: more than the bar's free travel in the shut clamp,
            lip to palm (``models.hrp2.gripper.bar_free_travel_m``; the hrp2_2014 clamp on a
            27 mm rung: 24 mm), so that a bar pushed against the lip can be brought back onto
            the palm. At kappa 1 mm/N and z_max 20 mm the clamp stopped short of the bar once
            the soles held (MuJoCo's elliptic friction cones) instead of sliding towards the
            ladder under the push. The default fits that clamp and rung;
            ``ClimbContext.grip`` sets it from the plan's clamp and ladder.
        weight, stiffness: of the position task.
    """

    def __init__(self, controller, contact_name: str, hand: str, threshold_n: float = 30.0,
                 gain_m_per_n: float = 0.002, max_displacement_m: float = 0.035,
                 hysteresis_n: float = 10.0, weight: float = 1000.0,
                 stiffness: float = 100.0) -> None:
        if hand not in ("right", "left"):
            raise ControllerError(f"hand must be 'right' or 'left', got {hand!r}")
        contact = held_contact(controller, contact_name, "clamp_on_bar", "clamp")
        self.controller = controller
        self.contact = contact
        self.field = f"wrench_{hand}_wrist"
        self.task_name = f"{contact_name}_force_control"
        self.threshold = threshold_n
        self.gain = gain_m_per_n
        self.max_displacement = max_displacement_m
        self.hysteresis = hysteresis_n
        self.weight, self.stiffness = weight, stiffness
        self.active = False
        self.activations = 0
        self._task: FramePositionTask | None = None
        self._start = None
        self._direction = None

    def update(self, sensed: dict[str, np.ndarray]) -> None:
        """Reads the wrist force and switches or updates the force control (before the QP)."""
        force = float(np.linalg.norm(sensed[self.field][:3]))
        robot = self.controller.robot
        if not self.active and force < self.threshold:
            placement = robot.data.oMf[robot.frame_id(self.contact.frame)]
            self._start = placement.translation.copy()
            self._direction = -placement.rotation[:, INSERTION_AXIS_LOCAL]  # into the clamp
            self.contact.free_axes = (INSERTION_AXIS_LOCAL,)
            self._task = FramePositionTask(robot, self.contact.frame, self._start,
                                           weight=self.weight, stiffness=self.stiffness)
            self.controller.add_task(self.task_name, self._task)
            self.active = True
            self.activations += 1
        elif self.active and force >= self.threshold + self.hysteresis:
            self.controller.remove_task(self.task_name)
            self.contact.free_axes = ()
            self.active = False
        if self.active:
            displacement = min(self.gain * (self.threshold - force), self.max_displacement)
            self._task.set_target(self._start + max(displacement, 0.0) * self._direction)

    def release(self) -> None:
        """Stops the force control (the clamp is about to leave its bar): its task is removed
        and the contact's insertion axis held again."""
        if self.active:
            self.controller.remove_task(self.task_name)
            self.contact.free_axes = ()
            self.active = False
