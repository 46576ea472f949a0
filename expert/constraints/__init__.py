"""The QP's constraints, one class a file."""

from expert.constraints.collision_constraint import CollisionConstraint
from expert.constraints.constraint import Constraint, LinearRows, VariableBounds
from expert.constraints.contact_constraint import ContactConstraint
from expert.constraints.dynamics_constraint import DynamicsConstraint
from expert.constraints.jaw_torque_constraint import JawTorqueConstraint
from expert.constraints.joint_limit_constraint import JointLimitConstraint

__all__ = ["CollisionConstraint",
           "Constraint", "ContactConstraint", "DynamicsConstraint", "JawTorqueConstraint",
           "JointLimitConstraint",
           "LinearRows", "VariableBounds"]
