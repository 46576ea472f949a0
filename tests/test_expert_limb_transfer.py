"""On the ladder, in MuJoCo, through the environment: three contacts held while the fourth
limb moves to another rung and makes contact there (issue 3, test 4), carried out by the
climbing states between two planned stances; and the waist's orientation error with the
ankle compliance compensation off and on (issue 3, test 6).

The plan is the iso14122 climb with the firm grippers; the robot starts in a planned stance
(``reset(options={"initial_qpos": ...})``): with both feet on rung 1 and both clamps on rung
6, the right foot goes to rung 2; with both clamps on rung 4, the right clamp goes to rung 5
while the robot hangs from the left one (the clamp's real place is the sensed one, 4-6 cm off
the controller's model).
"""

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from planned_stance import expert_plan_of_first_hand_changes, start_in_stance

import ladder_env  # noqa: F401
from expert.climbing_states import HANDS, change_states
from expert.fsm import DONE
from expert.plan_execution import PlanExecution
from expert.planner import plan_climb
from expert.stance_problem import contact_geoms
from ladder_env.initial_posture import planned_qpos
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset

SITES = {"right_foot": "r_sole", "left_foot": "l_sole", "right_hand": "r_gripper",
         "left_hand": "l_gripper"}
SETTLE_TICKS = 100  # the controller holds the final stance this long after the last state


@pytest.fixture(scope="module")
def plan():
    return plan_climb(ladder_preset("iso14122"), jaw_stop_rad=GRIPPER_PRESETS["firm"].jaw_stop_rad,
                      target_rung=2)


def limb_step(plan, limb: str, source: str, target: str) -> tuple[int, int]:
    """(start, stop): the stances before ``limb`` leaves ``source`` and after it holds
    ``target`` (a removal then an addition)."""
    for index in range(1, len(plan.stances) - 1):
        before, after = plan.stances[index - 1].stance, plan.stances[index + 1].stance
        if before.surface(limb) == source and after.surface(limb) == target:
            return index - 1, index + 1
    raise AssertionError(f"the plan has no step of the {limb} from {source} to {target}")


def transfer(plan, compensation: bool, limb: str = "right_foot", source: str = "rung_1",
             target: str = "rung_2") -> dict:
    start, stop = limb_step(plan, limb, source, target)
    env = gym.make("LadderClimb-v0", gripper="firm", ladder=plan.ladder,
                   max_episode_steps=100_000)
    env.reset(seed=0)
    sim = env.unwrapped
    stance = plan.stances[start]
    shut = [HANDS[c.limb] for c in stance.contacts if c.limb in HANDS]
    obs, info = env.reset(seed=0, options={
        "initial_qpos": planned_qpos(sim.model, plan.joint_names, stance.q, plan.jaw_stop_rad),
        "shut_clamps": shut})
    execution = PlanExecution(plan, start, stop, obs)
    execution.controller.compensation.enabled = compensation
    held = [other for other in SITES if other != limb]
    site = {other: sim.model.site(name).id for other, name in SITES.items()}
    held_start = {other: sim.data.site_xpos[site[other]].copy() for other in held}
    waist = sim.model.body("waist").id
    record = {"failure": "none", "waist_error_rad": [], "torque_ratio": 0.0, "solved": True}
    limit = sim.model.actuator_forcerange[:, 1]
    jaws = [sim.model.actuator(name).id for name in ("RARM_JOINT6", "LARM_JOINT6")]
    body = np.setdiff1d(np.arange(sim.model.nu), jaws)
    settle = SETTLE_TICKS
    while settle > 0:
        obs, _, terminated, _, info = env.step(execution.act(obs))
        record["solved"] &= execution.controller.diagnostics.fallbacks == 0
        ratio = np.abs(sim.data.actuator_force[body]) / limit[body]
        record["torque_ratio"] = max(record["torque_ratio"], float(ratio.max()))
        target = execution.context.waist.target
        real = sim.data.xmat[waist].reshape(3, 3)
        record["waist_error_rad"].append(float(np.linalg.norm(pin.log3(real @ target.T))))
        if terminated:
            record["failure"] = info["failure"]
            break
        if execution.failure:
            break
        if execution.finished:
            settle -= 1
    record.update(
        execution_failure=execution.failure, outputs=[r.output for r in execution.log],
        contacts=info["contacts"], grasping=info["grasping"],
        right_ankle_n=float(np.linalg.norm(obs[sim.observation_structure["wrench_right_ankle"]][:3])),
        held_motion_m=max(float(np.linalg.norm(sim.data.site_xpos[site[other]] - held_start[other]))
                          for other in held),
        duration_s=float(sim.data.time))
    env.close()
    return record


@pytest.fixture(scope="module")
def runs(plan):
    return {"on": transfer(plan, compensation=True), "off": transfer(plan, compensation=False)}


@pytest.fixture(scope="module")
def hand_change():
    # The plan as the expert makes it (its standing postures, grasp strategies and held-turn
    # cost, from half-sitting).
    return transfer(expert_plan_of_first_hand_changes(), compensation=True, limb="right_hand",
                    source="rung_4", target="rung_5")


def test_the_foot_reaches_the_next_rung_and_makes_contact(runs):
    run = runs["on"]
    assert run["failure"] == "none" and run["execution_failure"] == ""
    assert all(output == DONE for output in run["outputs"]), run["outputs"]
    assert run["contacts"]["right_foot"] == ("rung_2",)
    assert run["right_ankle_n"] > 50.0  # loaded: it carries part of the robot there


def test_the_three_other_contacts_hold(runs):
    run = runs["on"]
    assert run["contacts"]["left_foot"] == ("rung_1",)
    assert run["grasping"] == {"right_hand": "rung_6", "left_hand": "rung_6"}
    assert run["held_motion_m"] < 0.03


def test_the_qp_solves_and_the_servos_stay_within_their_limits(runs):
    run = runs["on"]
    assert run["solved"]
    assert run["torque_ratio"] < 1.0


def test_the_compensation_reduces_the_waist_orientation_error(runs):
    on, off = (np.sqrt(np.mean(np.square(runs[k]["waist_error_rad"]))) for k in ("on", "off"))
    assert runs["off"]["failure"] == "none"
    assert off > 1.2 * on, f"waist RMS error: {off:.4f} rad off, {on:.4f} rad on"


def test_the_right_clamp_goes_to_the_next_rung_while_the_robot_hangs_from_the_left(hand_change):
    run = hand_change
    assert run["failure"] == "none" and run["execution_failure"] == "", run["outputs"]
    assert all(output == DONE for output in run["outputs"]), run["outputs"]
    assert run["grasping"] == {"right_hand": "rung_5", "left_hand": "rung_4"}
    assert run["contacts"]["right_foot"] == ("rung_1",)
    assert run["contacts"]["left_foot"] == ("rung_1",)
    assert run["held_motion_m"] < 0.03
    assert run["solved"] and run["torque_ratio"] < 1.0


def test_a_clamp_shut_on_the_ladder_is_loaded_before_its_contact_is_added(plan):
    seen = set()
    for index in range(1, len(plan.stances)):
        before, after = plan.stances[index - 1].stance, plan.stances[index].stance
        change = before.change_to(after)
        limb = change.contact.limb
        if change.kind == "remove" or limb not in HANDS:
            continue
        names = [state.name for state in change_states(plan, index)]
        after_shut = names[names.index(f"shut_{limb}") + 1]
        standing = after.stands_on_ground
        assert after_shut == (f"add_{limb}" if standing else f"load_{limb}"), (index, names)
        seen.add(standing)
    assert seen == {True, False}  # the plan has both: the mount's grasps and the climb's


def test_the_held_contacts_geoms_leave_the_collision_pairs(plan):
    """On the ladder a held contact's geoms have no collision rows (its contact rows keep its
    place; the model's held clamp inside its stringer made every QP of a foot's transfer
    infeasible), while the rest of the limb keeps its rows against the ladder."""
    index = next(i for i, s in enumerate(plan.stances)
                 if len(s.contacts) == 4 and all(c.surface != "floor" for c in s.contacts))
    env, obs, controller, context = start_in_stance("LadderClimb-v0", plan, index)
    try:
        context.refresh_collision_pairs()
        pairs = set(context.collision.pairs)
        held = {geom for limb in context.support().contacts for geom in contact_geoms(limb)}
        assert len(held) == 10  # two soles, two clamps' palm, walls and jaw
        assert not {robot_geom for robot_geom, _ in pairs} & held
        assert ("l_forearm", "left_stringer") in pairs and ("r_shin", "rung_1") in pairs
    finally:
        env.close()
