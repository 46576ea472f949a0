"""Where the robot is on the ladder, from what it senses (expert/ladder_localization.py): the
stance LadderDescend-v0 starts it in and its posture there, from the first observation."""

import numpy as np
import pytest

from expert.controller import Controller
from expert.ladder_localization import MAX_MISFIT_M, locate_on_ladder
from expert.stances import Stance
from ladder_env.initial_posture import descend_start_qpos
from models.errors import ControllerError
from models.stance_geometry import descend_start_foot_rung


def started_stance(env) -> Stance:
    """The stance the environment put the robot in (the simulator's side, for the check)."""
    sim = env.unwrapped
    _, stance = descend_start_qpos(sim.model, sim.ladder, wrist_compliance=True,
                                   jaw_stop_rad=sim.options.gripper_preset.jaw_stop_rad)
    return Stance.of(right_foot=f"rung_{stance.right_foot}", left_foot=f"rung_{stance.left_foot}",
                     right_hand=f"rung_{stance.right_hand}", left_hand=f"rung_{stance.left_hand}")


def locate(env, observation, info, lower_foot_rung=None):
    controller = Controller()
    ladder = info["ladder"]
    rung = descend_start_foot_rung(ladder) if lower_foot_rung is None else lower_foot_rung
    return locate_on_ladder(controller.robot, ladder, controller.sensed_posture(observation),
                            env.unwrapped.options.gripper_preset.jaw_stop_rad, rung)


@pytest.mark.parametrize("options", [dict(gripper="firm"), dict(gripper="hrp2_2014"),
                                     dict(gripper="firm", randomize=True)])
def test_the_descent_start_is_located_from_the_sensed_posture(make_env, options):
    """The stance found is the one the environment started in, and the posture placed there
    has the waist within 15 mm of the simulator's (the sensed posture: encoders and IMU; the
    bushes' and servos' strain is what is left)."""
    env = make_env("LadderDescend-v0", **options)
    for seed in (0, 1):
        observation, info = env.reset(seed=seed)
        located = locate(env, observation, info)
        assert located.stance == started_stance(env)
        assert max(located.misfit_m.values()) < MAX_MISFIT_M / 2
        waist_error = located.q[:3] - env.unwrapped.data.qpos[:3]
        assert np.linalg.norm(waist_error) < 0.015, waist_error


def test_a_robot_off_its_stance_is_refused(make_env):
    """Told that the lower foot is two rungs higher than it is, or standing on the floor, the
    robot holds no stance there: the error names the limb and how far off it is."""
    env = make_env("LadderDescend-v0", gripper="firm")
    observation, info = env.reset(seed=0)
    with pytest.raises(ControllerError, match=r"mm from its rung"):
        locate(env, observation, info,
               lower_foot_rung=descend_start_foot_rung(info["ladder"]) + 2)
    standing = make_env("LadderClimb-v0", gripper="firm")
    observation, info = standing.reset(seed=0)
    with pytest.raises(ControllerError, match=r"mm from its rung|beyond its rungs' ends"):
        locate(standing, observation, info, lower_foot_rung=1)
