"""The pinocchio model of HRP-2, built from the same MJCF file that MuJoCo simulates."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from models.hrp2.model_files import WRIST_COMPLIANCE_JOINTS, mjcf_path, velocity_limits


def pinocchio_model(*, wrist_compliance: bool = True) -> pin.Model:
    """Returns the pinocchio model of HRP-2 loaded from :func:`mjcf_path`.

    The root is pinocchio's free flyer (configuration: position, then quaternion x, y, z, w;
    velocity: linear and angular, both in the waist frame), which differs from MuJoCo's free joint
    (quaternion w first; linear velocity in the world frame). Joint order, limits, armature,
    damping and effort limits are the MJCF's; velocity limits come from its ``velocity_limit:``
    numerics. Sites become operational frames of the same names (``r_sole``, ``l_gripper``, ...).

    Args:
        wrist_compliance: False locks the four wrist-compliance hinges at 0, matching an
            environment made with ``wrist_compliance=False``.
    """
    model = pin.buildModelFromMJCF(str(mjcf_path()))
    if not wrist_compliance:
        locked = [model.getJointId(name) for name in WRIST_COMPLIANCE_JOINTS]
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    limits = velocity_limits()
    upper = np.full(model.nv, np.inf)
    for joint_id in range(1, model.njoints):
        name = model.names[joint_id]
        if name in limits:
            upper[model.idx_vs[joint_id]] = limits[name]
    # pinocchio 4 keeps a signed pair beside the symmetric limit; set all three (its MJCF parser
    # leaves them infinite, and buildReducedModel does not keep the pair's signs).
    model.velocityLimit = upper
    model.upperVelocityLimit = upper
    model.lowerVelocityLimit = -upper
    return model


def mujoco_to_pinocchio_configuration(qpos_mujoco: np.ndarray) -> np.ndarray:
    """Converts a MuJoCo qpos (quaternion w, x, y, z) to a pinocchio q (quaternion x, y, z, w)."""
    q = np.array(qpos_mujoco, dtype=float, copy=True)
    q[3:7] = qpos_mujoco[[4, 5, 6, 3]]
    return q
