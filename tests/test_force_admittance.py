"""The climbing states' force admittance (expert/climbing_states.py: ForceAdmittance, the base of
Load and Unload): the limb's position target moves with the force error, the state is done once
the measured force holds within its tolerance, and at its timeout it fails the change only when
the load is required (a clamp shut on the ladder goes on from where its load got to)."""

from types import SimpleNamespace

import numpy as np
import pytest

from expert.climbing_states import ForceAdmittance, Load
from expert.fsm import DONE
from expert.robot_model import RobotModel
from expert.tasks import FrameOrientationTask, FramePositionTask
from models.errors import ControllerError

DT = 0.005


@pytest.fixture(scope="module")
def robot():
    return RobotModel.load()


def context_measuring(robot, force_n) -> SimpleNamespace:
    """The part of a ClimbContext the state reads: the free limb's tasks, the control period
    and the measured force (here a constant)."""
    tasks = (FramePositionTask(robot, "r_gripper", np.zeros(3), weight=400.0, stiffness=30.0),
             FrameOrientationTask(robot, "r_gripper", np.eye(3), weight=20.0, stiffness=30.0))
    return SimpleNamespace(limb_tasks={"right_hand": tasks}, controller=SimpleNamespace(dt=DT),
                           external_force=lambda limb, sensed: np.asarray(force_n, dtype=float))


def run_to_end(state, context) -> int:
    state.start(context, {})
    for tick in range(1, 10_000):
        if state.run(context, {}):
            state.teardown(context)
            return tick
    raise AssertionError(f"{state.name} never ended")


def test_a_required_load_that_times_out_fails_with_its_error(robot):
    context = context_measuring(robot, (0.0, 0.0, 100.0))
    state = ForceAdmittance("right_hand", (0.0, 0.0, 150.0), "load_right_hand", timeout_s=0.5)
    ticks = run_to_end(state, context)
    assert ticks == pytest.approx(0.5 / DT, abs=1)
    assert state.output() == "load_right_hand_timeout: right_hand force off its target by 50 N"
    # The target moved against the error, admittance x error x time: 6e-4 x -50 N x 0.5 s.
    position = context.limb_tasks["right_hand"][0]
    np.testing.assert_allclose(position.target, [0.0, 0.0, -0.015], atol=2e-4)


def test_a_load_that_is_not_required_goes_on_where_it_got_to(robot):
    context = context_measuring(robot, (0.0, 0.0, 100.0))
    state = ForceAdmittance("right_hand", (0.0, 0.0, 150.0), "load_right_hand", timeout_s=0.5,
                            required=False)
    assert run_to_end(state, context) == pytest.approx(0.5 / DT, abs=1)
    assert state.output() == DONE
    assert state.error_n == pytest.approx(50.0)


def test_a_force_within_tolerance_is_confirmed_and_the_gains_restored(robot):
    context = context_measuring(robot, (5.0, 0.0, 145.0))
    state = ForceAdmittance("right_hand", (0.0, 0.0, 150.0), "load_right_hand", tolerance_n=20.0,
                            window_s=0.1)
    assert run_to_end(state, context) == pytest.approx(0.1 / DT, abs=1)
    assert state.output() == DONE
    position, orientation = context.limb_tasks["right_hand"]
    assert (position.weight, orientation.weight) == (400.0, 20.0)
    assert position.stiffness == orientation.stiffness == 30.0


UP = (0.0, 0.0, 1.0)


def test_a_load_along_a_normal_ignores_the_tangential_split(robot):
    """A sole's planned (60, 0, 200) N with (-40, 30, 205) N measured: 105 N off in 3-D but
    5 N along the normal: confirmed; the target moved only along the normal (the
    tangential error would have dragged the sole along its rung)."""
    context = context_measuring(robot, (-40.0, 30.0, 205.0))
    state = ForceAdmittance("right_hand", (60.0, 0.0, 200.0), "load", tolerance_n=20.0,
                            normal=UP, timeout_s=1.0)
    assert run_to_end(state, context) == pytest.approx(0.25 / DT, abs=1)
    assert state.output() == DONE and state.error_n == pytest.approx(5.0)
    # 6e-4 x 5 N x 0.25 s along +z (the measured force is above its target: the limb yields)
    target = context.limb_tasks["right_hand"][0].target
    np.testing.assert_allclose(target, [0.0, 0.0, 7.5e-4], atol=2e-5)
    assert target[0] == target[1] == 0.0
    # Judged in 3-D, the same reading is 105 N off: it times out.
    context = context_measuring(robot, (-40.0, 30.0, 205.0))
    state = ForceAdmittance("right_hand", (60.0, 0.0, 200.0), "load", tolerance_n=20.0,
                            timeout_s=0.5)
    assert run_to_end(state, context) == pytest.approx(0.5 / DT, abs=1)
    assert state.output() == "load_timeout: right_hand force off its target by 105 N"


def test_a_normal_that_is_not_a_unit_vector_is_refused():
    with pytest.raises(ControllerError, match=r"normal \(0.0, 0.0, 2.0\) is not a unit"):
        ForceAdmittance("right_foot", (0.0, 0.0, 100.0), "load", normal=(0.0, 0.0, 2.0))


def test_a_soles_load_is_its_normal_force_a_clamps_is_3d():
    forces = np.array([[30.0, 0.0, 90.0], [30.0, 0.0, 110.0]])  # (60, 0, 200) N in all
    sole = Load(SimpleNamespace(limb="right_foot", forces_world=forces))
    np.testing.assert_array_equal(sole.normal, UP)
    assert sole.tolerance == pytest.approx(0.15 * 200.0)  # of the normal force
    clamp = Load(SimpleNamespace(limb="right_hand", forces_world=forces))
    assert clamp.normal is None
    assert clamp.tolerance == pytest.approx(0.15 * np.hypot(60.0, 200.0))


def context_measuring_in_turn(robot, forces_n, ticks_each: int) -> SimpleNamespace:
    """As :func:`context_measuring`, the force taking the values of ``forces_n`` in turn,
    each for ``ticks_each`` readings."""
    context = context_measuring(robot, (0.0, 0.0, 0.0))
    readings = iter(range(10**9))
    context.external_force = lambda limb, sensed: np.asarray(
        forces_n[next(readings) // ticks_each % len(forces_n)], dtype=float)
    return context


def test_an_unload_chattering_about_zero_is_judged_on_its_mean(robot):
    """A clamp struck front and back of its rung, +-60 N in x at 4 Hz about (0, 0, 10) N
    (as on seed 1006 of tasks-v0's climb): never within 20 N reading by reading, but 10 N
    on the mean of its 0.25 s window: done once that window is full."""
    chatter = ((60.0, 0.0, 10.0), (-60.0, 0.0, 10.0))
    state = ForceAdmittance("right_hand", (0.0, 0.0, 0.0), "unload", tolerance_n=20.0,
                            timeout_s=4.0)
    assert run_to_end(state, context_measuring_in_turn(robot, chatter, 25)) == 50
    assert state.output() == DONE and state.error_n == pytest.approx(10.0)
    # About (30, 0, 10) N instead, its mean stays 32 N off: it times out.
    state = ForceAdmittance("right_hand", (0.0, 0.0, 0.0), "unload", tolerance_n=20.0,
                            timeout_s=1.0)
    biased = ((90.0, 0.0, 10.0), (-30.0, 0.0, 10.0))
    assert run_to_end(state, context_measuring_in_turn(robot, biased, 25)) == pytest.approx(
        1.0 / DT, abs=1)
    assert state.output() == "unload_timeout: right_hand force off its target by 32 N"
