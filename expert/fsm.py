"""A small finite-state machine for the expert (seed paper, II; the interface of mc_rtc's
``fsm::State``): a state starts, runs once per control tick until it is done, tears down, and
its output picks the next state. The machine logs every state entered, with its start and end
time and its output.

States change the controller's tasks and contacts on-line; the machine itself knows nothing of
climbing (see :mod:`expert.climbing_states`).
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from models.errors import ControllerError

DONE = "done"  # the output of a state that did what it was for


@dataclass
class StateRecord:
    """One state entered: its name, start and end time [s] and output ("" while running)."""

    name: str
    start_s: float
    end_s: float | None = None
    output: str = ""


class State(abc.ABC):
    """One state. Subclasses implement :meth:`run` and may extend the others.

    ``context`` is what the states share (the controller, its core tasks, the plan); ``sensed``
    is the tick's observation by field (``Controller.parse``).
    """

    name: str = "state"

    def start(self, context: Any, sensed: dict) -> None:
        """Called once, on the tick the state is entered (before :meth:`run`)."""

    @abc.abstractmethod
    def run(self, context: Any, sensed: dict) -> bool:
        """One control tick, before the controller's QP; True when the state is done."""

    def teardown(self, context: Any) -> None:
        """Called once, when the state is left."""

    def output(self) -> str:
        """What the state ended with (:data:`DONE`, or a reason it failed); picks the next
        state."""
        return DONE


@dataclass
class StateMachine:
    """Runs states one after another.

    Args:
        next_state: given the state just left and its output, the state to enter next, or None
            to stop (the machine is then finished).
    """

    next_state: Callable[[State, str], State | None]
    log: list[StateRecord] = field(default_factory=list)
    current: State | None = None
    _started: bool = False

    def begin(self, state: State) -> None:
        if not isinstance(state, State):
            raise ControllerError(f"a state machine runs State objects, got {state!r}")
        self.current, self._started = state, False

    @property
    def finished(self) -> bool:
        return self.current is None

    def tick(self, context: Any, sensed: dict, time_s: float) -> None:
        """Runs the current state for one tick; at most one state change per tick."""
        state = self.current
        if state is None:
            return
        if not self._started:
            self.log.append(StateRecord(state.name, time_s))
            state.start(context, sensed)
            self._started = True
        if state.run(context, sensed):
            state.teardown(context)
            output = state.output()
            record = self.log[-1]
            record.end_s, record.output = time_s, output
            following = self.next_state(state, output)
            self.current, self._started = following, False
