"""Generates ``hrp2.xml``, the HRP-2 MJCF that MuJoCo and pinocchio both load.

Run ``python -m models.hrp2.build_mjcf`` after changing ``spec.py`` or ``gripper.py``; a test
checks that the committed file is what this script writes. The XML is kept explicit (no default
classes, radians, an ``<inertial>`` in every body) so that pinocchio's MJCF parser and MuJoCo's
compiler read exactly the same numbers.

Tree (qpos order): root free joint at the waist; right leg (6 joints, then the ankle
compliance's roll and pitch hinges); left leg; chest (2); head (2); right arm (6, the wrist
compliance's roll and pitch, the gripper jaw); left arm.
"""

from __future__ import annotations

import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np

from models.hrp2 import gripper as G
from models.hrp2 import spec as S

MJCF_PATH = pathlib.Path(__file__).with_name("hrp2.xml")

# Collision bitmasks: robot geoms collide with the world (ladder, floor: contype 1) but not with
# each other; the whole-body controller keeps the limbs apart.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1
ROBOT_FRICTION = "1.0 0.005 0.0001"
COLOR_SHELL = "0.80 0.82 0.86 1"
COLOR_JOINT = "0.25 0.30 0.45 1"
COLOR_SOLE = "0.15 0.15 0.15 1"
COLOR_CLAMP = "0.85 0.55 0.15 1"


def fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.atleast_1d(values))


def mirror(v, side: str):
    """Left-side vector of the reference for side 'l', y mirrored for side 'r'."""
    x, y, z = v
    return (x, y if side == "l" else -y, z)


class Builder:
    def __init__(self) -> None:
        self.root = ET.Element("mujoco", model="hrp2")
        ET.SubElement(self.root, "compiler", angle="radian", inertiafromgeom="false",
                      autolimits="true")
        # Elliptic friction cones with impratio 10: at MuJoCo's default (pyramidal, impratio 1)
        # the soft friction lets a loaded sole creep on a rung well inside its cone (10 mm in
        # 1.6 s at 0.58 of mu in a held four-contact stance on the ladder), which rubber on
        # steel does not; 10 cuts that creep 20-fold (MuJoCo's advice for grasping and feet).
        ET.SubElement(self.root, "option", timestep="0.001", integrator="implicitfast",
                      cone="elliptic", impratio="10")
        visual = ET.SubElement(self.root, "visual")
        ET.SubElement(visual, "global", offwidth="1280", offheight="960")
        self.custom = ET.SubElement(self.root, "custom")
        self.worldbody = ET.SubElement(self.root, "worldbody")
        self.actuator = ET.SubElement(self.root, "actuator")
        self.sensor = ET.SubElement(self.root, "sensor")
        self.servo_joints: list[str] = []  # actuated joints in actuator order

    # -- elements -----------------------------------------------------------------------------
    def body(self, parent, name, pos=(0, 0, 0), inertia: S.LinkInertia | None = None, side="l"):
        b = ET.SubElement(parent, "body", name=name, pos=fmt(pos))
        if inertia is not None:
            ET.SubElement(b, "inertial", pos=fmt(mirror(inertia.com, side)),
                          mass=fmt(inertia.mass_kg), diaginertia=fmt(inertia.diag_inertia))
        return b

    def servo_joint(self, body, figures: S.JointFigures, name: str, lower: float, upper: float):
        ET.SubElement(body, "joint", name=name, type="hinge", axis=fmt(figures.axis),
                      range=fmt((lower, upper)), armature=fmt(figures.armature_kg_m2),
                      damping="0.5", actuatorfrcrange=fmt((-figures.effort_nm, figures.effort_nm)))
        self.custom.append(ET.Element("numeric", name=f"velocity_limit:{name}",
                                      data=fmt(figures.velocity_rad_s)))
        ET.SubElement(self.actuator, "position", name=name, joint=name,
                      kp=fmt(figures.kp_nm_per_rad), kv="0", ctrlrange=fmt((lower, upper)),
                      forcerange=fmt((-figures.effort_nm, figures.effort_nm)))
        self.servo_joints.append(name)

    def servo_link(self, parent, name, pos, inertia: str, figures: S.JointFigures, side="l"):
        """A body moved by one servo joint."""
        link = self.body(parent, name, pos, S.LINK_INERTIA[inertia], side)
        self.servo_joint(link, figures, figures.name, figures.lower_rad, figures.upper_rad)
        return link

    def compliance_joint(self, body, name, axis, stiffness, damping):
        ET.SubElement(body, "joint", name=name, type="hinge", axis=fmt(axis),
                      range=fmt((-S.COMPLIANCE_RANGE_RAD, S.COMPLIANCE_RANGE_RAD)),
                      stiffness=fmt(stiffness), damping=fmt(damping),
                      armature=fmt(S.COMPLIANCE_ARMATURE_KG_M2))

    @staticmethod
    def geom(body, name, rgba=COLOR_SHELL, **attrs):
        attrs = {k: fmt(v) if not isinstance(v, str) else v for k, v in attrs.items()}
        ET.SubElement(body, "geom", name=name, contype=str(ROBOT_CONTYPE),
                      conaffinity=str(ROBOT_CONAFFINITY), friction=ROBOT_FRICTION, rgba=rgba,
                      **attrs)

    def site(self, body, name, pos, size=0.01):
        ET.SubElement(body, "site", name=name, pos=fmt(pos), size=fmt(size), rgba="1 0 0 0.5",
                      group="4")

    # -- limbs --------------------------------------------------------------------------------
    def leg(self, waist, side: str) -> None:
        prefix, sign = ("LLEG", 1.0) if side == "l" else ("RLEG", -1.0)
        figures = [self.mirrored(f, prefix) for f in S.RIGHT_LEG]
        inertias = ["hip_yaw", "hip_roll", "thigh", "shank", "ankle_pitch", "foot"]
        offsets = [mirror(S.WAIST_TO_HIP, side), (0, 0, 0), (0, 0, 0), S.HIP_TO_KNEE,
                   mirror(S.KNEE_TO_ANKLE, side), (0, 0, 0)]
        parent = waist
        links = []
        for i, (fig, inertia, offset) in enumerate(zip(figures, inertias, offsets)):
            parent = self.servo_link(parent, f"{prefix}_LINK{i}", offset, inertia, fig, side)
            links.append(parent)
        hip_roll, thigh, shank, ankle_roll = links[1], links[2], links[3], links[5]
        self.geom(hip_roll, f"{side}_hip", COLOR_JOINT, type="sphere", size=0.065)
        self.geom(thigh, f"{side}_thigh", type="capsule", size=0.055,
                  fromto=(0, 0, -0.06, 0, sign * 0.02, -0.26))
        knee_ankle = mirror(S.KNEE_TO_ANKLE, side)
        self.geom(shank, f"{side}_shin", type="capsule", size=0.05,
                  fromto=(0, 0, -0.05, *np.multiply(knee_ankle[:2], 0.9), knee_ankle[2] + 0.07))
        # Knee cover: the part that caught on a rung in the seed paper's experiments.
        self.geom(shank, f"{side}_knee_cover", COLOR_JOINT, type="box",
                  size=(0.02, 0.055, 0.06), pos=(0.06, 0, -0.02))
        self.geom(ankle_roll, f"{side}_ankle", COLOR_JOINT, type="box",
                  size=(0.07, 0.05, 0.03), pos=(0.01, 0, -0.045))
        # Rubber bush: roll hinge, then pitch hinge, between the force sensor and the sole.
        bush = self.body(ankle_roll, f"{side}_ankle_bush", (0, 0, -S.ANKLE_TO_BUSH_M),
                         S.LINK_INERTIA["bush"])
        self.compliance_joint(bush, f"{prefix[0]}_ANKLE_COMPLIANCE_ROLL", S.X,
                              S.ANKLE_STIFFNESS_NM_PER_RAD, S.ANKLE_DAMPING_NMS_PER_RAD)
        sole_z = -(S.ANKLE_TO_SOLE_M - S.ANKLE_TO_BUSH_M)
        # The force sensor sits in the bush link, so it measures the wrench that the leg passes
        # through the compliance into the sole (reference: frame 0.105 m below the ankle axis).
        self.site(bush, f"{side}_ankle_ft", (0, 0, sole_z))
        sole = self.body(bush, f"{side}_sole_plate", (0, 0, 0), S.LINK_INERTIA["sole"])
        self.compliance_joint(sole, f"{prefix[0]}_ANKLE_COMPLIANCE_PITCH", S.Y,
                              S.ANKLE_STIFFNESS_NM_PER_RAD, S.ANKLE_DAMPING_NMS_PER_RAD)
        length = S.SOLE_FRONT_M + S.SOLE_REAR_M
        self.geom(sole, f"{side}_sole", COLOR_SOLE, type="box",
                  size=(length / 2, S.SOLE_HALF_WIDTH_M, 0.01),
                  pos=((S.SOLE_FRONT_M - S.SOLE_REAR_M) / 2, 0, sole_z + 0.01))
        self.site(sole, f"{side}_sole", (0, 0, sole_z))

    def arm(self, chest, side: str) -> None:
        prefix, sign = ("LARM", 1.0) if side == "l" else ("RARM", -1.0)
        figures = [self.mirrored(f, prefix) for f in S.RIGHT_ARM]
        inertias = ["shoulder_pitch", "shoulder_roll", "upper_arm", "forearm", "wrist_yaw",
                    "wrist_pitch"]
        offsets = [mirror(S.CHEST_TO_SHOULDER, side), (0, 0, 0), (0, 0, 0), S.SHOULDER_TO_ELBOW,
                   S.ELBOW_TO_WRIST, (0, 0, 0)]
        parent = chest
        links = []
        for i, (fig, inertia, offset) in enumerate(zip(figures, inertias, offsets)):
            parent = self.servo_link(parent, f"{prefix}_LINK{i}", offset, inertia, fig, side)
            links.append(parent)
        self.geom(links[0], f"{side}_shoulder", COLOR_JOINT, type="sphere", size=0.06)
        self.geom(links[2], f"{side}_upper_arm", type="capsule", size=0.045,
                  fromto=(0, 0, -0.05, 0, 0, -0.21))
        self.geom(links[3], f"{side}_forearm", type="capsule", size=0.04,
                  fromto=(0, 0, -0.03, 0, 0, -0.21))
        wrist_pitch = links[5]
        bush = self.body(wrist_pitch, f"{side}_wrist_bush", (0, 0, -S.WRIST_TO_BUSH_M),
                         S.LINK_INERTIA["bush"])
        self.compliance_joint(bush, f"{prefix[0]}_WRIST_COMPLIANCE_ROLL", S.X,
                              S.WRIST_STIFFNESS_NM_PER_RAD, S.WRIST_DAMPING_NMS_PER_RAD)
        self.site(bush, f"{side}_wrist_ft", (0, 0, 0))
        hand = self.body(bush, f"{side}_hand", (0, 0, 0), S.LINK_INERTIA["hand"])
        self.compliance_joint(hand, f"{prefix[0]}_WRIST_COMPLIANCE_PITCH", S.Y,
                              S.WRIST_STIFFNESS_NM_PER_RAD, S.WRIST_DAMPING_NMS_PER_RAD)
        self.clamp(hand, side, prefix)

    def clamp(self, hand, side: str, prefix: str) -> None:
        # Stiff contacts between the clamp and a bar (see spec.GRIPPER_CONTACT_SOLREF).
        contact = dict(solref=fmt(S.GRIPPER_CONTACT_SOLREF), priority=str(S.GRIPPER_CONTACT_PRIORITY))
        wall_half_z = (G.CAVITY_BASE_DEPTH + 0.02) / 2
        palm_half_x = G.CAVITY_HALF_WIDTH + G.WALL_THICKNESS
        self.geom(hand, f"{side}_palm", COLOR_CLAMP, type="box",
                  size=(palm_half_x, G.HAND_HALF_LENGTH_Y, 0.015),
                  pos=(0, 0, G.PALM_FACE_Z + 0.015), **contact)
        for wall_side, x_sign in (("front", 1.0), ("back", -1.0)):
            self.geom(hand, f"{side}_clamp_wall_{wall_side}", COLOR_CLAMP, type="box",
                      size=(G.WALL_THICKNESS / 2, G.HAND_HALF_LENGTH_Y, wall_half_z),
                      pos=(x_sign * (G.CAVITY_HALF_WIDTH + G.WALL_THICKNESS / 2), 0,
                           G.PALM_FACE_Z - wall_half_z + 0.01), **contact)
        self.site(hand, f"{side}_gripper", (0, 0, G.GRIP_SITE_Z))
        preset = G.GRIPPER_PRESETS[G.DEFAULT_GRIPPER]
        jaw = self.body(hand, f"{prefix}_LINK6", (G.JAW_HINGE_X, 0, G.JAW_HINGE_Z),
                        S.LINK_INERTIA["jaw"])
        name = f"{prefix}_JOINT6"
        stop, open_ = preset.jaw_stop_rad, S.GRIPPER_JAW_OPEN_RAD
        torque = preset.jaw_torque_limit_nm
        # A shut command must saturate the jaw on its stop for every allowed grip strength.
        strongest = G.STRENGTH_RANGE_N[1] * G.JAW_LEVER_M
        if S.GRIPPER_KP_NM_PER_RAD * S.GRIPPER_COMMAND_BELOW_STOP_RAD < strongest:
            raise ValueError(f"GRIPPER_KP_NM_PER_RAD x GRIPPER_COMMAND_BELOW_STOP_RAD must reach "
                             f"{strongest} N m, the jaw torque of the strongest grip")
        ET.SubElement(jaw, "joint", name=name, type="hinge", axis="0 -1 0",
                      range=fmt((stop, open_)), armature=fmt(S.GRIPPER_ARMATURE_KG_M2),
                      damping="0.02", actuatorfrcrange=fmt((-torque, torque)),
                      # A stiff stop: the jaw presses on it with the full grip torque.
                      solreflimit="0.004 1")
        self.custom.append(ET.Element("numeric", name=f"velocity_limit:{name}",
                                      data=fmt(S.GRIPPER_VELOCITY_RAD_S)))
        # The command range reaches below the stop: a shut command presses the lip on its stop
        # with the full (force-limited) grip torque.
        ET.SubElement(self.actuator, "position", name=name, joint=name,
                      kp=fmt(S.GRIPPER_KP_NM_PER_RAD), kv="0",
                      ctrlrange=fmt((-S.GRIPPER_COMMAND_BELOW_STOP_RAD, open_)),
                      forcerange=fmt((-torque, torque)))
        self.servo_joints.append(name)
        lip_half_x = (G.JAW_HINGE_X + G.CAVITY_HALF_WIDTH - 0.005) / 2
        self.geom(jaw, f"{side}_clamp_jaw", COLOR_CLAMP, type="box",
                  size=(lip_half_x, G.HAND_HALF_LENGTH_Y, G.LIP_THICKNESS / 2),
                  pos=(-lip_half_x - 0.003, 0, 0), **contact)

    @staticmethod
    def mirrored(fig: S.JointFigures, prefix: str) -> S.JointFigures:
        """The figures of the joint on side ``prefix`` (reference figures are the right side's)."""
        name = prefix + fig.name[4:]
        if prefix.startswith("R"):
            return fig
        lower, upper = S.LEFT_LIMITS.get(name, (fig.lower_rad, fig.upper_rad))
        return S.JointFigures(name, fig.axis, lower, upper, fig.effort_nm, fig.velocity_rad_s,
                              fig.kp_nm_per_rad, fig.armature_kg_m2)

    # -- whole robot --------------------------------------------------------------------------
    def build(self) -> None:
        waist = self.body(self.worldbody, "waist", (0, 0, S.HALF_SITTING_WAIST_HEIGHT_M),
                          S.LINK_INERTIA["waist"])
        ET.SubElement(waist, "freejoint", name="root")
        self.geom(waist, "waist", type="box", size=(0.1, 0.12, 0.11), pos=(-0.01, 0, 0.14))
        self.leg(waist, "r")
        self.leg(waist, "l")
        chest0 = self.servo_link(waist, "CHEST_LINK0", S.WAIST_TO_CHEST, "chest0", S.CHEST[0])
        chest1 = self.servo_link(chest0, "CHEST_LINK1", (0, 0, 0), "chest1", S.CHEST[1])
        self.geom(chest1, "chest", type="box", size=(0.13, 0.17, 0.15), pos=(-0.03, 0, 0.12))
        self.site(chest1, "imu", S.IMU_IN_CHEST)
        head0 = self.servo_link(chest1, "HEAD_LINK0", S.CHEST_TO_HEAD, "head0", S.HEAD[0])
        head1 = self.servo_link(head0, "HEAD_LINK1", (0, 0, 0), "head1", S.HEAD[1])
        head_top = S.HEAD_TOP_ABOVE_HEAD_JOINT_M
        self.geom(head1, "head", type="box", size=(0.1, 0.09, head_top / 2 - 0.02),
                  pos=(0.01, 0, head_top / 2 + 0.02))
        self.arm(chest1, "r")
        self.arm(chest1, "l")
        self.sensors()
        self.keyframe()

    def sensors(self) -> None:
        for name in self.servo_joints:
            ET.SubElement(self.sensor, "jointpos", name=f"encoder:{name}", joint=name)
        for name in self.servo_joints:
            ET.SubElement(self.sensor, "jointvel", name=f"velocity:{name}", joint=name)
        for site in ("r_ankle_ft", "l_ankle_ft", "r_wrist_ft", "l_wrist_ft"):
            ET.SubElement(self.sensor, "force", name=f"{site}:force", site=site)
            ET.SubElement(self.sensor, "torque", name=f"{site}:torque", site=site)
        ET.SubElement(self.sensor, "framequat", name="imu:orientation", objtype="site",
                      objname="imu")
        ET.SubElement(self.sensor, "gyro", name="imu:gyro", site="imu")
        ET.SubElement(self.sensor, "accelerometer", name="imu:accelerometer", site="imu")

    def half_sitting(self) -> dict[str, float]:
        """Half-sitting joint angles by joint name (compliance joints at rest: 0)."""
        q = {}
        for prefix in ("RLEG", "LLEG"):
            for i, v in enumerate(S.HALF_SITTING_LEG):
                q[f"{prefix}_JOINT{i}"] = v
        for prefix, values in (("RARM", S.HALF_SITTING_RIGHT_ARM),
                               ("LARM", S.HALF_SITTING_LEFT_ARM)):
            for i, v in enumerate(values):
                q[f"{prefix}_JOINT{i}"] = v
            q[f"{prefix}_JOINT6"] = G.GRIPPER_PRESETS[G.DEFAULT_GRIPPER].jaw_stop_rad
        return q

    def keyframe(self) -> None:
        # Joint order of qpos is the tree's depth-first order.
        joint_names = [j.get("name") for j in self.worldbody.iter("joint")]
        q = self.half_sitting()
        qpos = [0.0, 0.0, S.HALF_SITTING_WAIST_HEIGHT_M, 1.0, 0.0, 0.0, 0.0]
        qpos += [q.get(n, 0.0) for n in joint_names]
        ctrl = [q.get(n, 0.0) for n in self.servo_joints]
        keyframe = ET.SubElement(self.root, "keyframe")
        ET.SubElement(keyframe, "key", name="half_sitting", qpos=fmt(qpos), ctrl=fmt(ctrl))

    def derive_servo_damping(self) -> None:
        """Sets each servo's D gain for SERVO_DAMPING_RATIO at half-sitting's joint inertia."""
        import mujoco  # a build-time dependency only

        model = mujoco.MjModel.from_xml_string(self.xml())
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_forward(model, data)
        mass_matrix = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass_matrix)
        for position in self.actuator.iter("position"):
            joint = model.joint(position.get("joint"))
            inertia = mass_matrix[joint.dofadr[0], joint.dofadr[0]]
            kp = float(position.get("kp"))
            position.set("kv", fmt(2.0 * S.SERVO_DAMPING_RATIO * math.sqrt(kp * inertia)))

    def xml(self) -> str:
        ET.indent(self.root)
        header = ("<!-- Generated by models/hrp2/build_mjcf.py from models/hrp2/spec.py: do not "
                  "edit by hand. -->\n")
        return header + ET.tostring(self.root, encoding="unicode") + "\n"


def generate() -> str:
    """Returns the text of hrp2.xml."""
    builder = Builder()
    builder.build()
    builder.derive_servo_damping()
    return builder.xml()


def main() -> None:
    MJCF_PATH.write_text(generate())
    print(f"wrote {MJCF_PATH}")


if __name__ == "__main__":
    main()
