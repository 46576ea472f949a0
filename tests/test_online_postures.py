"""A planned posture solved again on-line for contacts held off the plan's places
(expert.online_postures), as the controller's model holds each contact where its frame was
when the contact was made: on the default climb the right clamp is held 26-37 mm from its
planned place.

The plan is the expert's of the default climb's first hand changes (iso14122, 0.50 m, firm
clamps); the stance is the first with both soles on rung 1 and both clamps on the ladder. In
MuJoCo, the first hand change on the ladder (the right hand from rung 4 to rung 5) ends closer
to its shifts' targets when they are solved again on-line.
"""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from planned_stance import (
    expert_plan_of_first_hand_changes,
    on_rung_one_index,
    start_in_stance,
)
from test_hand_removal_shift import first_hand_removal_index

import ladder_env  # noqa: F401
from expert.climbing_states import HANDS, ShiftPosture
from expert.online_postures import OnlinePostures
from expert.plan_execution import PlanExecution
from expert.policy import ExpertPolicy, PlanCache, expert_config
from expert.robot_model import RobotModel
from models.errors import ControllerError

CLAMP_SHIFT_ALONG_RUNG_M = 0.03
SOLE_SHIFT_ALONG_RUNG_M = 0.01


@pytest.fixture(scope="module")
def plan():
    return expert_plan_of_first_hand_changes()


@pytest.fixture(scope="module")
def online(plan):
    return OnlinePostures(plan.ladder, plan.jaw_stop_rad, expert_config("LadderClimb-v0").planner)




def planned_placements(planned) -> dict[str, pin.SE3]:
    return {c.limb: pin.SE3(c.placement_world[:3, :3], c.placement_world[:3, 3])
            for c in planned.contacts}


def moved_along_rungs(placements: dict[str, pin.SE3]) -> dict[str, pin.SE3]:
    """The right clamp 30 mm and the left sole 10 mm inwards along their rungs (world y; the
    right side is -y). Outwards, the clamp and the sole would come nearer their stringers than
    the stance's margins allow, and the solve does not converge."""
    moved = {limb: placement.copy() for limb, placement in placements.items()}
    moved["right_hand"].translation = moved["right_hand"].translation + [
        0.0, CLAMP_SHIFT_ALONG_RUNG_M, 0.0]
    moved["left_foot"].translation = moved["left_foot"].translation + [
        0.0, -SOLE_SHIFT_ALONG_RUNG_M, 0.0]
    return moved


def frame_placements(robot: RobotModel, q: np.ndarray, planned) -> dict[str, pin.SE3]:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return {c.limb: data.oMf[robot.frame_id(c.frame)].copy() for c in planned.contacts}


def test_contacts_held_where_planned_give_the_planned_posture(plan, online):
    planned = plan.stances[on_rung_one_index(plan)]
    result = online.posture(planned, planned_placements(planned), planned.q)
    assert result.converged, result.status
    assert np.max(np.abs(result.q - planned.q)) < 5e-3  # measured 1.6e-3 (tolerance 5e-4)


def test_contacts_held_off_the_plan_get_a_posture_that_holds_them(plan, online):
    planned = plan.stances[on_rung_one_index(plan)]
    held = moved_along_rungs(planned_placements(planned))
    result = online.posture(planned, held, planned.q)
    assert result.converged, result.status
    robot = online.robot
    reached = frame_placements(robot, result.q, planned)
    for limb, placement in held.items():
        assert np.linalg.norm(reached[limb].translation - placement.translation) < 2e-3, limb
    model = robot.model
    assert np.all(result.q[7:] >= model.lowerPositionLimit[7:] - 1e-6)
    assert np.all(result.q[7:] <= model.upperPositionLimit[7:] + 1e-6)
    fraction = expert_config("LadderClimb-v0").planner.torque_fraction
    assert np.all(np.abs(result.tau[6:]) <= fraction * model.effortLimit[6:] + 1e-3)
    # The plan's own posture puts the right clamp where the plan put it, 30 mm off.
    planned_reach = frame_placements(robot, planned.q, planned)["right_hand"].translation
    assert np.linalg.norm(planned_reach - held["right_hand"].translation) == pytest.approx(
        CLAMP_SHIFT_ALONG_RUNG_M, abs=1e-6)
    # The new posture stays near the plan's: its arm moves, the rest barely.
    assert 0.01 < np.max(np.abs(result.q[7:] - planned.q[7:])) < 0.5


def test_a_clamp_held_off_its_bar_is_held_where_it_is(plan, online):
    """The model holds a clamp where its frame was at the grasp, centimetres past the real
    bar (both clamps 50-80 mm past rung 6 on LadderClimb-v0, firm, tasks-v0 seed 1009): the
    posture keeps it there, turning about a bar through that point, not on the ladder's bar
    (the posture the QP's model could not take: measured 30 and 50 mm off before)."""
    planned = plan.stances[on_rung_one_index(plan)]
    for past_bar in ([0.03, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.0, -0.03]):
        held = planned_placements(planned)
        held["right_hand"].translation = held["right_hand"].translation + past_bar
        result = online.posture(planned, held, planned.q)
        assert result.converged, (past_bar, result.status)
        reached = frame_placements(online.robot, result.q, planned)
        for limb, placement in held.items():
            miss = np.linalg.norm(reached[limb].translation - placement.translation)
            assert miss < 1e-3, (past_bar, limb, miss)  # measured 0.12 mm at most


def test_a_clamp_that_may_not_turn_stays_as_held(plan, online):
    planned = plan.stances[on_rung_one_index(plan)]
    held = moved_along_rungs(planned_placements(planned))
    fixed = online.posture(planned, held, planned.q, clamps_turn=False)
    assert fixed.converged, fixed.status
    reached = frame_placements(online.robot, fixed.q, planned)
    for hand in HANDS:
        turn = pin.log3(held[hand].rotation.T @ reached[hand].rotation)
        assert np.linalg.norm(turn) < 1e-3, hand


def test_an_unloaded_contact_carries_no_force(plan, online):
    index = on_rung_one_index(plan)
    transition = next(p.transition for p in plan.stances[index + 1:]
                      if p.transition is not None and len(p.transition.contacts) == 4)
    result = online.posture(transition, planned_placements(transition), transition.q,
                            unloaded="right_hand")
    assert result.converged, result.status
    assert np.max(np.abs(result.forces["right_hand"])) < 1e-6
    assert np.max(np.abs(result.forces["left_hand"])) > 10.0


def test_a_contact_without_a_held_placement_is_named(plan, online):
    planned = plan.stances[on_rung_one_index(plan)]
    held = planned_placements(planned)
    del held["left_hand"]
    with pytest.raises(ControllerError, match="left_hand"):
        online.posture(planned, held, planned.q)


def test_the_controller_solves_again_only_postures_of_the_contacts_it_holds(plan, online):
    index = on_rung_one_index(plan)
    env, _, _, context = start_in_stance("LadderClimb-v0", plan, index)
    try:
        assert context.online_posture(plan.stances[index]) is None  # none given: the plan's
        context.online_postures = online
        q = context.online_posture(plan.stances[index])
        assert q is not None
        # The model stands where the plan put it: the same posture, to the solver's tolerance.
        assert np.max(np.abs(q[7:] - plan.stances[index].q[7:])) < 0.02
        # A posture with a contact the QP does not hold (the body's posture while a limb is
        # carried to it) is the plan's.
        adding = next(k for k in range(index + 1, len(plan.stances))
                      if plan.stances[k - 1].stance.change_to(plan.stances[k].stance).kind
                      == "add")
        assert context.online_posture(plan.stances[adding]) is None
    finally:
        env.close()


def hand_change_posture_errors(plan, online: OnlinePostures | None) -> dict:
    """The first hand change on the ladder from its planned stance, in MuJoCo: per shift, the
    rms [rad] of the model's body joints from the shift's target at its end; the failure."""
    index = first_hand_removal_index(plan)
    env, obs, _, _ = start_in_stance("LadderClimb-v0", plan, index - 1)
    execution = PlanExecution(plan, index - 1, index + 1, obs, online_postures=online)
    joints = execution.controller.robot.body_joint_q
    errors, replanned, previous = {}, {}, None

    def measure(shift):
        error = execution.controller.q[joints] - shift.q_full[joints]
        errors[shift.name] = float(np.sqrt(np.mean(error**2)))
        replanned[shift.name] = shift.replanned

    try:
        while not execution.finished and not execution.failure:
            obs, _, terminated, _, info = env.step(execution.act(obs))
            assert not terminated, info["failure"]
            current = None if execution.finished else execution.machine.current
            if current is not previous and isinstance(previous, ShiftPosture):
                measure(previous)
            previous = current
        if isinstance(previous, ShiftPosture):
            measure(previous)
    finally:
        env.close()
    return {"errors": errors, "replanned": replanned, "failure": execution.failure,
            "grasping": info["grasping"]}


@pytest.fixture(scope="module")
def hand_changes(plan, online):
    return {"plan": hand_change_posture_errors(plan, None),
            "online": hand_change_posture_errors(plan, online)}


def test_the_hand_change_ends_nearer_its_targets_solved_again_on_line(hand_changes):
    plain, online = hand_changes["plan"], hand_changes["online"]
    print(plain, online)
    for run in (plain, online):
        assert run["failure"] == "", run["failure"]
        assert run["grasping"]["right_hand"] == "rung_5", run["grasping"]
    assert not any(plain["replanned"].values())
    assert all(online["replanned"].values()), online["replanned"]
    # After the right hand is added on rung 5, 35 mm from its planned place, the model cannot
    # take the plan's posture: measured rms 0.22 rad from it, 0.12 from the on-line one.
    final = "shift_onto_right_hand"
    assert online["errors"][final] < 0.7 * plain["errors"][final], (plain, online)


def test_the_expert_policy_solves_its_shifts_again_when_configured(plan):
    env = gym.make("LadderClimb-v0", gripper="firm")
    try:
        obs, info = env.reset(seed=0)
        for replan_online in (False, True):
            config = replace(expert_config("LadderClimb-v0"), replan_online=replan_online)
            cache = PlanCache()
            policy = ExpertPolicy(env, config=config, plan_cache=cache)
            ladder = info["ladder"]
            cache.put(PlanCache.key(ladder, policy.jaw_stop_rad,
                                    policy.task.target_level(ladder), config), plan)
            obs, info = env.reset(seed=0)
            policy.reset(obs, info)
            online = policy.execution.context.online_postures
            assert isinstance(online, OnlinePostures) if replan_online else online is None
            # The first shift (onto the right clamp, grasped from the floor) is solved again.
            while not isinstance(policy.execution.machine.current, ShiftPosture):
                obs, _, terminated, _, info = env.step(policy.act(obs))
                assert not terminated and not policy.failure
            obs, _, _, _, info = env.step(policy.act(obs))  # the shift has started
            assert policy.execution.machine.current.replanned is replan_online
    finally:
        env.close()
