"""Contact stances and sequences (expert/stances.py, expert/climbing_pattern.py): automatic
sequences from climbing patterns, user sequences, the reverse plan, and their rules."""

import pytest

from dataclasses import replace

from expert.climbing_pattern import (
    CLIMBING_PATTERNS,
    DESCENT_HAND_ABOVE_FOOT_M,
    GRASP_HEIGHT_RANGE_M,
    ClimbingPattern,
    candidate_patterns,
    climbing_sequence,
    default_pattern,
    descending_sequence,
    grasp_rung_candidates,
    hand_above_foot_window,
    reverse_sequence,
    user_sequence,
)
from expert.stances import FEET, HANDS, ContactChange, LimbContact, Stance, rung_index
from models.errors import PlanningError
from models.ladder_spec import ladder_preset

LADDERS = {
    "iso14122": ladder_preset("iso14122"),
    "iso14122_low": ladder_preset("iso14122").replace(pitch=0.225, first_rung_height=0.225,
                                                       clear_width=0.40),
    "iso14122_high": ladder_preset("iso14122").replace(pitch=0.30, first_rung_height=0.30,
                                                        clear_width=0.60),
    "hrp2_2014": ladder_preset("hrp2_2014"),
    "scaffold": ladder_preset("scaffold"),
    "narrow": ladder_preset("iso14122").replace(clear_width=0.30),
    # A pitch at which one_rung's window, as the pattern gives it, let no limb move.
    "iso14122_0.28": ladder_preset("iso14122").replace(pitch=0.28, first_rung_height=0.28),
}


def level(stance, limb):
    surface = stance.surface(limb)
    return 0 if surface in (None, "floor") else rung_index(surface) or 100


@pytest.mark.parametrize("name", sorted(LADDERS))
def test_automatic_sequence_climbs_one_change_at_a_time(name):
    ladder = LADDERS[name]
    pattern = default_pattern(ladder)
    stances = climbing_sequence(ladder, target_rung=4)
    assert stances[0] == Stance.of(right_foot="floor", left_foot="floor")
    for before, after in zip(stances, stances[1:]):
        before.change_to(after)  # raises unless exactly one contact differs
        assert len(after.contacts) >= 3 or len(before.contacts) == 2 or after is stances[1]
    final = stances[-1]
    assert min(level(final, f) for f in FEET) >= 4
    high = hand_above_foot_window(ladder, pattern)[1]
    for stance in stances[6:]:
        assert max(level(stance, h) for h in HANDS if stance.surface(h)) <= ladder.n_rungs
        if ladder.clear_width < 0.32:  # two soles do not fit on one rung
            feet = [stance.surface(f) for f in FEET if stance.surface(f)]
            assert len(set(feet)) == len(feet), stance
    # Once on the ladder, no hand is more than the pattern's reach above a foot.
    for stance in stances:
        if any(stance.surface(f) in (None, "floor") for f in FEET):
            continue
        for hand in HANDS:
            if stance.surface(hand) is None:
                continue
            for foot in FEET:
                gap = (ladder.rung_center(level(stance, hand))[2]
                       - ladder.rung_center(level(stance, foot))[2])
                assert gap <= high + 1e-9, (stance, gap)
    print(f"{name}: pattern {pattern.name}, {len(stances)} stances to rung 4")


def test_the_grasp_rung_candidates_start_nearest_the_reaching_height():
    # The nominal ladder (pitch 0.2625 m): rung 4 at 1.05 m, then rung 5 at 1.31 m; rung 3 at
    # 0.79 m is below the range.
    assert grasp_rung_candidates(LADDERS["iso14122"]) == [4, 5]
    low = LADDERS["iso14122_low"]  # pitch 0.225 m: rungs 4 (0.90), 5 (1.125), 6 (1.35)
    assert grasp_rung_candidates(low) == [4, 5, 6]
    for ladder in LADDERS.values():
        heights = [float(ladder.rung_center(r)[2]) for r in grasp_rung_candidates(ladder)]
        distances = [abs(h - 1.0) for h in heights]
        assert distances == sorted(distances)
        low_m, high_m = GRASP_HEIGHT_RANGE_M
        assert all(low_m <= h <= high_m for h in heights[1:])


def test_the_hands_grasp_the_rung_asked_for():
    ladder = LADDERS["iso14122"]
    stances = climbing_sequence(ladder, target_rung=2, grasp_rung=5)
    assert stances[2] == Stance.of(right_foot="floor", left_foot="floor", right_hand="rung_5",
                                   left_hand="rung_5")
    assert climbing_sequence(ladder, target_rung=2)[2].surface("left_hand") == "rung_4"
    with pytest.raises(PlanningError, match="grasp rung 11: .* rungs 1..10"):
        climbing_sequence(ladder, target_rung=2, grasp_rung=11)


def test_the_window_holds_a_hand_and_a_foot_step():
    one_rung = CLIMBING_PATTERNS["one_rung"]
    assert one_rung.hand_above_foot_m == (0.85, 1.35)
    # At the nominal pitch (0.2625 m) a hand's and a foot's step are 0.525 m: the most is
    # raised by 25 mm, and no rung lies between 1.35 and 1.375 m above a foot, so the
    # sequence is the one the pattern's own window gave.
    assert hand_above_foot_window(LADDERS["iso14122"], one_rung)[1] == pytest.approx(1.375)
    assert hand_above_foot_window(LADDERS["iso14122_low"], one_rung) == (0.85, 1.35)
    assert hand_above_foot_window(LADDERS["iso14122_0.28"], one_rung)[1] == pytest.approx(1.41)
    hands_first = CLIMBING_PATTERNS["hands_first"]  # feet 2 rungs a step: 3 steps <= 0.9 m
    assert hand_above_foot_window(LADDERS["iso14122_high"], hands_first) == pytest.approx(
        (0.6, 1.5))
    # With (0.85, 1.35) m as given, the 0.28 m ladder's sequence stalled after the mount (the
    # hands 4 rungs up); test_automatic_sequence_climbs_one_change_at_a_time climbs it.


def _largest_hand_above_foot_m(ladder, stances) -> float:
    """The largest height [m] of a hand's rung above a foot's, once both feet are on rungs."""
    gaps = [ladder.pitch * (level(stance, hand) - level(stance, foot))
            for stance in stances for hand in HANDS for foot in FEET
            if stance.surface(hand) and stance.surface(foot)
            and all(level(stance, f) > 0 for f in FEET if stance.surface(f))]
    return max(gaps)


def test_the_crouched_fallback_keeps_the_hands_a_rung_nearer_the_feet():
    assert [p.name for p in candidate_patterns(LADDERS["iso14122"])] == [
        "one_rung", "one_rung_crouched"]
    assert [p.name for p in candidate_patterns(LADDERS["narrow"])] == ["hands_first"]
    # At 0.225 m (tasks-v0 climb seed 1004's pitch) one_rung's hands go 5 rungs above the
    # feet, 1.125 m; the crouched pattern's 4, 0.90 m. Both climb to the same rung.
    ladder = LADDERS["iso14122_low"]
    default = climbing_sequence(ladder, "one_rung", target_rung=4)
    crouched = climbing_sequence(ladder, "one_rung_crouched", target_rung=4)
    assert _largest_hand_above_foot_m(ladder, default) == pytest.approx(5 * ladder.pitch)
    assert _largest_hand_above_foot_m(ladder, crouched) == pytest.approx(4 * ladder.pitch)
    assert min(level(crouched[-1], f) for f in FEET) == 4
    # At 0.30 m both give 4 rungs: 3 rungs, 0.90 m, are above both patterns' least.
    ladder = LADDERS["iso14122_high"]
    assert _largest_hand_above_foot_m(ladder, climbing_sequence(
        ladder, "one_rung_crouched", target_rung=4)) == pytest.approx(4 * ladder.pitch)


def test_narrow_ladder_gets_staggered_feet():
    assert default_pattern(LADDERS["narrow"]).name == "hands_first"
    assert default_pattern(LADDERS["iso14122"]).name == "one_rung"


def test_to_landing_ends_on_the_landing():
    stances = climbing_sequence(LADDERS["scaffold"], to_landing=True)
    assert stances[-1].surface("right_foot") == "landing"
    assert stances[-1].surface("left_foot") == "landing"
    with pytest.raises(PlanningError, match="no landing"):
        climbing_sequence(LADDERS["iso14122"], to_landing=True)


def test_reverse_sequence_descends():
    stances = climbing_sequence(LADDERS["iso14122"], target_rung=3)
    down = reverse_sequence(stances)
    assert down[0] == stances[-1] and down[-1] == stances[0]
    for before, after in zip(down, down[1:]):
        before.change_to(after)


@pytest.mark.parametrize("name", ["iso14122", "hrp2_2014", "narrow", "iso14122_low"])
def test_a_descent_from_feet_staggered_reaches_the_floor_one_rung_at_a_time(name):
    """LadderDescend-v0 starts with the feet on two rungs, a stance the one_rung climb never
    takes: the descent goes from there to a stance of the climb, a limb one rung a move (the
    lower foot up beside the other first, so that no hand leaves 1.31 m above the feet), then
    down the climb's stances to standing on the floor; its hands never more than
    DESCENT_HAND_ABOVE_FOOT_M's most above the feet once it has joined the climb."""
    ladder = LADDERS[name]
    start = Stance.of(right_foot="rung_4", left_foot="rung_5", right_hand="rung_8",
                      left_hand="rung_8")
    stances = descending_sequence(ladder, start)
    assert stances[0] == start
    assert stances[-1] == Stance.of(right_foot="floor", left_foot="floor")
    def surfaces(stance):
        return tuple(stance.surface(limb) for limb in (*FEET, *HANDS))

    left_from = {}
    for index, (before, after) in enumerate(zip(stances, stances[1:])):
        change = before.change_to(after)  # one contact change apart
        limb = change.contact.limb
        if change.kind == "remove":
            left_from[limb] = rung_index(change.contact.surface)
        elif change.contact.surface != "floor" and index > 1:
            assert rung_index(change.contact.surface) < left_from[limb]  # down, but the first
    pattern = replace(default_pattern(ladder), hand_above_foot_m=DESCENT_HAND_ABOVE_FOOT_M)
    climb = [surfaces(stance) for stance in climbing_sequence(ladder, pattern, target_rung=5)]
    down = [surfaces(stance) for stance in stances]
    # After two moves at most (the lower foot up beside the other; on the narrow ladder both
    # feet one rung down, staggered as its climb staggers them), the climb reversed.
    assert any(down[k:] == climb[:len(down) - k][::-1] for k in range(5))
    low, high = hand_above_foot_window(ladder, pattern)
    for stance in stances[3:]:
        hands = [ladder.rung_center(rung_index(stance.surface(h)))[2] for h in HANDS
                 if rung_index(stance.surface(h) or "")]
        feet = [ladder.rung_center(rung_index(stance.surface(f)))[2] for f in FEET
                if rung_index(stance.surface(f) or "")]
        if hands and feet:
            assert max(hands) - min(feet) <= high + 1e-9
    share = default_pattern(ladder).name == "one_rung"
    for stance in stances:
        feet = [stance.surface(f) for f in FEET]
        if not share and None not in feet and "floor" not in feet:
            assert feet[0] != feet[1]  # a narrow ladder's feet never share a rung


def test_a_descent_from_off_the_rungs_is_refused():
    with pytest.raises(PlanningError, match="right_foot on 'floor'"):
        descending_sequence(LADDERS["iso14122"], Stance.of(right_foot="floor", left_foot="rung_1",
                                                           right_hand="rung_5",
                                                           left_hand="rung_5"))


def test_user_sequence_and_its_errors():
    start = Stance.of(right_foot="floor", left_foot="floor")
    changes = [("add", "right_hand", "rung_4"), ("add", "left_hand", "rung_4"),
               ("remove", "right_foot", "floor"), ("add", "right_foot", "rung_1")]
    stances = user_sequence(start, changes, LADDERS["iso14122"])
    assert len(stances) == 5
    assert stances[-1].surface("right_foot") == "rung_1"
    with pytest.raises(PlanningError, match="contact change 1"):
        user_sequence(start, [("add", "right_hand", "rung_4"), ("add", "right_hand", "rung_5")])
    with pytest.raises(PlanningError, match="contact change 0"):
        user_sequence(start, [("remove", "right_hand", "rung_4")])
    with pytest.raises(PlanningError, match="rungs 1..10"):
        user_sequence(start, [("add", "right_hand", "rung_12")], LADDERS["iso14122"])
    with pytest.raises(PlanningError, match="leaves no contact"):
        user_sequence(Stance.of(right_foot="floor"), [("remove", "right_foot", "floor")])


def test_bad_input_names_the_value():
    with pytest.raises(PlanningError, match="unknown limb 'tail'"):
        LimbContact("tail", "rung_1")
    with pytest.raises(PlanningError, match="cannot touch 'landing'"):
        LimbContact("right_hand", "landing")
    with pytest.raises(PlanningError, match="one contact per limb"):
        Stance((LimbContact("right_foot", "floor"), LimbContact("right_foot", "rung_1")))
    with pytest.raises(PlanningError, match="rise as much"):
        ClimbingPattern((("right_hand", 1), ("left_hand", 2), ("right_foot", 1),
                         ("left_foot", 1)))
    with pytest.raises(PlanningError, match="unknown climbing pattern 'zigzag'"):
        climbing_sequence(LADDERS["iso14122"], "zigzag")
    with pytest.raises(PlanningError, match="target rung 12"):
        climbing_sequence(LADDERS["iso14122"], target_rung=12)
    with pytest.raises(PlanningError, match="differ by"):
        Stance.of(right_foot="floor").change_to(Stance.of(left_foot="floor"))
    assert str(ContactChange("add", LimbContact("left_hand", "rung_5"))) == \
        "add left_hand on rung_5"


def test_patterns_serialize():
    for pattern in CLIMBING_PATTERNS.values():
        assert ClimbingPattern.from_dict(pattern.to_dict()) == pattern
