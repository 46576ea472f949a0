"""The environment's options: one frozen, validated record of what ``gym.make`` was given."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ladder_env.randomization import Randomization, randomization_from_option
from ladder_env.tasks import TASKS
from models.errors import InvalidEnvOptionError
from models.hrp2 import GripperPreset, gripper_preset
from models.hrp2 import spec as hrp2_spec
from models.ladder import PRESET_NAMES, LadderSpec, ladder_preset

RENDER_MODES = ("human", "rgb_array", "depth_array")


@dataclass(frozen=True)
class EnvOptions:
    """Keyword arguments of the environments (``gym.make(id, **options)``).

    Attributes:
        task: "climb", "descend", "mount" or "to_scaffold" (set by the registered id).
        ladder: a preset name (``models.ladder.PRESET_NAMES``) or a LadderSpec; None: the task's
            default (iso14122, or scaffold for to_scaffold).
        gripper: "hrp2_2014" (the seed paper's weak, loose clamp), "firm", or a GripperPreset.
        randomize: False, True (every part of ladder_env.Randomization) or a Randomization.
        target_rung: rung to reach for climbing tasks (None: 4, or the landing if any).
        ankle_stiffness: ankle compliance stiffness [N m/rad] (400..5000).
        ankle_damping: ankle compliance damping [N m s/rad] (10..60).
        wrist_compliance: False makes the wrists rigid.
        privileged_observation: append simulator state to the observation.
        servo_off_after_s: how long [s] a servo may stay at its torque limit before the servo
            protection switches it off (0..60].
        render_mode: None, "human", "rgb_array" or "depth_array".
        width, height: image size [px].
        camera_name: "side" (default), "front", "back" or "track" (follows the robot).
        camera_id: a camera index, -1 for the free camera (give camera_name or camera_id).
        default_camera_config: free-camera settings (azimuth, elevation, distance, lookat).
        visual_options: MuJoCo mjVIS flags, {flag: bool}.
    """

    task: str = "climb"
    ladder: str | LadderSpec | None = None
    gripper: str | GripperPreset = "hrp2_2014"
    randomize: bool | Randomization = False
    target_rung: int | None = None
    ankle_stiffness: float = hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD
    ankle_damping: float = hrp2_spec.ANKLE_DAMPING_NMS_PER_RAD
    wrist_compliance: bool = True
    privileged_observation: bool = False
    servo_off_after_s: float = 0.5
    render_mode: str | None = None
    width: int = 640
    height: int = 480
    camera_name: str | None = None
    camera_id: int | None = None
    default_camera_config: dict | None = None
    visual_options: dict | None = None

    @classmethod
    def from_kwargs(cls, kwargs: dict) -> EnvOptions:
        """Options from ``gym.make``'s keyword arguments; unknown names are an error."""
        names = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise InvalidEnvOptionError(
                f"unknown option(s) {unknown}; allowed: {sorted(names)}")
        return cls(**kwargs)

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise InvalidEnvOptionError(
                f"task={self.task!r} is not a task; allowed: {sorted(TASKS)}")
        if self.ladder is not None and not isinstance(self.ladder, (str, LadderSpec)):
            raise InvalidEnvOptionError(
                f"ladder={self.ladder!r} must be a preset name {PRESET_NAMES} or a LadderSpec")
        if isinstance(self.ladder, str):
            ladder_preset(self.ladder)  # raises InvalidLadderSpecError on unknown names
        gripper_preset(self.gripper)  # raises InvalidRobotOptionError on unknown names
        randomization_from_option(self.randomize)
        if self.target_rung is not None and (
                isinstance(self.target_rung, (bool, np.bool_))
                or not isinstance(self.target_rung, (int, np.integer)) or self.target_rung < 1):
            raise InvalidEnvOptionError(
                f"target_rung={self.target_rung!r} must be None or an int >= 1")
        for name in ("wrist_compliance", "privileged_observation"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InvalidEnvOptionError(f"{name}={getattr(self, name)!r} must be a bool")
        trip = self.servo_off_after_s
        if isinstance(trip, (bool, np.bool_)) or not isinstance(trip, (int, float)) \
                or not (math.isfinite(trip) and 0 < trip <= 60):
            raise InvalidEnvOptionError(f"servo_off_after_s={trip!r} s must be in (0, 60] s")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise InvalidEnvOptionError(
                f"render_mode={self.render_mode!r}; allowed: None or one of {RENDER_MODES}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
                    or value < 1:
                raise InvalidEnvOptionError(f"{name}={value!r} must be an int >= 1 [px]")
        if self.camera_name is not None and self.camera_id is not None:
            raise InvalidEnvOptionError(
                f"camera_name={self.camera_name!r} and camera_id={self.camera_id!r}: "
                "give one at most")

    @property
    def gripper_preset(self) -> GripperPreset:
        return gripper_preset(self.gripper)

    @property
    def randomization(self) -> Randomization | None:
        return randomization_from_option(self.randomize)
