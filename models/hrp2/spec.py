"""The published HRP-2 (hrp2_14) figures that the MJCF generator turns into ``hrp2.xml``.

Every figure comes from ../shared/reference/hrp2.md unless its comment says "plausible": those
were not published and were chosen here. Runtime code never reads this table: it reads the
generated MJCF (the one source of truth shared by MuJoCo and pinocchio). This module only feeds
``build_mjcf.py``.

Frames: every link frame is parallel to the waist frame in the zero posture (x forward, y left,
z up); lengths in [m], masses in [kg], inertias in [kg m^2] about the link's CoM, angles in [rad].
"""

from __future__ import annotations

from dataclasses import dataclass

# --- actuated joints ------------------------------------------------------------------------


@dataclass(frozen=True)
class JointFigures:
    """Published figures of one actuated revolute joint (right side, or a central joint)."""

    name: str
    axis: tuple[float, float, float]
    lower_rad: float
    upper_rad: float
    effort_nm: float
    velocity_rad_s: float
    kp_nm_per_rad: float  # JSK variant's simulation P gain (two are raised, see RIGHT_LEG)
    armature_kg_m2: float  # plausible: rotor inertia x gear ratio^2 of a harmonic-drive joint


X, Y, Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)

# Hip yaw and ankle roll: plausible P gains, 4x the JSK figures (900, 750 N m/rad). With those,
# HRP-2 standing on one compliant ankle is barely stiffer than its own gravity (m g h = 450 N m/rad)
# and tips over; the real robot's servos are stiff ("it behaves like a rock", seed paper IV-C).
RIGHT_LEG = (
    JointFigures("RLEG_JOINT0", Z, -0.7854, 0.5236, 86.2, 3.541, 3600.0, 0.5),
    JointFigures("RLEG_JOINT1", X, -0.6109, 0.3491, 175.4, 3.810, 4300.0, 1.0),
    JointFigures("RLEG_JOINT2", Y, -2.1817, 0.7330, 151.4, 4.422, 3300.0, 1.0),
    JointFigures("RLEG_JOINT3", Y, -0.0349, 2.6180, 168.3, 3.980, 4100.0, 1.0),
    JointFigures("RLEG_JOINT4", Y, -1.3090, 0.7330, 131.6, 5.079, 2420.0, 0.5),
    JointFigures("RLEG_JOINT5", X, -0.3491, 0.6109, 73.1, 9.143, 3000.0, 0.3),
)
CHEST = (
    JointFigures("CHEST_JOINT0", Z, -0.7854, 0.7854, 151.8, 4.402, 3200.0, 1.0),
    JointFigures("CHEST_JOINT1", Y, -0.0873, 1.0472, 278.9, 2.396, 10900.0, 2.0),
)
HEAD = (
    JointFigures("HEAD_JOINT0", Z, -0.7854, 0.7854, 9.6, 6.877, 330.0, 0.05),
    JointFigures("HEAD_JOINT1", Y, -0.5236, 0.7854, 9.6, 6.877, 330.0, 0.05),
)
RIGHT_ARM = (
    JointFigures("RARM_JOINT0", Y, -3.1416, 1.0472, 160.3, 4.170, 3600.0, 0.5),
    JointFigures("RARM_JOINT1", X, -1.6581, 0.1745, 100.4, 2.419, 3700.0, 0.5),
    JointFigures("RARM_JOINT2", Z, -1.6057, 1.6057, 48.7, 4.157, 430.0, 0.2),
    JointFigures("RARM_JOINT3", Y, -2.3911, 0.0349, 108.5, 2.238, 4350.0, 0.3),
    JointFigures("RARM_JOINT4", Z, -1.6057, 1.6057, 13.9, 4.728, 700.0, 0.05),
    JointFigures("RARM_JOINT5", Y, -1.6057, 1.6057, 16.0, 2.771, 460.0, 0.05),
)

# Left side: the reference gives these limits; other joints mirror the right side's.
LEFT_LIMITS = {
    "LLEG_JOINT0": (-0.5236, 0.7854),
    "LLEG_JOINT1": (-0.3491, 0.6109),
    "LLEG_JOINT5": (-0.6109, 0.3491),
    "LARM_JOINT1": (-0.1745, 1.6581),
}

# Servo damping ratio used to derive each servo's D gain from its kp and the joint's inertia at
# half-sitting (plausible: the JSK D gains are tuned for another simulator and are underdamped here).
SERVO_DAMPING_RATIO = 0.8

# --- gripper (one jaw per hand; see hand geometry below) -------------------------------------

GRIPPER_JAW_OPEN_RAD = 1.6  # fully open jaw
GRIPPER_VELOCITY_RAD_S = 3.0  # plausible
# plausible; large enough that a shut command (GRIPPER_COMMAND_BELOW_STOP_RAD below the lowest
# stop, 0 rad) saturates the jaw at the strongest allowed grip (3000 N x 0.0475 m = 142.5 N m):
# 400 x 0.4 = 160 N m. (60 gave only 26.5 N m shut, so the "firm" clamp, 71.25 N m, began to
# open at about 700 N, under half its 1500 N strength.) build_mjcf checks this.
GRIPPER_KP_NM_PER_RAD = 400.0
GRIPPER_ARMATURE_KG_M2 = 0.002  # plausible
GRIPPER_COMMAND_BELOW_STOP_RAD = 0.4  # commands below the stop press the jaw shut at full force
# plausible: contacts of the clamp (palm, walls, jaw) are stiff, as steel on steel: a 4 ms time
# constant (MuJoCo's default 20 ms let a bar sink about 1 cm into the 10 mm lip under a 900 N
# pull, and pass through it at 1350 N, below the firm clamp's strength; now about 1 mm at 1.5
# kN). The clamp geoms' priority, above the ladder's 0, makes a clamp contact take the clamp's
# solref, solimp, friction and condim rather than a mix with the bar's (the friction is the
# clamp's 1.0, at least the ladder's nominal 0.8).
GRIPPER_CONTACT_SOLREF = (0.004, 1.0)
GRIPPER_CONTACT_PRIORITY = 1

# --- geometry (reference: offsets between joint frames) ---------------------------------------

WAIST_TO_HIP = (0.0, 0.06, 0.0)
HIP_TO_KNEE = (0.0, 0.0, -0.30)
KNEE_TO_ANKLE = (0.0, 0.035, -0.30)
ANKLE_TO_SOLE_M = 0.105
ANKLE_TO_BUSH_M = 0.085  # plausible: the rubber bush sits 20 mm above the sole surface
SOLE_FRONT_M, SOLE_REAR_M, SOLE_HALF_WIDTH_M = 0.135, 0.105, 0.07
WAIST_TO_CHEST = (0.032, 0.0, 0.3507)
CHEST_TO_HEAD = (-0.007, 0.0, 0.2973)
CHEST_TO_SHOULDER = (0.008, 0.28, 0.181)
SHOULDER_TO_ELBOW = (0.0, 0.0, -0.25)
ELBOW_TO_WRIST = (0.0, 0.0, -0.25)
WRIST_TO_BUSH_M = 0.06  # plausible: wrist force sensor and shock absorber below the wrist pitch axis
HEAD_TOP_ABOVE_HEAD_JOINT_M = 0.187  # so that the robot measures 1.54 m standing straight
IMU_IN_CHEST = (-0.13, 0.0, 0.118)

# --- masses (reference: JSK variant; CoM in link frame, left side; right mirrors y) ------------


@dataclass(frozen=True)
class LinkInertia:
    mass_kg: float
    com: tuple[float, float, float]
    diag_inertia: tuple[float, float, float]


LINK_INERTIA = {
    "waist": LinkInertia(15.03, (-0.0144, 0.0, 0.2201), (0.1610, 0.0953, 0.1919)),
    "chest0": LinkInertia(0.786, (-0.0158, 0.0053, -0.0252), (0.00182, 0.00185, 0.00233)),
    "chest1": LinkInertia(11.52, (-0.0290, 0.0072, 0.1210), (0.1605, 0.1368, 0.1817)),
    "head0": LinkInertia(0.375, (-0.0009, 0.0043, -0.0080), (0.00040, 0.00023, 0.00036)),
    "head1": LinkInertia(0.993, (0.0130, 0.0001, 0.0788), (0.00540, 0.00457, 0.00591)),
    "shoulder_pitch": LinkInertia(0.810, (-0.0099, -0.0465, -0.0002), (0.00221, 0.00184, 0.00345)),
    "shoulder_roll": LinkInertia(1.034, (-0.0106, 0.0120, -0.0095), (0.00122, 0.00172, 0.00161)),
    "upper_arm": LinkInertia(1.599, (-0.0054, 0.0048, -0.1669), (0.00973, 0.00970, 0.00135)),
    "forearm": LinkInertia(0.777, (0.0, 0.0162, -0.0627), (0.00233, 0.00212, 0.00056)),
    "wrist_yaw": LinkInertia(0.329, (-0.0084, 0.0, 0.0472), (0.00084, 0.00106, 0.00034)),
    "wrist_pitch": LinkInertia(0.461, (0.0036, 0.0018, -0.0066), (0.00026, 0.00029, 0.00030)),
    "hip_yaw": LinkInertia(1.169, (-0.0104, -0.0048, 0.0649), (0.00286, 0.00353, 0.00145)),
    "hip_roll": LinkInertia(0.806, (-0.0004, 0.0261, -0.0029), (0.00127, 0.00051, 0.00132)),
    "thigh": LinkInertia(2.076, (0.0035, 0.0779, -0.1517), (0.0262, 0.0249, 0.00376)),
    "shank": LinkInertia(1.748, (0.0180, 0.0579, -0.1384), (0.0223, 0.0225, 0.00455)),
    "ankle_pitch": LinkInertia(0.654, (0.0083, 0.0013, -0.0024), (0.00028, 0.00079, 0.00086)),
    "foot": LinkInertia(1.639, (-0.0007, 0.0047, -0.0654), (0.00400, 0.00688, 0.00712)),
    # The JSK variant's toe (0.51 kg) becomes the sole plate below the rubber bush.
    "sole": LinkInertia(0.51, (0.015, 0.0, -0.01), (0.0009, 0.0025, 0.0033)),
    # plausible: the small link between the two compliance hinges.
    "bush": LinkInertia(0.02, (0.0, 0.0, 0.0), (1e-5, 1e-5, 1e-5)),
    # plausible: the gripper's palm and walls, and its moving jaw; sized so the robot weighs 58 kg.
    "hand": LinkInertia(0.75, (0.0, 0.0, -0.12), (0.0012, 0.0012, 0.0006)),
    "jaw": LinkInertia(0.25, (-0.04, 0.0, 0.0), (0.00015, 0.00025, 0.00015)),
}

# --- compliance -------------------------------------------------------------------------------

# Defaults: the JSK simulator's bush model; ranges span it and the estimators run on the robot.
ANKLE_STIFFNESS_NM_PER_RAD = 5.0e3
ANKLE_DAMPING_NMS_PER_RAD = 50.0
ANKLE_STIFFNESS_RANGE = (400.0, 5.0e3)
ANKLE_DAMPING_RANGE = (10.0, 60.0)
# Wrists: "a similar, smaller shock absorber" (not published: plausible figures).
WRIST_STIFFNESS_NM_PER_RAD = 1.0e3
WRIST_DAMPING_NMS_PER_RAD = 10.0
WRIST_STIFFNESS_RANGE = (200.0, 2.0e3)
# Numerical: a passive hinge carrying only a 0.5 kg sole needs some rotor-like inertia to stay
# stable at a 1 ms explicit spring integration (omega * dt < 1).
COMPLIANCE_ARMATURE_KG_M2 = 0.01
COMPLIANCE_RANGE_RAD = 0.2  # the bush's mechanical stop

# --- half-sitting -----------------------------------------------------------------------------

HALF_SITTING_WAIST_HEIGHT_M = 0.648702
HALF_SITTING_LEG = (0.0, 0.0, -0.453786, 0.872665, -0.418879, 0.0)
HALF_SITTING_RIGHT_ARM = (0.261799, -0.17453, 0.0, -0.523599, 0.0, 0.0)
HALF_SITTING_LEFT_ARM = (0.261799, 0.17453, 0.0, -0.523599, 0.0, 0.0)
