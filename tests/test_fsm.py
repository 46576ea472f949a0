"""The expert's state machine: states start, run until done and tear down once each, their
output picks the next state, and the log records every state entered with its times."""

import pytest

from expert.fsm import DONE, State, StateMachine
from models.errors import ControllerError


class Counting(State):
    def __init__(self, name: str, ticks: int, output: str = DONE) -> None:
        self.name, self.ticks, self._output = name, ticks, output
        self.calls = {"start": 0, "run": 0, "teardown": 0}

    def start(self, context, sensed):
        self.calls["start"] += 1

    def run(self, context, sensed):
        self.calls["run"] += 1
        return self.calls["run"] >= self.ticks

    def teardown(self, context):
        self.calls["teardown"] += 1

    def output(self):
        return self._output


def test_states_run_in_turn_and_are_logged():
    first, second, fallback = Counting("a", 3), Counting("b", 2, "failed: x"), Counting("c", 1)
    following = {("a", DONE): second, ("b", "failed: x"): fallback}
    machine = StateMachine(lambda state, output: following.get((state.name, output)))
    machine.begin(first)
    time_s = 0.0
    while not machine.finished:
        machine.tick(None, {}, time_s)
        time_s += 0.005
        assert time_s < 1.0
    assert [(r.name, r.output) for r in machine.log] == [("a", DONE), ("b", "failed: x"),
                                                          ("c", DONE)]
    assert machine.log[0].start_s == 0.0 and machine.log[0].end_s == pytest.approx(0.01)
    assert machine.log[1].start_s == pytest.approx(0.015)
    for state, ticks in ((first, 3), (second, 2), (fallback, 1)):
        assert state.calls == {"start": 1, "run": ticks, "teardown": 1}


def test_only_states_can_begin():
    machine = StateMachine(lambda state, output: None)
    with pytest.raises(ControllerError, match="State objects"):
        machine.begin("not a state")
