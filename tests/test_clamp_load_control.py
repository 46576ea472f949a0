"""The load control of the held clamps while standing (expert/clamp_load_control.py), in MuJoCo.

HRP-2 starts in the planned stance of LadderMount-v0's preset (0.50 m, firm clamps) where both
clamps hold rung 4 and both soles stand on the floor. The clamps' planned forces are then moved
apart (the right clamp asked to carry more weight, the left one less, the sum unchanged): with
the load control each real clamp force follows its target, without it (zero admittance) the
servos' strain keeps them where it puts them. Both runs hold the same stance, so neither the
clamps nor the soles may slide, and no servo may reach its torque limit.
"""

import numpy as np
import pytest
from planned_stance import both_hands_standing_index, start_in_stance

import ladder_env  # noqa: F401
from expert.clamp_load_control import ClampLoadControl
from expert.climbing_states import HANDS
from expert.controller import Controller
from expert.planner import plan_climb
from expert.robot_model import RobotModel
from models.errors import ControllerError
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset

SHIFT_N = 20.0  # vertical load moved from the left clamp's target to the right one's
RUN_S = 3.0
SITES = {"right_foot": "r_sole", "left_foot": "l_sole", "right_hand": "r_gripper",
         "left_hand": "l_gripper"}


@pytest.fixture(scope="module")
def plan():
    return plan_climb(ladder_preset("iso14122"), target_rung=1,
                      jaw_stop_rad=GRIPPER_PRESETS["firm"].jaw_stop_rad,
                      q_start=RobotModel.load().half_sitting())


def hold_with_shifted_targets(plan, admittance: float) -> dict:
    index = both_hands_standing_index(plan)
    env, obs, controller, context = start_in_stance("LadderMount-v0", plan, index)
    sim = env.unwrapped
    assert set(context.clamp_loads) == set(HANDS)
    for control in context.clamp_loads.values():
        control.admittance = admittance
    context.planned_forces["right_hand"] = context.planned_forces["right_hand"] + [0, 0, SHIFT_N]
    context.planned_forces["left_hand"] = context.planned_forces["left_hand"] - [0, 0, SHIFT_N]
    site = {limb: sim.model.site(name).id for limb, name in SITES.items()}
    start = {limb: sim.data.site_xpos[i].copy() for limb, i in site.items()}
    limit = sim.model.actuator_forcerange[:, 1]
    jaws = [sim.model.actuator(name).id for name in ("RARM_JOINT6", "LARM_JOINT6")]
    body = np.setdiff1d(np.arange(sim.model.nu), jaws)  # the jaws squeeze at their limit
    peak_torque = 0.0
    for _ in range(round(RUN_S / controller.dt)):
        sensed = controller.parse(obs)
        obs, _, terminated, _, info = env.step(controller.step(obs, sensed))
        assert not terminated, info["failure"]
        peak_torque = max(peak_torque, float(np.max(np.abs(sim.data.actuator_force[body])
                                                    / limit[body])))
    sensed = controller.parse(obs)
    record = {
        "force_error_n": {hand: float(np.linalg.norm(context.external_force(hand, sensed)
                                                     - context.planned_forces[hand]))
                          for hand in HANDS},
        "offset_m": {hand: float(np.linalg.norm(c.offset_m))
                     for hand, c in context.clamp_loads.items()},
        "motion_m": {limb: float(np.linalg.norm(sim.data.site_xpos[i] - start[limb]))
                     for limb, i in site.items()},
        "peak_torque": peak_torque,
        "grasping": info["grasping"],
        "fallbacks": controller.diagnostics.fallbacks}
    env.close()
    return record


@pytest.fixture(scope="module")
def runs(plan):
    return {"on": hold_with_shifted_targets(plan, admittance=2e-4),
            "off": hold_with_shifted_targets(plan, admittance=0.0)}


def test_the_real_clamp_forces_follow_their_targets(runs):
    on, off = runs["on"], runs["off"]
    assert all(error < 25.0 for error in on["force_error_n"].values()), on
    # Without the control the servos' strain sets the forces: the shift is not taken.
    assert max(off["force_error_n"].values()) > 3.0 * max(on["force_error_n"].values()), off
    assert on["fallbacks"] == 0


def test_the_model_clamps_move_within_the_bound(runs):
    assert all(0.0 < offset <= 0.04 for offset in runs["on"]["offset_m"].values()), runs["on"]
    assert runs["off"]["offset_m"] == {"right_hand": 0.0, "left_hand": 0.0}


def test_nothing_slides_and_no_servo_saturates(runs):
    for run in runs.values():
        assert max(run["motion_m"].values()) < 0.01, run["motion_m"]
        assert run["peak_torque"] < 0.9, run["peak_torque"]
        assert run["grasping"] == {"right_hand": "rung_4", "left_hand": "rung_4"}


def test_a_clamp_load_control_needs_a_clamp_contact():
    controller = Controller()
    with pytest.raises(ControllerError, match="not a clamp contact"):
        ClampLoadControl(controller, "right_foot", lambda sensed: np.zeros(3),
                         lambda sensed: None, admittance_m_per_ns=1e-4, max_offset_m=0.01)
