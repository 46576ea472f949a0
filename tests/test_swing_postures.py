"""The posture of a sole's transfer at its path's waypoints (expert.online_postures.
OnlinePostures.swing_posture), and the transfer that takes the body there first.

The plan is the iso14122 climb with the firm grippers (as tests/test_expert_limb_transfer.py):
the right foot's step from rung 1 to rung 2, both clamps on rung 6. The sole's path lifts it
off rung 1, draws it back and up behind rung 2, then carries it forward over rung 2
(expert.climbing_states.foot_waypoints); the posture of the change (the plan's transition,
the sole on rung 2, unloaded) is solved again with the sole at the path's inner waypoints.
"""

import numpy as np
import pinocchio as pin
import pytest
from planned_stance import start_in_stance
from test_expert_limb_transfer import limb_step

import ladder_env  # noqa: F401
from expert.climbing_states import Transfer, foot_waypoints
from expert.online_postures import OnlinePostures
from expert.plan_execution import PlanExecution
from expert.planner import plan_climb
from expert.policy import expert_config
from expert.stance_problem import CLEARANCE_MARGIN_M, SOLE_STRINGER_CLEARANCE_M
from models.errors import ControllerError
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset

LIMB, FRAME, SOURCE, TARGET = "right_foot", "r_sole", "rung_1", "rung_2"


@pytest.fixture(scope="module")
def plan():
    return plan_climb(ladder_preset("iso14122"), jaw_stop_rad=GRIPPER_PRESETS["firm"].jaw_stop_rad,
                      target_rung=2)


@pytest.fixture(scope="module")
def online(plan):
    """The swing postures as the expert solves them."""
    config = expert_config("LadderClimb-v0")
    return OnlinePostures(plan.ladder, plan.jaw_stop_rad, config.planner,
                          swing_joint_limit_margin=config.swing_joint_limit_margin)


def the_step(plan):
    """(start, stop, transition, waypoints): the stances around the right foot's step, the
    posture of its addition, and the sole's path from its place on rung 1."""
    start, stop = limb_step(plan, LIMB, SOURCE, TARGET)
    transition = plan.stances[stop].transition
    source = next(c for c in plan.stances[start].contacts if c.limb == LIMB)
    target = next(c for c in plan.stances[stop].contacts if c.limb == LIMB)
    waypoints = foot_waypoints(plan.ladder, source.placement_world[:3, 3], SOURCE, target)
    return start, stop, transition, waypoints


def held_placements(planned) -> dict[str, pin.SE3]:
    return {c.limb: pin.SE3(c.placement_world[:3, :3], c.placement_world[:3, 3])
            for c in planned.contacts if c.limb != LIMB}


def sole_rotation(transition) -> np.ndarray:
    return next(c.placement_world[:3, :3] for c in transition.contacts if c.limb == LIMB)


@pytest.mark.parametrize("waypoint", [1, 2, 3],
                         ids=["lifted", "behind_the_next_rung", "over_the_next_rung"])
def test_the_body_holds_the_carried_sole_at_its_waypoint_clear_of_the_ladder(plan, online,
                                                                               waypoint):
    _, _, transition, waypoints = the_step(plan)
    held = held_placements(transition)
    goal = waypoints[waypoint]
    result = online.swing_posture(transition, held, LIMB, pin.SE3(sole_rotation(transition), goal),
                                  transition.q)
    assert result.converged, result.status
    robot = online.robot
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, result.q)
    sole = data.oMf[robot.frame_id(FRAME)].translation
    assert np.linalg.norm(sole - goal) < 2e-3
    for contact in transition.contacts:
        if contact.limb != LIMB:  # a held clamp may turn about its bar, not move
            reached = data.oMf[robot.frame_id(contact.frame)].translation
            assert np.linalg.norm(reached - held[contact.limb].translation) < 2e-3, contact.limb
    assert np.max(np.abs(result.forces[LIMB])) < 1e-6  # carried: it bears nothing
    # Clear of every ladder shape, rung 2 (the surface it is bound for) included.
    geometry = online.collision
    for ladder_geom in geometry.ladder_names:
        margin = (SOLE_STRINGER_CLEARANCE_M if ladder_geom.endswith("_stringer")
                  else CLEARANCE_MARGIN_M)
        distance = geometry.distance(data, FRAME, ladder_geom).distance
        assert distance >= margin - 1e-3, (ladder_geom, distance)
    model = robot.model
    assert np.all(result.q[7:] >= model.lowerPositionLimit[7:] - 1e-6)
    assert np.all(result.q[7:] <= model.upperPositionLimit[7:] + 1e-6)
    fraction = expert_config("LadderClimb-v0").planner.torque_fraction
    assert np.all(np.abs(result.tau[6:]) <= fraction * model.effortLimit[6:] + 1e-3)
    # Not the transition's posture, which has the sole on rung 2: the leg folds differently
    # (measured 0.46, 0.41 rad; over rung 2, the approach's start FOOT_LIFT_M above its
    # place, 0.094 rad).
    leg = [model.idx_qs[model.getJointId(f"RLEG_JOINT{i}")] for i in range(6)]
    assert np.max(np.abs(result.q[leg] - transition.q[leg])) > (0.1 if waypoint < 3 else 0.03)


def joint_limit_distances_rad(model, q: np.ndarray) -> np.ndarray:
    """(nv - 6,) each actuated joint's distance [rad] to its nearer limit."""
    return np.minimum(q[7:] - model.lowerPositionLimit[7:], model.upperPositionLimit[7:] - q[7:])


@pytest.mark.parametrize("waypoint", [1, 2, 3])
def test_the_joint_limit_margin_keeps_the_swing_posture_off_its_joint_limits(plan, waypoint):
    """Without the margin both shoulder rolls sit at their limits (measured 0.000-0.012 rad
    from them); with the expert's weight they keep 0.066-0.073 rad, the sole still at its
    waypoint."""
    _, _, transition, waypoints = the_step(plan)
    held = held_placements(transition)
    placement = pin.SE3(sole_rotation(transition), waypoints[waypoint])
    settings = expert_config("LadderClimb-v0").planner
    margin = expert_config("LadderClimb-v0").swing_joint_limit_margin
    assert margin > 0
    distances = {}
    for weight in (0.0, margin):
        swing = OnlinePostures(plan.ladder, plan.jaw_stop_rad, settings,
                               swing_joint_limit_margin=weight)
        result = swing.swing_posture(transition, held, LIMB, placement, transition.q)
        assert result.converged, (weight, result.status)
        data = swing.robot.model.createData()
        pin.framesForwardKinematics(swing.robot.model, data, result.q)
        assert np.linalg.norm(data.oMf[swing.robot.frame_id(FRAME)].translation
                              - placement.translation) < 2e-3
        distances[weight] = joint_limit_distances_rad(swing.robot.model, result.q)
    assert distances[0.0].min() < 0.02
    assert distances[margin].min() > 0.05


def test_a_negative_swing_joint_limit_margin_is_named(plan):
    with pytest.raises(ControllerError, match="swing_joint_limit_margin -1.0"):
        OnlinePostures(plan.ladder, plan.jaw_stop_rad, expert_config("LadderClimb-v0").planner,
                       swing_joint_limit_margin=-1.0)


def test_a_swing_posture_names_a_limb_it_does_not_know(plan, online):
    _, stop, transition, waypoints = the_step(plan)
    held = held_placements(transition)
    placement = pin.SE3(sole_rotation(transition), waypoints[1])
    with pytest.raises(ControllerError, match="left_hand"):
        online.swing_posture(transition, {k: v for k, v in held.items() if k != "left_hand"},
                             LIMB, placement, transition.q)
    three = plan.stances[stop - 1]  # the stance while the sole is carried: no right foot
    with pytest.raises(ControllerError, match=LIMB):
        online.swing_posture(three, held, LIMB, placement, three.q)


NEAR_LIMIT_RAD = 0.02  # a joint this near its limit has no room left for the QP


def carry_the_sole(plan, swing: OnlinePostures | None) -> dict:
    """The right foot's step in MuJoCo from its planned stance on rung 1, the swing postures
    from ``swing`` (None: none): over its transfer, the model's sole's largest distance [m]
    from its position task's target, its right hip roll's and every joint's least distance to
    a limit [rad], the joint-seconds its joints spent within NEAR_LIMIT_RAD of one; the body's
    first ramp; the outcome."""
    start, stop, _, _ = the_step(plan)
    env, obs, _, _ = start_in_stance("LadderClimb-v0", plan, start)
    info = {}
    execution = PlanExecution(plan, start, stop, obs, swing_postures=swing)
    model = execution.controller.robot.model
    roll = model.idx_qs[model.getJointId("RLEG_JOINT1")]
    limits = model.lowerPositionLimit[roll], model.upperPositionLimit[roll]
    record = {"hip_roll_margin_rad": np.inf, "sole_lag_m": 0.0, "first_ramp": None,
              "last_ramp": None, "failure": "", "near_limit_s": 0.0,
              "joint_margins_rad": np.full(model.nv - 6, np.inf)}
    try:
        while not execution.finished and not execution.failure:
            obs, _, terminated, _, info = env.step(execution.act(obs))
            if terminated:
                record["failure"] = info["failure"]
                break
            state = execution.machine.current
            if isinstance(state, Transfer) and state.limb == LIMB and hasattr(state, "body"):
                if record["first_ramp"] is None:
                    record["first_ramp"] = state.body.name
                record["last_ramp"] = state.body.name
                robot = execution.controller.robot
                sole = robot.data.oMf[robot.frame_id(FRAME)].translation
                record["sole_lag_m"] = max(record["sole_lag_m"],
                                           float(np.linalg.norm(sole - state.position.target)))
                q = execution.controller.q[roll]
                record["hip_roll_margin_rad"] = min(record["hip_roll_margin_rad"],
                                                    q - limits[0], limits[1] - q)
                margins = joint_limit_distances_rad(model, execution.controller.q)
                record["joint_margins_rad"] = np.minimum(record["joint_margins_rad"], margins)
                record["near_limit_s"] += execution.controller.dt * np.count_nonzero(
                    margins < NEAR_LIMIT_RAD)
        record.update(execution_failure=execution.failure, contacts=info["contacts"],
                      grasping=info["grasping"])
    finally:
        env.close()
    return record


@pytest.fixture(scope="module")
def carried(plan, online):
    return {"swing": carry_the_sole(plan, online), "plain": carry_the_sole(plan, None)}


def test_the_body_goes_through_the_swing_postures_and_the_sole_lands_on_its_rung(carried):
    run = carried["swing"]
    assert run["failure"] == "" and run["execution_failure"] == "", run
    assert run["first_ramp"] == f"swing_{LIMB}_1"
    # The last ramp goes to the swing posture at the approach's start, the path's end.
    assert run["last_ramp"] == f"swing_{LIMB}_3"
    assert run["contacts"][LIMB] == (TARGET,)
    assert run["grasping"] == {"right_hand": "rung_6", "left_hand": "rung_6"}
    assert carried["plain"]["first_ramp"] == carried["plain"]["last_ramp"] == "shift_posture"


def test_the_swing_postures_bring_the_sole_nearer_its_path_and_the_joints_off_their_limits(
        carried):
    """Measured: the model's sole at most 135 mm behind its moving target with the swing
    postures, 157 mm without; its joints within NEAR_LIMIT_RAD of a limit for 1.75 joint-
    seconds of the transfer, 6.65 without (6.75 with swing postures solved without their
    joint-limit margin: the shoulder rolls stay at their limits), the right hip roll at least
    0.104 rad from its limit (0.129 without, 0.147 without the margin)."""
    swing, plain = carried["swing"], carried["plain"]
    print({k: (swing[k], plain[k]) for k in ("sole_lag_m", "near_limit_s",
                                              "hip_roll_margin_rad")})
    assert swing["sole_lag_m"] < 0.9 * plain["sole_lag_m"]
    assert swing["near_limit_s"] < 0.5 * plain["near_limit_s"]
    assert swing["hip_roll_margin_rad"] > 0.1  # outside the posture's band at its limits
