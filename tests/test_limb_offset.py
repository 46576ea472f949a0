"""A free limb's sensed offset (expert/climbing_states.py: ClimbContext.model_target): its
targets take in how far the real frame is from the model's (the servos' sag, the bushes, the
clamps' gaps), but, standing, not the servos' lag behind a limb in a fast swing. Measured on
LadderMount-v0 (tasks-v0 seed 1008): the real clamp 100 mm behind the model's as it swung up
to rung 6 at 0.8 m/s; taken in as an offset, the target ran 105 mm past the approach start and
the real clamp stopped 60 mm past it, the transfer blocked "51 mm short"."""

from types import SimpleNamespace

import numpy as np
import pytest

from expert.climbing_states import LIMB_OFFSET_MAX_SPEED_M_S, ClimbContext
from expert.robot_model import RobotModel

DT = 0.005
FRAME = "r_gripper"


@pytest.fixture(scope="module")
def robot():
    return RobotModel.load()


def swinging_robot(robot: RobotModel, speed_m_s: float) -> RobotModel:
    """``robot`` at half-sitting, the whole body moving up at ``speed_m_s`` (so the clamp
    frame's velocity is that)."""
    v = np.zeros(robot.nv)
    v[2] = speed_m_s
    robot.update(robot.half_sitting(), v)
    return robot


def context(robot: RobotModel, real_lag_m: np.ndarray, standing: bool) -> SimpleNamespace:
    """The part of a ClimbContext that model_target reads, the real clamp ``real_lag_m`` [m]
    from the model's."""
    frame_id = robot.frame_id(FRAME)
    shifts = {}
    return SimpleNamespace(
        robot=robot, controller=SimpleNamespace(dt=DT), sensed_offsets={}, standing=standing,
        frame_placement=lambda frame: robot.data.oMf[frame_id].copy(),
        sensed_frame_position=lambda frame, sensed: (robot.data.oMf[frame_id].translation
                                                     - real_lag_m),
        collision=SimpleNamespace(geometry=SimpleNamespace(
            set_sensed_shift=lambda joint, shift: shifts.__setitem__(joint, shift))),
        _frame_joint=lambda frame: int(robot.model.frames[frame_id].parentJoint))


def offset_after(robot, speed_m_s: float, standing: bool, seconds: float = 0.5) -> np.ndarray:
    """The limb's offset after ``seconds`` of ticks, the first taken at rest with the real
    clamp 20 mm below the model's, the rest at ``speed_m_s`` with it 100 mm below."""
    target = np.array([0.4, -0.2, 1.4])
    sag, lag = np.array([0.0, 0.0, 0.02]), np.array([0.0, 0.0, 0.10])
    ctx = context(swinging_robot(robot, 0.0), sag, standing)
    ClimbContext.model_target(ctx, "right_hand", FRAME, target, {})
    ctx.sensed_frame_position = context(robot, lag, standing).sensed_frame_position
    swinging_robot(robot, speed_m_s)
    for _ in range(int(seconds / DT)):
        result = ClimbContext.model_target(ctx, "right_hand", FRAME, target, {})
    return result - target


def test_a_fast_swing_keeps_the_offset_it_had_at_rest(robot):
    assert LIMB_OFFSET_MAX_SPEED_M_S < 0.8
    swung = offset_after(robot, 0.8, standing=True)
    assert swung == pytest.approx([0.0, 0.0, 0.02], abs=1e-9)  # the lag is not taken in
    at_rest = offset_after(robot, 0.0, standing=True)
    assert at_rest[2] > 0.08  # 0.5 s of the 0.3 s filter: 81 % of the new offset taken in
    slow = offset_after(robot, 0.5 * LIMB_OFFSET_MAX_SPEED_M_S, standing=True)
    assert 0.02 < slow[2] < at_rest[2]  # half the rate
    on_ladder = offset_after(robot, 0.8, standing=False)
    assert on_ladder[2] == pytest.approx(at_rest[2], abs=1e-9)  # on the ladder, as before
