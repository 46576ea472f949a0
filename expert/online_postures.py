"""A planned posture solved again on-line, for the contacts where the controller holds them.

The plan's postures are made off-line for contacts where the plan put them. On the robot each
contact is held where the controller's model had its frame when the contact was made, which
is centimetres off the plan's (the servos' sag, the ankle bushes, the clamps' gaps): on the
0.50 m iso14122 climb the right clamp is held 26-37 mm from its planned place. The plan's
posture then does not close the chain through the held contacts, and the whole-body QP,
asked for it, ends 0.4-0.6 rad from it in a wrist with both shoulder rolls at their limits.

:class:`OnlinePostures` solves the planned stance's posture problem again (the posture
generator of the planner, :mod:`expert.posture_generator`) with every contact fixed where the
model holds it (a clamp still free to turn about its bar, :func:`expert.planner.held_target`),
the posture drawn to the plan's instead of the climbing reference. Its answer keeps the plan's
balance, torque, joint-limit and clearance constraints, for the contacts as they are.

:meth:`OnlinePostures.swing_posture` solves the posture of a limb's transfer at one waypoint of
its path: the transition posture's problem with the carried limb's frame fixed at the waypoint,
unloaded and clear of the whole ladder. The body's core tasks then go there first, not straight
to the posture with the limb on its new surface: on LadderClimb-v0 (firm, tasks-v0 seed 1009)
the whole-body QP, ramping to the latter while the sole rose behind its next rung, ran both
hip rolls into their limits and the sole 85 mm outside its path onto the stringer; the same
transition solved with the sole at those waypoints converges in 10-24 iterations (0.3-0.7
s, in the tick the transfer starts), the hip roll off its limit. Never imports mujoco.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin

from expert.collision_geometry import CollisionGeometry
from expert.plan import PlannedStance
from expert.planner import PlannerSettings, apply_settings, held_target
from expert.posture_generator import (
    ContactTarget,
    PostureProblem,
    PostureResult,
    generate_posture,
)
from expert.robot_model import RobotModel
from expert.stance_problem import clearance_pairs, stance_problem
from expert.stances import Stance
from models.errors import ControllerError
from models.ladder_spec import LadderSpec

# SQP iterations of one on-line solve: it starts from the model's posture, near its answer
# (most converge in 5-30); one that does not converge leaves the plan's posture in place.
ONLINE_MAX_ITERATIONS = 60


class OnlinePostures:
    """Solves planned postures again for held contact placements.

    Args:
        ladder: the ladder model; jaw_stop_rad: the clamps' jaw stop (their collision shape).
        settings: the planner's settings (weights, tolerance, torque fractions) the plan was
            made with.
        robot: a rigid model of its own (the solver moves its data).
        swing_joint_limit_margin: the swing postures' weight per rad^2 of an actuated joint's
            depth inside the band at its limits (``PostureWeights.joint_limit_margin``, the
            band ``PostureProblem.joint_limit_margin_rad``), >= 0; 0: the plan's weight.

    Raises:
        ControllerError: a negative or NaN ``swing_joint_limit_margin``.
    """

    def __init__(self, ladder: LadderSpec, jaw_stop_rad: float, settings: PlannerSettings,
                 robot: RobotModel | None = None, swing_joint_limit_margin: float = 0.0
                 ) -> None:
        if not swing_joint_limit_margin >= 0.0:
            raise ControllerError(f"swing_joint_limit_margin {swing_joint_limit_margin!r}; "
                                  "allowed: a weight >= 0 per rad^2")
        self.ladder, self.jaw_stop_rad, self.settings = ladder, jaw_stop_rad, settings
        self.swing_joint_limit_margin = float(swing_joint_limit_margin)
        self.robot = robot or RobotModel.load()
        self.collision = CollisionGeometry(ladder, self.robot.model, floor=True)
        self.collision.set_jaw_angles([jaw_stop_rad, jaw_stop_rad])

    def posture(self, planned: PlannedStance, held: dict[str, pin.SE3], q_init: np.ndarray,
                unloaded: str | None = None, clamps_turn: bool = True) -> PostureResult:
        """``planned``'s posture problem with each of its contacts fixed at ``held[limb]``
        (the world placement of the limb's contact frame), ``unloaded``'s contact carrying
        no force, the posture drawn to ``planned.q``; solved from ``q_init``. A held clamp
        may turn about its bar (as the plan's may) when ``clamps_turn``, else it is fixed
        too: the controller turns a held clamp only while a sole stands on a rung
        (:class:`expert.wrist_torque_control.WristTorqueControl`).

        Raises:
            ControllerError: a contact of ``planned`` missing from ``held``.
        """
        stance = planned.stance
        _check_held(stance, held)
        problem = self._problem(stance, planned.q)
        for index, limb in enumerate(stance.contacts):
            target = self._held(problem, index, held[limb.limb], clamps_turn)
            if limb.limb == unloaded:
                target = replace(target, carries_force=False)
            problem.contacts[index] = target
        return generate_posture(problem, np.asarray(q_init, dtype=float))

    def swing_posture(self, transition: PlannedStance, held: dict[str, pin.SE3], limb: str,
                      placement: pin.SE3, q_init: np.ndarray) -> PostureResult:
        """The posture of ``transition`` (the plan's posture of a change, ``limb`` on its new
        surface but unloaded) with ``limb``'s contact frame fixed at ``placement`` (world; a
        waypoint of its transfer) instead, carrying no force and kept clear of every ladder
        shape, the other contacts held at ``held[limb]`` as in :meth:`posture` (a held clamp
        free to turn about its bar: fixed, the solve did not converge in 60 iterations, 3.6-4.1
        s, on tasks-v0's seed 1009), the posture drawn to ``transition.q`` and, with
        ``swing_joint_limit_margin``, out of the bands at the joint limits; solved from
        ``q_init``.

        Raises:
            ControllerError: ``limb`` not in ``transition``, or another contact missing from
                ``held``.
        """
        stance = transition.stance
        if stance.surface(limb) is None:
            raise ControllerError(f"swing posture of {limb}: not in {stance}")
        others = Stance(tuple(c for c in stance.contacts if c.limb != limb))
        _check_held(others, held)
        problem = self._problem(stance, transition.q)
        if self.swing_joint_limit_margin > 0.0:
            problem.weights = replace(problem.weights,
                                      joint_limit_margin=self.swing_joint_limit_margin)
        # The carried limb's geoms against every ladder shape, its new surface included.
        problem.clearance_pairs = clearance_pairs(self.collision, others)
        for index, contact in enumerate(stance.contacts):
            problem.contacts[index] = (
                ContactTarget(problem.contacts[index].contact, "fixed", placement,
                              carries_force=False) if contact.limb == limb
                else self._held(problem, index, held[contact.limb], clamps_turn=True))
        return generate_posture(problem, np.asarray(q_init, dtype=float))

    def _problem(self, stance: Stance, q_ref: np.ndarray) -> PostureProblem:
        """``stance``'s posture problem drawn to ``q_ref``, as the planner solves it, with
        ONLINE_MAX_ITERATIONS."""
        problem = apply_settings(
            stance_problem(self.robot, self.collision, self.ladder, stance, self.jaw_stop_rad,
                           self.settings.weights, q_ref=np.asarray(q_ref, dtype=float)),
            self.settings)
        problem.max_iterations = ONLINE_MAX_ITERATIONS
        return problem

    @staticmethod
    def _held(problem: PostureProblem, index: int, placement: pin.SE3, clamps_turn: bool
              ) -> ContactTarget:
        """Contact ``index`` of ``problem`` held at ``placement``: one on a bar keeps to a bar
        through the point it holds (:func:`bar_through_held_point`), a clamp free to turn about
        it when ``clamps_turn`` (:func:`expert.planner.held_target`), else fixed."""
        target = problem.contacts[index]
        if clamps_turn or target.contact.kind != "clamp_on_bar":
            return bar_through_held_point(
                held_target(target, placement, problem.weights.held_turn), placement)
        return ContactTarget(target.contact, "fixed", placement)


def bar_through_held_point(target: ContactTarget, placement: pin.SE3) -> ContactTarget:
    """A cylindrical ``target`` with its bar's axis moved (across itself) through the point
    its frame holds on the axis, the frame at ``placement``: where the controller's model holds
    it, not where the ladder's bar is. The model's clamp is held where its frame was at the
    grasp, centimetres off the real bar (the real robot sags behind its model: on LadderClimb-v0,
    firm, tasks-v0 seed 1009, both clamps 50-80 mm past their rung 6 in the model); held on the
    real bar, the on-line posture's joints could not be taken by the QP's model (their right
    sole then stopped 116 mm short of rung 2). Others are returned as they are."""
    if target.model != "cylindrical":
        return target
    point = placement.act(target.point_in_frame)
    origin, along = target.placement.translation, target.placement.rotation[:, 0]
    across = (point - origin) - float(along @ (point - origin)) * along
    moved = pin.SE3(target.placement.rotation, origin + across)
    return replace(target, placement=moved)


def _check_held(stance: Stance, held: dict[str, pin.SE3]) -> None:
    """Raises ControllerError naming ``stance``'s contacts missing from ``held``."""
    missing = [c.limb for c in stance.contacts if c.limb not in held]
    if missing:
        raise ControllerError(f"on-line posture of {stance}: no held placement for "
                              f"{missing}; held: {sorted(held)}")
