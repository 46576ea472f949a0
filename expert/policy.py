"""The expert as a policy of the suite: ``ExpertPolicy(env)``, then ``reset(obs, info)`` and
``act(obs) -> action`` each step.

At reset it plans from the known ladder (``info["ladder"]``, the model the robot's operators
have) and the known gripper preset, then runs closed loop on observations only: the climbing
states (:mod:`expert.plan_execution`) beside the whole-body QP. It never reads the simulator's
state.

:data:`EXPERT_CONFIGS` maps every registered environment id to how the expert solves it.
Plans are cached per (ladder, gripper, configuration): an evaluation over the same ladder plans
once, and a ladder the planner cannot do fails at once after its first try.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from expert.climbing_pattern import descending_sequence, resolve_pattern
from expert.constraints import JawTorqueConstraint
from expert.controller import Controller
from expert.ladder_localization import LocatedStance, locate_on_ladder
from expert.online_postures import OnlinePostures
from expert.plan import Plan
from expert.plan_execution import PlanExecution
from expert.plan_process import plan_climb_in_fresh_process, plan_stances_in_fresh_process
from expert.planner import InfeasibilityReport, PlannerSettings, plan_climb, plan_stances
from expert.robot_model import RobotModel
from expert.servo_sag import ServoSagFeedForward
from ladder_env.files import write_atomically
from models.errors import ControllerError, PlanInfeasibleError, PlanningBudgetError, PlanningError
from models.ladder_spec import LadderSpec
from models.stance_geometry import descend_start_foot_rung

ALLOWED_DIRECTIONS = ("up", "down")
EXPERT_PLANNING_BUDGET = 5000  # SQP iterations per plan
# Part of every PlanCache key: bump it when a code change alters the plans for the same
# inputs, so that plans cached on disk by an older version are not reused (2: the soles on the
# rungs stand nearly under the clamps, models.stance_geometry.climbing_foot_half_spacing; 3: a
# held clamp's turn about its bar costs PostureWeights.held_turn; 4: a sole keeps
# expert.stance_problem.SOLE_STRINGER_CLEARANCE_M from the stringers; 5: the hands grasp, from
# the floor, a rung both clamps reach, expert.planner._grasp_rung_from_the_floor; 6: a clamp
# on a square or flat rung turns only where the rung fits its cavity, ContactTarget.fit_turns;
# 7: the floor is a shape the postures keep clear of, a lifted sole rests on its surface at
# most, expert.stance_problem.clearance_pairs; 8: with no pattern asked for, the planner falls
# back on the next of expert.climbing_pattern.candidate_patterns where the ladder's default
# gives no plan, so a failure cached before may now have a plan; 9 went to the knees kept out
# of the rung gaps, reverted; 10: the hands may grasp from the floor a rung up to 1.5 m high,
# expert.climbing_pattern.GRASP_HEIGHT_RANGE_M).
PLAN_REVISION = 10
STANDING_COM_CENTERING = 1000.0  # per m^2 (the planner's default: 100)
# per rad^2 of a held clamp's turn about its bar (the planner's default: 0, free within
# planner.HELD_TURN_RAD). Free, the posture generator swung the mount's left clamp 1 rad and
# back between consecutive postures and turned it 1.36 rad as the right hand first left the
# ladder; following such turns drove wrist servos to their limits.
HELD_TURN_WEIGHT = 10.0
# Climbing down, a new grasp's clamp faces the robot within this [rad] of horizontal
# (PlannerSettings.clamp_turn_rad; the grasps from the floor keep as much): the hand comes
# down behind the ladder and takes its bar from behind, not from below it.
DESCENT_CLAMP_TURN_RAD = 0.8

# The swing postures' weight per rad^2 of a joint inside the band at its limits. Without it
# the step of tasks-v0's climb seed 1006 (firm) asked the right hip pitch for -2.18 rad of its
# -2.182 limit; the QP settled against its limits and the sole stopped 40 mm short. With it
# a test step spends a quarter of the time near the limits (tests/test_swing_postures.py); the
# climb's firm seeds 1000-1019 climbed 5 of 20 with it and without (1.80 rungs against 1.65,
# 1 grasp loss against 6; the same plans, see the README).
SWING_JOINT_LIMIT_MARGIN = 100.0


def _climbing_planner() -> PlannerSettings:
    """The planner as the expert runs it: standing postures with the CoM drawn hard over the
    soles (the compliant robot leans on its clamps less), held clamps kept near where they
    were held (HELD_TURN_WEIGHT), clamps grasped from the floor
    anywhere on their side of the rung first (the widest grasp twists the chest least: the
    model's clamp lies in its forearm's plane, and the shoulder roll keeps each elbow at least
    0.237 m from the chest's mid-plane), within the expert's planning budget."""
    defaults = PlannerSettings()
    return PlannerSettings(
        weights=replace(defaults.weights, com_centering=STANDING_COM_CENTERING,
                        held_turn=HELD_TURN_WEIGHT),
        strategies=tuple(sorted(defaults.strategies,
                                key=lambda strategy: strategy.standing_hand_band is not None)),
        max_total_iterations=EXPERT_PLANNING_BUDGET)


@dataclass(frozen=True)
class ExpertConfig:
    """How the expert solves one environment.

    Attributes:
        direction: "up" (climb from the floor) or "down" (the reverse plan, to the floor).
        to_landing: the plan ends on the ladder's landing (the hands still on the rungs).
        pattern: the climbing pattern's name (None: the ladder's default pattern).
        planner: the planner's settings (default: ``_climbing_planner()``). Its budget of SQP
            iterations stops a ladder the planner cannot do in minutes, not the hours a full
            search may take (a plan of the iso14122 climb to rung 6 takes about 800).
        plan_in_fresh_process: plan in a new interpreter (:mod:`expert.plan_process`), as
            isolated from the process as a plan can be; False plans in this process (2 s
            faster; with proxsuite's generic build the same plan, bit for bit).
        replan_online: each shift of the posture goes to the planned posture solved again
            for the contacts where the controller holds them
            (:class:`expert.online_postures.OnlinePostures`); False (the default): to the
            plan's. On the default climb's first hand change it halves the model's distance
            from its targets (rms 0.22 to 0.12 rad), but it has not raised the success rate
            yet (see the README).
        swing_postures: while a sole is carried, the body goes first to the posture of the
            change solved on-line with the sole at its path's waypoints
            (:meth:`expert.online_postures.OnlinePostures.swing_posture`), then to the
            plan's; False: straight to the plan's.
        swing_joint_limit_margin: the swing postures' weight per rad^2 of a joint's depth
            inside the 0.1 rad band at its limits (:class:`expert.online_postures.
            OnlinePostures`); 0: none, as in the plan.
        sag_feedforward: the body servos' targets lead the model's angles by the angle
            each servo gives up under the QP's joint torque
            (:class:`expert.servo_sag.ServoSagFeedForward`); False: the model's angles.
        jaw_torque_fraction: the QP loads each held clamp's jaw with at most this share of
            the gripper preset's jaw torque limit
            (:class:`expert.constraints.JawTorqueConstraint`); None (the default): no bound.
        reanchor_model: before each contact is made, the controller's model is turned about
            its held soles onto the robot's sensed attitude (:mod:`expert.model_reanchoring`);
            False: the model keeps the attitude it integrated (the default climb then stopped
            at its first step to rung 2, the model's waist 0.10 rad off the real one).
        localize_from_clamps: the sensed kinematics (where the limbs' targets are taken from)
            is moved so that the clamps held on rungs hold their known bars in their cavities
            (:mod:`expert.clamp_localization`); False: it is placed at the held soles alone.
        estimate_ankle_stiffness: the ankle bushes' stiffness is estimated from the soles on
            level ground and read by the sensed kinematics
            (:mod:`expert.ankle_stiffness_estimation`); False: the nominal 5000 N m/rad.
    """

    direction: str = "up"
    to_landing: bool = False
    pattern: str | None = None
    planner: PlannerSettings = field(default_factory=_climbing_planner)
    plan_in_fresh_process: bool = True
    replan_online: bool = False
    swing_postures: bool = True
    swing_joint_limit_margin: float = SWING_JOINT_LIMIT_MARGIN
    sag_feedforward: bool = False
    jaw_torque_fraction: float | None = None
    reanchor_model: bool = True
    localize_from_clamps: bool = True
    estimate_ankle_stiffness: bool = True

    def __post_init__(self) -> None:
        if self.direction not in ALLOWED_DIRECTIONS:
            raise ControllerError(f"expert direction {self.direction!r}; allowed: "
                                  f"{ALLOWED_DIRECTIONS}")
        if not self.swing_joint_limit_margin >= 0:
            raise ControllerError(f"swing_joint_limit_margin {self.swing_joint_limit_margin!r}; "
                                  "allowed: a weight >= 0 per rad^2")
        if self.jaw_torque_fraction is not None and not 0 < self.jaw_torque_fraction <= 1:
            raise ControllerError(f"jaw_torque_fraction {self.jaw_torque_fraction!r}; allowed: "
                                  "None or a share in (0, 1]")


# ExpertConfig's fields that shape how a plan is run, not the plan: left out of the plans' keys
# (PlanCache.key), so that one plan serves every way of running it.
EXECUTION_ONLY_FIELDS = ("replan_online", "swing_postures", "swing_joint_limit_margin",
                         "sag_feedforward", "jaw_torque_fraction", "reanchor_model",
                         "localize_from_clamps", "estimate_ankle_stiffness")


# Every registered id (ladder_env.ENV_IDS); the target rung comes from the environment's task.
EXPERT_CONFIGS: dict[str, ExpertConfig] = {
    "LadderClimb-v0": ExpertConfig(),
    "LadderMount-v0": ExpertConfig(),
    # With swing postures the descent's first step (the lower sole up beside the other) ends
    # in a body from which the left hand's unload timed out 238 N off at 27.1 s (firm, seed 0;
    # without them the first rung down is made by 48.2 s).
    # Re-anchored at each contact, the descent's left foot did not make its contact on
    # rung 4 (firm, seed 0: tests/test_expert_descent.py), which it makes without. Placed
    # from its clamps (offsets under 9 mm there), its left hand's unload from rung 9 timed out
    # 236 N off at 27.7 s, after the right hand's grasp of rung 8; without, it goes on.
    "LadderDescend-v0": ExpertConfig(direction="down", swing_postures=False,
                                     reanchor_model=False, localize_from_clamps=False),
    "LadderToScaffold-v0": ExpertConfig(to_landing=True),
    "InclinedLadderClimb-v0": ExpertConfig(to_landing=True),
}


def expert_config(env_id: str) -> ExpertConfig:
    """The expert's configuration for a registered environment id."""
    try:
        return EXPERT_CONFIGS[env_id]
    except KeyError:
        raise ControllerError(f"no expert configuration for environment {env_id!r}; "
                              f"known: {sorted(EXPERT_CONFIGS)}") from None


class PlanCache:
    """Plans by (ladder, jaw stop, target, configuration, PLAN_REVISION), in memory and
    optionally as JSON files in ``directory`` (shared by processes: each file is written
    atomically).

    It keeps the planner's failures too (:class:`PlanInfeasibleError`,
    :class:`PlanningBudgetError`: the planner is deterministic, the same inputs fail the
    same way), so that an evaluation does not spend minutes again on a ladder the planner
    could not do (the tasks-v0 climb's seeds 1001 and 1004: 4 to 5 minutes each). Other
    errors (a bad request, a planning process that crashed) are not kept."""

    def __init__(self, directory: str | Path | None = None) -> None:
        self.directory = Path(directory) if directory is not None else None
        self._plans: dict[str, Plan] = {}
        self._failures: dict[str, PlanInfeasibleError | PlanningBudgetError] = {}
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(ladder: LadderSpec, jaw_stop_rad: float, target_rung: int,
            config: ExpertConfig, start: LocatedStance | None = None) -> str:
        """The plan's key; ``start``: where a plan that starts on the ladder (the descent)
        starts, its stance and posture (to 1e-6 m and rad) part of the key."""
        planning = {name: value for name, value in dataclasses.asdict(config).items()
                    if name not in EXECUTION_ONLY_FIELDS}
        description = dict(ladder=ladder.to_dict(), jaw_stop_rad=float(jaw_stop_rad),
                           target_rung=int(target_rung), config=planning,
                           revision=PLAN_REVISION)
        if start is not None:
            description["start"] = dict(stance=start.stance.to_list(),
                                        q=np.round(start.q, 6).tolist())
        text = json.dumps(description, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:24]

    def get(self, key: str) -> Plan | None:
        """The plan stored under ``key``, or None; raises the planner's failure stored
        under it (:meth:`put_failure`) instead, if any."""
        if key not in self._plans and key not in self._failures and self.directory is not None:
            plan_file = self.directory / f"{key}.json"
            failure_file = self.directory / f"{key}.failure.json"
            if plan_file.exists():
                self._plans[key] = Plan.load(plan_file)
            elif failure_file.exists():
                self._failures[key] = _failure_from_dict(json.loads(failure_file.read_text()))
        if key in self._plans:
            self.hits += 1
            return self._plans[key]
        if key in self._failures:
            self.hits += 1
            raise self._failures[key]
        self.misses += 1
        return None

    def put(self, key: str, plan: Plan) -> None:
        self._plans[key] = plan
        if self.directory is not None:
            plan.save(self.directory / f"{key}.json")

    def put_failure(self, key: str, error: PlanInfeasibleError | PlanningBudgetError) -> None:
        """Keeps the planner's failure for ``key``: :meth:`get` raises it from now on."""
        self._failures[key] = error
        if self.directory is not None:
            text = json.dumps(_failure_to_dict(error), indent=1)
            write_atomically(self.directory / f"{key}.failure.json",
                             lambda path: path.write_text(text))


def _failure_to_dict(error: PlanInfeasibleError | PlanningBudgetError) -> dict[str, Any]:
    notes = list(getattr(error, "__notes__", []))  # the fallback patterns' failures
    if isinstance(error, PlanInfeasibleError):
        return {"type": "PlanInfeasibleError", "report": error.report.to_dict(), "notes": notes}
    return {"type": "PlanningBudgetError", "message": str(error), "notes": notes}


def _failure_from_dict(data: dict[str, Any]) -> PlanInfeasibleError | PlanningBudgetError:
    if data.get("type") == "PlanInfeasibleError":
        error = PlanInfeasibleError(InfeasibilityReport.from_dict(data["report"]))
    elif data.get("type") == "PlanningBudgetError":
        error = PlanningBudgetError(str(data["message"]))
    else:
        raise PlanningError(f"a cached planning failure of type {data.get('type')!r}; known: "
                            "'PlanInfeasibleError', 'PlanningBudgetError'")
    for note in data.get("notes", []):
        error.add_note(str(note))
    return error


class ExpertPolicy:
    """The seed paper's expert driving an environment of the suite.

    Args:
        env: a suite environment (wrapped or not): the expert takes from it what the robot's
            operators know, its task, its nominal gripper preset and, at each reset, the ladder
            model in ``info["ladder"]``.
        config: how to solve it (default: :data:`EXPERT_CONFIGS` for the env's id).
        plan_cache: plans shared between policies (default: a private in-memory cache).

    Raises:
        ControllerError: an environment without a registered id and no ``config``.
    """

    def __init__(self, env: Any, config: ExpertConfig | None = None,
                 plan_cache: PlanCache | None = None) -> None:
        unwrapped = env.unwrapped
        spec_id = env.spec.id if env.spec is not None else None
        if config is None:
            if spec_id is None:
                raise ControllerError("ExpertPolicy: the environment has no registered id; "
                                      "pass config=ExpertConfig(...)")
            config = expert_config(spec_id)
        self.env_id = spec_id
        self.config = config
        self.task = unwrapped.task
        self.jaw_stop_rad = float(unwrapped.options.gripper_preset.jaw_stop_rad)
        self.jaw_torque_limit_nm = unwrapped.options.gripper_preset.jaw_torque_limit_nm
        self.action_space = env.action_space
        self.plan_cache = plan_cache if plan_cache is not None else PlanCache()
        self.plan: Plan | None = None
        self.execution: PlanExecution | None = None
        self._robot = RobotModel.load()

    # -- planning -----------------------------------------------------------------------------
    def plan_for(self, ladder: LadderSpec, start: LocatedStance | None = None) -> Plan:
        """The plan of this environment's task on ``ladder`` (from the cache if planned); a
        descent's from ``start`` (:meth:`locate_start`), where the robot is on the ladder."""
        target = self.task.target_level(ladder)
        key = PlanCache.key(ladder, self.jaw_stop_rad, target, self.config, start)
        plan = self.plan_cache.get(key)  # raises a failure planned before
        if plan is None:
            try:
                plan = self._plan(ladder, target, start)
            except (PlanInfeasibleError, PlanningBudgetError) as error:
                self.plan_cache.put_failure(key, error)
                raise
            self.plan_cache.put(key, plan)
        return plan

    def locate_start(self, ladder: LadderSpec, observation: np.ndarray,
                     controller: Controller) -> LocatedStance:
        """Where the robot starts a descent: the stance it holds, found from its posture as
        ``controller`` senses it, on the known ladder
        (:func:`expert.ladder_localization.locate_on_ladder`), its lower foot on the task's
        start rung."""
        q_sensed = controller.sensed_posture(observation)
        return locate_on_ladder(self._robot, ladder, q_sensed, self.jaw_stop_rad,
                                descend_start_foot_rung(ladder))

    def _plan(self, ladder: LadderSpec, target_level: int,
              start: LocatedStance | None = None) -> Plan:
        kwargs = self.planning_request(ladder, target_level, start)
        if "stances" in kwargs:
            if self.config.plan_in_fresh_process:
                return plan_stances_in_fresh_process(ladder=ladder, **kwargs)
            return plan_stances(ladder, **kwargs)
        if self.config.plan_in_fresh_process:
            return plan_climb_in_fresh_process(ladder=ladder, **kwargs)
        return plan_climb(ladder, **kwargs)

    def planning_request(self, ladder: LadderSpec, target_level: int | None = None,
                         start: LocatedStance | None = None) -> dict:
        """The keyword arguments, but the ladder, of :func:`expert.planner.plan_climb` with
        which the expert plans this environment's task on ``ladder`` (to ``target_level``,
        by default the task's), or for a descent from ``start`` those of
        :func:`expert.planner.plan_stances` (:func:`expert.climbing_pattern.
        descending_sequence`: to the nearest stance of the climb, then the climb reversed).
        Raises PlanningError for a task it cannot plan."""
        config = self.config
        if target_level is None:
            target_level = self.task.target_level(ladder)
        if config.direction == "down":
            if start is None:
                raise PlanningError("a descent is planned from where the robot is on the "
                                    "ladder: pass start (ExpertPolicy.locate_start)")
            pattern = resolve_pattern(ladder, config.pattern)
            stances = descending_sequence(ladder, start.stance, pattern)
            settings = replace(config.planner, clamp_turn_rad=DESCENT_CLAMP_TURN_RAD)
            return {"stances": stances, "jaw_stop_rad": self.jaw_stop_rad, "direction": "down",
                    "pattern": pattern, "settings": settings, "q_start": start.q}
        to_landing = config.to_landing and ladder.landing
        if target_level > ladder.n_rungs and not to_landing:
            raise PlanningError(f"the task's target level {target_level} is the landing; "
                                f"ExpertConfig.to_landing is False")
        target_rung = None if to_landing else target_level
        # The environments start standing at half-sitting with the waist above the origin:
        # the plan's first stance holds the soles there.
        q_start = self._robot.half_sitting() if config.direction == "up" else None
        return {"jaw_stop_rad": self.jaw_stop_rad, "direction": config.direction,
                "pattern": config.pattern, "target_rung": target_rung,
                "to_landing": bool(to_landing), "settings": config.planner, "q_start": q_start}

    # -- the policy interface -----------------------------------------------------------------
    def reset(self, observation: np.ndarray, info: dict) -> None:
        """Plans for the episode's ladder and starts the plan's execution from its first
        stance (where every environment of the suite starts)."""
        ladder = info["ladder"]
        controller = Controller()
        if self.config.sag_feedforward:
            controller.sag_feedforward = ServoSagFeedForward(controller.robot.servo_of_body_joint,
                                                             controller.dt)
        if self.config.jaw_torque_fraction is not None:
            controller.qp.constraints.append(JawTorqueConstraint(
                self.jaw_torque_limit_nm, self.config.jaw_torque_fraction))
        start = (self.locate_start(ladder, observation, controller)
                 if self.config.direction == "down" else None)
        self.plan = self.plan_for(ladder, start)
        online = None
        if self.config.replan_online or self.config.swing_postures:
            online = OnlinePostures(self.plan.ladder, self.jaw_stop_rad, self.config.planner,
                                    self._robot,
                                    swing_joint_limit_margin=self.config.swing_joint_limit_margin)
        self.execution = PlanExecution(
            self.plan, 0, len(self.plan.stances) - 1, observation, controller=controller,
            online_postures=online if self.config.replan_online else None,
            swing_postures=online if self.config.swing_postures else None,
            reanchor_model=self.config.reanchor_model,
            localize_from_clamps=self.config.localize_from_clamps,
            estimate_ankle_stiffness=self.config.estimate_ankle_stiffness)

    def act(self, observation: np.ndarray) -> np.ndarray:
        """The action for ``observation`` (float32, in the environment's action space)."""
        if self.execution is None:
            raise ControllerError("ExpertPolicy.act before reset(observation, info)")
        action = self.execution.act(observation)
        return np.asarray(action, dtype=self.action_space.dtype)

    __call__ = act

    @property
    def state_name(self) -> str:
        """The climbing state running now ("" before reset, "finished" after the plan)."""
        if self.execution is None:
            return ""
        machine = self.execution.machine
        return "finished" if machine.finished else machine.current.name

    @property
    def failure(self) -> str:
        """Why the expert stopped in a safe hold ("" while it goes on)."""
        return self.execution.failure if self.execution is not None else ""
