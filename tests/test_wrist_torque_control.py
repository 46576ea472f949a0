"""The wrist torque control of the held clamps (expert/wrist_torque_control.py), in MuJoCo.

HRP-2 starts in a planned stance of the iso14122 climb (the preset's 0.50 m, firm clamps): both
soles on rung 1, one clamp on rung 4, the other hand free, the body hanging from the held clamp
as the plan has it. The held wrist pitch carries the bar's force times its lever. With the
control the held clamp turns about its bar until that torque is nearly gone; without it
(zero rate) the torque stays where the servos' strain puts it. The wrist torque the control
reads from the wrist's force sensor is the one MuJoCo's servo exerts (opposite sign).
"""

import numpy as np
import pinocchio as pin
import pytest
from planned_stance import start_in_stance

import ladder_env  # noqa: F401
from expert.climbing_states import HANDS
from expert.controller import Controller
from expert.planner import plan_climb
from expert.wrist_torque_control import WRIST_PITCH_JOINT, WristTorqueControl, fit_turn_window
from models.errors import ControllerError
from models.hrp2 import GRIPPER_PRESETS
from models.hrp2.gripper import box_bar_fit_turns
from models.ladder_spec import ladder_preset
from models.stance_geometry import HAND_ON_RUNG_ROTATION

RUN_S = 3.0
# A turn window as a square bar's (a 34.7 mm one fits the firm clamp within 0.1 rad of face-on).
WINDOW_RAD = (-0.05, 0.05)
SITES = {"right_foot": "r_sole", "left_foot": "l_sole", "right_hand": "r_gripper",
         "left_hand": "l_gripper"}


@pytest.fixture(scope="module")
def plan():
    return plan_climb(ladder_preset("iso14122"), jaw_stop_rad=GRIPPER_PRESETS["firm"].jaw_stop_rad,
                      target_rung=2)


def one_hand_index(plan) -> int:
    """The first stance with both soles on rung 1 and one clamp held."""
    for index, planned in enumerate(plan.stances):
        stance = planned.stance
        if (stance.surface("right_foot") == stance.surface("left_foot") == "rung_1"
                and sum(bool(stance.surface(hand)) for hand in HANDS) == 1):
            return index
    raise AssertionError("the plan has no stance on rung 1 with one clamp held")


def hang(plan, rate_per_s: float, turn_window_rad: tuple[float, float] | None = None) -> dict:
    index = one_hand_index(plan)
    env, obs, controller, context = start_in_stance("LadderClimb-v0", plan, index)
    sim = env.unwrapped
    (hand, control), = context.wrist_torques.items()
    assert control.turn_window is None  # a round rung fits the cavity at any turn
    control.rate = rate_per_s
    control.turn_window = turn_window_rad
    servo = sim.model.actuator(WRIST_PITCH_JOINT[HANDS[hand]]).id
    site = {limb: sim.model.site(name).id for limb, name in SITES.items()}
    start = {limb: sim.data.site_xpos[i].copy() for limb, i in site.items()}
    servo_torque, read_error = [], []
    for _ in range(round(RUN_S / controller.dt)):
        sensed = controller.parse(obs)
        obs, _, terminated, _, info = env.step(controller.step(obs, sensed))
        assert not terminated, info["failure"]
        servo_torque.append(float(sim.data.actuator_force[servo]))
        read_error.append(abs(control.torque_nm + servo_torque[-1]))
    last_second = round(1.0 / controller.dt)
    record = {
        "hand": hand,
        "servo_torque_nm": float(np.mean(np.abs(servo_torque[-last_second:]))),
        "read_error_nm": float(np.median(read_error)),
        "turn_rad": control.turn_rad,
        "motion_m": {limb: float(np.linalg.norm(sim.data.site_xpos[i] - start[limb]))
                     for limb, i in site.items() if context.surfaces.get(limb)},
        "grasping": info["grasping"][hand],
        "fallbacks": controller.diagnostics.fallbacks}
    env.close()
    return record


@pytest.fixture(scope="module")
def runs(plan):
    return {"on": hang(plan, rate_per_s=2.0), "off": hang(plan, rate_per_s=0.0),
            "windowed": hang(plan, rate_per_s=2.0, turn_window_rad=WINDOW_RAD)}


def test_the_wrist_torque_read_from_the_sensor_is_the_servos(runs):
    assert runs["off"]["read_error_nm"] < 0.5, runs["off"]


def test_turning_the_clamp_about_its_bar_unloads_the_wrist(runs):
    on, off = runs["on"], runs["off"]
    assert off["servo_torque_nm"] > 3.0, off  # the hanging body loads the wrist
    assert on["servo_torque_nm"] < 0.3 * off["servo_torque_nm"], (on, off)
    assert 0.0 < abs(on["turn_rad"]) <= 0.35
    assert off["turn_rad"] == 0.0
    assert on["fallbacks"] == 0


def test_the_clamp_turns_on_its_bar_without_sliding(runs):
    for run in runs.values():
        assert run["grasping"].startswith("rung_"), run
        assert max(run["motion_m"].values()) < 0.01, run["motion_m"]


def test_the_turn_stays_where_the_bar_fits_the_cavity(runs):
    assert abs(runs["on"]["turn_rad"]) > WINDOW_RAD[1]  # unbounded, it turns farther
    windowed = runs["windowed"]
    assert WINDOW_RAD[0] - 1e-12 <= windowed["turn_rad"] <= WINDOW_RAD[1] + 1e-12
    assert windowed["servo_torque_nm"] > runs["on"]["servo_torque_nm"]  # less unloaded
    assert windowed["grasping"].startswith("rung_")


def test_the_turn_window_of_a_square_bar():
    fit = box_bar_fit_turns(GRIPPER_PRESETS["firm"].jaw_stop_rad, 0.0347, 0.0347)
    face_on_window = next(w for w in fit if w[0] < 0.0 < w[1])  # and a quarter turn apart
    assert face_on_window[1] < 0.12  # within 0.1 rad of face-on
    face_on = HAND_ON_RUNG_ROTATION
    turned = face_on @ pin.exp3(np.array([0.0, 0.05, 0.0]))  # 0.05 rad about the bar
    low, high = fit_turn_window(fit, turned)
    assert (low, high) == pytest.approx((face_on_window[0] - 0.05, face_on_window[1] - 0.05))
    # Turned past it (0.4 rad, as seed 1008's model clamp), the nearest window: turn back.
    low, high = fit_turn_window(fit, face_on @ pin.exp3(np.array([0.0, 0.4, 0.0])))
    assert high < 0.0
    assert fit_turn_window(None, face_on) is None  # a round bar fits at any turn
    assert fit_turn_window((), face_on) == (0.0, 0.0)


def test_a_wrist_torque_control_needs_a_clamp_contact():
    controller = Controller()
    with pytest.raises(ControllerError, match="not a clamp contact"):
        WristTorqueControl(controller, "right_foot", "right")
    with pytest.raises(ControllerError, match="hand must be"):
        WristTorqueControl(controller, "right_hand", "middle")
