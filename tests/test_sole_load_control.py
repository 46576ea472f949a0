"""The load control of the held soles on the ladder (expert/sole_load_control.py), in MuJoCo.

HRP-2 starts in a planned stance of the iso14122 climb (firm clamps): both soles on rung 1, both
clamps on a rung. The soles' planned loads are then moved apart (one sole asked for more, the
other for less, the sum unchanged): with the load control the split of the real soles' loads
follows, without it (zero admittance) it stays where the servos' strain puts it. Both runs hold
the same stance, so the contacts must not slide either way.
"""

import numpy as np
import pytest
from planned_stance import on_rung_one_index, start_in_stance

import ladder_env  # noqa: F401
from expert.controller import Controller
from expert.planner import plan_climb
from expert.sole_load_control import SoleLoadControl
from models.errors import ControllerError
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset

SHIFT_N = 60.0  # moved from the right sole's target load to the left one's
RUN_S = 3.0
SITES = {"right_foot": "r_sole", "left_foot": "l_sole", "right_hand": "r_gripper",
         "left_hand": "l_gripper"}


@pytest.fixture(scope="module")
def plan():
    return plan_climb(ladder_preset("iso14122"), jaw_stop_rad=GRIPPER_PRESETS["firm"].jaw_stop_rad,
                      target_rung=2)


def hold_with_shifted_targets(plan, admittance: float) -> dict:
    index = on_rung_one_index(plan)
    env, obs, controller, context = start_in_stance("LadderClimb-v0", plan, index)
    sim = env.unwrapped
    assert set(context.sole_loads) == {"right_foot", "left_foot"}
    for control in context.sole_loads.values():
        control.admittance = admittance
    context.planned_forces["left_foot"] = context.planned_forces["left_foot"] + [0, 0, SHIFT_N]
    context.planned_forces["right_foot"] = (context.planned_forces["right_foot"]
                                            - [0, 0, SHIFT_N])
    site = {limb: sim.model.site(name).id for limb, name in SITES.items()}
    start = {limb: sim.data.site_xpos[i].copy() for limb, i in site.items()}
    for _ in range(round(RUN_S / controller.dt)):
        sensed = controller.parse(obs)
        obs, _, terminated, _, info = env.step(controller.step(obs, sensed))
        assert not terminated, info["failure"]
    sensed = controller.parse(obs)
    planned = {limb: float(context.planned_forces[limb][2]) for limb in context.sole_loads}
    carried = {limb: float(context.external_force(limb, sensed)[2]) for limb in planned}
    record = {
        # The left sole's share of what the two soles carry, against its planned share.
        "left_share_error": (carried["left_foot"] / sum(carried.values())
                             - planned["left_foot"] / sum(planned.values())),
        "control_error_n": {limb: c.error_n for limb, c in context.sole_loads.items()},
        "offset_m": {limb: c.offset_m for limb, c in context.sole_loads.items()},
        "motion_m": max(float(np.linalg.norm(sim.data.site_xpos[i] - start[limb]))
                        for limb, i in site.items() if limb.endswith("foot")),
        "fallbacks": controller.diagnostics.fallbacks}
    env.close()
    return record


@pytest.fixture(scope="module")
def runs(plan):
    return {"on": hold_with_shifted_targets(plan, admittance=1e-4),
            "off": hold_with_shifted_targets(plan, admittance=0.0)}


def test_the_split_of_the_soles_real_loads_follows_the_plan(runs):
    on, off = runs["on"], runs["off"]
    assert abs(on["left_share_error"]) < 0.03, on
    assert all(abs(error) < 10.0 for error in on["control_error_n"].values()), on
    # Without the control the servos' strain keeps the split: the shift is not taken.
    assert off["left_share_error"] < -0.1, off
    assert on["fallbacks"] == 0


def test_the_model_soles_move_along_their_normals_within_the_bound(runs):
    offsets = runs["on"]["offset_m"]
    # More load is asked of the left sole: its model goes into the rung, the right one's out.
    assert offsets["left_foot"] > 0.0 > offsets["right_foot"], offsets
    assert all(abs(offset) <= 0.02 for offset in offsets.values())
    assert runs["off"]["offset_m"] == {"right_foot": 0.0, "left_foot": 0.0}


def test_the_soles_do_not_slide_on_their_rung(runs):
    assert runs["on"]["motion_m"] < 0.005
    assert runs["off"]["motion_m"] < 0.005


def test_a_sole_load_control_needs_a_sole_contact():
    controller = Controller()
    with pytest.raises(ControllerError, match="not a sole contact"):
        SoleLoadControl(controller, "right_hand", lambda sensed: np.zeros(3),
                        lambda sensed: None)
