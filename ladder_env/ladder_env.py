"""The Gymnasium environment: HRP-2 on a ladder, stepped at the robot's 5 ms control period.

## Action
Box(-1, 1, (30,), float32): joint position targets of the 30 servos (``models.hrp2.SERVO_JOINTS``
order), normalized; see ladder_env.actions for the mapping and ``env.unwrapped.action_mapping``
(``to_joint_targets`` / ``to_action``) to convert both ways.

## Observation
Box((136,), or (161,) with privileged state, float64): see ladder_env.observation for the table;
``env.unwrapped.observation_structure`` maps each field to its slice.

## Reward
``reward = reward_progress + reward_effort + reward_success + reward_failure`` (each in ``info``):
- reward_progress: PROGRESS_WEIGHT x the change of the task's progress potential [m] this step;
- reward_effort: -EFFORT_WEIGHT x mean over servos of (torque / torque limit)^2;
- reward_success: SUCCESS_BONUS on the step the task succeeds;
- reward_failure: -FAILURE_PENALTY on a fall, a servo switched off or an unstable simulation.

## Episode end
terminated: success, a fall (a robot part other than feet and clamps touches the floor, the waist
below FALL_WAIST_HEIGHT_M, or the waist tilted more than FALL_TILT_RAD), a servo switched off by
the servo protection, or an unstable simulation. truncated: only the TimeLimit of the
registration (``max_episode_steps``).

## Reset options
``reset(seed=..., options={"initial_qpos": qpos, "shut_clamps": ("right", "left")})`` starts
from a given MuJoCo state (nq,) instead of the task's start, for example a planned posture
placed by ``ladder_env.initial_posture.planned_qpos``, with those clamps shut; it settles in
contact before the first observation. Any other key is an error.

## Info (the same keys at every step and at reset)
is_success / success, failure ("none", "fall", "servo_off", "simulation_unstable"),
highest_rung (per limb, the highest level touched so far: 0 floor or none, i rung i,
n_rungs + 1 landing), contacts (per limb the world geoms touched, "other" for the rest), grasping
(per hand the bar its shut clamp holds, "" if none), servo_on (30 bools), servo_off_joints,
the reward terms, time [s], and ladder (the episode's LadderSpec).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ladder_env.actions import ActionMapping
from ladder_env.contacts import LIMBS, ContactClassifier
from ladder_env.observation import ObservationBuilder
from ladder_env.options import RENDER_MODES, EnvOptions
from ladder_env.randomization import (
    ModelParameterWriter,
    PhysicsParameters,
    draw_physics_parameters,
)
from ladder_env.scene import DEFAULT_CAMERA, build_scene
from ladder_env.servo_protection import ServoProtection
from ladder_env.tasks import TASKS, Snapshot, Task
from models.errors import DisplayUnavailableError, InvalidEnvOptionError, InvalidLadderSpecError
from models.hrp2 import GRIPPER_JOINTS
from models.ladder import LadderSpec, ladder_preset

CONTROL_PERIOD_S = 0.005  # HRP-2's 200 Hz control loop
PHYSICS_TIMESTEP_S = 0.001
PROGRESS_WEIGHT = 100.0  # reward per metre of progress (1 per cm)
EFFORT_WEIGHT = 0.01
SUCCESS_BONUS = 100.0
FAILURE_PENALTY = 10.0
FALL_WAIST_HEIGHT_M = 0.3
FALL_TILT_RAD = 1.2
UNSTABLE_SPEED = 1000.0  # [m/s] or [rad/s]: far beyond any motion of HRP-2, even an impact
HANDS = ("right", "left")  # the order of models.hrp2.GRIPPER_JOINTS
RESET_OPTIONS = ("initial_qpos", "shut_clamps")
SETTLE_STEPS_ON_LADDER = 100  # physics steps at reset so an on-ladder start settles in contact
JAW_SHUT_COMMAND_RAD = -1.0  # normalized command that presses a jaw shut (the range's low end)
FAILURES = ("none", "fall", "servo_off", "simulation_unstable")


class LadderEnv(gym.Env):
    """HRP-2 climbing a ladder. Use the registered ids (``LadderClimb-v0``, ...).

    Keyword arguments: the fields of :class:`ladder_env.options.EnvOptions` (task, ladder,
    gripper, randomize, target_rung, ankle_stiffness, ankle_damping, wrist_compliance,
    privileged_observation, servo_off_after_s, render_mode, width, height, camera_name,
    camera_id, default_camera_config, visual_options). An unknown one, or a bad value, raises
    InvalidEnvOptionError (a ValueError) naming it and what is allowed.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": int(round(1 / CONTROL_PERIOD_S))}

    def __init__(self, **options: Any) -> None:
        self.options = EnvOptions.from_kwargs(options)
        self.render_mode = self.options.render_mode
        self.task: Task = TASKS[self.options.task](self.options.target_rung)
        self._ladder_option = (self.task.default_ladder if self.options.ladder is None
                               else self.options.ladder)
        self.randomization = self.options.randomization
        self.nominal_parameters = PhysicsParameters(
            gripper=self.options.gripper_preset,
            ankle_stiffness_nm_per_rad=self.options.ankle_stiffness,
            ankle_damping_nms_per_rad=self.options.ankle_damping)
        self.frame_skip = int(round(CONTROL_PERIOD_S / PHYSICS_TIMESTEP_S))

        # The nominal ladder's scene fixes the spaces; a randomized ladder rebuilds the scene.
        self.ladder = self._nominal_ladder()
        self._build(self.ladder)
        self._check_cameras()
        self.action_space = spaces.Box(-1.0, 1.0, (self.model.nu,), dtype=np.float32)
        size = self._observer.size
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), dtype=np.float64)
        self._episode_ready = False

    @property
    def dt(self) -> float:
        """Control period [s]: one step() (as in Gymnasium's MuJoCo environments)."""
        return self.model.opt.timestep * self.frame_skip

    # -- construction -------------------------------------------------------------------------
    def _check_cameras(self) -> None:
        """Rejects cameras the renderer would silently misuse (an unknown name renders the free
        camera; an index out of range is a fatal MuJoCo error)."""
        cameras = [self.model.camera(i).name for i in range(self.model.ncam)]
        camera_name, camera_id = self.options.camera_name, self.options.camera_id
        if camera_name is not None and camera_name not in cameras:
            raise InvalidEnvOptionError(
                f"camera_name={camera_name!r} is not a camera; allowed: {cameras}")
        if camera_id is not None and (isinstance(camera_id, (bool, np.bool_))
                                      or not isinstance(camera_id, (int, np.integer))
                                      or not -1 <= camera_id < self.model.ncam):
            raise InvalidEnvOptionError(
                f"camera_id={camera_id!r} must be -1 (free camera) or a camera index in "
                f"[0, {self.model.ncam}) ({cameras})")

    def _nominal_ladder(self) -> LadderSpec:
        option = self._ladder_option
        return ladder_preset(option) if isinstance(option, str) else option

    def _draw_ladder(self) -> LadderSpec:
        option = self._ladder_option
        if isinstance(option, str) and self.randomization and self.randomization.ladder:
            return ladder_preset(option, self.np_random)
        return self._nominal_ladder()

    def _build(self, ladder: LadderSpec) -> None:
        if self.task.target_level(ladder) < 0:
            raise InvalidLadderSpecError(
                f"ladder {ladder.name!r} has no target level for task {self.task.name!r}")
        self.model = build_scene(ladder, wrist_compliance=self.options.wrist_compliance)
        self.model.opt.timestep = PHYSICS_TIMESTEP_S
        self.data = mujoco.MjData(self.model)
        self.action_mapping = ActionMapping(self.model.actuator_ctrlrange)
        self._contacts = ContactClassifier(self.model, ladder)
        self._observer = ObservationBuilder(self.model, self.options.privileged_observation)
        self.observation_structure = self._observer.structure
        self._parameters = ModelParameterWriter(self.model, self._contacts.robot_bodies)
        self._servos = ServoProtection(self.model, self.options.servo_off_after_s)
        self._servo_qpos = self.model.jnt_qposadr[self.model.actuator_trnid[:, 0]]
        self._jaw_actuators = np.array([self.model.actuator(n).id for n in GRIPPER_JOINTS])
        self._sole_sites = [self.model.site(n).id for n in ("r_sole", "l_sole")]
        self._gripper_sites = [self.model.site(n).id for n in ("r_gripper", "l_gripper")]
        self._waist = self.model.body("waist").id
        self._ladder_vector = ladder.task_vector()
        self._renderer = None
        self._built_ladder = ladder

    # -- Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = _start_options(options)
        ladder = self._draw_ladder()
        if ladder != self._built_ladder:
            self.close()
            self._build(ladder)
        self.ladder = ladder
        params = draw_physics_parameters(self.nominal_parameters, self.randomization,
                                         self.np_random, self.model.nbody)
        self.physics_parameters = params
        self._parameters.write(params)
        self._contacts.refresh_jaw_stops()
        self._servos.reset()

        mujoco.mj_resetData(self.model, self.data)
        jaw_stop = params.gripper.jaw_stop_rad
        if start.qpos is None:
            qpos = self.task.initial_qpos(self.model, ladder,
                                          wrist_compliance=self.options.wrist_compliance,
                                          jaw_stop_rad=jaw_stop)
            shut = ("right", "left") if self.task.starts_on_ladder else ()
        else:
            qpos = start.checked_qpos(self.model.nq)
            shut = start.shut_clamps
        noise = self.randomization.initial_posture_noise_rad if self.randomization else None
        if noise and start.qpos is None:  # a state the caller gave is not perturbed
            body_servos = np.setdiff1d(np.arange(self.model.nu), self._jaw_actuators)
            qpos[self._servo_qpos[body_servos]] += self.np_random.uniform(
                -noise, noise, body_servos.size)
            low, high = self.model.jnt_range[self.model.actuator_trnid[body_servos, 0]].T
            qpos[self._servo_qpos[body_servos]] = np.clip(qpos[self._servo_qpos[body_servos]],
                                                          low, high)
        self.data.qpos[:] = qpos
        ctrl = qpos[self._servo_qpos].copy()
        for hand in shut:  # a shut clamp presses with its full grip torque (the range's low end)
            jaw = self._jaw_actuators[HANDS.index(hand)]
            ctrl[jaw] = self.model.actuator_ctrlrange[jaw, 0]
        self.data.ctrl[:] = ctrl
        mujoco.mj_forward(self.model, self.data)
        if self.task.starts_on_ladder or start.qpos is not None:
            mujoco.mj_step(self.model, self.data, nstep=SETTLE_STEPS_ON_LADDER)
            self.data.time = 0.0

        self._step_count = 0
        self._failure = "none"
        self._succeeded = False
        self._highest = np.zeros(len(LIMBS), dtype=np.int64)
        self._sensor_rng = self.np_random if (self.randomization
                                              and self.randomization.sensor_noise) else None
        snapshot = self._snapshot()
        self._progress = self.task.progress(ladder, snapshot)
        self._last_obs = self._observation(snapshot)
        self._episode_ready = True
        zero_terms = dict(reward_progress=0.0, reward_effort=0.0, reward_success=0.0,
                          reward_failure=0.0)
        info = self._info(snapshot, zero_terms)
        if self.render_mode == "human":
            self.render()
        return self._last_obs.copy(), info

    def step(self, action):
        if not self._episode_ready:
            raise gym.error.ResetNeeded("call reset() before step()")
        targets = self.action_mapping.to_joint_targets(action)
        self.data.ctrl[:] = targets
        unstable = not self._advance_physics()
        if unstable:
            return self._unstable_step()
        self._step_count += 1
        self._servos.update(self.data, CONTROL_PERIOD_S)
        snapshot = self._snapshot()
        failure = self._failure_of(snapshot)
        success = (not self._succeeded) and failure == "none" and \
            self.task.is_success(self.ladder, snapshot)
        progress = self.task.progress(self.ladder, snapshot)
        torque_fraction = self.data.actuator_force / self.model.actuator_forcerange[:, 1]
        terms = dict(
            reward_progress=PROGRESS_WEIGHT * (progress - self._progress),
            reward_effort=-EFFORT_WEIGHT * float(np.mean(torque_fraction**2)),
            reward_success=SUCCESS_BONUS if success else 0.0,
            reward_failure=-FAILURE_PENALTY if failure != "none" else 0.0,
        )
        self._progress = progress
        self._succeeded = self._succeeded or success
        self._failure = failure
        obs = self._observation(snapshot)
        self._last_obs = obs
        terminated = success or failure != "none"
        self._episode_ready = not terminated
        info = self._info(snapshot, terms)
        if self.render_mode == "human":
            self.render()
        return obs.copy(), float(sum(terms.values())), terminated, False, info

    # -- stepping -----------------------------------------------------------------------------
    def _advance_physics(self) -> bool:
        """Steps the physics one control period; False if the simulation became unstable."""
        warnings_before = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        bad = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number != warnings_before
        return not (bad or not np.all(np.isfinite(self.data.qpos))
                    or not np.all(np.isfinite(self.data.qvel))
                    or np.abs(self.data.qvel).max() > UNSTABLE_SPEED)

    def _unstable_step(self):
        """Ends the episode without exposing the blown-up state: the last good observation."""
        self._failure = "simulation_unstable"
        self._episode_ready = False
        self._step_count += 1
        terms = dict(reward_progress=0.0, reward_effort=0.0, reward_success=0.0,
                     reward_failure=-FAILURE_PENALTY)
        info = self._info(self._last_snapshot, terms)
        return self._last_obs.copy(), float(sum(terms.values())), True, False, info

    def _snapshot(self) -> Snapshot:
        d = self.data
        waist_z_axis = d.xmat[self._waist].reshape(3, 3)[:, 2]
        mujoco.mj_subtreeVel(self.model, d)  # MuJoCo computes subtree velocities on demand
        snapshot = Snapshot(
            contacts=self._contacts.report(d),
            com=d.subtree_com[self._waist].copy(),
            com_velocity=d.subtree_linvel[self._waist].copy(),
            sole_heights=np.array([d.site_xpos[s, 2] for s in self._sole_sites]),
            gripper_positions=np.array([d.site_xpos[s] for s in self._gripper_sites]),
            waist_tilt_rad=float(math.acos(np.clip(waist_z_axis[2], -1.0, 1.0))),
        )
        self._highest = np.maximum(self._highest, snapshot.contacts.limb_levels)
        self._last_snapshot = snapshot
        return snapshot

    def _failure_of(self, snapshot: Snapshot) -> str:
        if not self._servos.servo_on.all():
            return "servo_off"
        waist_height = self.data.xpos[self._waist, 2]
        if (snapshot.contacts.non_limb_on_floor or waist_height < FALL_WAIST_HEIGHT_M
                or snapshot.waist_tilt_rad > FALL_TILT_RAD):
            return "fall"
        return "none"

    def _observation(self, snapshot: Snapshot) -> np.ndarray:
        return self._observer.build(
            self.data, self._servos.servo_on, self.task.target_level(self.ladder),
            self._ladder_vector, snapshot.contacts.limb_levels, self._sensor_rng)

    def _info(self, snapshot: Snapshot, terms: dict[str, float]) -> dict[str, Any]:
        success = bool(self._succeeded)
        servo_on = self._servos.servo_on.copy()
        return {
            "is_success": success,
            "success": success,
            "failure": self._failure,
            "highest_rung": dict(zip(LIMBS, self._highest.tolist())),
            "contacts": snapshot.contacts.as_info(),
            "grasping": dict(snapshot.contacts.grasped),
            "servo_on": servo_on,
            "servo_off_joints": tuple(self.model.actuator(int(a)).name
                                      for a in np.flatnonzero(~servo_on)),
            **terms,
            "time": float(self._step_count * CONTROL_PERIOD_S),
            "ladder": self.ladder,
        }

    # -- rendering ----------------------------------------------------------------------------
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to make")
            return None
        if self._renderer is None:
            from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer

            if self.render_mode == "human":
                _require_display()
            # The offscreen framebuffer must hold the image (else the excess stays black).
            o = self.options
            visual = self.model.vis.global_
            visual.offwidth = max(visual.offwidth, o.width)
            visual.offheight = max(visual.offheight, o.height)
            camera_name = o.camera_name
            if camera_name is None and o.camera_id is None and o.default_camera_config is None:
                camera_name = DEFAULT_CAMERA
            self._renderer = MujocoRenderer(
                self.model, self.data, default_cam_config=o.default_camera_config,
                width=o.width, height=o.height, camera_id=o.camera_id, camera_name=camera_name,
                visual_options=o.visual_options)
        return self._renderer.render(self.render_mode)

    def close(self) -> None:
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None

    # -- pickling: rebuild from the options, then restore the episode's state -------------------
    def __getstate__(self):
        state = {"options": self.options,
                 "np_random_state": self.np_random.bit_generator.state if self._np_random
                 else None}
        if self._episode_ready or getattr(self, "_step_count", 0):
            state["ladder"] = self.ladder
            state["physics_parameters"] = self.physics_parameters
            state["physics"] = {name: getattr(self.data, name).copy()
                                for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart")}
            state["time"] = self.data.time
            state["episode"] = dict(
                step_count=self._step_count, failure=self._failure, succeeded=self._succeeded,
                highest=self._highest.copy(), progress=self._progress,
                last_obs=self._last_obs.copy(), episode_ready=self._episode_ready,
                servo_on=self._servos.servo_on.copy(), saturated_s=self._servos.saturated_s.copy())
        return state

    def __setstate__(self, state):
        options = state["options"]  # not dataclasses.asdict: it would turn a LadderSpec to a dict
        self.__init__(**{f.name: getattr(options, f.name) for f in dataclasses.fields(options)})
        if state["np_random_state"] is not None:
            self.np_random.bit_generator.state = state["np_random_state"]
        if "physics" not in state:
            return
        if state["ladder"] != self._built_ladder:
            self._build(state["ladder"])
        self.ladder = state["ladder"]
        self.physics_parameters = state["physics_parameters"]
        self._parameters.write(self.physics_parameters)
        self._contacts.refresh_jaw_stops()
        episode = state["episode"]
        self._servos.reset()
        for a in np.flatnonzero(~episode["servo_on"]):
            self._servos.servo_on[a] = False
            self.model.actuator_gainprm[a, 0] = 0.0
            self.model.actuator_biasprm[a, :3] = 0.0
        self._servos.saturated_s[:] = episode["saturated_s"]
        for name, value in state["physics"].items():
            getattr(self.data, name)[:] = value
        self.data.time = state["time"]
        mujoco.mj_forward(self.model, self.data)
        self._step_count = episode["step_count"]
        self._failure = episode["failure"]
        self._succeeded = episode["succeeded"]
        self._highest = episode["highest"]
        self._progress = episode["progress"]
        self._last_obs = episode["last_obs"]
        self._episode_ready = episode["episode_ready"]
        self._sensor_rng = self.np_random if (self.randomization
                                              and self.randomization.sensor_noise) else None
        self._snapshot()
        # _snapshot() read the contacts of mj_forward at the restored qpos, which the original
        # never saw (its last contacts are from its last substep's start): keep its record.
        self._highest = episode["highest"].copy()


def _require_display() -> None:
    """Raises DisplayUnavailableError where GLFW cannot start: the viewer's next GLFW call
    would otherwise abort the whole process (a failed assertion inside GLFW)."""
    import warnings

    import glfw

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # GLFW reports the missing display as a warning too
        started = glfw.init()
    if not started:
        raise DisplayUnavailableError(
            'render_mode="human" needs a display (none found: set DISPLAY, or run under a '
            'virtual X server such as xvfb-run); offscreen modes: "rgb_array", "depth_array"')


@dataclasses.dataclass(frozen=True)
class _StartOptions:
    """``reset(options=...)``: ``initial_qpos``, a MuJoCo state (nq,) to start from instead of
    the task's start (for example a planned posture placed by
    ``ladder_env.initial_posture.planned_qpos``), not perturbed by the randomization, settled
    in contact for SETTLE_STEPS_ON_LADDER physics steps; ``shut_clamps``, the hands ("right",
    "left") whose clamps start shut with that state."""

    qpos: Any = None
    shut_clamps: tuple[str, ...] = ()

    def checked_qpos(self, nq: int) -> np.ndarray:
        qpos = np.array(self.qpos, dtype=np.float64)
        if qpos.shape != (nq,) or not np.all(np.isfinite(qpos)):
            raise InvalidEnvOptionError(
                f"reset option initial_qpos must be {nq} finite values (the scene's nq), got "
                f"shape {qpos.shape}" + ("" if qpos.shape != (nq,) else " with NaN or inf"))
        return qpos


def _start_options(options: dict | None) -> _StartOptions:
    options = dict(options or {})
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise InvalidEnvOptionError(
            f"unknown reset option(s) {unknown}; allowed: {list(RESET_OPTIONS)}")
    shut = tuple(options.get("shut_clamps", ()))
    bad = [hand for hand in shut if hand not in HANDS]
    if bad:
        raise InvalidEnvOptionError(f"reset option shut_clamps {bad}; allowed hands: {HANDS}")
    if shut and options.get("initial_qpos") is None:
        raise InvalidEnvOptionError("reset option shut_clamps needs initial_qpos beside it")
    return _StartOptions(options.get("initial_qpos"), shut)
