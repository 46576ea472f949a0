"""The free limbs' paths (expert.climbing_states.foot_waypoints): a sole carried from one rung
to the next keeps its side clear of the stringers until it is carried over its rung."""

import numpy as np
import pytest

from expert.climbing_states import (
    FOOT_LIFT_M,
    FOOT_SWING_CLEARANCE_M,
    foot_waypoints,
    sole_clear_x,
)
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
