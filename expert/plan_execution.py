"""Carrying out a plan, stance after stance, in closed loop: the climbing states
(:mod:`expert.climbing_states`) run by the state machine (:mod:`expert.fsm`) beside the
whole-body controller, one control tick per observation.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from expert.climbing_states import ClimbContext, SafeHold, change_states
from expert.controller import Controller
from expert.fsm import DONE, State, StateMachine, StateRecord
from expert.plan import Plan
from models.errors import ControllerError


class PlanExecution:
    """Moves the robot from stance ``start`` of ``plan`` (where it is now) to stance ``stop``.

    A primitive that fails (its output is not :data:`expert.fsm.DONE`) sends the robot to
    :class:`~expert.climbing_states.SafeHold`, holding its remaining contacts; ``failure``
    then names the reason.

    Args:
        plan: the plan; ``start`` / ``stop``: stance indices, ``start < stop``.
        observation: the observation at the start (the robot in stance ``start``).
        controller: the controller to drive (a new one if None).
    """

    def __init__(self, plan: Plan, start: int, stop: int, observation: np.ndarray,
                 controller: Controller | None = None) -> None:
        if not 0 <= start < stop < len(plan.stances):
            raise ControllerError(f"plan execution from stance {start} to {stop}: the plan "
                                  f"has stances 0 to {len(plan.stances) - 1}, start < stop")
        self.controller = controller or Controller()
        self.context = ClimbContext.on_planned_stance(self.controller, plan, start, observation)
        self.queue: deque[State] = deque(state for index in range(start + 1, stop + 1)
                                         for state in change_states(plan, index))
        self.failure = ""
        self.machine = StateMachine(self._next_state)
        self.machine.begin(self.queue.popleft())

    def _next_state(self, state: State, output: str) -> State | None:
        if output != DONE:
            self.failure = f"{state.name}: {output}"
            return SafeHold(self.failure)
        return self.queue.popleft() if self.queue else None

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
        self.machine.tick(self.context, sensed, self.context.time_s)
        self.context.feet_force_feedback(sensed)
        action = self.controller.step(observation, sensed)
        self.context.time_s += self.controller.dt
        return action
