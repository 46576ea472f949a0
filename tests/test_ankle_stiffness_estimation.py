"""The ankle bushes' stiffness estimated from a sole held level (expert.ankle_stiffness_estimation):
synthetic readings of a robot whose right sole stands level on a bush of known stiffness, turned
by known moments; the estimate finds that stiffness, and the sensed kinematics then reads the
bush's deflection as it is."""

import numpy as np
import pinocchio as pin
import pytest

from expert.ankle_stiffness_estimation import AnkleStiffnessEstimator
from expert.sensed_kinematics import SensedKinematics
from models.errors import ControllerError
from models.hrp2 import ANKLE_COMPLIANCE_JOINTS, SERVO_JOINTS
from models.hrp2 import spec as hrp2_spec

TRUE_STIFFNESS_NM_PER_RAD = 800.0
LOAD_N = 500.0
WRENCH_FIELDS = ("wrench_right_ankle", "wrench_left_ankle", "wrench_right_wrist",
                 "wrench_left_wrist")


def level_right_sole_reading(kinematics: SensedKinematics, rng: np.random.Generator,
                             moment_nm: np.ndarray, load_n: float = LOAD_N) -> dict:
    """What the sensors read with the right sole level, its bush turned by ``moment_nm``
    (roll, pitch) over the true stiffness, the legs' joints at random small angles."""
    model = kinematics.model
    data = model.createData()
    q = pin.neutral(model)
    servo_q = [model.idx_qs[model.getJointId(n)] for n in SERVO_JOINTS]
    q[servo_q] = rng.uniform(-0.2, 0.2, len(servo_q))
    bush = [model.idx_qs[model.getJointId(n)] for n in ANKLE_COMPLIANCE_JOINTS[:2]]
    q[bush] = moment_nm / TRUE_STIFFNESS_NM_PER_RAD
    pin.framesForwardKinematics(model, data, q)
    # The waist turned so that the right sole is level (its yaw kept).
    sole = data.oMf[model.getFrameId("r_sole")].rotation
    yaw = np.arctan2(sole[1, 0], sole[0, 0])
    waist = pin.utils.rpyToMatrix(0.0, 0.0, yaw) @ sole.T
    imu = pin.Quaternion(waist @ data.oMf[model.getFrameId("imu")].rotation)
    sensed = {"joint_position": q[servo_q],
              "imu_orientation": np.array([imu.w, imu.x, imu.y, imu.z])}
    for field_name in WRENCH_FIELDS:
        sensed[field_name] = np.zeros(6)
    # The hinges' moment from a pure torque (the sensor's forces along its z pass through
    # the hinges): the load, and the moment as the sensor's torque.
    sensed["wrench_right_ankle"] = np.array([0.0, 0.0, -load_n, *moment_nm, 0.0])
    return sensed


def estimate_from(samples: int, seed: int = 0, load_n: float = LOAD_N,
                  moment_scale_nm: float = 15.0):
    kinematics = SensedKinematics()
    estimator = AnkleStiffnessEstimator(kinematics, sample_every_ticks=1)
    rng = np.random.default_rng(seed)
    for _ in range(samples):
        moment = rng.uniform(-moment_scale_nm, moment_scale_nm, 2)
        estimator.observe(level_right_sole_reading(kinematics, rng, moment, load_n), ["r_sole"])
    return kinematics, estimator


def test_a_level_sole_gives_its_bush_stiffness_and_the_kinematics_reads_the_bush_with_it():
    kinematics, estimator = estimate_from(400)
    estimate = estimator.stiffness_nm_per_rad("r_sole")
    # Exact readings: only the nominal prior's weight pulls the estimate (1-2 %).
    assert estimate == pytest.approx(TRUE_STIFFNESS_NM_PER_RAD, rel=0.03)
    assert kinematics.bush_stiffness_nm_per_rad("wrench_right_ankle") == estimate
    # The other ankle, never level here, keeps the nominal stiffness.
    assert estimator.stiffness_nm_per_rad("l_sole") == hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD
    assert estimator.softest_stiffness_nm_per_rad == estimate  # the rocking bound's input
    # A new reading's bush is now read at its true deflection, 6 times the nominal reading.
    rng = np.random.default_rng(7)
    moment = np.array([12.0, -9.0])
    sensed = level_right_sole_reading(kinematics, rng, moment)
    indices, angles = kinematics.bush_deflections_rad(sensed)
    np.testing.assert_allclose(angles[:2], moment / TRUE_STIFFNESS_NM_PER_RAD, rtol=0.03)


def test_the_sole_is_sampled_only_loaded_and_with_its_pressure_inside():
    _, light = estimate_from(50, load_n=50.0)  # under MIN_SOLE_LOAD_N: it may rest on an edge
    assert light.samples["r_sole"] == 0
    assert light.stiffness_nm_per_rad("r_sole") == hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD
    # 40 N m of roll on 500 N: the pressure 80 mm out, past the sole's 70 mm half-width.
    _, edge = estimate_from(50, moment_scale_nm=200.0)
    assert edge.samples["r_sole"] < 10


def test_one_call_in_sample_every_ticks_is_sampled():
    kinematics = SensedKinematics()
    estimator = AnkleStiffnessEstimator(kinematics, sample_every_ticks=4)
    rng = np.random.default_rng(3)
    for _ in range(10):
        sensed = level_right_sole_reading(kinematics, rng, np.array([10.0, 5.0]))
        estimator.observe(sensed, ["r_sole"])
    assert estimator.samples["r_sole"] == 3  # calls 1, 5 and 9


def test_reset_forgets_the_samples():
    kinematics, estimator = estimate_from(100)
    estimator.reset()
    assert estimator.samples == {"r_sole": 0, "l_sole": 0}
    assert kinematics.bush_stiffness_nm_per_rad("wrench_right_ankle") == (
        hrp2_spec.ANKLE_STIFFNESS_NM_PER_RAD)


def test_bad_input_is_refused_with_what_is_allowed():
    kinematics = SensedKinematics()
    with pytest.raises(ControllerError, match="r_foot"):
        AnkleStiffnessEstimator(kinematics).stiffness_nm_per_rad("r_foot")
    with pytest.raises(ControllerError, match="prior_weight_nm2"):
        AnkleStiffnessEstimator(kinematics, prior_weight_nm2=float("nan"))
    with pytest.raises(ControllerError, match="sample_every_ticks"):
        AnkleStiffnessEstimator(kinematics, sample_every_ticks=0)
    with pytest.raises(ControllerError, match="cop_margin"):
        AnkleStiffnessEstimator(kinematics, cop_margin=1.5)
    with pytest.raises(ControllerError, match="wrench_right_knee"):
        kinematics.set_bush_stiffness("wrench_right_knee", 500.0)
    with pytest.raises(ControllerError, match="-1"):
        kinematics.set_bush_stiffness("wrench_right_ankle", -1.0)
