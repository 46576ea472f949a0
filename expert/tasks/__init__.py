"""The QP's set-point tasks, one class a file (as in mink)."""

from expert.tasks.com_task import ComTask
from expert.tasks.frame_orientation_task import FrameOrientationTask
from expert.tasks.frame_position_task import FramePositionTask
from expert.tasks.linear_velocity_task import FrameLinearVelocityTask
from expert.tasks.posture_task import PostureTask
from expert.tasks.task import Objective, Task

__all__ = ["ComTask", "FrameLinearVelocityTask", "FrameOrientationTask", "FramePositionTask",
           "Objective", "PostureTask", "Task"]
