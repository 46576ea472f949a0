"""Composes the simulated scene: the HRP-2 MJCF, the floor and a ladder, with cameras.

The robot's MJCF file is the root of the scene (so robot names stay unprefixed, exactly those
that pinocchio reads from the same file); the floor and the ladder are added to its worldbody.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from models.hrp2 import WRIST_COMPLIANCE_JOINTS, mjcf_path
from models.ladder import LadderSpec, add_floor, add_ladder



def _look_at(position, target) -> dict:
    """Camera placement (pos, xyaxes) at ``position`` looking at ``target``, z up [m]."""
    position, target = np.asarray(position, float), np.asarray(target, float)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return dict(pos=position.tolist(), xyaxes=[*right.tolist(), *up.tolist()])


# Fixed cameras of the scene (names usable as ``camera_name=``), aimed at the lower ladder.
CAMERAS = {
    "side": _look_at([0.3, -4.2, 1.4], [0.3, 0.0, 1.1]),
    "front": _look_at([3.2, -2.6, 2.4], [0.3, 0.0, 1.1]),
    "back": _look_at([-2.8, -1.4, 2.0], [0.3, 0.0, 1.1]),
}
DEFAULT_CAMERA = "side"
# A camera that follows the robot's centre of mass from its right side.
TRACKING_CAMERA = "track"


def build_scene(ladder: LadderSpec, *, wrist_compliance: bool = True) -> mujoco.MjModel:
    """Compiles the robot standing at the origin in front of ``ladder``.

    Args:
        ladder: the ladder to add.
        wrist_compliance: False removes the wrist shock absorbers' hinges (the wrists are then
            rigid; pinocchio's matching model is ``pinocchio_model(wrist_compliance=False)``).
    """
    root = mjcf.from_path(str(mjcf_path()))
    if not wrist_compliance:
        _remove_joints(root, WRIST_COMPLIANCE_JOINTS)
    root.asset.add("texture", name="sky", type="skybox", builtin="gradient",
                   rgb1=[0.55, 0.7, 0.9], rgb2=[0.95, 0.97, 1.0], width=256, height=256)
    root.visual.headlight.ambient = [0.35, 0.35, 0.35]
    root.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    add_floor(root)
    add_ladder(root, ladder)
    for name, placement in CAMERAS.items():
        root.worldbody.add("camera", name=name, mode="fixed", fovy=50, **placement)
    root.find("body", "waist").add(
        "camera", name=TRACKING_CAMERA, mode="trackcom", pos=[0.6, -2.6, 0.6],
        xyaxes=[1, 0, 0, 0, 0.25, 1], fovy=50)
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())


def _remove_joints(root: mjcf.RootElement, names) -> None:
    """Removes hinge joints (welding their bodies) and their entries in the keyframes."""
    joints = root.find_all("joint")  # free joint first, then hinges, in qpos order
    qpos_index = {joint.name: 7 + i for i, joint in enumerate(joints[1:])}
    dropped = sorted(qpos_index[name] for name in names)
    for key in root.keyframe.key:
        key.qpos = [v for i, v in enumerate(key.qpos) if i not in dropped]
    for name in names:
        root.find("joint", name).remove()
