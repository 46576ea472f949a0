"""Domain randomization and the robot's physical parameters applied to a compiled scene.

``randomize=True`` draws, at every reset and only from the environment's ``np_random``: the
ladder (when its preset is a distribution, i.e. ``iso14122``), a friction scale of the ladder and
floor, the ankle compliance stiffness (log-uniform over the reference's range), a grip-strength
scale, a mass scale per link, sensor noise, and initial posture noise. ``randomize=False`` (the
default) leaves every nominal value. A :class:`Randomization` chooses each part and its range;
``None`` turns a part off.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from models.errors import InvalidEnvOptionError
from models.hrp2 import ANKLE_COMPLIANCE_JOINTS, GRIPPER_JOINTS, GripperPreset
from models.hrp2 import spec as hrp2_spec
from models.hrp2.gripper import check_in_range


@dataclass(frozen=True)
class Randomization:
    """What ``randomize`` draws at each reset (``None``: that part stays nominal).

    Attributes:
        ladder: draw the ladder from its preset's distribution (``iso14122``).
        friction_scale: range of the factor on the ladder's and floor's sliding friction.
        ankle_stiffness_nm_per_rad: range [N m/rad] of the ankle compliance stiffness, drawn
            log-uniformly; the damping keeps the nominal damping ratio.
        grip_strength_scale: range of the factor on the clamp's grip strength.
        link_mass_scale: range of the factor on each robot link's mass and inertia.
        sensor_noise: add Gaussian sensor noise (observation.SENSOR_NOISE_STD).
        initial_posture_noise_rad: half-width [rad] of uniform noise on the initial joint angles.
    """

    ladder: bool = True
    friction_scale: tuple[float, float] | None = (0.7, 1.3)
    ankle_stiffness_nm_per_rad: tuple[float, float] | None = hrp2_spec.ANKLE_STIFFNESS_RANGE
    grip_strength_scale: tuple[float, float] | None = (0.7, 1.3)
    link_mass_scale: tuple[float, float] | None = (0.95, 1.05)
    sensor_noise: bool = True
    initial_posture_noise_rad: float | None = 0.02

    def __post_init__(self) -> None:
        for field in ("friction_scale", "ankle_stiffness_nm_per_rad", "grip_strength_scale",
                      "link_mass_scale"):
            bounds = getattr(self, field)
            if bounds is None:
                continue
            if (len(bounds) != 2 or not all(math.isfinite(b) and b > 0 for b in bounds)
                    or bounds[0] > bounds[1]):
                raise InvalidEnvOptionError(
                    f"Randomization.{field} = {bounds!r} must be None or (low, high) with "
                    "0 < low <= high")
        noise = self.initial_posture_noise_rad
        if noise is not None and not (math.isfinite(noise) and 0 <= noise <= 0.2):
            raise InvalidEnvOptionError(
                f"Randomization.initial_posture_noise_rad = {noise!r} rad is outside [0, 0.2]")


def randomization_from_option(randomize) -> Randomization | None:
    """``randomize=`` option (bool or Randomization) -> Randomization, or None when off."""
    if isinstance(randomize, Randomization):
        return randomize
    if isinstance(randomize, (bool, np.bool_)):
        return Randomization() if randomize else None
    raise InvalidEnvOptionError(
        f"randomize={randomize!r} must be True, False or a ladder_env.Randomization")


@dataclass(frozen=True)
class PhysicsParameters:
    """The robot and contact parameters of one episode.

    Attributes:
        gripper: the clamp preset (strength may be scaled by randomization).
        ankle_stiffness_nm_per_rad / ankle_damping_nms_per_rad: each ankle compliance hinge.
        friction_scale: factor on the sliding friction of every world geom.
        link_mass_scale: (nbody,) factor on each body's mass and inertia, or None.
    """

    gripper: GripperPreset
    ankle_stiffness_nm_per_rad: float = hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD
    ankle_damping_nms_per_rad: float = hrp2_spec.ANKLE_DAMPING_NMS_PER_RAD
    friction_scale: float = 1.0
    link_mass_scale: np.ndarray | None = dataclasses.field(default=None, compare=False)

    def __post_init__(self) -> None:
        check_in_range("ankle_stiffness", self.ankle_stiffness_nm_per_rad,
                       hrp2_spec.ANKLE_STIFFNESS_RANGE, "N m/rad")
        check_in_range("ankle_damping", self.ankle_damping_nms_per_rad,
                       hrp2_spec.ANKLE_DAMPING_RANGE, "N m s/rad")


def draw_physics_parameters(nominal: PhysicsParameters, randomization: Randomization | None,
                            rng: np.random.Generator, nbody: int) -> PhysicsParameters:
    """The episode's parameters: ``nominal``, with the parts ``randomization`` turns on drawn."""
    if randomization is None:
        return nominal
    params = nominal
    r = randomization
    if r.friction_scale is not None:
        params = dataclasses.replace(params, friction_scale=float(rng.uniform(*r.friction_scale)))
    if r.ankle_stiffness_nm_per_rad is not None:
        low, high = np.log(r.ankle_stiffness_nm_per_rad)
        stiffness = float(np.exp(rng.uniform(low, high)))
        # Keep the nominal damping ratio: damping scales with sqrt(stiffness).
        ratio = math.sqrt(stiffness / nominal.ankle_stiffness_nm_per_rad)
        damping = float(np.clip(nominal.ankle_damping_nms_per_rad * ratio,
                                *hrp2_spec.ANKLE_DAMPING_RANGE))
        params = dataclasses.replace(params, ankle_stiffness_nm_per_rad=stiffness,
                                     ankle_damping_nms_per_rad=damping)
    if r.grip_strength_scale is not None:
        scale = float(rng.uniform(*r.grip_strength_scale))
        gripper = dataclasses.replace(nominal.gripper,
                                      strength_n=nominal.gripper.strength_n * scale)
        params = dataclasses.replace(params, gripper=gripper)
    if r.link_mass_scale is not None:
        params = dataclasses.replace(params, link_mass_scale=rng.uniform(*r.link_mass_scale,
                                                                         size=nbody))
    return params


class ModelParameterWriter:
    """Writes PhysicsParameters into a compiled scene, from its nominal values each time."""

    def __init__(self, model: mujoco.MjModel, robot_body_ids: np.ndarray) -> None:
        self.model = model
        self.robot_bodies = robot_body_ids
        self.nominal_mass = model.body_mass.copy()
        self.nominal_inertia = model.body_inertia.copy()
        self.nominal_friction = model.geom_friction.copy()
        self.world_geoms = ~np.isin(model.geom_bodyid, robot_body_ids)
        self.ankle_dofs = np.array([model.jnt_dofadr[model.joint(n).id]
                                    for n in ANKLE_COMPLIANCE_JOINTS])
        self.ankle_joints = np.array([model.joint(n).id for n in ANKLE_COMPLIANCE_JOINTS])
        self.jaw_joints = np.array([model.joint(n).id for n in GRIPPER_JOINTS])
        self.jaw_actuators = np.array([model.actuator(n).id for n in GRIPPER_JOINTS])

    def write(self, params: PhysicsParameters) -> None:
        m = self.model
        m.body_mass[:] = self.nominal_mass
        m.body_inertia[:] = self.nominal_inertia
        if params.link_mass_scale is not None:
            scale = np.ones(m.nbody)
            scale[self.robot_bodies] = params.link_mass_scale[self.robot_bodies]
            m.body_mass[:] = self.nominal_mass * scale
            m.body_inertia[:] = self.nominal_inertia * scale[:, None]
        m.geom_friction[:] = self.nominal_friction
        m.geom_friction[self.world_geoms, 0] *= params.friction_scale
        m.jnt_stiffness[self.ankle_joints] = params.ankle_stiffness_nm_per_rad
        m.dof_damping[self.ankle_dofs] = params.ankle_damping_nms_per_rad
        torque = params.gripper.jaw_torque_limit_nm
        m.jnt_range[self.jaw_joints, 0] = params.gripper.jaw_stop_rad
        m.jnt_actfrcrange[self.jaw_joints] = (-torque, torque)
        m.actuator_forcerange[self.jaw_actuators] = (-torque, torque)
