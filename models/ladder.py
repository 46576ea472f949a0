"""MJCF scene builders for the ladders of :mod:`models.ladder_spec`: :func:`add_ladder`,
:func:`add_floor` and :func:`build_ladder_scene` (composed with ``dm_control.mjcf``).

The specification names are re-exported here, so ``from models.ladder import LadderSpec``
works; code that must not load the simulator (the expert) imports ``models.ladder_spec``.

Frames and units: see :mod:`models.ladder_spec`. The MJCF written here never depends on the
compiler's ``angle`` setting: every orientation is a unit quaternion ``quat`` (w, x, y, z) or a
``fromto`` segment, because the root a ladder is added to may be a robot model compiled with
``angle="radian"`` while dm_control's default is degrees.

The ladder is fixed to the floor (no joint). MuJoCo does not collide geoms of bodies welded to
the world with each other, so stringer ends that dip into the floor are harmless.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from dm_control import mjcf

from models.errors import InvalidLadderSpecError
from models.ladder_spec import *  # noqa: F403  (re-exported: the specification's public names)
from models.ladder_spec import (
    CAGE_HOOP_PREFIX,
    FLOOR,
    LADDER_BODY,
    LADDER_CLASS,
    LANDING,
    LANDING_RAIL_LEFT,
    LANDING_RAIL_RIGHT,
    LEFT_HANDRAIL,
    LEFT_STRINGER,
    RIGHT_HANDRAIL,
    RIGHT_STRINGER,
    RUNG_PREFIX,
    LadderSpec,
)
from models.ladder_spec import __all__ as _spec_all

__all__ = [*_spec_all, "add_floor", "add_ladder", "build_ladder_scene"]


STEEL_RGBA = (0.55, 0.57, 0.60, 1.0)  # galvanised steel grey: stringers, rungs, cage
LANDING_RGBA = (0.55, 0.40, 0.25, 1.0)  # wooden scaffold board
RAIL_RGBA = (0.85, 0.65, 0.10, 1.0)  # safety-yellow guard rails and handrails
FLOOR_RGB1 = (0.25, 0.27, 0.30)
FLOOR_RGB2 = (0.35, 0.37, 0.40)

#: Torsional and rolling friction of the ladder geoms (MuJoCo's defaults); only the sliding
#: coefficient is a spec field. With condim=3 only the sliding one is used anyway.
TORSIONAL_FRICTION = 0.005
ROLLING_FRICTION = 0.0001
#: condim=3: point contacts with a (pyramidal/elliptic) sliding friction cone, no torsional or
#: rolling friction. Enough for feet and hands pressing on rungs, and the cheapest stable choice.
LADDER_CONDIM = 3

GUARD_RAIL_HEIGHT = 1.0  # m above the landing surface (industrial guard-rail height)
GUARD_RAIL_RADIUS = 0.02  # m, posts and bar of the landing guard rail
CAGE_HOOP_RADIUS = 0.35  # m, nominal hoop radius (enlarged for wide ladders so hoops close)
CAGE_HOOP_CLEARANCE = 0.05  # m, minimum hoop radius beyond the stringer attachment points
CAGE_BAR_RADIUS = 0.012  # m, capsule radius of the hoop segments
CAGE_HOOP_SEGMENTS = 12  # capsules per hoop arc
HANDRAIL_HEIGHT = 0.9  # m above the step nosings, as on the DRC ladder
HANDRAIL_SIDE_GAP = 0.005  # m between a handrail and the outer face of its stringer
HANDRAIL_MIN_POST = 0.05  # m, posts shorter than this are omitted (steep ladders)

# Quaternion (w, x, y, z) turning a capsule's local z axis onto world +y: -90 deg about x.
_QUAT_Z_TO_Y = (math.cos(math.pi / 4), -math.sin(math.pi / 4), 0.0, 0.0)
_IDENTITY_QUAT = (1.0, 0.0, 0.0, 0.0)

# --------------------------------------------------------------------------------------------
# MJCF scene building
# --------------------------------------------------------------------------------------------


def _vec(v: Any) -> list[float]:
    return [float(x) for x in v]


def _quat_about_y(angle: float) -> tuple[float, float, float, float]:
    """Unit quaternion (w, x, y, z) of a rotation by ``angle`` radians about world y."""
    return (math.cos(angle / 2.0), 0.0, math.sin(angle / 2.0), 0.0)


def _ladder_class(root: mjcf.RootElement, spec: LadderSpec):
    """The default class shared by all ladder geoms: every contact-relevant attribute is set
    here, so nothing is inherited from a robot model's own top-level defaults."""
    cls = root.default.add("default", dclass=LADDER_CLASS)
    cls.geom.set_attributes(
        friction=[spec.friction, TORSIONAL_FRICTION, ROLLING_FRICTION],
        contype=1,
        conaffinity=1,
        condim=LADDER_CONDIM,
        rgba=list(STEEL_RGBA),
        group=0,
        margin=0.0,
        gap=0.0,
        priority=0,
    )
    return cls


def _add_stringers(body, spec: LadderSpec, cls) -> None:
    # A flat bar from the floor to top_height along the rung-axis line. Rotating a box about y
    # by (90 deg - angle) turns its local z onto the incline direction (cos a, 0, sin a) and its
    # local x onto (sin a, 0, -cos a), so size[0] is along the ladder normal.
    a = spec.angle_rad
    half_len = 0.5 * spec.top_height / math.sin(a)
    zc = 0.5 * spec.top_height
    quat = _quat_about_y(math.pi / 2.0 - a)
    size = [0.5 * spec.stringer_depth, 0.5 * spec.stringer_thickness, half_len]
    for name, sign in ((LEFT_STRINGER, 1.0), (RIGHT_STRINGER, -1.0)):
        body.add(
            "geom", name=name, dclass=cls, type="box", size=size,
            pos=[spec.axis_x(zc), sign * spec.stringer_y, zc], quat=list(quat),
        )


def _add_rungs(body, spec: LadderSpec, cls) -> None:
    # Rungs stay horizontal and parallel to y at any incline. Square/flat rungs are boxes with
    # a horizontal stepping face (like the steps of real inclined ladders), so their box axes
    # stay aligned with the world: depth along x, length along y, thickness along z.
    for i in range(1, spec.n_rungs + 1):
        name = f"{RUNG_PREFIX}{i}"
        rung = body.add("body", name=name, pos=_vec(spec.rung_center(i)),
                        quat=list(_IDENTITY_QUAT))
        if spec.rung_profile == "round":
            # A capsule whose end caps touch the stringers' inner faces: total length =
            # clear_width. (Capsules have analytic contacts with boxes, capsules and spheres.)
            r = 0.5 * spec.rung_diameter
            rung.add("geom", name=name, dclass=cls, type="capsule",
                     size=[r, 0.5 * spec.clear_width - r], pos=[0.0, 0.0, 0.0],
                     quat=list(_QUAT_Z_TO_Y))
        else:
            rung.add("geom", name=name, dclass=cls, type="box",
                     size=[0.5 * spec.rung_depth, 0.5 * spec.clear_width,
                           0.5 * spec.rung_thickness],
                     pos=[0.0, 0.0, 0.0], quat=list(_IDENTITY_QUAT))


def _add_landing(body, spec: LadderSpec, cls) -> None:
    h = spec.landing_height
    x0 = spec.landing_front_x
    landing = body.add("body", name=LANDING, pos=[0.0, 0.0, 0.0], quat=list(_IDENTITY_QUAT))
    landing.add(
        "geom", name=LANDING, dclass=cls, type="box", rgba=list(LANDING_RGBA),
        size=[0.5 * spec.landing_depth, 0.5 * spec.landing_width, 0.5 * spec.landing_thickness],
        pos=[x0 + 0.5 * spec.landing_depth, 0.0, h - 0.5 * spec.landing_thickness],
        quat=list(_IDENTITY_QUAT),
    )
    # Front guard rail with an opening of exactly passage_width between the inner posts'
    # surfaces, one section on each side.
    r = GUARD_RAIL_RADIUS
    x = x0 + r
    z_top = h + GUARD_RAIL_HEIGHT
    y_in = 0.5 * spec.passage_width + r
    y_out = 0.5 * spec.landing_width - r
    for name, sign in ((LANDING_RAIL_LEFT, 1.0), (LANDING_RAIL_RIGHT, -1.0)):
        rail = landing.add("body", name=name, pos=[0.0, 0.0, 0.0], quat=list(_IDENTITY_QUAT))
        for part, y in (("post_inner", y_in), ("post_outer", y_out)):
            rail.add("geom", name=f"{name}_{part}", dclass=cls, type="capsule", size=[r],
                     rgba=list(RAIL_RGBA), fromto=[x, sign * y, h + r, x, sign * y, z_top])
        rail.add("geom", name=f"{name}_bar", dclass=cls, type="capsule", size=[r],
                 rgba=list(RAIL_RGBA), fromto=[x, sign * y_in, z_top, x, sign * y_out, z_top])


def _add_cage(body, spec: LadderSpec, cls) -> None:
    # Horizontal hoops behind the climber (x smaller than the rungs), attached to the
    # climber-side faces of both stringers; the circle passes through both attachment points.
    sin_a = math.sin(spec.angle_rad)
    hw = spec.stringer_y
    radius = max(CAGE_HOOP_RADIUS, hw + CAGE_HOOP_CLEARANCE)
    back = math.sqrt(radius * radius - hw * hw)  # attachment line to circle centre, along -x
    theta0 = math.atan2(hw, back)  # angle of the left attachment point seen from the centre
    thetas = np.linspace(theta0, 2.0 * math.pi - theta0, CAGE_HOOP_SEGMENTS + 1)
    for k, z in enumerate(spec.cage_hoop_heights, start=1):
        x_attach = spec.axis_x(z) - 0.5 * spec.stringer_depth / sin_a
        xc = x_attach - back
        pts = [(xc + radius * math.cos(t), radius * math.sin(t)) for t in thetas]
        hoop = body.add("body", name=f"{CAGE_HOOP_PREFIX}{k}", pos=[0.0, 0.0, 0.0],
                        quat=list(_IDENTITY_QUAT))
        for j in range(CAGE_HOOP_SEGMENTS):
            (x1, y1), (x2, y2) = pts[j], pts[j + 1]
            hoop.add("geom", name=f"{CAGE_HOOP_PREFIX}{k}_seg_{j + 1}", dclass=cls,
                     type="capsule", size=[CAGE_BAR_RADIUS], fromto=[x1, y1, z, x2, y2, z])


def _add_handrails(body, spec: LadderSpec, cls) -> None:
    # The nosing line (front top edges of the steps) shifted 0.9 m up, from above step 1 to
    # above a virtual step n+1 (the landing level). Each rail runs just outside its stringer
    # so it never intersects it, even on a vertical ladder.
    r = spec.handrail_radius
    half_depth = 0.5 * spec.rung_step_depth
    top_off = 0.5 * spec.rung_vertical_size + HANDRAIL_HEIGHT

    def above_nosing(z_center: float) -> tuple[float, float]:
        return spec.axis_x(z_center) - half_depth, z_center + top_off

    p0 = above_nosing(spec.first_rung_height)
    p1 = above_nosing(spec.landing_height)
    y = 0.5 * spec.clear_width + spec.stringer_thickness + HANDRAIL_SIDE_GAP + r
    a = spec.angle_rad
    cos_a = math.cos(a)
    for name, sign in ((LEFT_HANDRAIL, 1.0), (RIGHT_HANDRAIL, -1.0)):
        rail = body.add("body", name=name, pos=[0.0, 0.0, 0.0], quat=list(_IDENTITY_QUAT))
        rail.add("geom", name=name, dclass=cls, type="capsule", size=[r], rgba=list(RAIL_RGBA),
                 fromto=[p0[0], sign * y, p0[1], p1[0], sign * y, p1[1]])
        if cos_a < 1e-3:
            continue  # vertical ladder: the rail runs beside the stringer, no posts needed
        for part, (x, z) in (("post_lower", p0), ("post_upper", p1)):
            # Height of the stringer's upper (climber-side) face at this x.
            z_face = (x - spec.base_distance) * math.tan(a) + 0.5 * spec.stringer_depth / cos_a
            if z - z_face >= HANDRAIL_MIN_POST:
                rail.add("geom", name=f"{name}_{part}", dclass=cls, type="capsule", size=[r],
                         rgba=list(RAIL_RGBA), fromto=[x, sign * y, z_face, x, sign * y, z])


def add_ladder(root: mjcf.RootElement, spec: LadderSpec) -> None:
    """Add the ladder described by ``spec`` to ``root.worldbody``.

    Adds a fixed body ``ladder`` (no joint; at the world origin with identity orientation, so
    all its contents are in world coordinates) holding the geoms ``left_stringer`` (y > 0) and
    ``right_stringer`` (y < 0), bodies ``rung_1`` ... ``rung_n`` (each with one geom of the same
    name, a capsule along y if round, else a box with a horizontal top face), and optionally the
    body/geom ``landing`` with rail bodies ``landing_rail_left``/``landing_rail_right``, hoop
    bodies ``cage_hoop_1`` ..., and bodies/geoms ``left_handrail``/``right_handrail``.

    Every geom uses the default class ``ladder``: friction ``[spec.friction, 0.005, 0.0001]``,
    ``contype = conaffinity = 1``, ``condim = 3``. Orientations are quaternions or ``fromto``
    only, so the result is independent of ``root.compiler.angle``. Call it once per root
    (names would clash otherwise).
    """
    if not isinstance(spec, LadderSpec):
        raise InvalidLadderSpecError(f"spec must be a LadderSpec, got {type(spec).__name__}")
    cls = _ladder_class(root, spec)
    body = root.worldbody.add("body", name=LADDER_BODY, pos=[0.0, 0.0, 0.0],
                              quat=list(_IDENTITY_QUAT))
    _add_stringers(body, spec, cls)
    _add_rungs(body, spec, cls)
    if spec.landing:
        _add_landing(body, spec, cls)
    if spec.cage:
        _add_cage(body, spec, cls)
    if spec.handrails:
        _add_handrails(body, spec, cls)


def add_floor(root: mjcf.RootElement) -> None:
    """Adds a checkered ``floor`` plane at z = 0 (procedural texture, no files, renders
    offscreen) and a directional light ``sun`` to ``root``."""
    tex = root.asset.add("texture", name="floor_checker", type="2d", builtin="checker",
                         rgb1=list(FLOOR_RGB1), rgb2=list(FLOOR_RGB2), width=256, height=256)
    mat = root.asset.add("material", name="floor_checker", texture=tex, texrepeat=[8, 8],
                         reflectance=0.0)
    root.worldbody.add("light", name="sun", directional=True, pos=[0.0, 0.0, 6.0],
                       dir=[0.3, 0.2, -1.0], diffuse=[0.7, 0.7, 0.7], castshadow=False)
    root.worldbody.add("geom", name=FLOOR, type="plane", size=[8.0, 8.0, 0.1], material=mat,
                       friction=[1.0, TORSIONAL_FRICTION, ROLLING_FRICTION], condim=3,
                       contype=1, conaffinity=1)


def build_ladder_scene(spec: LadderSpec) -> mjcf.RootElement:
    """A standalone scene: 1 ms implicit-fast integration, the floor of :func:`add_floor` and
    the ladder of ``spec`` (see :func:`add_ladder`)."""
    root = mjcf.RootElement(model=f"ladder_{spec.name}")
    root.compiler.angle = "radian"  # irrelevant to our quaternions; explicit for clarity
    root.option.timestep = 0.001
    root.option.integrator = "implicitfast"
    root.visual.headlight.ambient = [0.3, 0.3, 0.3]
    add_floor(root)
    add_ladder(root, spec)
    return root
