"""Where the real robot is, from its clamps shut on rungs of the known ladder
(expert/clamp_localization.py, and ClimbContext's sensed kinematics placed by it).

Geometry: a clamp placed as the planner and the environments place it on a rung (the bar on the
shut lip) holds the rung in its cavity (no offset); moved inside the cavity's room, or along the
rung, it still does; moved beyond the room, the offset is the part beyond it.

In MuJoCo: HRP-2 starts in LadderMount-v0's planned stance with both clamps on rung 4 and both
soles on the floor; the contexts' sole anchors are then moved 80 mm behind the real soles, as if
both had slid 80 mm towards the ladder unseen (tasks-v0 seed 1008 slid 8-10 cm). Placed at the
anchors alone, the sensed soles are 80 mm off the real ones; placed from the clamps, within the
firm cavity's room of them.
"""

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from planned_stance import both_hands_standing_index, start_in_stance

import ladder_env  # noqa: F401
from expert.clamp_localization import bar_room_local, cavity_offset_world
from expert.planner import plan_climb
from expert.robot_model import RobotModel
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset
from models.stance_geometry import HAND_ON_RUNG_ROTATION, clamp_on_rung_position

JAW_STOP_RAD = GRIPPER_PRESETS["firm"].jaw_stop_rad
RUNG = 4
SLIDE_M = np.array([0.08, 0.0, 0.0])  # the soles' unseen slide towards the ladder


@pytest.fixture(scope="module")
def ladder():
    return ladder_preset("iso14122")


def clamp_on_rung(ladder, shift_world=(0.0, 0.0, 0.0)) -> pin.SE3:
    position = clamp_on_rung_position(ladder, RUNG, 0.0, JAW_STOP_RAD)
    return pin.SE3(HAND_ON_RUNG_ROTATION, position + np.asarray(shift_world))


def test_a_clamp_placed_on_its_rung_holds_it_in_its_cavity(ladder):
    assert np.linalg.norm(cavity_offset_world(ladder, JAW_STOP_RAD, RUNG,
                                              clamp_on_rung(ladder))) < 1e-12
    # Along the rung, a clamp cannot tell where it is.
    along = cavity_offset_world(ladder, JAW_STOP_RAD, RUNG, clamp_on_rung(ladder, (0, 0.1, 0)))
    assert np.linalg.norm(along) < 1e-12


def test_a_clamp_off_its_rung_is_offset_by_what_lies_beyond_the_room(ladder):
    (across_low, across_high), (lip, palm) = bar_room_local(ladder, JAW_STOP_RAD)
    assert across_high - across_low > 0.03  # 75 mm across a 25-35 mm rung
    assert 0.0 < palm - lip < 0.015  # along the pull: the cavity past the bar, the 2 mm clearance
    # Up by less than the room across (the clamp's x is world up): still holding it.
    inside = cavity_offset_world(ladder, JAW_STOP_RAD, RUNG,
                                 clamp_on_rung(ladder, (0, 0, 0.8 * across_high)))
    assert np.linalg.norm(inside) < 1e-12
    up = cavity_offset_world(ladder, JAW_STOP_RAD, RUNG, clamp_on_rung(ladder, (0, 0, 0.1)))
    assert up == pytest.approx([0.0, 0.0, -(0.1 - across_high)], abs=1e-9)
    # Towards the robot, the bar already on the lip: the whole move.
    back = cavity_offset_world(ladder, JAW_STOP_RAD, RUNG, clamp_on_rung(ladder, (-0.1, 0, 0)))
    assert back == pytest.approx([0.1, 0.0, 0.0], abs=1e-9)
    # Towards the ladder, the bar first crosses the room to the palm.
    ahead = cavity_offset_world(ladder, JAW_STOP_RAD, RUNG, clamp_on_rung(ladder, (0.1, 0, 0)))
    assert ahead == pytest.approx([-(0.1 - (palm - lip)), 0.0, 0.0], abs=1e-9)


def test_a_bar_bigger_than_the_cavity_leaves_it_a_line():
    too_big = SimpleNamespace(rung_vertical_size=0.1, rung_step_depth=0.1)  # 0.075 x 0.036 m
    (across_low, across_high), (lip, palm) = bar_room_local(too_big, JAW_STOP_RAD)
    assert across_low == across_high == 0.0
    assert lip == palm


@pytest.fixture(scope="module")
def plan(ladder):
    return plan_climb(ladder, target_rung=1, jaw_stop_rad=JAW_STOP_RAD,
                      q_start=RobotModel.load().half_sitting())


def sensed_sole_errors_m(plan, localize: bool, slide_m: np.ndarray) -> tuple[float, np.ndarray]:
    """(the largest sensed-real distance of the soles [m], the clamps' offset [m]) with the
    sole anchors ``slide_m`` behind the real soles."""
    env, obs, controller, context = start_in_stance("LadderMount-v0", plan,
                                                    both_hands_standing_index(plan))
    sim = env.unwrapped
    context.localize_from_clamps = localize
    for site in ("r_sole", "l_sole"):
        context.anchors[site] = sim.data.site(site).xpos - slide_m
    sensed = controller.parse(obs)
    for _ in range(round(1.0 / controller.dt)):  # a second of ticks through the filter
        context.time_s += controller.dt
        context.sensed_kinematics(sensed)
    errors = [np.linalg.norm(context.sensed_frame_position(site, sensed)
                             - sim.data.site(site).xpos) for site in ("r_sole", "l_sole")]
    offset = context.clamp_offset_m.copy()
    env.close()
    return max(errors), offset


def test_the_clamps_place_the_sensed_soles_the_anchors_lost(plan):
    unseen, _ = sensed_sole_errors_m(plan, localize=False, slide_m=SLIDE_M)
    assert unseen > 0.07
    found, offset = sensed_sole_errors_m(plan, localize=True, slide_m=SLIDE_M)
    assert offset[0] > 0.05  # forward, as they slid
    # 30 mm measured: the offsets' 15 mm deadband, and the clamps, turned about their bar,
    # take part of the slide across their cavity, where its room is 50 mm (21 mm without the
    # deadband).
    assert found < 0.035
    # With the anchors right, the clamps agree with them: no move.
    _, offset = sensed_sole_errors_m(plan, localize=True, slide_m=np.zeros(3))
    assert np.linalg.norm(offset) < 0.01
