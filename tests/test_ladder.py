"""Tests of models/ladder.py: spec validation, presets, and the compiled MJCF geometry."""

import dataclasses
import json
import math
import re

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from models.errors import InvalidLadderSpecError
from models.hrp2.spec import SOLE_HALF_WIDTH_M
from models.ladder import (
    LADDER_SPEC_RANGES,
    PRESET_NAMES,
    RUNG_PROFILES,
    TASK_VECTOR_FIELDS,
    LadderSpec,
    add_ladder,
    build_ladder_scene,
    ladder_preset,
)
from models.stance_geometry import climbing_foot_half_spacing, foot_half_spacing

TOL = 1e-3  # m


def compile_root(root: mjcf.RootElement):
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def check_geometry(spec: LadderSpec, model, data) -> None:
    for i in range(1, spec.n_rungs + 1):
        name = f"rung_{i}"
        geom = model.geom(name)
        assert model.body(geom.bodyid[0]).name == name
        np.testing.assert_allclose(data.geom(name).xpos, spec.rung_center(i), atol=TOL)
        # Top surface of the rung.
        top = data.geom(name).xpos[2] + (
            geom.size[0] if spec.rung_profile == "round" else geom.size[2]
        )
        assert abs(top - spec.rung_top_z(i)) < TOL
    y_expected = spec.clear_width / 2 + spec.stringer_thickness / 2
    assert abs(data.geom("left_stringer").xpos[1] - y_expected) < TOL
    assert abs(data.geom("right_stringer").xpos[1] + y_expected) < TOL
    # Stringers reach from the floor to top_height along the rung-axis line.
    for s in ("left_stringer", "right_stringer"):
        zc = data.geom(s).xpos[2]
        assert abs(zc - spec.top_height / 2) < TOL
        assert abs(data.geom(s).xpos[0] - spec.axis_x(zc)) < TOL
        # Local z of the stringer box follows the incline.
        axis = data.geom(s).xmat.reshape(3, 3)[:, 2]
        a = math.radians(spec.angle_deg)
        np.testing.assert_allclose(axis, [math.cos(a), 0.0, math.sin(a)], atol=1e-9)
    if spec.landing:
        top = data.geom("landing").xpos[2] + model.geom("landing").size[2]
        assert abs(top - spec.landing_height) < TOL
        front = data.geom("landing").xpos[0] - model.geom("landing").size[0]
        assert front > spec.rung_center(spec.n_rungs)[0]
        for rail in ("landing_rail_left", "landing_rail_right"):
            model.body(rail)
        # The inner rail posts leave exactly passage_width between their surfaces.
        yl = data.geom("landing_rail_left_post_inner").xpos[1]
        yr = data.geom("landing_rail_right_post_inner").xpos[1]
        r = model.geom("landing_rail_left_post_inner").size[0]
        assert abs((yl - yr - 2 * r) - spec.passage_width) < TOL
    else:
        with pytest.raises(KeyError):
            model.geom("landing")
    hoops = spec.cage_hoop_heights
    for k, z in enumerate(hoops, start=1):
        body = model.body(f"cage_hoop_{k}")
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body.id]
        assert geoms
        for g in geoms:
            assert abs(data.geom_xpos[g][2] - z) < TOL
            assert data.geom_xpos[g][0] < spec.axis_x(z)  # behind the climber
    if spec.handrails:
        for name in ("left_handrail", "right_handrail"):
            model.geom(name)
        assert data.geom("left_handrail").xpos[1] > y_expected
        assert data.geom("right_handrail").xpos[1] < -y_expected
    # Every ladder geom carries the spec's contact parameters.
    ladder_body = model.body("ladder").id
    ladder_geoms = [
        g for g in range(model.ngeom) if model.body_rootid[model.geom_bodyid[g]] == ladder_body
    ]
    assert len(ladder_geoms) >= spec.n_rungs + 2
    for g in ladder_geoms:
        np.testing.assert_allclose(model.geom_friction[g], [spec.friction, 0.005, 0.0001])
        assert model.geom_contype[g] == 1 and model.geom_conaffinity[g] == 1
        assert model.geom_condim[g] == 3
    # The ladder is fixed: no joints, and static geoms never collide with each other/the floor.
    assert model.njnt == 0
    assert data.ncon == 0


def build_and_check(spec: LadderSpec) -> None:
    model, data = compile_root(build_ladder_scene(spec))
    check_geometry(spec, model, data)


# ------------------------------------------------------------------ compilation across ranges


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_presets_compile(name):
    spec = ladder_preset(name)
    assert spec.name == name
    build_and_check(spec)


def test_iso14122_draws_compile():
    rng = np.random.default_rng(1234)
    profiles = set()
    for _ in range(30):
        spec = ladder_preset("iso14122", rng)
        profiles.add(spec.rung_profile)
        assert 0.225 <= spec.pitch <= 0.30
        assert 0.40 <= spec.clear_width <= 0.60
        assert 75.0 <= spec.angle_deg <= 90.0
        assert 0.6 <= spec.friction <= 1.0
        build_and_check(spec)
    assert profiles == set(RUNG_PROFILES)


def _extreme(which: int) -> dict:
    return {k: (r.low, r.high)[which] for k, r in LADDER_SPEC_RANGES.items()}


@pytest.mark.parametrize("which", [0, 1], ids=["all_min", "all_max"])
@pytest.mark.parametrize("profile", RUNG_PROFILES)
def test_all_fields_at_extremes(which, profile):
    spec = LadderSpec(
        rung_profile=profile, landing=True, cage=True, handrails=True, **_extreme(which)
    )
    build_and_check(spec)


@pytest.mark.parametrize(
    "field,which",
    [(f, w) for f in LADDER_SPEC_RANGES for w in (0, 1)],
)
def test_each_field_at_extremes(field, which):
    value = LADDER_SPEC_RANGES[field][which]
    changes = {field: value}
    if field == "passage_width" and which == 1:
        changes["landing_width"] = 1.2  # stays >= passage + 0.1
    if field == "landing_width" and which == 0:
        changes["passage_width"] = 0.5
    spec = LadderSpec(landing=True, cage=True, handrails=True, **changes)
    build_and_check(spec)


@pytest.mark.parametrize("angle", [45.0, 60.0, 75.0, 90.0])
@pytest.mark.parametrize("profile", RUNG_PROFILES)
def test_inclined_ladders(angle, profile):
    spec = LadderSpec(angle_deg=angle, rung_profile=profile, rung_depth=0.08,
                      rung_thickness=0.03, landing=True, cage=True, handrails=True)
    model, data = compile_root(build_ladder_scene(spec))
    check_geometry(spec, model, data)
    # Rungs stay horizontal and parallel to y whatever the incline.
    for i in range(1, spec.n_rungs + 1):
        xmat = data.geom(f"rung_{i}").xmat.reshape(3, 3)
        axis = xmat[:, 2] if profile == "round" else xmat[:, 1]
        np.testing.assert_allclose(np.abs(axis), [0.0, 1.0, 0.0], atol=1e-9)
        if profile != "round":
            np.testing.assert_allclose(xmat[:, 2], [0.0, 0.0, 1.0], atol=1e-9)
    # Consecutive rungs follow the incline.
    d = spec.rung_center(2) - spec.rung_center(1)
    assert math.isclose(math.degrees(math.atan2(d[2], d[0])), angle, abs_tol=1e-9)


@pytest.mark.parametrize("angle_unit", ["radian", "degree"])
def test_add_ladder_is_independent_of_compiler_angle(angle_unit):
    spec = ladder_preset("drc_2013").replace(cage=True)
    root = mjcf.RootElement(model="robotlike")
    root.compiler.angle = angle_unit
    add_ladder(root, spec)
    model, data = compile_root(root)
    check_geometry(spec, model, data)


# ------------------------------------------------------------------ contact probe


@pytest.mark.parametrize("profile", ["round", "square", "flat"])
def test_dropped_box_rests_on_first_rung(profile):
    spec = LadderSpec(rung_profile=profile, rung_depth=0.05, rung_thickness=0.03)
    root = build_ladder_scene(spec)
    c = spec.rung_center(1)
    half_h = 0.005  # a thin plate: stable even on a round bar (half-height < bar radius)
    probe = root.worldbody.add("body", name="probe", pos=[c[0], c[1], c[2] + 0.1])
    probe.add("freejoint")
    probe.add("geom", name="probe", type="box", size=[0.04, 0.04, half_h], mass=0.2)
    model, data = compile_root(root)
    mujoco.mj_step(model, data, nstep=1500)
    pos = data.body("probe").xpos
    assert abs(pos[2] - (spec.rung_top_z(1) + half_h)) < 2e-3
    assert abs(pos[0] - c[0]) < 5e-3 and abs(pos[1]) < 5e-3
    assert np.linalg.norm(data.qvel) < 1e-2
    # Touching the rung, not the floor.
    rung = model.geom("rung_1").id
    touching = {(data.contact[k].geom1, data.contact[k].geom2) for k in range(data.ncon)}
    assert any(rung in pair for pair in touching)


# ------------------------------------------------------------------ validation


@pytest.mark.parametrize(
    "kwargs,field,value",
    [
        ({"rung_diameter": -0.03}, "rung_diameter", "-0.03"),
        ({"stringer_depth": -0.06}, "stringer_depth", "-0.06"),
        ({"clear_width": -0.45}, "clear_width", "-0.45"),
        ({"pitch": 0.01}, "pitch", "0.01"),
        ({"pitch": 0.15, "rung_profile": "square", "rung_thickness": 0.06}, "pitch", "0.15"),
        ({"pitch": 0.16, "rung_profile": "flat", "rung_thickness": 0.065}, "rung_thickness",
         "0.065"),
        ({"clear_width": 0.1}, "clear_width", "0.1"),
        ({"angle_deg": 30.0}, "angle_deg", "30.0"),
        ({"angle_deg": 100.0}, "angle_deg", "100.0"),
        ({"pitch": float("nan")}, "pitch", "nan"),
        ({"friction": float("inf")}, "friction", "inf"),
        ({"n_rungs": 0}, "n_rungs", "0"),
        ({"n_rungs": 41}, "n_rungs", "41"),
        ({"n_rungs": 2.5}, "n_rungs", "2.5"),
        ({"landing_width": 0.6, "passage_width": 0.6}, "landing_width", "0.6"),
        ({"cage_start_height": 1.0}, "cage_start_height", "1.0"),
        ({"rung_profile": "hexagonal"}, "rung_profile", "hexagonal"),
        ({"landing": "yes"}, "landing", "yes"),
    ],
)
def test_invalid_specs_raise(kwargs, field, value):
    pattern = rf"LadderSpec\.{field}\b.*{re.escape(value)}"
    with pytest.raises(InvalidLadderSpecError, match=pattern):
        LadderSpec(**kwargs)
    with pytest.raises(ValueError, match=pattern):
        LadderSpec(**kwargs)


def test_range_message_format():
    with pytest.raises(InvalidLadderSpecError) as err:
        LadderSpec(pitch=0.01)
    assert str(err.value) == (
        "LadderSpec.pitch = 0.01 m is outside the allowed range [0.15, 0.45] m"
    )


def test_unknown_profile_lists_allowed_names():
    with pytest.raises(ValueError, match="round, square, flat"):
        LadderSpec(rung_profile="hexagonal")


def test_unknown_preset():
    with pytest.raises(InvalidLadderSpecError, match=r"'nope'.*iso14122.*scaffold"):
        ladder_preset("nope")
    with pytest.raises(ValueError):
        ladder_preset("nope")


def test_replace_validates_and_rung_index_checked():
    spec = LadderSpec()
    assert spec.replace(pitch=0.3).pitch == 0.3
    with pytest.raises(InvalidLadderSpecError, match=r"pitch.*0\.5"):
        spec.replace(pitch=0.5)
    with pytest.raises(InvalidLadderSpecError, match="unknown"):
        spec.replace(colour="red")
    for bad in (0, spec.n_rungs + 1):
        with pytest.raises(InvalidLadderSpecError, match=rf"{bad}.*1\.\.{spec.n_rungs}"):
            spec.rung_center(bad)
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.pitch = 0.3  # type: ignore[misc]


# ------------------------------------------------------------------ determinism, serialisation


def test_iso14122_determinism():
    a = ladder_preset("iso14122", np.random.default_rng(7))
    b = ladder_preset("iso14122", np.random.default_rng(7))
    c = ladder_preset("iso14122", np.random.default_rng(8))
    assert a == b
    assert a != c
    # Draws use only the given generator, never numpy's global state.
    state = np.random.get_state()
    ladder_preset("iso14122", np.random.default_rng(7))
    assert np.random.get_state()[1].tolist() == state[1].tolist()


def test_iso14122_mid_values():
    spec = ladder_preset("iso14122")
    assert spec.angle_deg == 90.0
    assert spec.rung_profile == "round"
    assert math.isclose(spec.rung_diameter, 0.027)
    assert math.isclose(spec.pitch, 0.2625)
    assert math.isclose(spec.clear_width, 0.50)
    assert math.isclose(spec.friction, 0.8)
    assert math.isclose(spec.stringer_depth, 0.06)
    assert math.isclose(spec.stringer_thickness, 0.01)
    assert spec == ladder_preset("iso14122", None)


def test_fixed_presets():
    hrp2 = ladder_preset("hrp2_2014", np.random.default_rng(0))  # generator ignored
    assert hrp2 == ladder_preset("hrp2_2014")
    assert (hrp2.angle_deg, hrp2.clear_width, hrp2.pitch, hrp2.n_rungs) == (90.0, 0.40, 0.25, 10)
    assert hrp2.clear_width < 2 * 0.14 + 0.15  # two feet cannot share a rung
    drc = ladder_preset("drc_2013")
    assert drc.angle_deg == 60.0 and drc.n_rungs == 8 and drc.handrails and drc.landing
    assert math.isclose(drc.rung_center(8)[2], 2.136)
    assert math.isclose(drc.landing_height, 2.403)
    scaffold = ladder_preset("scaffold")
    assert scaffold.landing and scaffold.n_rungs == 8 and scaffold.passage_width == 0.6


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_dict_round_trip(name):
    spec = ladder_preset(name, np.random.default_rng(3))
    d = spec.to_dict()
    text = json.dumps(d)
    again = LadderSpec.from_dict(json.loads(text))
    assert again == spec
    assert again.to_dict() == d
    with pytest.raises(InvalidLadderSpecError, match="colour"):
        LadderSpec.from_dict({**d, "colour": "red"})


def test_numpy_scalars_are_normalised():
    spec = LadderSpec(pitch=np.float64(0.3), n_rungs=np.int64(5))
    assert type(spec.pitch) is float and type(spec.n_rungs) is int
    json.dumps(spec.to_dict())


def test_task_vector_and_derived_quantities():
    spec = LadderSpec(angle_deg=75.0, rung_profile="flat", rung_depth=0.05,
                      rung_thickness=0.02, landing=True)
    v = spec.task_vector()
    assert v.dtype == np.float64 and v.shape == (len(TASK_VECTOR_FIELDS),)
    named = dict(zip(TASK_VECTOR_FIELDS, v))
    assert named["angle_deg"] == 75.0
    assert named["n_rungs"] == 10
    assert named["rung_vertical_size"] == 0.02
    assert named["rung_step_depth"] == 0.05
    assert named["landing"] == 1.0
    assert math.isclose(named["landing_height"], 0.25 + 10 * 0.25)
    assert LadderSpec().task_vector()[TASK_VECTOR_FIELDS.index("landing_height")] == 0.0
    np.testing.assert_allclose(spec.rung_heights, 0.25 + 0.25 * np.arange(10))
    assert spec.rung_length == spec.clear_width
    assert math.isclose(spec.rung_top_z(3), 0.75 + 0.01)
    assert math.isclose(spec.top_height, 0.25 + 9 * 0.25 + 1.0)
    c = spec.rung_center(1)
    assert math.isclose(c[0], 0.30 + 0.25 / math.tan(math.radians(75.0)))
    assert LadderSpec().rung_center(4)[0] == 0.30


@pytest.mark.parametrize("clear_width", [0.40, 0.45, 0.50, 0.60])
def test_a_climbing_sole_stands_under_its_clamp_and_inside_the_stringers(clear_width):
    ladder = ladder_preset("iso14122").replace(clear_width=clear_width)
    y = climbing_foot_half_spacing(ladder)
    # The sole's edge stays 1 cm inside the stringer's inner face.
    assert y + SOLE_HALF_WIDTH_M <= clear_width / 2 - 0.01 + 1e-12
    # No narrower than the starting stances' hips' spacing, and as wide as the norm's widest
    # ladder allows there (its clamps grasp at +-0.24 m).
    assert y >= foot_half_spacing(ladder)
    if clear_width == 0.60:
        assert y == pytest.approx(0.22)
