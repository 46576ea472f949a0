"""The controller's model turned onto the sensed attitude about its held soles
(expert/model_reanchoring.py): the waist takes the sensed rotation, the soles stay where they
are, the joints (what the servos follow) do not move."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from expert.model_reanchoring import reanchored_configuration
from expert.robot_model import RobotModel
from models.errors import ControllerError

SOLES = ["r_sole", "l_sole"]


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.load()


def placements(robot: RobotModel, q: np.ndarray, frames: list[str]) -> np.ndarray:
    pin.framesForwardKinematics(robot.model, robot.data, q)
    return np.array([robot.data.oMf[robot.frame_id(f)].translation for f in frames])


def test_the_model_turns_about_its_soles_onto_the_sensed_waist(robot):
    q = robot.half_sitting()
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.05, -0.10, 0.20)).coeffs()  # a drifted base
    q[robot.model.idx_qs[robot.model.getJointId("RLEG_JOINT3")]] += 0.3  # not a symmetric pose
    sensed_waist = pin.rpy.rpyToMatrix(0.02, -0.25, 0.15)
    soles_before = placements(robot, q, SOLES)
    hands_before = placements(robot, q, ["r_gripper", "l_gripper"])
    turn = sensed_waist @ robot.data.oMf[robot.frame_id("waist")].rotation.T

    turned, turn_rad = reanchored_configuration(robot, q, sensed_waist, SOLES)

    np.testing.assert_array_equal(turned[7:], q[7:])  # the servos' targets do not move
    assert turn_rad == pytest.approx(np.linalg.norm(pin.log3(turn)), abs=1e-12)
    pin.framesForwardKinematics(robot.model, robot.data, turned)
    waist = robot.data.oMf[robot.frame_id("waist")].rotation
    np.testing.assert_allclose(waist, sensed_waist, atol=1e-12)
    soles_after = placements(robot, turned, SOLES)
    np.testing.assert_allclose(soles_after.mean(axis=0), soles_before.mean(axis=0), atol=1e-12)
    # One rigid turn about the soles' midpoint carries every frame: the hands, a metre from
    # the soles, move 7-11 cm.
    pivot = soles_before.mean(axis=0)
    hands_after = placements(robot, turned, ["r_gripper", "l_gripper"])
    np.testing.assert_allclose(hands_after, pivot + (hands_before - pivot) @ turn.T, atol=1e-12)
    assert np.linalg.norm(hands_after - hands_before, axis=1).min() > 0.05


def test_the_sensed_attitude_already_held_changes_nothing(robot):
    q = robot.half_sitting()
    pin.framesForwardKinematics(robot.model, robot.data, q)
    waist = robot.data.oMf[robot.frame_id("waist")].rotation.copy()
    turned, turn_rad = reanchored_configuration(robot, q, waist, ["l_sole"])
    np.testing.assert_allclose(turned, q, atol=1e-12)
    assert turn_rad < 1e-12


def test_bad_reanchoring_input_is_refused(robot):
    q = robot.half_sitting()
    with pytest.raises(ControllerError, match="pivot frame"):
        reanchored_configuration(robot, q, np.eye(3), [])
    with pytest.raises(ControllerError, match="finite"):
        reanchored_configuration(robot, q, np.full((3, 3), np.nan), SOLES)
