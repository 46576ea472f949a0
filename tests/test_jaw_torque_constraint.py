"""The QP's bound on the bar's push on each held clamp's jaw (expert.constraints.
JawTorqueConstraint): its row is the jaw motor's torque of the cone-edge weights, and with it the
QP holds the same load with the jaw's torque at the bound instead of past it."""

import gymnasium as gym
import numpy as np
import pytest

import ladder_env  # noqa: F401
from expert.constraints import JawTorqueConstraint
from expert.contacts import clamp_on_bar, jaw_motor_torque, sole_on_plane
from expert.controller import Controller
from expert.policy import ExpertConfig
from expert.tasks import ComTask, PostureTask
from expert.whole_body_qp import QPContext, QPStatus
from models.errors import ControllerError


def hanging_solution(jaw_torque_limit_nm: float | None):
    """One tick of the controller standing in LadderClimb-v0 but held by its two clamps only
    (the QP does not know where bars are): the clamps carry the robot's weight."""
    env = gym.make("LadderClimb-v0")
    obs, _ = env.reset(seed=0)
    controller = Controller()
    controller.reset_standing(obs)
    robot = controller.robot
    clamps = [clamp_on_bar("right_hand", "r", 0.8), clamp_on_bar("left_hand", "l", 0.8)]
    for clamp in clamps:
        controller.add_contact(clamp)
    if jaw_torque_limit_nm is not None:
        controller.qp.constraints.append(JawTorqueConstraint(jaw_torque_limit_nm, fraction=1.0))
    controller.add_task("com", ComTask(robot, robot.data.com[0].copy(), weight=100.0))
    controller.add_task("posture", PostureTask(robot, controller.q.copy(), weight=1.0))
    controller.step(obs)
    env.close()
    solution = controller.diagnostics.solution
    torques, start = [], 0
    for clamp in clamps:
        torques.append(jaw_motor_torque(clamp, solution.lam[start:start + clamp.n_lambda]))
        start += clamp.n_lambda
    forces = np.array([f.sum(axis=0) for f in solution.point_forces.values()])
    return solution.status, np.array(torques), forces


def test_the_row_is_the_jaw_motor_torque_of_each_clamp():
    controller = Controller()
    contacts = [sole_on_plane("right_foot", "r", 1.0), clamp_on_bar("right_hand", "r", 0.8),
                clamp_on_bar("left_hand", "l", 0.5)]
    context = QPContext(controller.robot, contacts, controller.dt)
    rows = JawTorqueConstraint(9.5, fraction=0.8).compute_rows(context)
    assert rows.A.shape == (2, context.n_x)  # one per clamp, none for the sole
    assert np.allclose(rows.upper, 0.8 * 9.5) and np.all(rows.lower <= -1e19)
    lam = np.random.default_rng(0).uniform(0.0, 10.0, context.n_lambda)
    x = np.concatenate([np.zeros(controller.robot.nv), lam])
    nv, sole = controller.robot.nv, contacts[0].n_lambda
    right = lam[sole:sole + contacts[1].n_lambda]
    left = lam[sole + contacts[1].n_lambda:]
    assert rows.A @ x == pytest.approx([jaw_motor_torque(contacts[1], right),
                                        jaw_motor_torque(contacts[2], left)], rel=1e-12)
    assert not rows.A[:, :nv + sole].any()  # no qdd, no sole weight


def test_hanging_from_the_clamps_the_qp_keeps_the_jaws_within_their_bound():
    status, free_torques, free_forces = hanging_solution(None)
    assert status is QPStatus.SOLVED
    assert free_torques.min() > 2.2  # the jaws would be pushed past the bound below
    status, torques, forces = hanging_solution(2.0)
    assert status is QPStatus.SOLVED
    assert torques.max() <= 2.0 + 1e-6
    # The same load carried: the other faces take what the jaws give up.
    assert np.abs(forces - free_forces).max() < 1.0
    assert forces[:, 2].sum() > 500.0  # the robot's weight, on the two clamps


def test_bad_jaw_torque_settings_are_refused():
    with pytest.raises(ControllerError, match="jaw_torque_limit_nm"):
        JawTorqueConstraint(0.0)
    with pytest.raises(ControllerError, match="fraction"):
        JawTorqueConstraint(9.5, fraction=1.5)
    with pytest.raises(ControllerError, match="jaw_torque_fraction"):
        ExpertConfig(jaw_torque_fraction=0.0)
