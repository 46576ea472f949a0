"""The free limbs' paths (expert.climbing_states.foot_waypoints): a sole carried from one rung
to the next keeps its side clear of the stringers until it is carried over its rung; a sole
bound for a rung may land where it is along the rung, on its own side, clear of the stringer
(sole_along_rung_slack), off its place along its length (sole_length_shortfall), and from
below its approach's start while over its rung (sole_may_land)."""

import numpy as np
import pytest

from expert.climbing_states import (
    FOOT_LANDING_CLEARANCE_M,
    FOOT_LIFT_M,
    FOOT_SWING_CLEARANCE_M,
    LIMB_TRANSFER_REACH_M,
    SOLE_AHEAD_SLACK_M,
    SOLE_LENGTH_SLACK_M,
    approach_offset,
    foot_waypoints,
    sole_along_rung_slack,
    sole_clear_x,
    sole_length_shortfall,
    sole_may_land,
)
from expert.stance_problem import SOLE_EDGE_MARGIN_M, SOLE_MIN_Y_M
from expert.plan import PlannedContact
from models.hrp2 import spec as hrp2_spec
from models.ladder_spec import ladder_preset
from models.stance_geometry import climbing_foot_half_spacing, sole_on_rung_position


def sole_on_rung(ladder, rung: int, y: float) -> PlannedContact:
    placement = np.eye(4)
    placement[:3, 3] = sole_on_rung_position(ladder, rung, y)
    return PlannedContact("right_foot", f"rung_{rung}", "sole_on_rung", "cylindrical", "r_sole",
                          np.zeros((4, 3)), np.tile([0.0, 0.0, 1.0], (4, 1)), np.zeros((4, 3)),
                          placement, 1.0)


@pytest.mark.parametrize("clear_width", [0.50, 0.60])
def test_a_rising_sole_stays_clear_of_the_stringer(clear_width):
    """On the 0.50 m iso14122 ladder a planned sole's side is 10 mm from the stringer: the
    real right sole swung 15 mm outwards as it rose, caught the stringer and stuck below
    rung 2. Lifted and raised behind the rung, the sole's side stays FOOT_SWING_CLEARANCE_M
    inside the stringer; carried over the rung it goes to the plan's place."""
    ladder = ladder_preset("iso14122").replace(clear_width=clear_width)
    y = -climbing_foot_half_spacing(ladder)
    here = sole_on_rung_position(ladder, 1, y)
    target = sole_on_rung(ladder, 2, y)
    start, lifted, behind, end = foot_waypoints(ladder, here, "rung_1", target)
    inner_face = clear_width / 2
    assert inner_face - (abs(y) + hrp2_spec.SOLE_HALF_WIDTH_M) < FOOT_SWING_CLEARANCE_M
    for point in (lifted, behind):
        side = abs(point[1]) + hrp2_spec.SOLE_HALF_WIDTH_M
        assert inner_face - side == pytest.approx(FOOT_SWING_CLEARANCE_M)
        assert point[0] <= min(sole_clear_x(ladder, "rung_1"), sole_clear_x(ladder, "rung_2"))
    assert np.array_equal(start, here)
    assert lifted[2] == pytest.approx(here[2] + FOOT_LIFT_M)
    assert np.allclose(end, target.placement_world[:3, 3] + [0.0, 0.0, FOOT_LIFT_M])


def test_a_sole_with_room_keeps_its_lateral_place():
    ladder = ladder_preset("iso14122").replace(clear_width=0.80)
    y = -climbing_foot_half_spacing(ladder)  # 0.22 m: 110 mm of room beside the sole
    here = sole_on_rung_position(ladder, 1, y)
    waypoints = foot_waypoints(ladder, here, "rung_1", sole_on_rung(ladder, 2, y))
    assert all(point[1] == pytest.approx(y) for point in waypoints)


def test_a_sole_lands_where_it_is_along_its_rung_only_on_its_side_clear_of_the_stringer():
    """The transfer accepts a sole off its planned place along the rung, and its approach goes
    straight down there, only where a sole stands on the rung as well: on its own side of the
    ladder, its edge SOLE_EDGE_MARGIN_M inside the stringer."""
    ladder = ladder_preset("iso14122").replace(clear_width=0.50)
    y = -climbing_foot_half_spacing(ladder)  # the right sole's planned place
    target = sole_on_rung(ladder, 2, y)
    outer = ladder.clear_width / 2 - hrp2_spec.SOLE_HALF_WIDTH_M - SOLE_EDGE_MARGIN_M
    assert sole_along_rung_slack(ladder, target, y)
    assert sole_along_rung_slack(ladder, target, y + 0.014)  # 14 mm inwards (seed 1006's)
    assert sole_along_rung_slack(ladder, target, -outer)
    assert not sole_along_rung_slack(ladder, target, -outer - 0.002)  # against the stringer
    assert not sole_along_rung_slack(ladder, target, -SOLE_MIN_Y_M + 0.002)  # at the middle
    assert not sole_along_rung_slack(ladder, target, -y)  # the other foot's side
    on_floor = PlannedContact("right_foot", "floor", "sole_on_plane", "planar", "r_sole",
                              target.points_in_frame, target.normals_in_frame,
                              target.forces_world, target.placement_world, 1.0)
    assert not sole_along_rung_slack(ladder, on_floor, y)  # a floor has no rung axis
    clamp = PlannedContact("right_hand", "rung_2", "clamp_on_bar", "cylindrical", "r_gripper",
                           target.points_in_frame, target.normals_in_frame,
                           target.forces_world, target.placement_world, 1.0)
    assert not sole_along_rung_slack(ladder, clamp, y)  # a clamp's place is its approach's


def test_a_sole_lands_short_of_its_place_along_its_length_only_within_the_slack():
    """A sole's transfer that stops behind its place over the rung (the model's shin on its
    security distance under the rung above) may land there, the rung further towards its
    toe, up to SOLE_LENGTH_SLACK_M; farther behind, or a clamp or a floor, it may not."""
    ladder = ladder_preset("iso14122").replace(clear_width=0.50)
    target = sole_on_rung(ladder, 2, -climbing_foot_half_spacing(ladder))
    place = target.placement_world[:3, 3]
    along = target.placement_world[:3, 0]
    assert sole_length_shortfall(target, place - 0.025 * along, place) == pytest.approx(0.025)
    assert sole_length_shortfall(target, place + 0.01 * along, place) == pytest.approx(-0.01)
    too_far_ahead = place + (SOLE_AHEAD_SLACK_M + 0.002) * along
    assert sole_length_shortfall(target, too_far_ahead, place) is None
    sideways = place - 0.02 * along + [0.0, 0.03, 0.01]  # only the length counts here
    assert sole_length_shortfall(target, sideways, place) == pytest.approx(0.02)
    too_far = place - (SOLE_LENGTH_SLACK_M + 0.002) * along
    assert sole_length_shortfall(target, too_far, place) is None
    # The slack keeps the planned rung under the sole, well inside its toe.
    rung_ahead = ladder.rung_center(2)[0] - place[0]
    assert hrp2_spec.SOLE_FRONT_M - (rung_ahead + SOLE_LENGTH_SLACK_M) > 0.05
    assert rung_ahead - SOLE_AHEAD_SLACK_M > 0.009  # ahead of the sole site (the ankle's axis)
    clamp = PlannedContact("right_hand", "rung_2", "clamp_on_bar", "cylindrical", "r_gripper",
                           target.points_in_frame, target.normals_in_frame,
                           target.forces_world, target.placement_world, 1.0)
    assert sole_length_shortfall(clamp, place - 0.02 * along, place) is None
    on_floor = PlannedContact("right_foot", "floor", "sole_on_plane", "planar", "r_sole",
                              target.points_in_frame, target.normals_in_frame,
                              target.forces_world, target.placement_world, 1.0)
    assert sole_length_shortfall(on_floor, place - 0.02 * along, place) is None


def test_a_sole_stopped_below_its_approach_start_lands_only_while_over_its_rung():
    """LadderClimb-v0 (firm, tasks-v0 seed 1006): the right sole's transfer onto rung 1
    stopped 16 mm ahead of its approach's start and 33 mm below it, 7 mm over its place on
    the rung, the model's hip pitch at its limit; with nothing else wrong, it lands from
    there. On the rung (below the clearance), under it, or off sideways, it does not."""
    ladder = ladder_preset("iso14122")
    target = sole_on_rung(ladder, 1, -climbing_foot_half_spacing(ladder))
    place = target.placement_world[:3, 3]
    start = place + approach_offset(target.limb, target.placement_world)
    along = target.placement_world[:3, 0]
    reach = LIMB_TRANSFER_REACH_M
    assert start[2] - place[2] == pytest.approx(FOOT_LIFT_M)
    seed_1006 = place + 0.016 * along + [0.0, 0.0, 0.007]
    assert np.linalg.norm(start - seed_1006) > 2 * reach  # blocked, without this rule
    assert sole_may_land(target, seed_1006, start, reach, along_rung=False)
    assert sole_may_land(target, start, start, reach, along_rung=False)
    on_the_rung = place + [0.0, 0.0, FOOT_LANDING_CLEARANCE_M / 2]
    assert not sole_may_land(target, on_the_rung, start, reach, along_rung=False)
    under_it = place - [0.0, 0.0, 0.05]
    assert not sole_may_land(target, under_it, start, reach, along_rung=False)
    sideways = place + [0.0, 0.02, 0.01]
    assert not sole_may_land(target, sideways, start, reach, along_rung=False)
    assert sole_may_land(target, sideways, start, reach, along_rung=True)
    behind_the_rung = place - (SOLE_LENGTH_SLACK_M + 0.01) * along + [0.0, 0.0, 0.01]
    assert not sole_may_land(target, behind_the_rung, start, reach, along_rung=False)
    above_the_start = start + [0.0, 0.0, 2 * reach]  # only below the start is slack
    assert not sole_may_land(target, above_the_start, start, reach, along_rung=False)
    clamp = PlannedContact("right_hand", "rung_1", "clamp_on_bar", "cylindrical", "r_gripper",
                           target.points_in_frame, target.normals_in_frame,
                           target.forces_world, target.placement_world, 1.0)
    assert not sole_may_land(clamp, seed_1006, start, reach, along_rung=False)
