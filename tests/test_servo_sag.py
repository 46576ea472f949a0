"""The servo sag feed-forward (expert/servo_sag.py): with it the real joints stand where the
controller's model is; without it each servo rests tau / kp behind its target."""

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.controller import Controller
from expert.servo_sag import ServoSagFeedForward
from expert.standing import stand
from models.errors import ControllerError


def standing_joint_error_rad(feedforward: bool) -> np.ndarray:
    """|sensed - model| of the body joints [rad] after 2 s standing in half-sitting."""
    env = gym.make("LadderClimb-v0", max_episode_steps=1_000)
    obs, _ = env.reset(seed=0)
    controller = Controller()
    if feedforward:
        controller.sag_feedforward = ServoSagFeedForward(controller.robot.servo_of_body_joint,
                                                         controller.dt)
    stand(controller, obs)
    for _ in range(400):
        obs, _, terminated, _, _ = env.step(controller.step(obs))
        assert not terminated
    env.close()
    robot = controller.robot
    sensed = controller.parse(obs)["joint_position"][robot.servo_of_body_joint]
    return np.abs(sensed - controller.q[robot.body_joint_q])


def test_the_feedforward_puts_the_standing_joints_where_the_model_is():
    sagging = standing_joint_error_rad(feedforward=False)
    compensated = standing_joint_error_rad(feedforward=True)
    print(f"largest joint error standing: {sagging.max():.4f} rad without, "
          f"{compensated.max():.5f} rad with the feed-forward")
    assert sagging.max() > 0.003  # the knees and hips sag under the body's weight
    assert compensated.max() < 0.1 * sagging.max()


def test_the_lead_is_the_filtered_torque_over_the_gain():
    servos = np.array([3, 16])  # RLEG_JOINT3 (kp 4100), RARM_JOINT0 (kp 3600)
    feedforward = ServoSagFeedForward(servos, tick_s=0.005, filter_time_s=0.015)
    np.testing.assert_array_equal(feedforward.lead_rad(), [0.0, 0.0])
    feedforward.update(np.array([41.0, -36.0]))  # the first torques are taken as they are
    np.testing.assert_allclose(feedforward.lead_rad(), [0.01, -0.01])
    feedforward.update(np.array([82.0, -36.0]))  # a quarter of the step per tick
    np.testing.assert_allclose(feedforward.lead_rad(), [0.0125, -0.01])
    feedforward.reset()
    np.testing.assert_array_equal(feedforward.lead_rad(), [0.0, 0.0])


@pytest.mark.parametrize("options, message", [
    (dict(tick_s=0.0), "tick_s 0.0"), (dict(filter_time_s=-1.0), "filter_time_s -1.0"),
    (dict(fraction=1.5), "fraction 1.5")])
def test_bad_settings_are_refused(options, message):
    settings = dict(tick_s=0.005) | options
    with pytest.raises(ControllerError, match=message):
        ServoSagFeedForward(np.arange(28), **settings)
