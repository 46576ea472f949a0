"""Each ankle bush's stiffness, estimated on-line from the soles held flat on level ground.

The rubber bushes' stiffness is not known to better than an order of magnitude
(../shared/reference/hrp2.md: no measured value is published; 400 to 5000 N m/rad between the
public models, the range the environments draw from). The sensed kinematics reads a bush's
deflection as its sensed moment over its stiffness (:mod:`expert.sensed_kinematics`): read with
the nominal 5000 N m/rad, a 660 N m/rad bush deflects 7.5 times more than it is read, 25 mrad
under a sole on its rung, and the free sole is sensed 30-50 mm from where it is (tasks-v0,
LadderClimb-v0, firm, seed 1008: the left foot's step onto rung 1 stopped 56 mm short).

A sole held flat on level ground (the floor, a landing) shows its bush's deflection without the
stiffness: the bushes' hinges are what turns the level sole against the leg, whose attitude the
chest IMU and the encoders give. Each ankle's compliance [rad/(N m)] is the least-squares
ratio of those deflections (roll and pitch together) to the sensed hinge moments, starting from
the nominal stiffness as a prior worth ``prior_weight_nm2`` of squared moment; the estimate
then reads the bush everywhere, on the rungs too. Samples are taken only where the sole cannot
be tilting on an edge: loaded by ``min_load_n`` at least, its centre of pressure inside
``cop_margin`` of its edges.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from expert.sensed_kinematics import SensedKinematics, waist_rotation_from_imu
from models.errors import ControllerError
from models.hrp2 import spec as hrp2_spec

# Per sole frame, the observation field of the force sensor over its bush.
ANKLE_BUSHES = {"r_sole": "wrench_right_ankle", "l_sole": "wrench_left_ankle"}
# The nominal stiffness's weight, as squared hinge moment [(N m)^2]: 12 samples of a 5 N m
# moment (a quarter second of standing at SAMPLE_EVERY_TICKS), so that a few seconds on the
# floor outweigh it (standing still, the moments are a few N m: 50 samples' weight left the
# estimate of a 420 N m/rad bush at 530 after 7 s).
PRIOR_WEIGHT_NM2 = 12 * 5.0**2
MIN_SOLE_LOAD_N = 100.0  # a lighter sole may rest on an edge, not flat
# The centre of pressure within this fraction of the sole's half-extent from its ankle: beyond,
# the sole may be rolling onto an edge.
COP_MARGIN = 0.6
# One sample every this many calls of observe() (every 20 ms at 200 Hz): consecutive ticks'
# readings are nearly the same, and a sample costs 0.13 ms, a sixth of a standing tick
# (benchmarks/controller_speed.py).
SAMPLE_EVERY_TICKS = 4
# The estimate is kept within the public models' range widened by this factor either side.
STIFFNESS_RANGE_WIDENING = 2.0


class AnkleStiffnessEstimator:
    """Estimates the ankle bushes' stiffness and gives it to ``kinematics``.

    Args:
        kinematics: the sensed kinematics whose ankle bushes the estimate sets.
        prior_weight_nm2: the weight [(N m)^2] of the nominal stiffness.
        min_load_n: the least normal force [N] on a sole to sample it.
        cop_margin: the centre of pressure's largest offset from the ankle, as a fraction of
            the sole's half-extent, to sample it.
        sample_every_ticks: observe() samples once in this many calls.
    """

    def __init__(self, kinematics: SensedKinematics,
                 prior_weight_nm2: float = PRIOR_WEIGHT_NM2,
                 min_load_n: float = MIN_SOLE_LOAD_N, cop_margin: float = COP_MARGIN,
                 sample_every_ticks: int = SAMPLE_EVERY_TICKS) -> None:
        if not (np.isfinite(prior_weight_nm2) and prior_weight_nm2 > 0.0):
            raise ControllerError(f"prior_weight_nm2 = {prior_weight_nm2!r} (N m)^2 must be "
                                  "finite and > 0")
        if not (np.isfinite(min_load_n) and min_load_n > 0.0):
            raise ControllerError(f"min_load_n = {min_load_n!r} N must be finite and > 0")
        if not 0.0 < cop_margin <= 1.0:
            raise ControllerError(f"cop_margin = {cop_margin!r} must be in (0, 1]")
        if not (isinstance(sample_every_ticks, int) and sample_every_ticks >= 1):
            raise ControllerError(f"sample_every_ticks = {sample_every_ticks!r} must be an "
                                  "integer >= 1")
        self.sample_every_ticks = sample_every_ticks
        self.kinematics = kinematics
        self.prior_weight_nm2 = float(prior_weight_nm2)
        self.min_load_n = float(min_load_n)
        self.cop_margin = float(cop_margin)
        model = kinematics.model
        self._data = model.createData()
        self._bush_index = {sole: kinematics.bush_index(field_name)
                            for sole, field_name in ANKLE_BUSHES.items()}
        self._q = pin.neutral(model)  # bushes straight, the waist at the origin
        self._imu_frame = model.getFrameId("imu")
        self._sole_frames = {sole: model.getFrameId(sole) for sole in ANKLE_BUSHES}
        self._nominal_compliance = 1.0 / hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD
        low, high = hrp2_spec.ANKLE_STIFFNESS_RANGE
        self._compliance_bounds = (1.0 / (high * STIFFNESS_RANGE_WIDENING),
                                   STIFFNESS_RANGE_WIDENING / low)
        self.reset()

    def reset(self) -> None:
        """Back to the nominal stiffness, every sample forgotten."""
        self._moment_deflection = dict.fromkeys(ANKLE_BUSHES, 0.0)  # sum of M . theta
        self._moment_squared = dict.fromkeys(ANKLE_BUSHES, 0.0)  # sum of M . M
        self.samples = dict.fromkeys(ANKLE_BUSHES, 0)
        self._calls = 0
        for sole in ANKLE_BUSHES:
            self._publish(sole)

    softest_stiffness_nm_per_rad: float  # [N m/rad] the softer ankle's estimate

    def stiffness_nm_per_rad(self, sole: str) -> float:
        """The estimated stiffness [N m/rad] of the bush above ``sole`` ("r_sole", "l_sole")."""
        if sole not in ANKLE_BUSHES:
            raise ControllerError(f"no ankle bush above {sole!r}; the soles are "
                                  f"{list(ANKLE_BUSHES)}")
        return 1.0 / self._compliance(sole)

    def observe(self, sensed: dict[str, np.ndarray], level_soles: Iterable[str]) -> None:
        """Takes a sample of each of ``level_soles`` (sole frames held flat on level ground)
        that is loaded and whose centre of pressure is well inside it, at one call in
        ``sample_every_ticks``."""
        level_soles = list(level_soles)
        if not level_soles:
            return
        self._calls += 1
        if (self._calls - 1) % self.sample_every_ticks:
            return
        for sole in level_soles:
            if sole not in ANKLE_BUSHES:
                raise ControllerError(f"no ankle bush above {sole!r}; the soles are "
                                      f"{list(ANKLE_BUSHES)}")
        moments = self.kinematics.hinge_moments_nm(sensed)
        flat = [sole for sole in level_soles
                if self._flat(sensed[ANKLE_BUSHES[sole]], self._moment(moments, sole))]
        if not flat:
            return
        deflections = self._level_sole_deflections_rad(sensed, flat)
        for sole in flat:
            moment = self._moment(moments, sole)
            self._moment_deflection[sole] += float(moment @ deflections[sole])
            self._moment_squared[sole] += float(moment @ moment)
            self.samples[sole] += 1
            self._publish(sole)

    def _moment(self, moments_nm: np.ndarray, sole: str) -> np.ndarray:
        """(roll, pitch) [N m] of ``sole``'s bush hinges, out of hinge_moments_nm()'s."""
        i = self._bush_index[sole]
        return moments_nm[2 * i:2 * i + 2]

    def _flat(self, wrench: np.ndarray, moment_nm: np.ndarray) -> bool:
        """Loaded, and its centre of pressure (about the hinges) within the margin."""
        load = abs(wrench[2])
        if load < self.min_load_n:
            return False
        reach_x = self.cop_margin * min(hrp2_spec.SOLE_FRONT_M, hrp2_spec.SOLE_REAR_M) * load
        reach_y = self.cop_margin * hrp2_spec.SOLE_HALF_WIDTH_M * load
        # The roll moment is the load's lateral offset, the pitch moment its fore-aft one.
        return abs(moment_nm[0]) <= reach_y and abs(moment_nm[1]) <= reach_x

    def _level_sole_deflections_rad(self, sensed: dict[str, np.ndarray],
                                    soles: list[str]) -> dict[str, np.ndarray]:
        """Per sole, the (roll, pitch) [rad] of its bush hinges that levels it: the leg's
        attitude from the IMU and the encoders, the bush straight, against the level sole."""
        model, data, q = self.kinematics.model, self._data, self._q
        q[self.kinematics.servo_q] = sensed["joint_position"]
        pin.forwardKinematics(model, data, q)
        imu = pin.updateFramePlacement(model, data, self._imu_frame).rotation
        waist = waist_rotation_from_imu(sensed["imu_orientation"], imu)
        deflections = {}
        for sole in soles:
            straight = waist @ pin.updateFramePlacement(model, data,
                                                        self._sole_frames[sole]).rotation
            # The hinges (roll about the straight sole's x, then pitch about its y) turn its z
            # onto the world's: up = R_x(roll) R_y(pitch) e_z, up in the straight sole's axes.
            up = straight[2]
            deflections[sole] = np.array([np.arctan2(-up[1], up[2]),
                                          np.arcsin(np.clip(up[0], -1.0, 1.0))])
        return deflections

    def _compliance(self, sole: str) -> float:
        prior = self.prior_weight_nm2
        compliance = ((self._moment_deflection[sole] + prior * self._nominal_compliance)
                      / (self._moment_squared[sole] + prior))
        return float(np.clip(compliance, *self._compliance_bounds))

    def _publish(self, sole: str) -> None:
        self.kinematics.set_bush_stiffness(ANKLE_BUSHES[sole], 1.0 / self._compliance(sole))
        # Kept as it changes (a sample at most every SAMPLE_EVERY_TICKS), read every tick.
        self.softest_stiffness_nm_per_rad = min(
            self.kinematics.bush_stiffness_nm_per_rad(field_name)
            for field_name in ANKLE_BUSHES.values())
