"""The observation: what HRP-2's controller senses, plus the task, as one float64 vector.

Layout (``OBSERVATION_FIELDS``; ``env.unwrapped.observation_structure`` maps each name to its
slice). Frames: "sensor" frames are the MJCF sites of the same name.

| name | size | unit | content |
|---|---|---|---|
| joint_position | 30 | rad | encoders of the 30 servos (SERVO_JOINTS order; 28 body joints, 2 jaws) |
| joint_velocity | 30 | rad/s | joint velocities of the same joints |
| imu_orientation | 4 | - | chest IMU attitude, quaternion (w, x, y, z), IMU frame to world |
| imu_gyro | 3 | rad/s | angular velocity, IMU frame |
| imu_accelerometer | 3 | m/s^2 | specific force (gravity included: +9.81 z at rest), IMU frame |
| wrench_right_ankle | 6 | N, N m | force then torque that the sole exerts on the leg, at the sensor, sensor frame (+z ~ body weight when standing) |
| wrench_left_ankle | 6 | N, N m | same, left ankle |
| wrench_right_wrist | 6 | N, N m | wrench that the clamp exerts on the forearm, wrist sensor frame |
| wrench_left_wrist | 6 | N, N m | same, left wrist |
| servo_on | 30 | 0/1 | 1 while the servo is on (servo protection trips servos, see servo_protection.py) |
| target_rung | 1 | - | rung the task aims at (n_rungs + 1: the landing; 0: the floor) |
| ladder | 11 | m, deg | the ladder's dimensions as the robot's model knows them (models.ladder.TASK_VECTOR_FIELDS) |

With ``privileged_observation=True`` these follow (simulator state a real robot cannot sense):

| name | size | unit | content |
|---|---|---|---|
| base_position | 3 | m | waist origin, world frame |
| base_orientation | 4 | - | waist quaternion (w, x, y, z), waist to world |
| base_linear_velocity | 3 | m/s | waist origin, world frame |
| base_angular_velocity | 3 | rad/s | waist frame |
| compliance_angle | 8 | rad | ankle (and wrist) compliance hinges, ANKLE then WRIST_COMPLIANCE_JOINTS order (0 where removed) |
| contact_level | 4 | - | per limb (right foot, left foot, right hand, left hand): highest part touched (hands: or grasped): 0 floor, i rung i, n_rungs + 1 landing, -1 another ladder part, -2 nothing |

With sensor noise on (``randomize``), zero-mean Gaussian noise of ``SENSOR_NOISE_STD`` is added to
the sensed fields, drawn from the environment's ``np_random``.
"""

from __future__ import annotations

from models.ladder_spec import TASK_VECTOR_FIELDS

N_SERVOS = 30
SENSED_FIELDS = (
    ("joint_position", N_SERVOS),
    ("joint_velocity", N_SERVOS),
    ("imu_orientation", 4),
    ("imu_gyro", 3),
    ("imu_accelerometer", 3),
    ("wrench_right_ankle", 6),
    ("wrench_left_ankle", 6),
    ("wrench_right_wrist", 6),
    ("wrench_left_wrist", 6),
    ("servo_on", N_SERVOS),
)
TASK_FIELDS = (("target_rung", 1), ("ladder", len(TASK_VECTOR_FIELDS)))
PRIVILEGED_FIELDS = (
    ("base_position", 3),
    ("base_orientation", 4),
    ("base_linear_velocity", 3),
    ("base_angular_velocity", 3),
    ("compliance_angle", 8),
    ("contact_level", 4),
)
# Standard deviation of sensor noise per field (plausible figures for HRP-2's sensors).
SENSOR_NOISE_STD = {
    "joint_position": 1e-4,  # [rad] encoder quantization-like
    "joint_velocity": 5e-3,  # [rad/s]
    "imu_orientation": 2e-3,  # quaternion components; renormalized after noise
    "imu_gyro": 5e-3,  # [rad/s]
    "imu_accelerometer": 5e-2,  # [m/s^2]
    "wrench_right_ankle": (2.0, 2.0, 4.0, 0.2, 0.2, 0.1),  # [N]x3, [N m]x3
    "wrench_left_ankle": (2.0, 2.0, 4.0, 0.2, 0.2, 0.1),
    "wrench_right_wrist": (1.0, 1.0, 1.0, 0.1, 0.1, 0.1),
    "wrench_left_wrist": (1.0, 1.0, 1.0, 0.1, 0.1, 0.1),
}
def observation_fields(privileged: bool) -> tuple[tuple[str, int], ...]:
    return SENSED_FIELDS + TASK_FIELDS + (PRIVILEGED_FIELDS if privileged else ())


def observation_structure(privileged: bool) -> dict[str, slice]:
    """Name -> slice of each field in the observation vector."""
    structure, start = {}, 0
    for name, size in observation_fields(privileged):
        structure[name] = slice(start, start + size)
        start += size
    return structure
