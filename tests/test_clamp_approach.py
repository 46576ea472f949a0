"""A clamp's approach to its bar (expert/climbing_states.py: Approach): a push back along the
approach confirms the bar on the palm only when the sensed clamp is at the mouth, within the
cavity's half width of its goal across the approach. A wall striking the bar outside the mouth
pushes back too; confirmed there, the jaw would shut beside the bar (measured in
LadderClimb-v0: 58 mm across the mouth, after which the clamp came off the rung)."""

from types import SimpleNamespace

import numpy as np
import pytest

from expert.climbing_states import HAND_MOUTH_HALF_WIDTH_M, Approach
from expert.fsm import DONE
from expert.plan import PlannedContact
from expert.robot_model import RobotModel
from expert.tasks import FrameOrientationTask, FramePositionTask

DT = 0.005
GOAL = np.array([0.30, -0.24, 1.30])  # [m] the planned clamp placement, world
START = GOAL + np.array([0.0, 0.0, -0.10])  # the approach comes up from below the bar
STRIKE_M = 0.02  # the clamp meets something this far before its goal along the approach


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
    """The part of a ClimbContext an approach reads. The sensed clamp follows its position
    target, offset by ``across_m`` (an arm that cannot come closer sideways), until it strikes
    something STRIKE_M before its goal: it stops there and feels a 30 N push back along the
    approach."""

    def __init__(self, robot, across_m: np.ndarray) -> None:
        tasks = (FramePositionTask(robot, "r_gripper", START, weight=1000.0, stiffness=30.0),
                 FrameOrientationTask(robot, "r_gripper", np.eye(3), weight=5.0,
                                      stiffness=30.0))
        super().__init__(limb_tasks={"right_hand": tasks}, controller=SimpleNamespace(dt=DT),
                         exempt=[], across=np.asarray(across_m, dtype=float))

    def limb_task(self, limb, frame):
        return self.limb_tasks[limb]

    def refresh_collision_pairs(self) -> None:
        pass

    def model_target(self, limb, frame, world_point, sensed):
        return np.asarray(world_point, dtype=float)

    def _along(self) -> float:
        """How far [m] the clamp has come along the approach (up), stopped at the strike."""
        return min(self.limb_tasks["right_hand"][0].target[2] - START[2], 0.10 - STRIKE_M)

    def sensed_frame_position(self, frame, sensed):
        return START + np.array([0.0, 0.0, self._along()]) + self.across

    def external_force(self, limb, sensed):
        struck = self._along() >= 0.10 - STRIKE_M - 1e-9
        return np.array([0.0, 0.0, -30.0]) if struck else np.zeros(3)


def run_approach(robot, across_m) -> tuple[Approach, float]:
    context = StrikingContext(robot, across_m)
    approach = Approach("right_hand", planned_clamp())
    approach.start(context, {})
    for tick in range(1, 20_000):
        if approach.run(context, {}):
            return approach, tick * DT
    raise AssertionError("the approach never ended")


def test_the_palm_on_the_bar_at_the_mouth_confirms_the_approach(robot):
    approach, ended_s = run_approach(robot, (0.005, 0.0, 0.0))
    assert approach.output() == DONE
    # At 0.05 m/s the clamp strikes after 1.6 s; the push holds 0.05 s before it counts.
    assert ended_s == pytest.approx(1.6 + 0.05, abs=0.05)


def test_a_wall_striking_the_bar_outside_the_mouth_does_not(robot):
    across = 0.058  # [m] where the wall struck the rung in LadderClimb-v0
    assert across > HAND_MOUTH_HALF_WIDTH_M
    approach, ended_s = run_approach(robot, (across, 0.0, 0.0))
    assert approach.output().startswith("clamp_blocked: right_hand")
    assert ended_s > 3.0  # the path, its overshoot and the insert timeout: not the strike
