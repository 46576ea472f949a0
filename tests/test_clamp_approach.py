"""A clamp's approach to its bar (expert/climbing_states.py: Approach): a push back along the
approach confirms the bar on the palm only when the sensed clamp is at the mouth, within the
cavity's half width of its goal along the cavity's width (the clamp frame's x). A wall striking
the bar outside the mouth pushes back too; confirmed there, the jaw would shut beside the bar.
Measured in LadderClimb-v0: the rung 53-58 mm across the mouth and 41 mm short of the cavity,
after an approach that came in aslant; the clamp then came off the rung as it was loaded."""

from types import SimpleNamespace

import numpy as np
import pytest

from expert import climbing_states
from expert.climbing_states import (
    HAND_MOUTH_HALF_WIDTH_M,
    HAND_OVERSHOOT_M,
    HAND_RETRY_OVERSHOOT_STEP_M,
    Approach,
    BackOff,
)
from expert.fsm import DONE
from expert.plan import PlannedContact
from expert.plan_execution import PlanExecution
from expert.robot_model import RobotModel
from expert.tasks import FrameOrientationTask, FramePositionTask

DT = 0.005
GOAL = np.array([0.30, -0.24, 1.30])  # [m] the planned clamp placement, world; its frame's
# axes are the world's: x across the cavity's mouth, z along it
MOUTH_AXIS_START = GOAL + np.array([0.0, 0.0, -0.10])  # the approach start, below the bar


@pytest.fixture(scope="module")
def robot():
    return RobotModel.load()


def planned_clamp() -> PlannedContact:
    placement = np.eye(4)
    placement[:3, 3] = GOAL
    zeros = np.zeros((1, 3))
    return PlannedContact("right_hand", "rung_5", "clamp_on_bar", "cylindrical", "r_gripper",
                          zeros, zeros, zeros, placement, 0.8)


class StrikingContext(SimpleNamespace):
    """The part of a ClimbContext an approach reads. The sensed clamp starts at ``start`` and
    follows its position target along the straight approach, offset by ``lag_m`` (an arm
    that cannot come closer sideways), until ``strike_m`` [m] from its goal along the path:
    there it strikes something and stops, and feels a 30 N push back along the approach. The
    model's clamp (without the lag) stops ``reach_m`` past the goal too: the arm's reach."""

    def __init__(self, robot, start, lag_m, strike_m, reach_m=np.inf) -> None:
        self.start = np.asarray(start, dtype=float)
        path = GOAL - self.start
        self.length = float(np.linalg.norm(path))
        self.direction = path / self.length
        tasks = (FramePositionTask(robot, "r_gripper", self.start, weight=1000.0,
                                   stiffness=30.0),
                 FrameOrientationTask(robot, "r_gripper", np.eye(3), weight=5.0,
                                      stiffness=30.0))
        super().__init__(limb_tasks={"right_hand": tasks}, controller=SimpleNamespace(dt=DT),
                         exempt=[], lag=np.asarray(lag_m, dtype=float), stop=self.length - strike_m,
                         reach=self.length + reach_m)

    def limb_task(self, limb, frame):
        return self.limb_tasks[limb]

    def refresh_collision_pairs(self) -> None:
        pass

    def model_target(self, limb, frame, world_point, sensed):
        return np.asarray(world_point, dtype=float)

    def _travelled(self) -> float:
        target = self.limb_tasks["right_hand"][0].target
        return min(float((target - self.start) @ self.direction), self.stop, self.reach)

    def frame_placement(self, frame):
        """The model's clamp: on the path, as far as the target, the bar and the arm allow."""
        return SimpleNamespace(translation=self.start + self._travelled() * self.direction)

    def sensed_frame_position(self, frame, sensed):
        return self.start + self._travelled() * self.direction + self.lag

    def external_force(self, limb, sensed):
        struck = self._travelled() >= self.stop - 1e-9
        return -30.0 * self.direction if struck else np.zeros(3)


def run_approach(robot, start=MOUTH_AXIS_START, lag_m=(0.0, 0.0, 0.0), strike_m=0.02,
                 reach_m=np.inf, approach: Approach | None = None) -> tuple[Approach, float]:
    """Runs ``approach`` (a fresh one if None) to its end in a StrikingContext."""
    context = StrikingContext(robot, start, lag_m, strike_m, reach_m)
    if approach is None:
        approach = Approach("right_hand", planned_clamp())
    approach.start(context, {})
    for tick in range(1, 20_000):
        if approach.run(context, {}):
            return approach, tick * DT
    raise AssertionError("the approach never ended")


def test_the_palm_on_the_bar_at_the_mouth_confirms_the_approach(robot):
    approach, ended_s = run_approach(robot, lag_m=(0.005, 0.0, 0.0))
    assert approach.output() == DONE
    # At 0.05 m/s the clamp strikes after 1.6 s; the push holds 0.05 s before it counts.
    assert ended_s == pytest.approx(1.6 + 0.05, abs=0.05)


def test_a_wall_striking_the_bar_beside_the_path_does_not(robot):
    """The clamp lags 58 mm sideways of a path along the mouth's axis."""
    assert 0.058 > HAND_MOUTH_HALF_WIDTH_M
    approach, ended_s = run_approach(robot, lag_m=(0.058, 0.0, 0.0))
    assert approach.output() == "clamp_blocked: right_hand struck its bar 58 mm across the mouth"
    # It stops on the strike (the plan execution then backs off and approaches again) rather
    # than pushing on until its timeout (the path, its overshoot and 2 s more: over 3.6 s).
    assert ended_s < 2.5


def test_a_wall_striking_the_bar_on_an_aslant_path_does_not(robot, monkeypatch):
    """The approach starts 45 mm off the mouth's axis and the clamp follows its straight path
    exactly; it strikes the bar 58 mm across the mouth and 41 mm short of the cavity. Across
    the approach's own direction it is on its path, so only the cavity's width tells."""
    struck_at = np.array([0.058, 0.0, -0.041])  # [m] from the goal
    start = GOAL + struck_at * (0.10 / 0.041)  # the same line, 0.10 m below the goal
    strike_m = float(np.linalg.norm(struck_at))
    approach, _ = run_approach(robot, start=start, strike_m=strike_m)
    assert approach.output() == "clamp_blocked: right_hand struck its bar 58 mm across the mouth"
    # Without the mouth check the push would have confirmed it: the false grasp.
    monkeypatch.setattr(climbing_states, "HAND_MOUTH_HALF_WIDTH_M", np.inf)
    approach, ended_s = run_approach(robot, start=start, strike_m=strike_m)
    assert approach.output() == DONE and ended_s < 3.0


def retry_budget() -> SimpleNamespace:
    """What PlanExecution._retry reads of its execution: three grasp retries, none spent."""
    return SimpleNamespace(grasp_retries=3, _retries_left={})


def test_a_retried_approach_goes_further_after_stopping_short_untouched(robot):
    """The sensed clamp passes its goal 12 mm aside (along the rung: an arm that cannot come
    closer), and the real bar is 55 mm past the planned placement along the path (the sensed
    clamp centimetres ahead of the real one: the default ladder, seed 0). The first approach
    stops short of it, untouched; the plan execution's retry goes further and finds it."""
    lag_m, strike_m = (0.0, 0.012, 0.0), -0.055
    first, _ = run_approach(robot, lag_m=lag_m, strike_m=strike_m)
    assert first.output().startswith("clamp_blocked: right_hand ") and not first.struck
    assert "0 N on it" in first.output()
    attempts = retry_budget()
    retried = first
    for attempt in range(1, 4):
        back_off, retried = PlanExecution._retry(attempts, retried, retried.output())
        assert isinstance(back_off, BackOff)
        assert retried.overshoot == pytest.approx(
            HAND_OVERSHOOT_M + attempt * HAND_RETRY_OVERSHOOT_STEP_M)
        run_approach(robot, lag_m=lag_m, strike_m=strike_m, approach=retried)
        if retried.output() == DONE:
            break
    assert retried.output() == DONE and attempt == 2  # 0.07 m past: beyond the bar at 55 mm
    # An arm at its reach (the model's clamp 30 mm short of its target: tasks-v0 seed 1002)
    # is not sent further: a farther target would only stretch it.
    blocked, _ = run_approach(robot, lag_m=lag_m, strike_m=strike_m, reach_m=0.0)
    assert blocked.output().startswith("clamp_blocked") and not blocked.struck
    assert blocked.model_shortfall_m == pytest.approx(HAND_OVERSHOOT_M, abs=1e-3)
    _, again = PlanExecution._retry(retry_budget(), blocked, blocked.output())
    assert again.overshoot == HAND_OVERSHOOT_M
    # A clamp that struck its bar across the mouth is not sent further on its retry.
    struck, _ = run_approach(robot, lag_m=(0.058, 0.0, 0.0))
    assert struck.struck
    _, again = PlanExecution._retry(retry_budget(), struck, struck.output())
    assert again.overshoot == HAND_OVERSHOOT_M
