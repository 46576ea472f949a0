"""The first hand change on the ladder, in MuJoCo: the shift before the hand leaves
(expert.climbing_states.removal_force_targets) and the held clamp turned about its bar as the
plan turns it (ShiftPosture, expert.wrist_torque_control).

HRP-2 starts in the expert's plan of LadderClimb-v0's default ladder (iso14122, 0.50 m, firm
clamps) in the stance before a hand first leaves its rung: both soles on rung 1, both clamps
on rung 4. The change's first state shifts the body to the transition posture. The sole load
controls split the soles' real load as the shift's force targets ask: the stance after the
removal's (the sole under the leaving hand carries its share of the body), not the transition
posture's own, which the planner leaves free and which here hangs the body from the other
side's clamp and sole. (The clamps keep the transition's forces: standing, the mount tests
measure them.) Then the whole change of that hand to rung 5 runs: the plan turns the held
clamp about its bar by about 0.4 rad between the posture before the hand leaves and the one the
body holds while it is carried (1.2 rad before the planner's held-turn cost), and the
controller turns it along.
"""

import numpy as np
import pytest
from planned_stance import expert_plan_of_first_hand_changes, start_in_stance

import ladder_env  # noqa: F401
from expert.climbing_states import HANDS, ShiftPosture, change_states, removal_force_targets
from expert.fsm import StateMachine
from expert.plan_execution import PlanExecution

FEET = ("right_foot", "left_foot")


@pytest.fixture(scope="module")
def plan():
    return expert_plan_of_first_hand_changes()


def first_hand_removal_index(plan) -> int:
    """The first stance a hand leaves the ladder into, both soles on rung 1."""
    for index in range(1, len(plan.stances)):
        change = plan.stances[index - 1].stance.change_to(plan.stances[index].stance)
        stance = plan.stances[index].stance
        if (change.kind == "remove" and change.contact.limb in HANDS
                and stance.surface("right_foot") == stance.surface("left_foot") == "rung_1"):
            return index
    raise AssertionError("the plan has no hand leaving the ladder with both soles on rung 1")


def shift_before_removal(plan, stance_after_targets: bool) -> dict:
    index = first_hand_removal_index(plan)
    leaving = plan.stances[index - 1].stance.change_to(plan.stances[index].stance).contact.limb
    shift = change_states(plan, index)[0]
    assert isinstance(shift, ShiftPosture) and shift.name == f"shift_to_lift_{leaving}"
    if not stance_after_targets:  # the transition posture's own forces, as before the fix
        shift.force_targets = None
    env, obs, controller, context = start_in_stance("LadderClimb-v0", plan, index - 1)
    assert set(context.sole_loads) == set(FEET)
    machine = StateMachine(lambda state, output: None)
    machine.begin(shift)
    steps = 0
    while not machine.finished:
        sensed = controller.parse(obs)
        machine.tick(context, sensed, steps * controller.dt)
        obs, _, terminated, _, info = env.step(controller.step(obs, sensed))
        assert not terminated, info["failure"]
        steps += 1
    sensed = controller.parse(obs)
    carried = {foot: float(context.external_force(foot, sensed)[2]) for foot in FEET}
    same_side = f"{leaving.split('_')[0]}_foot"
    after = {foot: float(plan.stances[index].contact(foot).forces_world.sum(axis=0)[2])
             for foot in FEET}
    record = {"leaving": leaving,
              "share": carried[same_side] / sum(carried.values()),
              "planned_share": after[same_side] / sum(after.values()),
              "fallbacks": controller.diagnostics.fallbacks}
    env.close()
    return record


@pytest.fixture(scope="module")
def runs(plan):
    return {"after": shift_before_removal(plan, stance_after_targets=True),
            "transition": shift_before_removal(plan, stance_after_targets=False)}


def test_the_shift_asks_the_soles_for_the_stance_afters_forces_none_of_the_leaving_limb(plan):
    index = first_hand_removal_index(plan)
    after = plan.stances[index]
    transition = after.transition
    leaving = plan.stances[index - 1].stance.change_to(after.stance).contact.limb
    targets = removal_force_targets(transition, after, leaving)
    assert set(targets) == {c.limb for c in transition.contacts}
    assert np.array_equal(targets[leaving], np.zeros(3))
    for contact in after.contacts:
        source = after if contact.limb in FEET else transition
        assert np.allclose(targets[contact.limb],
                           source.contact(contact.limb).forces_world.sum(axis=0))


def test_the_sole_under_the_leaving_hand_keeps_its_share_of_the_load(runs):
    after, transition = runs["after"], runs["transition"]
    # The real split of the soles' vertical load follows the stance after the removal.
    assert abs(after["share"] - after["planned_share"]) < 0.1, after
    # The transition posture's own split unloads that sole: the body hangs from the other side
    # (measured: 0.42 against 0.34; 0.45 against 0.14 before the planner's held-turn cost).
    assert transition["share"] < after["share"] - 0.05, (after, transition)
    assert after["fallbacks"] == 0


def test_the_first_hand_change_reaches_the_next_rung_within_the_servos_limits(plan):
    index = first_hand_removal_index(plan)  # the hand leaves; at index + 1 it is added higher
    after_change = plan.stances[index + 1]
    leaving = plan.stances[index - 1].stance.change_to(plan.stances[index].stance).contact.limb
    target_rung = after_change.stance.surface(leaving)
    held = next(hand for hand in HANDS if hand != leaving)
    env, obs, _, _ = start_in_stance("LadderClimb-v0", plan, index - 1)
    execution = PlanExecution(plan, index - 1, index + 1, obs)
    held_control = execution.context.wrist_torques[held]
    planned_turn = held_control.turn_to(after_change.transition.contact(held)
                                        .placement_world[:3, :3])  # while the hand is carried
    final_turn = held_control.turn_to(after_change.contact(held).placement_world[:3, :3])
    sim = env.unwrapped
    limit = sim.model.actuator_forcerange[:, 1]
    body = [sim.model.actuator(i).id for i in range(sim.model.nu)
            if not sim.model.actuator(i).name.endswith("JOINT6")]  # the jaws aside
    peak = followed = 0.0
    while not execution.finished and not execution.failure:
        obs, _, terminated, _, info = env.step(execution.act(obs))
        followed = max(followed, abs(held_control.planned_turn_rad))
        assert not terminated, (info["failure"], info["servo_off_joints"],
                                execution.machine.current.name)
        peak = max(peak, float(np.max(np.abs(sim.data.actuator_force[body]) / limit[body])))
    env.close()
    print(f"the held clamp's planned turn {planned_turn:+.2f} rad, the body servos' peak "
          f"{peak:.2f} of their limits")
    assert execution.failure == "", execution.failure
    assert info["grasping"][leaving] == target_rung and info["grasping"][held], info["grasping"]
    assert abs(planned_turn) > 0.25  # the change needs the held clamp's turn
    assert followed > abs(planned_turn) - 0.01  # turned as the plan turns it
    assert abs(held_control.planned_turn_rad - final_turn) < 0.01  # ends on the stance after
    assert peak < 1.0
