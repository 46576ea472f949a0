"""The ladder specification: a validated, frozen :class:`LadderSpec`, its parameter ranges and
its named presets (:func:`ladder_preset`). Pure numpy, no simulator: the expert reads the
known ladder model from here; :mod:`models.ladder` builds the MJCF scene from it.

Frames and units
----------------
* World frame: z up, the floor is the plane z = 0. The robot starts at the origin facing +x.
  The ladder stands in front of it (x > 0), its rungs parallel to the world y axis and centred
  on y = 0; the left stringer is at y > 0, the right one at y < 0 (left/right as seen by the
  robot, which faces +x).
* All lengths are in metres, the only angle field (``angle_deg``) is in degrees, friction is
  dimensionless. The MJCF written here never depends on the compiler's ``angle`` setting:
  every orientation is a unit quaternion ``quat`` (w, x, y, z) or a ``fromto`` segment, because
  the root a ladder is added to may be a robot model compiled with ``angle="radian"`` while
  dm_control's default is degrees.
* The rung-axis line: the centres of all rungs lie on the line in the x-z plane that meets the
  floor at ``x = base_distance`` and rises at ``angle_deg`` from the floor, away from the robot
  (towards +x): ``x(z) = base_distance + z / tan(angle)``. Rung i (1-indexed) has its centre at
  height ``z_i = first_rung_height + (i - 1) * pitch``. A vertical ladder has angle 90.
* The "ladder normal" is the unit vector perpendicular to the rung-axis line and to y, pointing
  from the ladder towards the climber: ``(-sin a, 0, cos a)``; for a vertical ladder it is -x.
* The ``ladder`` body is placed at the world origin with identity orientation, so every
  position inside it (and every number returned by :class:`LadderSpec`) is a world position.

The ladder is fixed to the floor (no joint). MuJoCo does not collide geoms of bodies welded to
the world with each other, so stringer ends that dip into the floor are harmless.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from models.errors import InvalidLadderSpecError

__all__ = [
    "FieldRange",
    "LADDER_SPEC_RANGES",
    "RUNG_PROFILES",
    "TASK_VECTOR_FIELDS",
    "PRESET_NAMES",
    "LadderSpec",
    "ladder_preset",
]

# --------------------------------------------------------------------------------------------
# Validation tables
# --------------------------------------------------------------------------------------------


class FieldRange(NamedTuple):
    """Closed interval ``[low, high]`` of a numeric :class:`LadderSpec` field, and its unit."""

    low: float
    high: float
    unit: str  # "m", "deg" or "" (dimensionless / count)


#: Allowed range of every numeric :class:`LadderSpec` field (inclusive bounds, SI units).
LADDER_SPEC_RANGES: dict[str, FieldRange] = {
    "angle_deg": FieldRange(45.0, 90.0, "deg"),
    "n_rungs": FieldRange(1, 40, ""),
    "pitch": FieldRange(0.15, 0.45, "m"),
    "first_rung_height": FieldRange(0.10, 0.50, "m"),
    # A foot is 0.14 m wide and a hand needs room beside it.
    "clear_width": FieldRange(0.30, 1.20, "m"),
    "rung_diameter": FieldRange(0.015, 0.05, "m"),
    "rung_depth": FieldRange(0.015, 0.15, "m"),
    "rung_thickness": FieldRange(0.005, 0.06, "m"),
    "stringer_depth": FieldRange(0.02, 0.20, "m"),
    "stringer_thickness": FieldRange(0.005, 0.06, "m"),
    "stringer_extension": FieldRange(0.0, 1.5, "m"),
    "friction": FieldRange(0.1, 2.0, ""),
    "base_distance": FieldRange(0.15, 1.0, "m"),
    "landing_depth": FieldRange(0.3, 3.0, "m"),
    "landing_width": FieldRange(0.6, 3.0, "m"),
    "landing_thickness": FieldRange(0.02, 0.15, "m"),
    # Opening in the landing's guard rail: industrial passages are 0.5 to 1.0 m.
    "passage_width": FieldRange(0.5, 1.0, "m"),
    # EN ISO 14122-4: lowest hoop 2.2 to 3.0 m above the access level, hoops <= 1.5 m apart.
    "cage_start_height": FieldRange(2.2, 3.0, "m"),
    "cage_hoop_pitch": FieldRange(0.3, 1.5, "m"),
    "handrail_radius": FieldRange(0.01, 0.05, "m"),
}

#: Allowed values of :attr:`LadderSpec.rung_profile`.
RUNG_PROFILES: tuple[str, ...] = ("round", "square", "flat")

#: Free space (m) required between a rung's top surface and the underside of the next rung,
#: so a toe fits in.
TOE_ROOM = 0.10

#: Minimum margin (m) by which the landing is wider than its guard-rail passage (room for the
#: rail posts on both sides).
LANDING_RAIL_MARGIN = 0.10

#: Names of the entries of :meth:`LadderSpec.task_vector`, in order (index = position).
TASK_VECTOR_FIELDS: tuple[str, ...] = (
    "angle_deg",  # 0: inclination from the floor, degrees (90 = vertical)
    "n_rungs",  # 1: number of rungs
    "pitch",  # 2: vertical rise between rung centres, m
    "first_rung_height",  # 3: height of rung 1's centre, m
    "clear_width",  # 4: inside distance between the stringers, m
    "rung_vertical_size",  # 5: vertical size of a rung (diameter or thickness), m
    "rung_step_depth",  # 6: horizontal depth of the stepping surface (diameter if round), m
    "base_distance",  # 7: x where the rung-axis line meets the floor, m
    "landing",  # 8: 1.0 if there is a top landing, else 0.0
    "landing_height",  # 9: height of the landing's top surface, m (0.0 if no landing)
    "friction",  # 10: sliding friction of the ladder geoms
)

# --------------------------------------------------------------------------------------------
# MJCF names, colours and fixed geometry
# --------------------------------------------------------------------------------------------

LADDER_BODY = "ladder"
LADDER_CLASS = "ladder"  # MuJoCo default class of every ladder geom
LEFT_STRINGER = "left_stringer"  # y > 0
RIGHT_STRINGER = "right_stringer"  # y < 0
RUNG_PREFIX = "rung_"  # bodies and geoms rung_1 ... rung_n
LANDING = "landing"
LANDING_RAIL_LEFT = "landing_rail_left"
LANDING_RAIL_RIGHT = "landing_rail_right"
CAGE_HOOP_PREFIX = "cage_hoop_"  # bodies cage_hoop_1 ...; geoms cage_hoop_<k>_seg_<j>
LEFT_HANDRAIL = "left_handrail"
RIGHT_HANDRAIL = "right_handrail"
FLOOR = "floor"

LANDING_GAP = 0.005  # m between the stringers' back faces and the landing's front edge




# --------------------------------------------------------------------------------------------
# Specification
# --------------------------------------------------------------------------------------------

_FLOAT_FIELDS = tuple(k for k in LADDER_SPEC_RANGES if k != "n_rungs")
_BOOL_FIELDS = ("landing", "cage", "handrails")


def _fmt(value: float) -> str:
    """Shortest round-trip text of a number (``nan``/``inf`` included)."""
    return repr(float(value))


def _range_error(field: str, value: Any) -> InvalidLadderSpecError:
    rng = LADDER_SPEC_RANGES[field]
    unit = f" {rng.unit}" if rng.unit else ""
    fmt = str if field == "n_rungs" else _fmt  # counts print as integers
    return InvalidLadderSpecError(
        f"LadderSpec.{field} = {fmt(value)}{unit} is outside the allowed range "
        f"[{fmt(rng.low)}, {fmt(rng.high)}]{unit}"
    )


@dataclasses.dataclass(frozen=True)
class LadderSpec:
    """Dimensions of one fixed ladder (metres; ``angle_deg`` in degrees). Frozen and validated.

    The defaults describe a vertical norm ladder (EN ISO 14122-4 / OSHA 1910.23 ranges).
    Allowed ranges are in :data:`LADDER_SPEC_RANGES`; see the module docstring for frames.

    Attributes:
        angle_deg: Inclination of the stringers from the floor, degrees; 90 = vertical. The
            ladder leans away from the robot (its top is at larger x). Range 45..90.
        n_rungs: Number of rungs (steps). Range 1..40.
        pitch: Vertical rise between consecutive rung centres, m. Range 0.15..0.45; it must
            also leave :data:`TOE_ROOM` (0.1 m) above a rung: ``pitch >= rung_vertical_size
            + 0.1``.
        first_rung_height: Height of rung 1's centre above the floor, m. Range 0.10..0.50.
        clear_width: Inside distance between the stringers, m (= rung length). Range
            0.30..1.20.
        rung_profile: ``"round"`` (capsule bar of ``rung_diameter``), ``"square"`` or
            ``"flat"`` (box of ``rung_depth`` x ``rung_thickness``; "flat" is meant thin and
            deep, "square" roughly square, but neither shape is enforced).
        rung_diameter: Diameter of round rungs, m. Range 0.015..0.05. Unused otherwise.
        rung_depth: Square/flat rungs: depth of the stepping surface, m, measured
            horizontally (for a vertical ladder: along the ladder normal). Range 0.015..0.15.
        rung_thickness: Square/flat rungs: vertical size, m. Range 0.005..0.06.
        stringer_depth: Size of the flat-bar stringers along the ladder normal, m. Range
            0.02..0.20. The stringers are centred on the rung-axis line.
        stringer_thickness: Size of the stringers along y, m. Range 0.005..0.06.
        stringer_extension: Vertical distance the stringers rise above the top rung's centre,
            m. Range 0..1.5.
        friction: Sliding friction coefficient of every ladder geom. Range 0.1..2.0.
        base_distance: x of the rung-axis line where it meets the floor (z = 0), m: the
            horizontal distance from the robot's start to the foot of the ladder. Range
            0.15..1.0.
        landing: Whether there is a top platform (scaffold) behind the ladder.
        landing_depth: Landing size along x, m. Range 0.3..3.0.
        landing_width: Landing size along y, m. Range 0.6..3.0; at least ``passage_width +
            0.1``.
        landing_thickness: Landing board thickness, m. Range 0.02..0.15.
        passage_width: Width of the opening in the landing's front guard rail, m (the gap
            the robot passes through). Range 0.5..1.0. Not required to be >= clear_width.
        cage: Whether there is a safety cage (hoops behind the climber).
        cage_start_height: Height of the lowest hoop, m. Range 2.2..3.0.
        cage_hoop_pitch: Vertical distance between hoops, m. Range 0.3..1.5. Hoops are added
            up to :attr:`top_height`; a ladder whose top is below ``cage_start_height`` has
            none.
        handrails: Whether there are round handrails beside both stringers, 0.9 m above the
            step nosings (DRC 2013 style).
        handrail_radius: Handrail radius, m. Range 0.01..0.05.
        name: Display name.
    """

    angle_deg: float = 90.0
    n_rungs: int = 10
    pitch: float = 0.25
    first_rung_height: float = 0.25
    clear_width: float = 0.45
    rung_profile: str = "round"
    rung_diameter: float = 0.03
    rung_depth: float = 0.03
    rung_thickness: float = 0.03
    stringer_depth: float = 0.06
    stringer_thickness: float = 0.01
    stringer_extension: float = 1.0
    friction: float = 0.8
    base_distance: float = 0.30
    landing: bool = False
    landing_depth: float = 0.8
    landing_width: float = 1.2
    landing_thickness: float = 0.05
    passage_width: float = 0.6
    cage: bool = False
    cage_start_height: float = 2.2
    cage_hoop_pitch: float = 0.9
    handrails: bool = False
    handrail_radius: float = 0.024
    name: str = "custom"

    # ---------------------------------------------------------------- validation

    def __post_init__(self) -> None:
        # Types first; numbers are normalised to built-in float/int so the spec is JSON-safe
        # and compares equal after a to_dict/from_dict round trip.
        for field in _FLOAT_FIELDS:
            value = getattr(self, field)
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                value, (int, float, np.integer, np.floating)
            ):
                raise InvalidLadderSpecError(
                    f"LadderSpec.{field} = {value!r} is not a number"
                )
            object.__setattr__(self, field, float(value))
        n = self.n_rungs
        if isinstance(n, (bool, np.bool_)) or not isinstance(
            n, (int, float, np.integer, np.floating)
        ):
            raise InvalidLadderSpecError(f"LadderSpec.n_rungs = {n!r} is not an integer")
        if not math.isfinite(float(n)) or float(n) != int(n):
            raise InvalidLadderSpecError(f"LadderSpec.n_rungs = {n!r} is not an integer")
        object.__setattr__(self, "n_rungs", int(n))
        for field in _BOOL_FIELDS:
            value = getattr(self, field)
            if not isinstance(value, (bool, np.bool_)):
                raise InvalidLadderSpecError(
                    f"LadderSpec.{field} = {value!r} is not a bool (True/False)"
                )
            object.__setattr__(self, field, bool(value))
        if not isinstance(self.name, str):
            raise InvalidLadderSpecError(f"LadderSpec.name = {self.name!r} is not a string")
        if not isinstance(self.rung_profile, str) or self.rung_profile not in RUNG_PROFILES:
            raise InvalidLadderSpecError(
                f"LadderSpec.rung_profile = {self.rung_profile!r} is not a known rung profile; "
                f"allowed: {', '.join(RUNG_PROFILES)}"
            )

        # Ranges (NaN and infinities fail the comparison and are reported the same way).
        for field, rng in LADDER_SPEC_RANGES.items():
            value = getattr(self, field)
            if not (math.isfinite(value) and rng.low <= value <= rng.high):
                raise _range_error(field, value)

        # Cross-field rules.
        need = self.rung_vertical_size + TOE_ROOM
        if self.pitch < need - 1e-12:
            raise InvalidLadderSpecError(
                f"LadderSpec.pitch = {_fmt(self.pitch)} m is too small for a rung of vertical "
                f"size {_fmt(self.rung_vertical_size)} m: it must be at least the rung's size "
                f"plus {TOE_ROOM} m of toe room ({_fmt(round(need, 12))} m)"
            )
        if self.landing_width < self.passage_width + LANDING_RAIL_MARGIN - 1e-12:
            raise InvalidLadderSpecError(
                f"LadderSpec.landing_width = {_fmt(self.landing_width)} m is too narrow for "
                f"passage_width = {_fmt(self.passage_width)} m: it must be at least "
                f"passage_width + {LANDING_RAIL_MARGIN} m (room for the guard-rail posts)"
            )

    # ---------------------------------------------------------------- geometry (world frame)

    @property
    def angle_rad(self) -> float:
        """Inclination from the floor in radians."""
        return math.radians(self.angle_deg)

    @property
    def cot_angle(self) -> float:
        """Horizontal run per metre of rise along the rung-axis line (0 for vertical)."""
        a = self.angle_rad
        return 0.0 if self.angle_deg == 90.0 else math.cos(a) / math.sin(a)

    def axis_x(self, z: float) -> float:
        """World x (m) of the rung-axis line at height ``z`` (m)."""
        return self.base_distance + z * self.cot_angle

    @property
    def rung_vertical_size(self) -> float:
        """Vertical size of a rung, m: the diameter if round, else ``rung_thickness``."""
        return self.rung_diameter if self.rung_profile == "round" else self.rung_thickness

    @property
    def rung_step_depth(self) -> float:
        """Horizontal depth of a rung's stepping surface, m: the diameter if round, else
        ``rung_depth``."""
        return self.rung_diameter if self.rung_profile == "round" else self.rung_depth

    @property
    def rung_length(self) -> float:
        """Length of a rung along y, m: it spans between the stringers' inner faces, so it
        equals ``clear_width``."""
        return self.clear_width

    @property
    def rung_heights(self) -> np.ndarray:
        """Heights (m, world z) of the rung centres, rung 1 first; shape ``(n_rungs,)``."""
        return self.first_rung_height + self.pitch * np.arange(self.n_rungs, dtype=np.float64)

    def _check_rung(self, i: int) -> int:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise InvalidLadderSpecError(
                f"rung index {i!r} is not an integer; valid rungs are 1..{self.n_rungs}"
            )
        if not 1 <= int(i) <= self.n_rungs:
            raise InvalidLadderSpecError(
                f"rung index {i} is out of range; valid rungs are 1..{self.n_rungs}"
            )
        return int(i)

    def rung_center(self, i: int) -> np.ndarray:
        """World position (m) of rung ``i``'s centre (1-indexed, 1 = lowest), shape ``(3,)``:
        ``z_i = first_rung_height + (i - 1) * pitch``, ``x_i = base_distance + z_i /
        tan(angle)``, ``y = 0``. Raises :class:`InvalidLadderSpecError` outside 1..n_rungs."""
        i = self._check_rung(i)
        z = self.first_rung_height + (i - 1) * self.pitch
        return np.array([self.axis_x(z), 0.0, z], dtype=np.float64)

    def rung_top_z(self, i: int) -> float:
        """Height (m, world z) of rung ``i``'s stepping surface (its highest point)."""
        return float(self.rung_center(i)[2] + 0.5 * self.rung_vertical_size)

    @property
    def landing_height(self) -> float:
        """Height (m) of the landing's top surface: one pitch above the last rung's centre,
        ``first_rung_height + n_rungs * pitch``. Defined (where a landing would be) even when
        ``landing`` is False; :meth:`task_vector` reports 0 then."""
        return self.first_rung_height + self.n_rungs * self.pitch

    @property
    def top_height(self) -> float:
        """Height (m) of the stringers' top ends: top rung centre + ``stringer_extension``."""
        return self.first_rung_height + (self.n_rungs - 1) * self.pitch + self.stringer_extension

    @property
    def stringer_y(self) -> float:
        """|y| (m) of the stringers' centre planes: ``clear_width/2 + stringer_thickness/2``."""
        return 0.5 * self.clear_width + 0.5 * self.stringer_thickness

    @property
    def landing_front_x(self) -> float:
        """World x (m) of the landing's front edge: just behind the stringers' back faces (and
        behind the top rung, if that is deeper) at the landing's height."""
        sin_a = math.sin(self.angle_rad)
        stringer_back = self.axis_x(self.landing_height) + 0.5 * self.stringer_depth / sin_a
        rung_back = self.rung_center(self.n_rungs)[0] + 0.5 * self.rung_step_depth
        return float(max(stringer_back, rung_back) + LANDING_GAP)

    @property
    def cage_hoop_heights(self) -> np.ndarray:
        """Heights (m) of the cage hoops (empty if ``cage`` is False or the ladder is lower than
        ``cage_start_height``): from ``cage_start_height`` every ``cage_hoop_pitch`` up to
        :attr:`top_height`."""
        if not self.cage or self.top_height < self.cage_start_height:
            return np.zeros(0, dtype=np.float64)
        n = int(math.floor((self.top_height - self.cage_start_height) / self.cage_hoop_pitch
                           + 1e-9)) + 1
        return self.cage_start_height + self.cage_hoop_pitch * np.arange(n, dtype=np.float64)

    # ---------------------------------------------------------------- (de)serialisation

    def to_dict(self) -> dict[str, Any]:
        """All fields as a JSON-safe dict (built-in float/int/bool/str values)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LadderSpec:
        """Inverse of :meth:`to_dict`. Missing keys take their defaults; unknown keys raise
        :class:`InvalidLadderSpecError` naming them."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidLadderSpecError(
                f"unknown LadderSpec field(s): {', '.join(map(str, unknown))}; "
                f"known: {', '.join(sorted(known))}"
            )
        return cls(**dict(data))

    def replace(self, **changes: Any) -> LadderSpec:
        """A copy with ``changes`` applied (``dataclasses.replace``), validated again."""
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise InvalidLadderSpecError(f"unknown LadderSpec field(s): {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)

    def task_vector(self) -> np.ndarray:
        """The dimensions the robot's controller knows, as a float64 array of shape
        ``(len(TASK_VECTOR_FIELDS),)``; entry k is :data:`TASK_VECTOR_FIELDS` [k] (metres,
        degrees for the angle, 0/1 for the landing flag)."""
        return np.array(
            [
                self.angle_deg,
                float(self.n_rungs),
                self.pitch,
                self.first_rung_height,
                self.clear_width,
                self.rung_vertical_size,
                self.rung_step_depth,
                self.base_distance,
                1.0 if self.landing else 0.0,
                self.landing_height if self.landing else 0.0,
                self.friction,
            ],
            dtype=np.float64,
        )



# --------------------------------------------------------------------------------------------
# Presets
# --------------------------------------------------------------------------------------------

PRESET_NAMES: tuple[str, ...] = ("iso14122", "hrp2_2014", "drc_2013", "scaffold")

# EN ISO 14122-4 / OSHA sampling ranges used by the "iso14122" preset.
ISO_PITCH = (0.225, 0.30)
ISO_CLEAR_WIDTH = (0.40, 0.60)
ISO_ROUND_SQUARE_SIZE = (0.019, 0.035)
ISO_FLAT_DEPTH = (0.02, 0.04)
ISO_FLAT_THICKNESS = (0.01, 0.02)
ISO_ANGLE_DEG = (75.0, 90.0)
ISO_FRICTION = (0.6, 1.0)
ISO_STRINGER_DEPTH = (0.05, 0.07)
ISO_STRINGER_THICKNESS = (0.008, 0.012)


def _mid(r: tuple[float, float]) -> float:
    return 0.5 * (r[0] + r[1])


def _iso14122(np_random: np.random.Generator | None) -> LadderSpec:
    if np_random is None:
        pitch = _mid(ISO_PITCH)
        return LadderSpec(
            angle_deg=90.0,
            pitch=pitch,
            first_rung_height=pitch,  # norm: the first rise equals the pitch
            clear_width=_mid(ISO_CLEAR_WIDTH),
            rung_profile="round",
            rung_diameter=_mid(ISO_ROUND_SQUARE_SIZE),
            friction=_mid(ISO_FRICTION),
            stringer_depth=_mid(ISO_STRINGER_DEPTH),
            stringer_thickness=_mid(ISO_STRINGER_THICKNESS),
            name="iso14122",
        )
    if not isinstance(np_random, np.random.Generator):
        raise InvalidLadderSpecError(
            f"np_random must be a numpy.random.Generator or None, got {type(np_random).__name__}"
        )
    rng = np_random
    # Fixed draw order, all from the given generator (never numpy's global state).
    pitch = float(rng.uniform(*ISO_PITCH))
    clear_width = float(rng.uniform(*ISO_CLEAR_WIDTH))
    profile = RUNG_PROFILES[int(rng.integers(len(RUNG_PROFILES)))]
    size = float(rng.uniform(*ISO_ROUND_SQUARE_SIZE))
    flat_depth = float(rng.uniform(*ISO_FLAT_DEPTH))
    flat_thickness = float(rng.uniform(*ISO_FLAT_THICKNESS))
    angle = float(rng.uniform(*ISO_ANGLE_DEG))
    friction = float(rng.uniform(*ISO_FRICTION))
    stringer_depth = float(rng.uniform(*ISO_STRINGER_DEPTH))
    stringer_thickness = float(rng.uniform(*ISO_STRINGER_THICKNESS))
    if profile == "round":
        rung = dict(rung_diameter=size)
    elif profile == "square":
        rung = dict(rung_depth=size, rung_thickness=size)
    else:
        rung = dict(rung_depth=flat_depth, rung_thickness=flat_thickness)
    return LadderSpec(
        angle_deg=angle,
        pitch=pitch,
        first_rung_height=pitch,
        clear_width=clear_width,
        rung_profile=profile,
        friction=friction,
        stringer_depth=stringer_depth,
        stringer_thickness=stringer_thickness,
        name="iso14122",
        **rung,
    )


def ladder_preset(name: str, np_random: np.random.Generator | None = None) -> LadderSpec:
    """A named ladder.

    * ``"iso14122"``: a distribution over the norm ranges (pitch 0.225..0.30 m, clear width
      0.40..0.60 m, round/square rungs 0.019..0.035 m or flat 0.02..0.04 x 0.01..0.02 m, angle
      75..90 deg, friction 0.6..1.0, stringers 0.05..0.07 x 0.008..0.012 m; first rise = pitch,
      10 rungs). With ``np_random=None`` the mid values (vertical, round 0.027 m rungs); with a
      ``numpy.random.Generator`` every drawn field comes from that generator only.
    * ``"hrp2_2014"``: the seed paper's vertical ladder: round 0.03 m rungs, pitch 0.25 m,
      10 rungs, clear width 0.40 m (too narrow for both feet on one rung).
    * ``"drc_2013"``: the DRC trials' 60 deg ladder: 8 flat steps 0.90 x 0.1016 x 0.0381 m,
      rise 0.267 m, stringers 0.13 x 0.0508 m, handrails (r 0.024 m), landing 0.6 m deep at
      2.403 m.
    * ``"scaffold"``: a vertical norm ladder (pitch 0.25, width 0.45, round 0.03 m) of 8 rungs up
      to a scaffold landing whose guard rail leaves a 0.6 m passage.

    The fixed presets ignore ``np_random``. Unknown names raise
    :class:`InvalidLadderSpecError` listing :data:`PRESET_NAMES`.
    """
    if name == "iso14122":
        return _iso14122(np_random)
    if name == "hrp2_2014":
        return LadderSpec(
            angle_deg=90.0,
            n_rungs=10,
            pitch=0.25,
            first_rung_height=0.25,
            clear_width=0.40,
            rung_profile="round",
            rung_diameter=0.03,
            name="hrp2_2014",
        )
    if name == "drc_2013":
        return LadderSpec(
            angle_deg=60.0,
            n_rungs=8,
            pitch=0.267,
            first_rung_height=0.267,  # step 8 at 2.136 m, landing one rise higher at 2.403 m
            clear_width=0.90,
            rung_profile="flat",
            rung_depth=0.1016,
            rung_thickness=0.0381,
            stringer_depth=0.13,
            stringer_thickness=0.0508,
            stringer_extension=0.267,  # stringers end at the landing
            handrails=True,
            handrail_radius=0.024,
            landing=True,
            landing_depth=0.6,
            landing_width=1.2,
            passage_width=1.0,  # the whole ladder width opens onto the landing
            name="drc_2013",
        )
    if name == "scaffold":
        return LadderSpec(
            angle_deg=90.0,
            n_rungs=8,
            pitch=0.25,
            first_rung_height=0.25,
            clear_width=0.45,
            rung_profile="round",
            rung_diameter=0.03,
            landing=True,
            passage_width=0.6,
            name="scaffold",
        )
    raise InvalidLadderSpecError(
        f"unknown ladder preset {name!r}; known presets: {', '.join(PRESET_NAMES)}"
    )
