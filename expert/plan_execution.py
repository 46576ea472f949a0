"""Carrying out a plan, stance after stance, in closed loop: the climbing states
(:mod:`expert.climbing_states`) run by the state machine (:mod:`expert.fsm`) beside the
whole-body controller, one control tick per observation.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from expert.climbing_states import (
    HAND_RETRY_MAX_MODEL_SHORTFALL_M,
    HAND_RETRY_OVERSHOOT_STEP_M,
    Approach,
    BackOff,
    ClimbContext,
    OpenClamp,
    Regrasp,
    SafeHold,
    ShutClamp,
    Transfer,
    change_states,
)
from expert.controller import Controller
from expert.fsm import DONE, State, StateMachine, StateRecord
from expert.online_postures import OnlinePostures
from expert.plan import Plan
from models.errors import ControllerError


class PlanExecution:
    """Moves the robot from stance ``start`` of ``plan`` (where it is now) to stance ``stop``.

    A grasp that does not confirm (the shut jaw short of its stop), or a clamp's approach
    blocked short of its bar, is retried up to ``grasp_retries`` times per grasp: re-open,
    back off, approach again (and shut); an approach that stopped short of its bar untouched
    (its model's clamp at its target: not the arm's reach) goes HAND_RETRY_OVERSHOOT_STEP_M
    further past its placement each time. A held clamp that opens during another limb's
    transfer stops the transfer; it is shut again and confirmed (``Regrasp``) before the
    transfer goes on from where it stopped, up to ``grasp_retries`` times per clamp. Any other
    primitive that fails (its output is not :data:`expert.fsm.DONE`), or a grasp out of
    retries, sends the robot to :class:`~expert.climbing_states.SafeHold`, holding its
    remaining contacts; ``failure`` then names the reason, and ``retries`` lists the retried
    failures.

    Args:
        plan: the plan; ``start`` / ``stop``: stance indices, ``start < stop``.
        observation: the observation at the start (the robot in stance ``start``).
        controller: the controller to drive (a new one if None).
        grasp_retries: retries of one grasp before giving up.
        online_postures: solves each shift's planned posture again for the contacts where
            the controller holds them (None: the shifts go to the plan's postures).
        swing_postures: solves the posture of a sole's transfer at its waypoints (None: the
            body goes straight to the plan's posture while the sole is carried).
        reanchor_model: before each contact is made, turn the controller's model about its
            held soles onto the robot's sensed attitude (:mod:`expert.model_reanchoring`).
        localize_from_clamps: the sensed kinematics moved so that the clamps held on rungs
            hold their bars in their cavities (:mod:`expert.clamp_localization`).
        estimate_ankle_stiffness: estimate the ankle bushes' stiffness from the soles held on
            level ground, for the sensed kinematics (:mod:`expert.ankle_stiffness_estimation`;
            False: the nominal stiffness throughout).
    """

    def __init__(self, plan: Plan, start: int, stop: int, observation: np.ndarray,
                 controller: Controller | None = None, grasp_retries: int = 2,
                 online_postures: OnlinePostures | None = None,
                 swing_postures: OnlinePostures | None = None,
                 reanchor_model: bool = True, localize_from_clamps: bool = True,
                 estimate_ankle_stiffness: bool = True) -> None:
        if not 0 <= start < stop < len(plan.stances):
            raise ControllerError(f"plan execution from stance {start} to {stop}: the plan "
                                  f"has stances 0 to {len(plan.stances) - 1}, start < stop")
        self.controller = controller or Controller()
        self.context = ClimbContext.on_planned_stance(self.controller, plan, start, observation)
        self.context.online_postures = online_postures
        self.context.swing_postures = swing_postures
        self.context.reanchor = reanchor_model
        self.context.localize_from_clamps = localize_from_clamps
        self.estimate_ankle_stiffness = estimate_ankle_stiffness
        self.queue: deque[State] = deque(state for index in range(start + 1, stop + 1)
                                         for state in change_states(plan, index))
        self.failure = ""
        self.grasp_retries = grasp_retries
        self.retries: list[str] = []  # "state: output" of each failure retried
        self._retries_left: dict[str, int] = {}
        self.machine = StateMachine(self._next_state)
        self.machine.begin(self.queue.popleft())

    def _next_state(self, state: State, output: str) -> State | None:
        if output != DONE:
            retry = self._retry(state, output)
            if retry:
                self.retries.append(f"{state.name}: {output}")
                self.queue.extendleft(reversed(retry))
            else:
                self.failure = f"{state.name}: {output}"
                return SafeHold(self.failure)
        elif isinstance(state, ShutClamp):
            self._retries_left.pop(state.limb, None)  # the grasp holds: a fresh budget next
        return self.queue.popleft() if self.queue else None

    def _retry(self, state: State, output: str) -> list[State]:
        """The states that retry a failed grasp, or re-establish one lost during a transfer
        before the transfer goes on from where it stopped (empty: no retry)."""
        if isinstance(state, Transfer) and output.startswith("grasp_lost"):
            key = f"lost:{state.lost_limb}"
            left = self._retries_left.get(key, self.grasp_retries)
            if left <= 0:
                return []
            self._retries_left[key] = left - 1
            return [Regrasp(state.lost_limb),
                    Transfer(state.limb, state.source, state.target, state.body_posture)]
        grasp_failed = isinstance(state, ShutClamp) and output.startswith("grasp_unconfirmed")
        approach_blocked = (isinstance(state, Approach) and state.is_hand
                            and output.startswith("clamp_blocked"))
        if not (grasp_failed or approach_blocked):
            return []
        left = self._retries_left.get(state.limb, self.grasp_retries)
        if left <= 0:
            return []
        self._retries_left[state.limb] = left - 1
        target = state.target
        overshoot_m = None
        if (approach_blocked and not state.struck
                and state.model_shortfall_m <= HAND_RETRY_MAX_MODEL_SHORTFALL_M):
            overshoot_m = state.overshoot + HAND_RETRY_OVERSHOOT_STEP_M  # the bar is further on
        again = [BackOff(state.limb, target), Approach(state.limb, target, overshoot_m=overshoot_m)]
        if grasp_failed:
            # Back to the jaw angle it approached with: opened wider, the lip would sweep
            # through the bar it failed to close on.
            return [OpenClamp(state.limb, open_rad=state.jaw_before_rad), *again,
                    ShutClamp(state.limb, target)]
        return again

    @property
    def finished(self) -> bool:
        """True once every state is done (not when stopped in a safe hold)."""
        return self.machine.finished

    @property
    def log(self) -> list[StateRecord]:
        return self.machine.log

    def act(self, observation: np.ndarray) -> np.ndarray:
        """One control tick: the action for ``observation``. After the last state the
        controller holds the final stance."""
        sensed = self.controller.parse(observation)
        if self.estimate_ankle_stiffness:
            self.context.observe_level_soles(sensed)
        self.machine.tick(self.context, sensed, self.context.time_s)
        self.context.feet_force_feedback(sensed)
        action = self.controller.step(observation, sensed)
        self.context.time_s += self.controller.dt
        return action
