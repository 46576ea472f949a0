"""One episode of a policy in an environment of the suite, and what it measured.

The policy sees observations only; the measurements (torques, energy, grasps) read the
simulator, as an evaluation may.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ladder_env.policies import Policy
from models.errors import LadderClimbError
from models.hrp2 import GRIPPER_JOINTS

HANDS = ("right_hand", "left_hand")
GRASP_LOSS_MIN_S = 0.1  # a grasp gone this long (the clamp still shut) is lost, not flickering
FEET = ("right_foot", "left_foot")


def surface_level(surface: str, n_rungs: int) -> int:
    """A contact surface's level: 0 the floor, i rung i, n_rungs + 1 the landing, -1 else."""
    if surface == "floor":
        return 0
    if surface == "landing":
        return n_rungs + 1
    if surface.startswith("rung_"):
        return int(surface.split("_")[1])
    return -1


def feet_level(info: dict) -> int | None:
    """The lower foot's level (None while a foot touches nothing)."""
    n_rungs = info["ladder"].n_rungs
    levels = []
    for foot in FEET:
        touched = [surface_level(s, n_rungs) for s in info["contacts"][foot]]
        touched = [level for level in touched if level >= 0]
        if not touched:
            return None
        levels.append(max(touched))
    return min(levels)


@dataclass
class EpisodeResult:
    """What one episode measured.

    Attributes:
        seed: the reset seed.
        steps: control steps taken; simulated_s: their time [s]; wall_s: wall-clock [s], the
            policy included.
        success / failure: the environment's verdict ("none", "fall", "servo_off", ...).
        truncated: the time limit ended it.
        start_level / end_level: the lower foot's level at the start and the end (0 floor, i
            rung i; the last known one while a foot is in the air).
        rungs_climbed: levels the feet gained (descending: lost), at least 0.
        seconds_per_rung: simulated seconds per rung climbed (None without a rung).
        grasp_losses: grasps that ended while their clamp was commanded shut, for at least
            GRASP_LOSS_MIN_S (a bar moving in the clamp's gap may leave the cavity for a tick).
        servo_offs: servos the protection switched off; servo_off_joints: their joint names.
        peak_torque_fraction: the largest |torque| / limit of any body joint (clamps aside).
        energy_j: mechanical work of the servos, the integral of sum |tau qdot| [J].
        episode_return: the sum of rewards.
        policy_failure: why the policy stopped, if it says (the expert's safe hold; "reset: ..."
            when it could not start, e.g. no plan for the ladder: the episode has no step).
        policy_state: the state the policy was in at the end, if it says (its ``state_name``
            attribute: the expert's climbing state), where a failure happened.
        ladder: the episode's ladder (its to_dict()).
    """

    seed: int | None
    steps: int = 0
    simulated_s: float = 0.0
    wall_s: float = 0.0
    success: bool = False
    failure: str = "none"
    truncated: bool = False
    start_level: int = 0
    end_level: int = 0
    rungs_climbed: int = 0
    seconds_per_rung: float | None = None
    grasp_losses: int = 0
    servo_offs: int = 0
    servo_off_joints: tuple[str, ...] = ()
    peak_torque_fraction: float = 0.0
    energy_j: float = 0.0
    episode_return: float = 0.0
    policy_failure: str = ""
    policy_state: str = ""
    ladder: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.simulated_s / self.wall_s if self.wall_s > 0 else float("inf")

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["real_time_factor"] = self.real_time_factor
        return data


StepCallback = Callable[[int, np.ndarray, np.ndarray, float, bool, bool, dict], None]


def run_episode(env, policy: Policy, seed: int | None, *, options: dict | None = None,
                max_steps: int | None = None, on_step: StepCallback | None = None,
                progress: Callable[[int], None] | None = None,
                linger_after_policy_failure_s: float | None = None) -> EpisodeResult:
    """Resets ``env`` with ``seed``, runs ``policy`` until the episode ends (or ``max_steps``),
    and measures it.

    Args:
        on_step: called after each step with (step, action, observation, reward, terminated,
            truncated, info).
        progress: called with the number of steps just taken (a progress bar's update).
        linger_after_policy_failure_s: end the episode this long after the policy reports a
            failure (its ``failure`` attribute: the expert holding its contacts for good);
            None runs on to the environment's end.
    """
    sim = env.unwrapped
    obs, info = env.reset(seed=seed, options=options)
    result = EpisodeResult(seed=seed, ladder=info["ladder"].to_dict())
    try:
        policy.reset(obs, info)
    except LadderClimbError as error:  # the expert found no plan for this ladder, say
        result.policy_failure = f"reset: {type(error).__name__}: {error}"
        return result
    start_level = feet_level(info)
    result.start_level = start_level if start_level is not None else 0
    last_level = result.start_level
    descending = sim.task.target_level(info["ladder"]) < result.start_level
    limit = sim.model.actuator_forcerange[:, 1]
    jaws = np.array([sim.model.actuator(name).id for name in GRIPPER_JOINTS])  # right, left
    body = np.setdiff1d(np.arange(sim.model.nu), jaws)
    # A shut clamp's servo target is below its jaw stop (it presses against the stop).
    jaw_stops = sim.model.jnt_range[sim.model.actuator_trnid[jaws, 0], 0]
    held = {hand: bool(info["grasping"][hand]) for hand in HANDS}  # a grasp not lost yet
    gone_since: dict[str, float] = {}
    started = time.perf_counter()
    terminated = truncated = False
    gave_up_at_s = None
    while not (terminated or truncated):
        action = policy.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        result.steps += 1
        result.episode_return += float(reward)
        force = sim.data.actuator_force
        result.peak_torque_fraction = max(result.peak_torque_fraction,
                                          float(np.max(np.abs(force[body]) / limit[body])))
        result.energy_j += float(np.sum(np.abs(force * sim.data.actuator_velocity))) * sim.dt
        for index, hand in enumerate(HANDS):
            commanded_shut = sim.data.ctrl[jaws[index]] < jaw_stops[index]
            if info["grasping"][hand] or not commanded_shut:
                gone_since.pop(hand, None)
                held[hand] = bool(info["grasping"][hand])
            elif held[hand]:
                since = gone_since.setdefault(hand, info["time"])
                if info["time"] - since >= GRASP_LOSS_MIN_S:
                    result.grasp_losses += 1
                    held[hand] = False
        level = feet_level(info)
        last_level = level if level is not None else last_level
        if on_step is not None:
            on_step(result.steps, action, obs, reward, terminated, truncated, info)
        if progress is not None:
            progress(1)
        if max_steps is not None and result.steps >= max_steps:
            break
        if linger_after_policy_failure_s is not None and getattr(policy, "failure", ""):
            gave_up_at_s = info["time"] if gave_up_at_s is None else gave_up_at_s
            if info["time"] - gave_up_at_s >= linger_after_policy_failure_s:
                break
    result.wall_s = time.perf_counter() - started
    result.simulated_s = result.steps * sim.dt
    result.success = bool(info["is_success"])
    result.failure = info["failure"]
    result.truncated = bool(truncated)
    result.servo_off_joints = tuple(info["servo_off_joints"])
    result.servo_offs = len(result.servo_off_joints)
    result.end_level = last_level
    gained = result.start_level - last_level if descending else last_level - result.start_level
    result.rungs_climbed = max(0, int(gained))
    if result.rungs_climbed > 0:
        result.seconds_per_rung = result.simulated_s / result.rungs_climbed
    result.policy_failure = getattr(policy, "failure", "") or ""
    result.policy_state = str(getattr(policy, "state_name", "") or "")
    return result
