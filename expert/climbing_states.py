"""The climbing primitives between planned stances (seed paper, II), as FSM states.

A contact change of the plan (:class:`expert.plan.Plan`) is carried out through its transition
posture (``PlannedStance.transition``: both stances' contacts placed, the changed one unloaded):

* a removal: :class:`ShiftPosture` to the transition posture with every contact held;
  :class:`Unload` the limb (admittance on its force sensor: the QP's forces are the model's,
  the servos are position-controlled, so the real load leaves the limb only when the model
  yields to it); :class:`OpenClamp` for a hand. The limb is then free, held by its own tasks.
* an addition: :class:`Transfer` the free limb clear of the ladder to above or behind its
  target while the body goes to the next transition posture; :class:`Approach` slowly until
  its force sensor confirms the contact; :class:`ShutClamp` for a hand; :class:`Load` it with
  its planned force (the same admittance); :class:`AddContact`; :class:`ShiftPosture` to the
  new stance's posture.

:func:`change_states` lists the states of one change; :class:`ClimbContext` holds what they
share. Frames: world, z up, the ladder's rungs along y, the robot behind them (-x). Units: m,
rad, N, s. Never imports mujoco: the states read the observation's sensors only.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from expert.clamp_load_control import ClampLoadControl
from expert.clamp_localization import cavity_offset_world
from expert.constraints import CollisionConstraint
from expert.controller import Controller
from expert.fsm import DONE, State
from expert.gripper_force_control import GripperForceControl
from expert.model_reanchoring import reanchored_configuration
from expert.online_postures import OnlinePostures
from expert.plan import Plan, PlannedContact, PlannedStance
from expert.robot_model import BODY_JOINTS
from expert.sole_load_control import SoleLoadControl
from expert.stance_contacts import qp_contact
from expert.stance_problem import (
    SOLE_EDGE_MARGIN_M,
    SOLE_MIN_Y_M,
    clamp_fit_turns,
    clearance_pairs,
    contact_geoms,
)
from expert.stances import LIMB_JOINT_PREFIX, LimbContact, Stance, rung_index
from expert.tasks import ComTask, FrameOrientationTask, FramePositionTask, PostureTask
from expert.wrist_torque_control import WristTorqueControl, fit_turn_window
from models.errors import ControllerError
from models.hrp2 import spec as hrp2_spec
from models.hrp2.gripper import CAVITY_HALF_WIDTH, bar_free_travel_m
from models.ladder_spec import FLOOR, LANDING, LadderSpec

HANDS = {"right_hand": "right", "left_hand": "left"}
FORCE_FIELDS = {"right_foot": ("wrench_right_ankle", "r_ankle_ft"),
                "left_foot": ("wrench_left_ankle", "l_ankle_ft"),
                "right_hand": ("wrench_right_wrist", "r_wrist_ft"),
                "left_hand": ("wrench_left_wrist", "l_wrist_ft")}
COLLISION_SECURITY_M = 0.005  # the planner keeps 0.01 m: half of it for the model's tracking
# The head has no business near the ladder, and the model's head is off the real one by more
# than that: on LadderMount-v0 (seed 1004, a ladder leaning back 13 degrees) the real head
# touched the left stringer in the right foot's transfer where the model's was 16.6 mm from
# it (7-17 mm off it all along the transfer), and the head pitch servo switched off; with
# 25 mm it mounts.
HEAD_COLLISION_SECURITY_M = 0.025
COLLISION_INFLUENCE_M = 0.05
# A limb's position target moves this fast per newton between the force sensed on it and its
# target force (ForceAdmittance; ShutClamp.give_way, towards zero).
FORCE_ADMITTANCE_M_PER_NS = 6e-4
# A sole touched down on a rung is loaded at half that rate: at 6e-4 the right foot's load on
# LadderClimb-v0's first rung (0.50 m preset) swung +-70 N about its target, 0.55 s a cycle,
# until its 4 s ran out.
FOOT_LOAD_ADMITTANCE_M_PER_NS = 3e-4
FORCE_JUDGING_WINDOW_S = 0.25  # a force admittance is judged on its error's mean over this
# Standing, a held clamp's load control (expert.clamp_load_control): 100 N off its target
# moves the model's clamp 4 cm/s, at most 4 cm from where it was held. At 2e-4 it lagged the
# weight shift of LadderMount-v0's 0.50 m preset by 50 N, the left wrist pitch at 99 % of its
# limit.
CLAMP_LOAD_ADMITTANCE = 4e-4  # [m/(N s)]
CLAMP_LOAD_MAX_OFFSET_M = 0.04
FEET_FEEDBACK_GAIN = 1e-4  # [m/(N s)]: 100 N off the plan moves the CoM 1 cm/s
FEET_FEEDBACK_MAX_M = 0.05
FORCE_CONTROL_MARGIN_M = 0.01  # past the bar's free travel: the real clamp lags the model's
SOLE_FRAMES = {"right_foot": "r_sole", "left_foot": "l_sole"}
HAND_FRAMES = {"right_hand": "r_gripper", "left_hand": "l_gripper"}
# A held clamp's sensed cavity farther than this [m] from its rung (held_clamps_offset) is not
# a fix of where the robot is: the sensed kinematics keeps its anchors' placement. Seed 1008's
# soles slid 10 cm (clamp_localization).
MAX_CLAMP_OFFSET_M = 0.25
CLAMP_OFFSET_FILTER_S = 0.2
# Within this much [m] beyond its cavity's room a clamp is not heard: the sensed chain's own
# error (10-20 mm at the clamps on seed 1000) jitters the clamp across the room's edge, and the
# offsets, all outwards, had added up to a 20 mm error that a flat rung's room (63 mm across,
# the clamp turned) then kept; 1008's soles slid 70-140 mm.
CLAMP_OFFSET_DEADBAND_M = 0.015
# A held sole's load control on the ladder (expert.sole_load_control): 100 N off its target
# (its planned share of the soles' weight) moves the model's sole 1 cm/s along its normal, at
# most 2 cm.
SOLE_LOAD_ADMITTANCE = 1e-4  # [m/(N s)]
SOLE_LOAD_MAX_OFFSET_M = 0.02
# The weight of a free limb's position task (the posture task's is 1). A clamp must get where
# it is sent, within millimetres, when the sensed offset asks its arm for more than the plan's
# posture gives: on the ladder, the right shoulder's roll at its limit, at 50 the transfer to
# rung 5 ended 20 mm short; at 400 the chest turns and the clamp gets there. A sole's stays at
# 50: at 400 the mount's first step drove the standing knee's servo off.
LIMB_POSITION_WEIGHT = {"hand": 400.0, "foot": 50.0}
LIMB_ORIENTATION_WEIGHT = 20.0
# On the ladder (the soles not both on the ground) a clamp carried to its next rung asks its
# arm for more than the plan's posture gives. The model then holds the other contacts where
# their frames were when each was added (15 cm off the real ones on the iso14122 ladder 0.60 m
# wide), so its posture cannot be the plan's, and the shoulder roll is at its limit. There the
# clamp's position weighs 1000, its orientation 5 while it is carried (20 again for the
# approach), and its transfer is done within 30 mm of the approach start (the approach
# confirms on the palm's touch or the sensed clamp's reach). Measured on that ladder, the right
# hand's change from rung 5 to 6 (LadderClimb-v0, firm, seed 0, forked at 66 s):
# - as standing (400, 20, 15 mm): 50 mm short;
# - position 1000 alone: 32 mm short;
# - orientation 5 alone: 42 mm short;
# - both: 20 mm short;
# - both, done within 30 mm: shut on rung 6.
# The left hand's change to rung 6 that follows then ends 30 mm short. Done within 45 mm, its
# approach came in aslant: a wall struck the rung 58 mm across the mouth from the cavity, and
# the jaw shut beside the bar (hence the approach's mouth check, HAND_MOUTH_HALF_WIDTH_M).
LADDER_HAND_POSITION_WEIGHT = 1000.0
LADDER_HAND_TRANSFER_ORIENTATION_WEIGHT = 5.0
LADDER_HAND_TRANSFER_REACH_M = 0.03
LIMB_TRANSFER_REACH_M = 0.015
# K_i / K_p of the compensated CoM and waist tasks [1/s]. At 3/s the integrators oscillate on
# soft ankle bushes (the randomization's 400-5000 N m/rad): the standing robot fell in its first
# reach at 800 N m/rad and below; at 1/s it mounts at 400 (35.1 s) as at 5000 (25.7 s).
COMPENSATION_GAIN = 1.0
COM_ROCKING_DAMPING_S = 0.2  # standing: ComplianceCompensation.damp_com
COMPENSATION_MAX_OFFSET = 0.05  # [m, rad] on the ladder
STANDING_COMPENSATION_MAX_OFFSET = 0.1  # [m, rad] (as expert.standing's users found)
GROUND = (FLOOR, LANDING)


def smoothstep(fraction: float) -> float:
    """0 -> 1 with zero slope at both ends (a set point ramp without jerks at its ends)."""
    x = min(max(fraction, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


def interpolate_rotation(start: np.ndarray, end: np.ndarray, fraction: float) -> np.ndarray:
    return start @ pin.exp3(fraction * pin.log3(start.T @ end))


@dataclass
class ClimbContext:
    """What the climbing states share.

    Attributes:
        controller: the whole-body controller.
        plan: the plan being carried out.
        posture, com, waist: the core tasks (posture over the body joints, centre of mass,
            waist orientation); states move their targets.
        collision: robot-ladder collision avoidance, its pairs refreshed at each contact change.
        limb_tasks: per free limb, its frame's position and orientation tasks.
        time_s: the controller's clock [s] (ticks x the control period).
    """

    controller: Controller
    plan: Plan
    posture: PostureTask
    com: ComTask
    waist: FrameOrientationTask
    collision: CollisionConstraint
    limb_tasks: dict[str, tuple[FramePositionTask, FrameOrientationTask]] = field(
        default_factory=dict)
    time_s: float = 0.0
    surfaces: dict[str, str] = field(default_factory=dict)  # the QP contacts' surfaces
    # Per contact, the force [N, world] the plan expects it to carry now.
    planned_forces: dict[str, np.ndarray] = field(default_factory=dict)
    feet_feedback_gain: float = FEET_FEEDBACK_GAIN
    # Before each contact is made, the model turned onto the sensed attitude about its held
    # soles (reanchor_model).
    reanchor: bool = True
    # The sensed kinematics moved so that the clamps held on rungs hold them in their cavities
    # (held_clamps_offset, filtered over CLAMP_OFFSET_FILTER_S): that offset [m, world].
    localize_from_clamps: bool = True
    clamp_offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    exempt: list[LimbContact] = field(default_factory=list)  # limbs touching outside the QP
    # Limbs being unloaded where they hold: their contact geoms exempt against every ladder
    # shape (:class:`Unload`).
    unloading: list[LimbContact] = field(default_factory=list)
    _sensed_at_s: float = field(default=-1.0, repr=False)  # sensed_frame_position's last tick
    # Per free limb, the filtered offset [m] of its model frame from the sensed one.
    sensed_offsets: dict[str, np.ndarray] = field(default_factory=dict)
    # Per contact frame, where the real one was sensed when its contact was made [m, world]:
    # the model's is off it by the limb's offset then, and the sensed kinematics would carry
    # that error to every limb after (2 cm after the mount's steps).
    anchors: dict[str, np.ndarray] = field(default_factory=dict)
    # Per sole held on the ladder, the control of its real load (:meth:`refresh_sole_loads`).
    sole_loads: dict[str, SoleLoadControl] = field(default_factory=dict)
    # Standing, per held clamp, the control of its real load (:meth:`refresh_clamp_loads`),
    # and the forces [N, world] a state asks of them instead of their planned ones.
    clamp_loads: dict[str, ClampLoadControl] = field(default_factory=dict)
    clamp_force_targets: dict[str, np.ndarray] = field(default_factory=dict)
    # Per held clamp, the turn about its bar against its wrist pitch's torque.
    wrist_torques: dict[str, WristTorqueControl] = field(default_factory=dict)
    # Solves a planned posture again for the contacts where the model holds them (None: the
    # shifts go to the plan's postures).
    online_postures: OnlinePostures | None = None
    # Solves the posture of a sole's transfer at its waypoints (None: the body goes straight
    # to the transition's posture while the sole is carried).
    swing_postures: OnlinePostures | None = None

    @classmethod
    def on_planned_stance(cls, controller: Controller, plan: Plan, index: int,
                          observation: np.ndarray) -> ClimbContext:
        """Starts ``controller`` in stance ``index`` of ``plan`` (the robot is there): the
        model placed on the stance's contacts, its clamps shut, the core tasks holding the
        sensed posture, collision avoidance on."""
        planned = plan.stances[index]
        controller.reset_in_contacts(
            observation, {c.frame: c.placement_world[:3, 3] for c in planned.contacts})
        for contact in planned.contacts:
            controller.add_contact(qp_contact(contact, plan.ladder))
        robot = controller.robot
        context = cls(
            controller, plan,
            PostureTask(robot, controller.q.copy(), weight=1.0, stiffness=10.0),
            ComTask(robot, robot.data.com[0].copy(), weight=100.0, stiffness=20.0),
            FrameOrientationTask(robot, "waist", robot.data.oMf[robot.frame_id("waist")]
                                 .rotation.copy(), weight=10.0, stiffness=20.0),
            CollisionConstraint([], influence_m=COLLISION_INFLUENCE_M,
                                security_m=COLLISION_SECURITY_M, ladder=plan.ladder,
                                security_by_geom={"head": HEAD_COLLISION_SECURITY_M}))
        controller.add_task("posture", context.posture)
        controller.add_task("com", context.com)
        controller.add_task("waist", context.waist)
        controller.qp.constraints.append(context.collision)
        for contact in planned.contacts:
            if contact.limb in HANDS:
                context.grip(contact.limb)
        for hand in HANDS:  # a free hand stays where it is (behind the ladder) until it moves
            if planned.stance.surface(hand) is None:
                context.limb_task(hand, f"{hand[0]}_gripper")
        context.surfaces = {c.limb: c.surface for c in planned.contacts}
        context.planned_forces = {c.limb: c.forces_world.sum(axis=0) for c in planned.contacts}
        context.refresh_collision_pairs()
        context.apply_support_mode()
        return context

    @property
    def standing(self) -> bool:
        """Both soles on the ground (the floor or the landing), whatever the hands hold."""
        return all(self.surfaces.get(foot) in GROUND for foot in SOLE_FRAMES)

    @property
    def sole_on_rungs(self) -> bool:
        """A sole held on a rung (a sole being carried counts as on the ground)."""
        return any(self.surfaces.get(foot, FLOOR) not in GROUND for foot in SOLE_FRAMES)

    def apply_support_mode(self) -> None:
        """The core tasks' weights and the compliance compensation (paper III-B) for the
        support: standing, the CoM (stiff) and the waist compensated, as on the floor
        (:mod:`expert.standing`); on the ladder, the waist only, the CoM's set point following
        the soles' planned forces instead (:meth:`feet_force_feedback`), and with both soles on
        rungs their load split controlled (:meth:`refresh_sole_loads`)."""
        self.refresh_sole_loads()
        self.refresh_clamp_loads()
        self.refresh_wrist_torques()
        compensation = self.controller.compensation
        compensation.reset()
        self.com.error_offset = 0.0
        self.waist.error_offset = 0.0
        if self.standing:
            self.com.weight, self.waist.weight = 1000.0, 100.0
            compensation.max_offset = STANDING_COMPENSATION_MAX_OFFSET
            compensation.compensate("com", COMPENSATION_GAIN)
            compensation.damp_com(COM_ROCKING_DAMPING_S)
        else:
            self.com.weight, self.waist.weight = 100.0, 10.0
            compensation.max_offset = COMPENSATION_MAX_OFFSET
        compensation.compensate("waist", COMPENSATION_GAIN)

    # -- the model and the sensors ------------------------------------------------------------
    @property
    def robot(self):
        return self.controller.robot

    def frame_placement(self, frame: str) -> pin.SE3:
        return self.robot.data.oMf[self.robot.frame_id(frame)].copy()

    def external_force(self, limb: str, sensed: dict) -> np.ndarray:
        """(3,) the force the world exerts on ``limb`` [N], world axes: its wrist or ankle
        sensor's reading (the reaction of the limb's side on the robot's) rotated by the
        model's sensor frame, less the weight of the limb's part beyond the sensor."""
        field_name, site = FORCE_FIELDS[limb]
        rotation = self.robot.data.oMf[self.robot.frame_id(site)].rotation
        measured = rotation @ sensed[field_name][:3]
        return measured - self._beyond_sensor_weight(site)

    def held_soles(self) -> list[str]:
        """The frames of the soles the QP holds now."""
        return [c.frame for c in self.controller.qp.contacts.values()
                if c.frame in SOLE_FRAMES.values()]

    def observe_level_soles(self, sensed: dict) -> None:
        """Gives the soles the QP holds on the floor or the landing (level, flat) to the ankle
        stiffness estimate (:mod:`expert.ankle_stiffness_estimation`)."""
        level = [SOLE_FRAMES[limb] for limb in self.controller.qp.contacts
                 if limb in SOLE_FRAMES and self.surfaces.get(limb) in GROUND]
        self.controller.ankle_stiffness.observe(sensed, level)

    def sensed_kinematics(self, sensed: dict):
        """The real robot's closed chain from the sensors
        (:class:`expert.sensed_kinematics.SensedKinematics`), anchored at the QP's soles (its
        clamps when no sole is held: a bar moves centimetres in a loose clamp, a sole does not
        on its surface): where ``anchors`` has them, else where the model holds them.
        Updated once per tick."""
        kinematics = self.controller.sensed_kinematics
        if self._sensed_at_s != self.time_s:
            frames = self.held_soles() or [c.frame for c in self.controller.qp.contacts.values()]
            anchors = {f: self.anchors[f] if f in self.anchors else
                       self.robot.data.oMf[self.robot.frame_id(f)].translation
                       for f in frames}
            kinematics.update(sensed, anchors)
            if self.localize_from_clamps:
                # Filtered: the clamps' sensed placement jitters by 1-2 cm from tick to tick
                # (their wrist bushes read from the wrist sensors), the soles' slides take 1 s.
                share = 1.0 if self._sensed_at_s < 0 else min(
                    (self.time_s - self._sensed_at_s) / CLAMP_OFFSET_FILTER_S, 1.0)
                self.clamp_offset_m = self.clamp_offset_m + share * (
                    self.held_clamps_offset(kinematics) - self.clamp_offset_m)
                kinematics.translate(self.clamp_offset_m)
            self._sensed_at_s = self.time_s
        return kinematics

    def held_clamps_offset(self, kinematics) -> np.ndarray:
        """(3,) [m, world] the mean :func:`expert.clamp_localization.cavity_offset_world` of
        the clamps the QP holds on rungs, as ``kinematics`` places them: how far the chain
        placed at its anchors must move for their rungs to be in their cavities, each less
        CLAMP_OFFSET_DEADBAND_M. Zero with none, or beyond MAX_CLAMP_OFFSET_M (no clamp is that
        far from its bar: not a fix)."""
        offsets = []
        for hand, frame in HAND_FRAMES.items():
            rung = rung_index(self.surfaces.get(hand, ""))
            if rung is None or hand not in self.controller.qp.contacts:
                continue
            offset = cavity_offset_world(self.plan.ladder, self.plan.jaw_stop_rad, rung,
                                         kinematics.frame_placement(frame))
            size = np.linalg.norm(offset)  # less the deadband, towards zero
            offsets.append(offset * max(0.0, 1.0 - CLAMP_OFFSET_DEADBAND_M / max(size, 1e-9)))
        if not offsets:
            return np.zeros(3)
        offset = np.mean(offsets, axis=0)
        return offset if np.linalg.norm(offset) <= MAX_CLAMP_OFFSET_M else np.zeros(3)

    def sensed_frame_position(self, frame: str, sensed: dict) -> np.ndarray:
        """(3,) [m] where the real robot's ``frame`` is, world axes (:meth:`sensed_kinematics`)."""
        return self.sensed_kinematics(sensed).frame_position(frame)

    def reanchor_model(self, sensed: dict) -> float:
        """Turns the controller's model about its held soles onto the waist's sensed attitude
        (:mod:`expert.model_reanchoring`); its joints stay. Returns the turn [rad]; 0 with no
        sole held or ``reanchor`` off."""
        soles = self.held_soles()
        if not (self.reanchor and soles):
            return 0.0
        waist_world = self.sensed_kinematics(sensed).base_world.rotation
        controller = self.controller
        controller.q, turn_rad = reanchored_configuration(controller.robot, controller.q,
                                                          waist_world, soles)
        controller.robot.update(controller.q, controller.v)
        return turn_rad

    def model_target(self, limb: str, frame: str, world_point: np.ndarray,
                     sensed: dict) -> np.ndarray:
        """The model's target for the free ``limb``'s real ``frame`` to be at ``world_point``:
        the point plus the offset of the model's frame from the sensed one (the servos' sag,
        the bushes, the clamps' gaps: 3-6 cm for a hand of the robot hanging from the other),
        taken whole at the limb's first target (a path that starts at the sensed frame then
        starts at the model's), filtered over LIMB_OFFSET_FILTER_S after, and bounded by
        LIMB_MAX_OFFSET_M (a wrong estimate cannot run the limb away). The collision
        avoidance's geoms on the limb's last joint move by it too, onto the real ones."""
        raw = self.frame_placement(frame).translation - self.sensed_frame_position(frame, sensed)
        offset = self.sensed_offsets.get(limb)
        if offset is None:
            offset = raw
        else:
            # The servos' sag is an offset to take in, not their lag behind a moving target:
            # taken in through a standing robot's swing, the lag became a target past the
            # approach start. (On the ladder too, the climb stopped sooner: tasks-v0, 1.2
            # rungs on average instead of 1.5.)
            settled = 1.0
            if self.standing:
                speed = float(np.linalg.norm(pin.getFrameVelocity(
                    self.robot.model, self.robot.data, self.robot.frame_id(frame),
                    pin.LOCAL_WORLD_ALIGNED).linear))
                settled = max(0.0, 1.0 - speed / LIMB_OFFSET_MAX_SPEED_M_S)
            offset = offset + settled * min(1.0, self.controller.dt / LIMB_OFFSET_FILTER_S) * (
                raw - offset)
        offset = _bounded_offset(offset)
        self.sensed_offsets[limb] = offset
        # Collision avoidance keeps the real clamp or sole off the ladder, not the model's.
        self.collision.geometry.set_sensed_shift(self._frame_joint(frame), -offset)
        return np.asarray(world_point, dtype=float) + offset

    def limb_offset(self, limb: str, frame: str, sensed: dict) -> np.ndarray:
        """(3,) the offset [m, world] :meth:`model_target` adds for ``limb`` now, its filter
        left as it is: the filtered one, or before the limb's first target the whole sensed
        one (bounded the same)."""
        offset = self.sensed_offsets.get(limb)
        if offset is None:
            offset = _bounded_offset(self.frame_placement(frame).translation
                                     - self.sensed_frame_position(frame, sensed))
        return offset

    def _frame_joint(self, frame: str) -> int:
        return int(self.robot.model.frames[self.robot.frame_id(frame)].parentJoint)

    def _beyond_sensor_weight(self, site: str) -> np.ndarray:
        """(3,) the weight [N], world axes, of the robot's part beyond ``site``'s sensor."""
        return self.robot.sensor_masses_kg[site] * self.robot.model.gravity.linear

    def support(self) -> Stance:
        """The stance of the QP's contacts now."""
        return Stance(tuple(LimbContact(name, self.surfaces[name])
                            for name in self.controller.qp.contacts))

    def refresh_collision_pairs(self) -> None:
        """Every robot geom against every ladder shape, but each contact's own geoms against
        its surface (the QP's contacts and ``exempt``, as the planner's clearance pairs), and
        the contact geoms of the limbs ``unloading`` and of the QP's contacts against any: a
        held contact's place is its contact rows' to keep, and a collision row on it can only
        fight them (the model's held left clamp 23 mm into its stringer, 1.0 mm inside the
        security distance with its palm and jaw, made the QP infeasible at every tick of the
        next foot's transfer: tasks-v0's LadderClimb-v0, firm, seed 1000)."""
        support = self.support()
        pairs = clearance_pairs(self.collision.geometry, support,
                                also_touching=tuple(self.exempt))
        free_of_the_ladder = {geom for limb in (*self.unloading, *support.contacts)
                              for geom in contact_geoms(limb)}
        self.collision.pairs = [(p.robot_geom, p.other_geom) for p in pairs
                                if p.robot_geom not in free_of_the_ladder]

    def grip(self, hand: str) -> None:
        """Shuts the clamp of ``hand`` (a limb name) on its bar, under gripper force control
        (paper III-C: the loose clamp's bar is pressed back into it when its force drops), its
        z_max the bar's free travel in the clamp, lip to palm, plus FORCE_CONTROL_MARGIN_M."""
        self.controller.set_gripper(HANDS[hand], shut=True)
        reach = bar_free_travel_m(self.plan.jaw_stop_rad, self.plan.ladder.rung_step_depth)
        control = GripperForceControl(self.controller, hand, HANDS[hand],
                                      max_displacement_m=reach + FORCE_CONTROL_MARGIN_M)
        self.controller.force_controls.append(control)

    def release_grip(self, hand: str) -> None:
        """Ends the force control of ``hand``'s clamp (before its contact leaves the QP)."""
        for control in [c for c in self.controller.force_controls
                        if isinstance(c, GripperForceControl) and c.contact.name == hand]:
            control.release()
            self.controller.force_controls.remove(control)

    def refresh_sole_loads(self) -> None:
        """With both soles held on the ladder (neither on the ground), each gets a
        :class:`SoleLoadControl` (from where the model's sole is then) towards its planned
        share of what the two soles carry (:meth:`sole_load_target`): how the weight splits
        between two soles is what the rigid model cannot tell. Standing, the CoM task sets it
        (:mod:`expert.standing`). With one sole held, its load is what the clamps leave; with
        the other on the floor, the next foot's transfer ended 20 mm short. A control ends
        when its contact leaves the QP or that no longer holds."""
        contacts = self.controller.qp.contacts
        active = all(foot in contacts and self.surfaces.get(foot) not in GROUND
                     for foot in SOLE_FRAMES)
        self._end_controls(self.sole_loads,
                           lambda limb, control: active and contacts.get(limb) is control.contact)
        if not active:
            return
        for limb in SOLE_FRAMES:
            if limb not in self.sole_loads:
                self._start_control(self.sole_loads, limb, SoleLoadControl(
                    self.controller, limb,
                    measured_force_n=lambda sensed, limb=limb: self.external_force(limb, sensed),
                    target_force_n=lambda sensed, limb=limb: self.sole_load_target(limb, sensed),
                    admittance_m_per_ns=SOLE_LOAD_ADMITTANCE, max_offset_m=SOLE_LOAD_MAX_OFFSET_M))

    def _start_control(self, controls: dict, limb: str, control) -> None:
        """Registers a per-limb control in ``controls`` and in the controller's loop."""
        controls[limb] = control
        self.controller.force_controls.append(control)

    def _end_controls(self, controls: dict, keep) -> list[tuple[str, object]]:
        """Releases, and takes out of ``controls`` and the controller's loop, every control
        for which ``keep(limb, control)`` is false; returns those (limb, control) pairs."""
        ended = [(limb, control) for limb, control in controls.items()
                 if not keep(limb, control)]
        for limb, control in ended:
            control.release()
            self.controller.force_controls.remove(control)
            del controls[limb]
        return ended

    def refresh_clamp_loads(self) -> None:
        """Standing, each clamp held in the QP gets a :class:`ClampLoadControl` (from where the
        model's clamp is then) towards its planned force, or the one a state asks of it
        (``clamp_force_targets``); its gripper force control waits meanwhile (both would move
        the clamp along its insertion axis). A control ends, and the clamp's force control
        starts again, when the robot no longer stands or its contact leaves the QP."""
        contacts = self.controller.qp.contacts
        standing = self.standing
        ended = self._end_controls(
            self.clamp_loads,
            lambda hand, control: standing and contacts.get(hand) is control.contact)
        for hand, control in ended:
            if contacts.get(hand) is control.contact:  # still held: its force control again
                self.grip(hand)
        if not standing:
            return
        for hand in HANDS:
            if hand in contacts and hand not in self.clamp_loads:
                self.release_grip(hand)
                self._start_control(self.clamp_loads, hand, ClampLoadControl(
                    self.controller, hand,
                    measured_force_n=lambda sensed, hand=hand: self.external_force(hand, sensed),
                    target_force_n=lambda sensed, hand=hand: self.clamp_load_target(hand),
                    admittance_m_per_ns=CLAMP_LOAD_ADMITTANCE,
                    max_offset_m=CLAMP_LOAD_MAX_OFFSET_M))

    def refresh_wrist_torques(self) -> None:
        """Each clamp held in the QP gets a :class:`WristTorqueControl` (from where the
        model's clamp is then); a control ends when its contact leaves the QP."""
        contacts = self.controller.qp.contacts
        self._end_controls(self.wrist_torques,
                           lambda hand, control: contacts.get(hand) is control.contact)
        for hand, side in HANDS.items():
            if hand in contacts and hand not in self.wrist_torques:
                window = None
                if rung_index(self.surfaces.get(hand, "")) is not None:
                    window = fit_turn_window(
                        clamp_fit_turns(self.plan.ladder, self.plan.jaw_stop_rad),
                        self.frame_placement(HAND_FRAMES[hand]).rotation)
                self._start_control(self.wrist_torques, hand, WristTorqueControl(
                    self.controller, hand, side, turn_window_rad=window))

    def clamp_load_target(self, hand: str) -> np.ndarray | None:
        """(3,) [N, world] the force held ``hand``'s clamp should carry now."""
        if hand in self.clamp_force_targets:
            return self.clamp_force_targets[hand]
        return self.planned_forces.get(hand)

    def sole_load_target(self, sole: str, sensed: dict) -> np.ndarray | None:
        """(3,) [N, world] the force ``sole`` should carry: its planned force, scaled so that
        the two soles' planned vertical loads sum to what they carry now. Only the split is
        asked of the soles: the clamps carry less weight than the plan (a loose clamp on a
        round rung), and asking each sole for its planned load drove both model soles 15-19 mm
        out of their rungs (the right hand's change on the 0.50 m ladder), where the free
        clamp then struck the stringer and a servo switched off. None without a plan for
        both."""
        planned = [self.planned_forces.get(foot) for foot in SOLE_FRAMES]
        if any(force is None for force in planned):
            return None
        planned_total = sum(float(force[2]) for force in planned)
        if planned_total < 1.0:
            return None
        carried = sum(float(self.external_force(foot, sensed)[2]) for foot in SOLE_FRAMES)
        return self.planned_forces[sole] * (carried / planned_total)

    def feet_force_feedback(self, sensed: dict) -> None:
        """Shifts the CoM task's set point towards the soles in the QP that carry less
        vertical load than the plan expects (and away from those carrying more), at
        ``feet_feedback_gain`` [m/(N s)] per N of error, within FEET_FEEDBACK_MAX_M: how the
        real load spreads over the contacts is the compliance's, which the rigid model lacks
        (a body hanging from one hand leans onto the foot on that side)."""
        if not self.feet_feedback_gain or self.standing:
            return
        com = self.robot.data.com[0]
        rate = np.zeros(3)
        for limb, force in self.planned_forces.items():
            if not limb.endswith("foot") or limb not in self.controller.qp.contacts:
                continue
            deficit = force[2] - self.external_force(limb, sensed)[2]
            towards = self.frame_placement(SOLE_FRAMES[limb]).translation - com
            towards[2] = 0.0
            rate += deficit * towards / max(float(np.linalg.norm(towards)), 1e-3)
        offset = self.com.error_offset + self.feet_feedback_gain * rate * self.controller.dt
        self.com.error_offset = np.clip(offset, -FEET_FEEDBACK_MAX_M, FEET_FEEDBACK_MAX_M)

    # -- postures -----------------------------------------------------------------------------
    def online_posture(self, planned: PlannedStance, unloaded: str | None = None
                       ) -> np.ndarray | None:
        """(nq,) ``planned``'s posture solved again (:attr:`online_postures`) for its contacts
        where the model holds them now, from the model's posture, ``unloaded`` carrying no
        force; a held clamp may turn about its bar only while a sole stands on a rung (the
        wrist torque control then turns it as the posture asks). None without
        ``online_postures``, when the QP does not hold exactly the posture's contacts (the
        same limbs on the same surfaces: the body's posture while a limb is carried to its
        contact stays the plan's), or when the solve does not converge (the plan's posture
        stands)."""
        if self.online_postures is None:
            return None
        surfaces = {limb: self.surfaces.get(limb) for limb in self.controller.qp.contacts}
        if surfaces != {contact.limb: contact.surface for contact in planned.contacts}:
            return None
        held = {contact.limb: self.frame_placement(contact.frame)
                for contact in planned.contacts}
        result = self.online_postures.posture(planned, held, self.controller.q, unloaded,
                                              clamps_turn=self.sole_on_rungs)
        return result.q.copy() if result.converged else None

    def swing_posture(self, transition: PlannedStance, limb: str,
                      position_world: np.ndarray, from_plan: bool = False
                      ) -> PlannedStance | None:
        """``transition`` with its posture solved again (:attr:`swing_postures`) for the
        carried ``limb``'s contact frame at ``position_world`` (the model's target there: its
        rotation the transition's), the held contacts where the model holds them, from the
        model's posture (``from_plan``: from the transition's, near a waypoint over the limb's
        new surface, where from the model's, the limb still behind its rung, the solve did not
        converge in 60 iterations); None without ``swing_postures`` or when the solve does not
        converge (the transition's posture stands)."""
        if self.swing_postures is None:
            return None
        held = {contact.limb: self.frame_placement(contact.frame)
                for contact in transition.contacts if contact.limb != limb}
        rotation = next(c.placement_world[:3, :3] for c in transition.contacts
                        if c.limb == limb)
        result = self.swing_postures.swing_posture(
            transition, held, limb, pin.SE3(rotation, np.asarray(position_world, dtype=float)),
            transition.q if from_plan else self.controller.q)
        return replace(transition, q=result.q.copy()) if result.converged else None

    # -- limb tasks ---------------------------------------------------------------------------
    def limb_task(self, limb: str, frame: str) -> tuple[FramePositionTask, FrameOrientationTask]:
        """The free limb's frame tasks, made at the model's current placement if missing."""
        if limb not in self.limb_tasks:
            here = self.frame_placement(frame)
            if limb in HANDS and not self.standing:
                weight = LADDER_HAND_POSITION_WEIGHT
            else:
                weight = LIMB_POSITION_WEIGHT["hand" if limb in HANDS else "foot"]
            tasks = (FramePositionTask(self.robot, frame, here.translation, weight=weight,
                                       stiffness=30.0),
                     FrameOrientationTask(self.robot, frame, here.rotation,
                                          weight=LIMB_ORIENTATION_WEIGHT, stiffness=30.0))
            self.controller.add_task(f"{limb}_position", tasks[0])
            self.controller.add_task(f"{limb}_orientation", tasks[1])
            self.limb_tasks[limb] = tasks
        return self.limb_tasks[limb]

    def drop_limb_tasks(self, limb: str) -> None:
        self.sensed_offsets.pop(limb, None)
        tasks = self.limb_tasks.pop(limb, None)
        if tasks is not None:
            self.collision.geometry.set_sensed_shift(self._frame_joint(tasks[0].frame), None)
            self.controller.remove_task(f"{limb}_position")
            self.controller.remove_task(f"{limb}_orientation")


def _bounded_offset(offset: np.ndarray) -> np.ndarray:
    """``offset`` scaled down to LIMB_MAX_OFFSET_M if longer (a wrong estimate cannot run the
    limb away)."""
    size = float(np.linalg.norm(offset))
    return offset * (LIMB_MAX_OFFSET_M / size) if size > LIMB_MAX_OFFSET_M else offset


def limb_chain(limb: str) -> np.ndarray:
    """Indices, in the body joints' order (``BODY_JOINTS``), of ``limb``'s chain."""
    prefix = LIMB_JOINT_PREFIX[limb]
    return np.array([i for i, name in enumerate(BODY_JOINTS) if name.startswith(prefix)])


def _posture_kinematics(context: ClimbContext, q: np.ndarray, frames: tuple[str, ...] = ()
                        ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Posture ``q``'s CoM [m, world], waist rotation and each of ``frames``' rotation."""
    model = context.robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    com = pin.centerOfMass(model, data, q).copy()
    rotations = {frame: data.oMf[context.robot.frame_id(frame)].rotation.copy()
                 for frame in frames}
    return com, data.oMf[context.robot.frame_id("waist")].rotation.copy(), rotations


class TimedState(State):
    """A state that counts its own time [s] (ticks x the control period)."""

    def start(self, context: ClimbContext, sensed: dict) -> None:
        self.elapsed_s = 0.0
        self._output = DONE

    def tick(self, context: ClimbContext) -> None:
        self.elapsed_s += context.controller.dt

    def output(self) -> str:
        return self._output


class ShiftPosture(TimedState):
    """Moves the core tasks' targets to a planned posture (its joints, its CoM and its waist
    orientation) along a smooth ramp of ``duration_s``, then settles ``settle_s``; the
    contacts stay held. The contacts' planned forces ramp along, to the posture's own or to
    ``force_targets`` (limb -> (3,) [N, world]): the targets of the feet's force feedback
    (:meth:`ClimbContext.feet_force_feedback`) and of the load controls."""

    def __init__(self, posture: PlannedStance, duration_s: float = 1.5, settle_s: float = 0.3,
                 name: str = "shift_posture",
                 force_targets: dict[str, np.ndarray] | None = None,
                 unloaded: str | None = None) -> None:
        self.posture = posture
        self.force_targets = force_targets
        self.unloaded = unloaded  # the limb about to leave, which the posture does not load
        self.q_target = np.asarray(posture.q, dtype=float)
        self.replanned = False  # the target is the posture solved again on-line
        self.duration_s, self.settle_s, self.name = duration_s, settle_s, name

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        self.q_target = np.asarray(self.posture.q, dtype=float)
        self.replanned = False
        online = context.online_posture(self.posture, self.unloaded)
        if online is not None:
            self.q_target, self.replanned = online, True
        self.forces_start = dict(context.planned_forces)
        self.forces_end = (dict(self.force_targets) if self.force_targets is not None else
                           {c.limb: c.forces_world.sum(axis=0) for c in self.posture.contacts})
        self.q_full = self.q_target.copy()  # the joints move, set_target takes a full q
        self.joints = context.robot.body_joint_q
        self.joints_start = context.posture.target.copy()
        self.joints_end = self.q_target[self.joints]
        # A free hand keeps its arm as it is: the plan puts a free limb anywhere clear of the
        # ladder, even in front of it, where no straight path leads to its next rung.
        for limb in HANDS:
            if limb not in context.surfaces and limb not in context.limb_tasks:
                chain = limb_chain(limb)
                self.joints_end[chain] = self.joints_start[chain]
        self.com_start = context.com.target.copy()
        self.waist_start = context.waist.target.copy()
        frames = tuple(c.frame for c in self.posture.contacts) if self.replanned else ()
        self.com_end, self.waist_end, frame_rotations = _posture_kinematics(
            context, self.q_target, frames)
        # With a sole on a rung a held clamp turns about its bar as the plan turns it between
        # postures (the planner lets a held clamp turn up to planner.HELD_TURN_RAD): held where
        # it was, the arm cannot take the posture's joints. Before, it stays held: there the
        # plan swings a clamp 1 rad and back between consecutive postures of the mount, and
        # following it on LadderMount-v0's 0.50 m preset drove the left wrist pitch to its
        # limit as the right foot left the floor, and the head pitch in its transfer.
        rotations = {contact.limb: (frame_rotations[contact.frame] if self.replanned
                                    else contact.placement_world[:3, :3])
                     for contact in self.posture.contacts}
        self.turns = [(control, control.planned_turn_rad, control.turn_to(rotations[contact.limb]))
                      for contact in (self.posture.contacts if context.sole_on_rungs else ())
                      if (control := context.wrist_torques.get(contact.limb)) is not None]

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        a = smoothstep(self.elapsed_s / self.duration_s)
        self.q_full[self.joints] = self.joints_start + a * (self.joints_end - self.joints_start)
        context.posture.set_target(self.q_full)
        context.com.set_target(self.com_start + a * (self.com_end - self.com_start))
        context.waist.set_target(interpolate_rotation(self.waist_start, self.waist_end, a))
        context.planned_forces = {
            limb: (1.0 - a) * self.forces_start.get(limb, force) + a * force
            for limb, force in self.forces_end.items()}
        for control, begin, end in self.turns:  # a control released meanwhile is inert
            control.planned_turn_rad = begin + a * (end - begin)
        return self.elapsed_s >= self.duration_s + self.settle_s


LOAD_TOLERANCE_FRACTION = 0.15  # of a large planned force, a sole's load is close enough
SOLE_SURFACE_NORMAL = np.array([0.0, 0.0, 1.0])  # floor, rung tops, landing: world up
JAW_INDEX = {"right_hand": 0, "left_hand": 1}  # the controller's jaw targets, the clamp servos


def sensed_jaw_rad(context: ClimbContext, sensed: dict, hand: str) -> float:
    """The measured angle [rad] of ``hand``'s jaw (its encoder)."""
    return float(sensed["joint_position"][context.robot.gripper_servos[JAW_INDEX[hand]]])


class ForceAdmittance(TimedState):
    """Brings the real force the world exerts on a free ``limb`` to ``target_force_n``
    (world axes): the limb's frame is held by stiff tasks whose position target moves at
    ``admittance`` x (measured - target force). The QP's contact forces are the rigid
    model's and the servos are position-controlled, so the real load on a contact is set by
    the strain the model lacks (the bushes, servo sag, clamp gaps), not by the QP: this is
    how a load leaves a limb before it is lifted, or reaches it after it touches down.
    Done when the error's mean over the last ``window_s`` is under ``tolerance_n``; after
    ``timeout_s``, "<name>_timeout" if ``required``, else done where it got to
    (``error_n``: that mean's norm). The mean, not each reading: against the ladder's stiff
    bars the admittance can end in a chatter about its target (a clamp unloaded from its
    rung struck front and back, +-60 N in x flipping within 0.1 s about 10 N, for the last
    2.5 s of its 4 s on seed 1006 of tasks-v0's climb) that the next state ends anyway.

    With ``normal`` (a unit world direction), only the force along it is controlled and
    judged: what a sole must carry is its share of the weight. How the rigid model splits
    the tangential forces between the contacts is arbitrary (its internal forces), and
    driving a sole that sticks on its rung towards them only strains the legs: judged in
    3-D, a sole's load within 9-26 N of its plan timed out on three of ten tasks-v0 climbs,
    its force swinging through the tolerance in every direction."""

    def __init__(self, limb: str, target_force_n, name: str, tolerance_n: float = 20.0,
                 admittance_m_per_ns: float = FORCE_ADMITTANCE_M_PER_NS,
                 window_s: float = FORCE_JUDGING_WINDOW_S, timeout_s: float = 4.0,
                 required: bool = True, normal=None) -> None:
        self.limb, self.target_force = limb, np.asarray(target_force_n, dtype=float)
        self.tolerance, self.admittance = tolerance_n, admittance_m_per_ns
        self.window_s, self.timeout_s, self.name = window_s, timeout_s, name
        self.required = required
        self.normal = None if normal is None else np.asarray(normal, dtype=float)
        if self.normal is not None and not (self.normal.shape == (3,) and np.isclose(
                np.linalg.norm(self.normal), 1.0)):
            raise ControllerError(f"{name}: normal {normal} is not a unit 3-vector")
        self.error_n = np.inf

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        position, orientation = context.limb_tasks[self.limb]
        self.gains = (position.weight, orientation.weight, position.stiffness,
                      orientation.stiffness)
        position.weight, orientation.weight = 1000.0, 100.0
        position.stiffness = orientation.stiffness = 100.0
        position.damping = orientation.damping = 20.0
        self.errors = deque(maxlen=max(1, round(self.window_s / context.controller.dt)))

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        position, _ = context.limb_tasks[self.limb]
        error = context.external_force(self.limb, sensed) - self.target_force
        if self.normal is not None:
            error = self.normal * (self.normal @ error)
        position.set_target(position.target + self.admittance * error * context.controller.dt)
        self.errors.append(error)
        self.error_n = float(np.linalg.norm(np.mean(self.errors, axis=0)))
        if len(self.errors) == self.errors.maxlen and self.error_n < self.tolerance:
            return True
        if self.elapsed_s >= self.timeout_s:
            if self.required:
                self._output = (f"{self.name}_timeout: {self.limb} force off its target by "
                                f"{self.error_n:.0f} N")
            return True
        return False

    def teardown(self, context: ClimbContext) -> None:
        position, orientation = context.limb_tasks[self.limb]
        position.weight, orientation.weight, position.stiffness, orientation.stiffness = (
            self.gains)
        position.damping = 2.0 * np.sqrt(position.stiffness)
        orientation.damping = 2.0 * np.sqrt(orientation.stiffness)


class Unload(ForceAdmittance):
    """Takes ``limb``'s contact out of the QP and unloads it on the real robot
    (:class:`ForceAdmittance` to zero force), the core tasks holding the body.

    Meanwhile the limb's contact geoms are exempt from collision avoidance against every
    ladder shape, not only against the bar it holds: the limb stays where it holds, moving a
    few cm along its load, and the controller's model of it may lie centimetres from the
    real one (after two rungs of tasks-v0's climb, seed 1000, the model's left clamp was
    29 mm from the real one along the rung, 12 mm inside the stringer while the real clamp
    held 17 mm clear of it; its collision row pinned the model clamp while its unload moved
    the target 25 cm, the load unchanged, 104 N)."""

    def __init__(self, limb: str, threshold_n: float = 20.0, **kwargs) -> None:
        super().__init__(limb, np.zeros(3), f"unload_{limb}", tolerance_n=threshold_n,
                         **kwargs)

    def start(self, context: ClimbContext, sensed: dict) -> None:
        contact = context.controller.qp.contacts[self.limb]
        context.release_grip(self.limb)
        context.controller.remove_contact(self.limb)
        held = LimbContact(self.limb, context.surfaces.pop(self.limb))
        context.exempt.append(held)
        context.unloading.append(held)
        context.refresh_collision_pairs()
        context.apply_support_mode()
        context.limb_task(self.limb, contact.frame)
        super().start(context, sensed)

    def teardown(self, context: ClimbContext) -> None:
        super().teardown(context)
        context.unloading = [limb for limb in context.unloading if limb.limb != self.limb]
        context.refresh_collision_pairs()


class Load(ForceAdmittance):
    """Loads a limb that has touched down with the force its planned contact carries in the
    stance it joins (``target``'s forces), before the contact enters the QP: else the real
    robot keeps its weight where it was."""

    def __init__(self, target: PlannedContact, **kwargs) -> None:
        force = target.forces_world.sum(axis=0)
        if target.limb in SOLE_FRAMES:  # a sole: its load along the surface's normal
            kwargs.setdefault("normal", SOLE_SURFACE_NORMAL)
        super().__init__(target.limb, force, f"load_{target.limb}", **kwargs)
        judged = force if self.normal is None else self.normal @ force
        # The planned force is the rigid model's: within 20 N, or LOAD_TOLERANCE_FRACTION of a
        # large one, the limb carries its share.
        if "tolerance_n" not in kwargs:
            self.tolerance = max(20.0, LOAD_TOLERANCE_FRACTION * float(np.linalg.norm(judged)))


class OpenClamp(TimedState):
    """Opens ``limb``'s clamp, fully or to ``open_rad``; done when its jaw has opened to
    ``open_fraction`` of the way from where it was to its target, or after ``timeout_s``
    ("clamp_stuck")."""

    def __init__(self, limb: str, open_fraction: float = 0.8, timeout_s: float = 1.0,
                 open_rad: float | None = None) -> None:
        self.limb, self.open_fraction, self.timeout_s = limb, open_fraction, timeout_s
        self.open_target_rad = open_rad
        self.name = f"open_{limb}"

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        self.shut_rad = sensed_jaw_rad(context, sensed, self.limb)
        if self.open_target_rad is None:
            context.controller.set_gripper(HANDS[self.limb], shut=False)
        else:
            context.controller.set_jaw_target(HANDS[self.limb], self.open_target_rad)
        self.open_rad = float(context.controller.jaw_targets[JAW_INDEX[self.limb]])

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        jaw = sensed_jaw_rad(context, sensed, self.limb)
        if jaw >= self.open_rad - JAW_AT_TARGET_RAD:
            return True  # fully open (it may have been nearly open already)
        travelled = (jaw - self.shut_rad) / (self.open_rad - self.shut_rad)
        if travelled >= self.open_fraction:
            return True
        if self.elapsed_s >= self.timeout_s:
            self._output = f"clamp_stuck: {self.limb} opened {travelled:.0%}"
            return True
        return False


FOOT_LIFT_M = 0.04  # a sole leaves its surface, and crosses over a rung, this high above it
FOOT_CLEARANCE_M = 0.03  # a sole's front passes this far behind a rung's back face
FOOT_SWING_CLEARANCE_M = 0.035  # a rising sole's side stays this far inside a stringer [m]
# A sole going down goes on within this [m] of drawn back: its toe then 8 mm behind the rung
# (FOOT_CLEARANCE_M less this). Crouched over its rung, the hip's pitch at its limit, the left
# sole got within 20-22 mm (LadderDescend-v0, firm, seed 0).
FOOT_GATE_TOLERANCE_M = 0.022
FOOT_DESCENT_LIFT_M = 0.015  # a sole going down leaves its rung this high before drawn back
# A sole whose transfer stops short of its place over a rung lands that far behind it along its
# length, up to this [m]: the planned rung lies RUNG_AHEAD_OF_ANKLE_M (30 mm) ahead of the sole
# site, 105 mm behind its toe; 35 mm further forward it is still 70 mm inside the toe. (On
# LadderClimb-v0, firm, tasks-v0, three of five blocked foot transfers stopped 20-30 mm short,
# the model's shin on its security distance under the rung above.)
SOLE_LENGTH_SLACK_M = 0.035
# ... or that far ahead of it, up to this [m]: the rung still 10 mm ahead of the sole site (the
# ankle's axis). LadderClimb-v0, firm, tasks-v0 seed 1006: the right sole stopped 16 mm ahead
# of its approach's start, 33 mm below it, 7 mm over its rung, the model's hip pitch at its
# limit.
SOLE_AHEAD_SLACK_M = 0.02
# A sole stopped below its approach's start but at least this high [m] over its planned place
# on the rung is over the rung: it may land from there, straight down (LadderClimb-v0, firm,
# tasks-v0: seeds 1005, 1006 and 1007 stopped 7-16 mm over their rungs, 24-37 mm short).
FOOT_LANDING_CLEARANCE_M = 0.005
# A clamp leaves, and approaches, its bar from this far behind it: past the wide-open lip
# (about 7.5 cm from the bar's axis in the cavity to clear of the lip's tip, plus a margin);
# 16 cm left the arm of a standing robot, which must lean on its other hand, no reach.
HAND_BACK_OFF_M = 0.10
HAND_BEHIND_LADDER_M = 0.12  # a free clamp crosses over this far behind the ladder's front
HAND_REACH_M = 0.005  # the sensed clamp this close to its planned placement: shut it
HAND_LATERAL_ADMITTANCE = 5e-4  # [m/(N s)]: the clamp yields sideways to the bar's push
HAND_INSERT_TIMEOUT_S = 2.0
# A free limb's targets take in the sensed offset of its real frame from the model's this fast
# [s], and no more than this far [m]: the hanging robot's hand is 3-6 cm off; after the second
# hand change on the ladder (LadderClimb-v0, 0.60 m) 15-17 cm, the sensed clamp within 1 cm of
# the real one.
LIMB_OFFSET_FILTER_S = 0.3
# ... standing, while the model's frame is at rest, less as it moves, not at all this fast
# [m/s]: the position servos lag a moving target (LadderMount-v0, tasks-v0 seed 1008: the real
# clamp 100 mm behind the model's as it swung up to rung 6 at 0.8 m/s; taken in as an offset,
# the target went 105 mm past the approach start, and the real clamp stopped 60 mm past it,
# its jaw 12 mm from the rung).
LIMB_OFFSET_MAX_SPEED_M_S = 0.2
LIMB_MAX_OFFSET_M = 0.2
HAND_LOAD_TIMEOUT_S = 1.5  # a clamp shut on the ladder is loaded towards its plan this long
HAND_OVERSHOOT_M = 0.03  # a clamp's approach target goes this far past its planned placement
# A clamp's approach retried after it stopped short of its bar, untouched, goes this much
# further each time: the sensed clamp can be centimetres ahead of the real one (the default
# ladder, seed 0: its bar 21 mm short of the palm with the sensed clamp 13 mm past it).
HAND_RETRY_OVERSHOOT_STEP_M = 0.02
# ... unless the model's clamp itself stopped this far [m] from its target: the arm at its
# reach, where a farther target only stretches it (tasks-v0 climb seed 1002, firm: 43-67 mm;
# the default ladder's 13 mm).
HAND_RETRY_MAX_MODEL_SHORTFALL_M = 0.02
# A sole's: the robot hanging from its clamps sags several cm below the rigid model.
FOOT_OVERSHOOT_M = 0.05
# The bar on the palm: this much force against the approach [N], for HAND_PALM_TOUCH_S (the
# wrist sensor's noise is about 1 N; the jaw wide open, nothing else pushes back along it).
HAND_PALM_FORCE_N = 8.0
HAND_PALM_TOUCH_S = 0.05
# A push against the approach is the bar on the palm only with the sensed clamp this close to
# its goal along the cavity's width (the clamp frame's x) [m]: the cavity's half width.
# Farther, a wall or the lip struck the bar outside the mouth (an approach that starts off the
# mouth's axis comes in aslant, so its own direction does not tell).
HAND_MOUTH_HALF_WIDTH_M = CAVITY_HALF_WIDTH
JAW_CONFIRM_RAD = 0.1  # a shut jaw this close to its stop [rad] holds the bar in its cavity
JAW_AT_TARGET_RAD = 0.05  # an opening jaw this close to its open target [rad] is open


def approach_offset(limb: str, placement_world: np.ndarray) -> np.ndarray:
    """(3,) [m] from a contact's placement (4x4, world) to where its approach starts: above a
    rung for a sole; out of the clamp's mouth for a clamp (along the clamp frame's +z, from
    the palm towards the open jaw: the way the bar leaves the open clamp)."""
    if limb.endswith("foot"):
        return np.array([0.0, 0.0, FOOT_LIFT_M])
    return HAND_BACK_OFF_M * placement_world[:3, 2]


def sole_clear_x(ladder: LadderSpec, surface: str) -> float:
    """The largest world x [m] of a sole's site with the sole's front behind rung
    ``surface``'s back face by FOOT_CLEARANCE_M (inf for a surface that is no rung)."""
    rung = rung_index(surface)
    if rung is None:
        return np.inf
    back_face = ladder.rung_center(rung)[0] - ladder.rung_step_depth / 2
    return back_face - FOOT_CLEARANCE_M - hrp2_spec.SOLE_FRONT_M


def foot_waypoints(ladder: LadderSpec, here: np.ndarray, source: str, target: PlannedContact
                   ) -> list[np.ndarray]:
    """A sole's path from ``here`` (its site, on ``source``) to above ``target``: lifted and
    drawn back until its front clears the source rung, raised (or lowered, climbing down)
    behind the rungs to FOOT_LIFT_M above the target, then carried forward over the rung;
    until then its side stays FOOT_SWING_CLEARANCE_M inside the stringers."""
    end = target.placement_world[:3, 3] + approach_offset(target.limb, target.placement_world)
    clear_x = min(here[0], sole_clear_x(ladder, source), sole_clear_x(ladder, target.surface))
    # Raised between the stringers with room to spare: the lifted leg swings outwards (on the
    # 0.50 m iso14122 ladder the right sole rose 15 mm outside its path, caught the stringer,
    # 10 mm away in its stance on the rung, and stuck there below rung 2).
    swing_y = max(ladder.clear_width / 2 - hrp2_spec.SOLE_HALF_WIDTH_M - FOOT_SWING_CLEARANCE_M,
                  0.0)
    # Going down, a sole is lifted only off its rung: crouched over it, the hands 0.79 m above
    # the soles, the hip's pitch reached its limit before the sole was drawn back behind it
    # (LadderDescend-v0, firm, seed 0, -2.16 rad of -2.18).
    lift = FOOT_LIFT_M if end[2] >= here[2] else FOOT_DESCENT_LIFT_M
    lifted = np.array([clear_x, np.clip(here[1], -swing_y, swing_y), here[2] + lift])
    # Up or down to the approach's height behind the rungs, then forward: carried down on a
    # slant, the descending foot's toe caught under the rung it had left (LadderDescend-v0,
    # firm, seed 0: the left foot from rung 5, 30 mm under it, the right sole lifted off).
    behind = np.array([clear_x, np.clip(end[1], -swing_y, swing_y), end[2]])
    return [here, lifted, behind, end]


def sole_along_rung_slack(ladder: LadderSpec, target: PlannedContact, sensed_y_m: float
                          ) -> bool:
    """Whether a sole bound for a rung may land where it is along the rung (its sensed
    lateral place ``sensed_y_m``), not at its planned place: the paper's cylindrical contact is
    free along the rung, and a sole on its own side of the ladder, its edge
    SOLE_EDGE_MARGIN_M inside the stringer, stands on it as well. On LadderClimb-v0 (firm,
    randomize, seed 1006) the left foot's transfer to rung 1 stopped 17 mm from its approach
    start, 14 mm of it along the rung, the model's hip roll at its limit."""
    if not target.limb.endswith("foot") or rung_index(target.surface) is None:
        return False
    side = np.sign(target.placement_world[1, 3]) or 1.0
    outer = ladder.clear_width / 2 - hrp2_spec.SOLE_HALF_WIDTH_M - SOLE_EDGE_MARGIN_M
    return SOLE_MIN_Y_M <= side * sensed_y_m <= outer


def sole_length_shortfall(target: PlannedContact, here: np.ndarray, place: np.ndarray
                          ) -> float | None:
    """How far [m] a sole at ``here`` (its site, world) is behind ``place`` (its planned place
    over ``target``'s rung, or the approach's start above it) along the sole's length (its x
    axis), negative ahead of it, when it may land there: at most SOLE_LENGTH_SLACK_M behind,
    SOLE_AHEAD_SLACK_M ahead. None for a limb that is no sole bound for a rung, or a sole
    farther off."""
    if not target.limb.endswith("foot") or rung_index(target.surface) is None:
        return None
    behind = float((place - here) @ target.placement_world[:3, 0])
    if not -SOLE_AHEAD_SLACK_M <= behind <= SOLE_LENGTH_SLACK_M:
        return None
    return behind


def sole_may_land(target: PlannedContact, here: np.ndarray, approach_start: np.ndarray,
                  reach_m: float, along_rung: bool) -> bool:
    """Whether a sole whose transfer stopped at ``here`` (its site, sensed, world), off
    ``approach_start`` (above its place over ``target``'s rung), may land from there: off that
    start along its length within the slacks (:func:`sole_length_shortfall`), below it while
    still FOOT_LANDING_CLEARANCE_M over its planned place, and within ``reach_m`` [m] of it in
    the other directions (but along the rung, ``along_rung``). False for any other limb."""
    shortfall = sole_length_shortfall(target, here, approach_start)
    if shortfall is None:
        return False
    miss = approach_start - here - shortfall * target.placement_world[:3, 0]
    if along_rung:
        miss[1] = 0.0
    if here[2] - target.placement_world[2, 3] >= FOOT_LANDING_CLEARANCE_M:
        miss[2] = min(miss[2], 0.0)  # below the approach's start, over the rung
    return float(np.linalg.norm(miss)) <= reach_m


def hand_waypoints(ladder: LadderSpec, here: pin.SE3, target: PlannedContact
                   ) -> list[np.ndarray]:
    """A clamp's path from ``here`` (its frame) to the start of its approach to ``target``:
    out of its bar's way (along the palm), back behind the ladder's front plane by
    HAND_BEHIND_LADDER_M (a free hand may hang beside a stringer, in front of it), across to
    behind its target, then to the approach start."""
    out = here.translation + approach_offset(target.limb, here.homogeneous)
    end = target.placement_world[:3, 3] + approach_offset(target.limb, target.placement_world)
    front = ladder.axis_x(end[2]) - max(ladder.stringer_depth, ladder.rung_step_depth) / 2
    behind_x = min(out[0], end[0], front - HAND_BEHIND_LADDER_M)
    back = np.array([behind_x, out[1], out[2]])
    across = np.array([behind_x, end[1], end[2]])
    return [here.translation, out, back, across, end]


GRASP_LOSS_CONFIRM_S = 0.05  # a held jaw open this long has let its bar go


class GraspLossWatch:
    """Watches the clamps in the QP's contacts: a shut jaw whose encoder reads more than
    JAW_CONFIRM_RAD past its stop for GRASP_LOSS_CONFIRM_S has opened (pried open by the
    load, as the paper's weak grippers were during the other arm's transfer), and its bar
    may leave the cavity. ``update`` returns the first such hand, or "" (none).
    """

    def __init__(self) -> None:
        self.open_s: dict[str, float] = {}

    def update(self, context: ClimbContext, sensed: dict) -> str:
        stop = context.plan.jaw_stop_rad
        for hand in HANDS:
            if hand not in context.surfaces:
                self.open_s.pop(hand, None)
                continue
            if sensed_jaw_rad(context, sensed, hand) > stop + JAW_CONFIRM_RAD:
                self.open_s[hand] = self.open_s.get(hand, 0.0) + context.controller.dt
                if self.open_s[hand] >= GRASP_LOSS_CONFIRM_S:
                    return hand
            else:
                self.open_s[hand] = 0.0
        return ""


class Regrasp(TimedState):
    """Re-establishes the grasp of ``limb``, a clamp the robot holds by whose jaw has opened:
    commands it shut and waits, the other limbs held where they are (a free one where it was
    sensed at the start: the body leans on the loose clamp meanwhile), until its jaw is back
    within JAW_CONFIRM_RAD of its stop for ``confirm_s``; "regrasp_failed" after
    ``timeout_s``."""

    def __init__(self, limb: str, confirm_s: float = 0.1, timeout_s: float = 3.0) -> None:
        self.limb, self.confirm_s, self.timeout_s = limb, confirm_s, timeout_s
        self.name = f"regrasp_{limb}"

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        context.controller.set_gripper(HANDS[self.limb], shut=True)
        self.shut_s = 0.0
        self.free_limbs = {limb: context.sensed_frame_position(position.frame, sensed)
                           for limb, (position, _) in context.limb_tasks.items()}

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        for limb, held in self.free_limbs.items():
            position, _ = context.limb_tasks[limb]
            position.set_target(context.model_target(limb, position.frame, held, sensed))
        jaw = sensed_jaw_rad(context, sensed, self.limb)
        stop = context.plan.jaw_stop_rad
        self.shut_s = self.shut_s + context.controller.dt if jaw <= stop + JAW_CONFIRM_RAD else 0.0
        if self.shut_s >= self.confirm_s:
            return True
        if self.elapsed_s >= self.timeout_s:
            self._output = (f"regrasp_failed: {self.limb} jaw at {jaw:.2f} rad, its stop at "
                            f"{stop:.2f} rad")
            return True
        return False


class Transfer(TimedState):
    """Moves the free ``limb`` from where it is to the start of its approach to ``target``
    (the planned contact): away from its surface, then across, clear of the ladder (lifted
    and behind for a sole), while the core tasks ramp to ``body`` (the next transition
    posture). Done when the last waypoint is reached within ``reach_m`` (None: 30 mm for a
    clamp on the ladder, where its orientation also weighs less while it is carried, 15 mm
    otherwise: see LADDER_HAND_POSITION_WEIGHT);
    a sole stopped over its rung then may land off its place along its length, or from below
    its approach's start (:func:`sole_may_land`); else "transfer_blocked" after ``timeout_s``
    beyond the path's time; "grasp_lost: <hand> ..."
    as soon as a clamp the robot holds by opens (:class:`GraspLossWatch`), the limb stopped
    where it is (``lost_limb`` names the clamp)."""

    def __init__(self, limb: str, source: str | None, target: PlannedContact,
                 body: PlannedStance, segment_s: float = 1.0, reach_m: float | None = None,
                 timeout_s: float = 2.0) -> None:
        self.limb, self.target, self.body_posture = limb, target, body
        self.source = source or ""
        self.segment_s, self.reach_m, self.timeout_s = segment_s, reach_m, timeout_s
        self.name = f"transfer_{limb}"

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        if self.limb in HANDS:
            # The bar enters through the lip's side only with the jaw wide open: at the start
            # posture's 0.32 rad the mouth is narrower than a rung, and a clamp shut there
            # closes in front of the bar.
            context.controller.set_gripper(HANDS[self.limb], shut=False)
        frame = self.target.frame
        position, orientation = context.limb_task(self.limb, frame)
        on_ladder_hand = self.limb in HANDS and not context.standing
        self.reach = self.reach_m
        if self.reach is None:
            self.reach = LADDER_HAND_TRANSFER_REACH_M if on_ladder_hand else LIMB_TRANSFER_REACH_M
        orientation.weight = (LADDER_HAND_TRANSFER_ORIENTATION_WEIGHT if on_ladder_hand
                              else LIMB_ORIENTATION_WEIGHT)
        here = context.frame_placement(frame)
        here.translation = context.sensed_frame_position(frame, sensed)  # the real limb's path
        if self.limb.endswith("foot"):
            self.waypoints = foot_waypoints(context.plan.ladder, here.translation,
                                            self.source, self.target)
        else:
            self.waypoints = hand_waypoints(context.plan.ladder, here, self.target)
        self.rotation_start, self.rotation_end = here.rotation, self.target.placement_world[:3, :3]
        self.body_schedule = self._body_schedule(context, sensed)
        self.body = self.body_schedule.pop(0)[1]
        self.body.start(context, sensed)
        self.position = position
        self.orientation = orientation
        self.loss_watch = GraspLossWatch()
        self.lost_limb = ""
        # A sole going down waits, drawn back, until the real one is behind its source rung:
        # lowered on time, 40 mm short of it, the left sole's toe caught on rung 5
        # (LadderDescend-v0, firm, seed 0).
        self.gate_x = None
        if self.limb.endswith("foot") and self.waypoints[-1][2] < self.waypoints[0][2]:
            self.gate_x = float(self.waypoints[1][0]) + FOOT_GATE_TOLERANCE_M
        self.held_s = 0.0

    def _body_schedule(self, context: ClimbContext, sensed: dict
                       ) -> list[tuple[int, ShiftPosture]]:
        """The core tasks' ramps along the path, (first segment, shift) each: a sole's to its
        swing posture at each inner waypoint that has one (:meth:`ClimbContext.
        swing_posture`), then to the one at the path's end (the approach's start, solved from
        the transition's posture), else to the transition's own; a clamp's straight to the
        transition's over the whole path (with a swing posture at its approach start, the
        mount's left clamp stopped 24 mm short on the 0.50 m preset, firm). The plan's
        transition holds the other contacts where the plan put them, centimetres off where the
        model holds them: on LadderClimb-v0 (firm, tasks-v0 seed 1009) the right foot's step
        to rung 2, ramping there with both clamps held 50-80 mm past rung 6, left the model's
        knees 0.2-0.8 rad off it, the hip rolls at their limits and the sole 121 mm short."""
        segments = len(self.waypoints) - 1
        schedule: list[tuple[int, ShiftPosture]] = []
        first, end = 0, None
        if self.limb.endswith("foot"):
            # The model's targets there, as the offset is now (run's model_target moves it).
            offset = context.limb_offset(self.limb, self.target.frame, sensed)
            for k in range(1, segments):
                swing = context.swing_posture(self.body_posture, self.limb,
                                              self.waypoints[k] + offset)
                if swing is not None:
                    schedule.append((first, ShiftPosture(
                        swing, duration_s=self.segment_s * (k - first), settle_s=0.0,
                        name=f"swing_{self.limb}_{k}")))
                    first = k
            end = context.swing_posture(self.body_posture, self.limb,
                                        self.waypoints[-1] + offset, from_plan=True)
        schedule.append((first, ShiftPosture(
            end if end is not None else self.body_posture, settle_s=0.0,
            duration_s=self.segment_s * (segments - first),
            name=f"swing_{self.limb}_{segments}" if end is not None else "shift_posture")))
        return schedule

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        lost = self.loss_watch.update(context, sensed)
        if lost:
            # Stop where it is: the free limb's and the core tasks' targets stay put until the
            # grasp is re-established (the plan execution then starts a new transfer here).
            self.lost_limb = lost
            self._output = (f"grasp_lost: {lost} jaw at "
                            f"{sensed_jaw_rad(context, sensed, lost):.2f} rad")
            return True
        segments = len(self.waypoints) - 1
        frame = self.target.frame
        progress = min((self.elapsed_s - self.held_s) / self.segment_s, segments)
        if self.body_schedule and progress >= self.body_schedule[0][0]:
            self.body = self.body_schedule.pop(0)[1]  # the next ramp, from where the body is
            self.body.start(context, sensed)
        self.body.run(context, sensed)
        if self.gate_x is not None and progress > 1.0:
            ahead = context.sensed_frame_position(frame, sensed)[0] - self.gate_x
            if ahead <= 0.0:
                self.gate_x = None  # behind its rung: down it goes
            else:
                self.held_s += context.controller.dt
                progress = 1.0
                if self.held_s >= self.timeout_s:
                    self._output = (f"transfer_blocked: {self.limb} {ahead * 1e3:.0f} mm short "
                                    "of behind its rung")
                    return True
        k = min(int(progress), segments - 1)
        a = smoothstep(progress - k)
        self.position.set_target(context.model_target(
            self.limb, frame, self.waypoints[k] + a * (self.waypoints[k + 1] - self.waypoints[k]),
            sensed))
        self.orientation.set_target(interpolate_rotation(
            self.rotation_start, self.rotation_end, smoothstep(progress / segments)))
        if progress >= segments:
            here = context.sensed_frame_position(frame, sensed)
            miss = self.waypoints[-1] - here
            error = float(np.linalg.norm(miss))
            along_rung = sole_along_rung_slack(context.plan.ladder, self.target, float(here[1]))
            if along_rung:
                error = float(np.linalg.norm(miss[[0, 2]]))  # the rung lies along y
            if error <= self.reach:
                return True
            if self.elapsed_s - self.held_s >= self.segment_s * segments + self.timeout_s:
                if sole_may_land(self.target, here, self.waypoints[-1], self.reach,
                                 along_rung):
                    return True  # the approach goes down from there (sole_may_land)
                self._output = f"transfer_blocked: {self.limb} {error * 1e3:.0f} mm short"
                return True
        return False


class Approach(TimedState):
    """Moves ``limb`` from its approach start towards the planned contact at ``speed_m_s``
    (its own surface exempt from collision avoidance). A sole goes up to ``overshoot_m``
    (FOOT_OVERSHOOT_M if None) beyond it, until the measured external force exceeds
    ``threshold_n`` (pressed on its rung): done, "no_contact" when the overshoot is reached
    first. A clamp goes to the planned placement and up to ``overshoot_m`` (HAND_OVERSHOOT_M if
    None) past it (its jaw wide open): done when the bar presses the palm (``threshold_n``
    against the approach for HAND_PALM_TOUCH_S; a push sideways, the bar on a wall's edge,
    slides the clamp off the edge instead) or when the
    *real* clamp, as sensed (:meth:`ClimbContext.sensed_frame_position`), is at the placement;
    "clamp_blocked" when neither happens in time (``struck`` True when the bar pushed it back
    across the mouth, not on the palm; ``model_shortfall_m``, on a timeout, how far the model's
    clamp stopped from its target: the arm's reach). The model's clamp being there is no
    confirmation: the real one hangs centimetres off it, and a jaw shut there closes on
    nothing. The path is the real limb's (:meth:`ClimbContext.model_target`)."""

    def __init__(self, limb: str, target: PlannedContact, speed_m_s: float = 0.05,
                 threshold_n: float | None = None,
                 overshoot_m: float | None = None) -> None:
        self.limb, self.target = limb, target
        self.is_hand = limb in HANDS
        if threshold_n is None:
            threshold_n = HAND_PALM_FORCE_N if self.is_hand else 30.0
        self.speed, self.threshold = speed_m_s, threshold_n
        # A clamp's frame task settles 1-2 cm short of its target against the core tasks: its
        # target goes on past the planned placement until the palm meets the bar.
        if overshoot_m is None:
            overshoot_m = HAND_OVERSHOOT_M if self.is_hand else FOOT_OVERSHOOT_M
        self.overshoot = overshoot_m
        self.name = f"approach_{limb}"

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        self.position, orientation = context.limb_task(self.limb, self.target.frame)
        orientation.weight = LIMB_ORIENTATION_WEIGHT  # a carried clamp's was lower
        self.begin = context.sensed_frame_position(self.target.frame, sensed)
        goal = self.target.placement_world[:3, 3].copy()
        if not self.is_hand and sole_along_rung_slack(context.plan.ladder, self.target,
                                                      float(self.begin[1])):
            goal[1] = self.begin[1]  # straight down onto the rung, where the sole is along it
        shortfall = sole_length_shortfall(self.target, self.begin, goal)
        if shortfall is not None and abs(shortfall) > LIMB_TRANSFER_REACH_M:
            # A transfer stopped off its place over the rung (sole_may_land): straight down.
            goal -= shortfall * self.target.placement_world[:3, 0]
        direction = goal - self.begin
        self.length = float(np.linalg.norm(direction))
        self.direction = direction / max(self.length, 1e-9)
        context.exempt.append(LimbContact(self.limb, self.target.surface))
        context.refresh_collision_pairs()
        self.side_shift = np.zeros(3)
        self.touch_s = 0.0
        self.struck = False
        self.model_shortfall_m = 0.0

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        travelled = min(self.speed * self.elapsed_s, self.length + self.overshoot)
        path_point = self.begin + travelled * self.direction
        force_world = context.external_force(self.limb, sensed)
        force = float(np.linalg.norm(force_world))
        if self.is_hand:
            # The bar pushing sideways (on a wall's or the jaw's edge) slides the clamp off the
            # edge; pushing back along the approach, on the palm, means the bar is in.
            axial = -float(force_world @ self.direction)
            lateral = force_world + axial * self.direction
            self.side_shift += HAND_LATERAL_ADMITTANCE * lateral * context.controller.dt
            frame = self.target.frame
            self.position.set_target(context.model_target(self.limb, frame,
                                                          path_point + self.side_shift, sensed))
            placement = self.target.placement_world
            here = context.sensed_frame_position(frame, sensed)
            error = float(np.linalg.norm(placement[:3, 3] + self.side_shift - here))
            pushed = axial >= self.threshold
            self.touch_s = self.touch_s + context.controller.dt if pushed else 0.0
            if self.touch_s >= HAND_PALM_TOUCH_S:
                # Across the mouth from the bar's planned place (the side shift moves the goal,
                # not the bar), along the cavity's width.
                across = float((placement[:3, 3] - here) @ placement[:3, 0])
                if abs(across) <= HAND_MOUTH_HALF_WIDTH_M:
                    return True  # the palm on the bar
                # A wall or the lip on the bar: pushing on would load the arms that hold the
                # robot (a shoulder servo switched off); back off and approach again.
                self.struck = True
                self._output = (f"clamp_blocked: {self.limb} struck its bar "
                                f"{abs(across) * 1e3:.0f} mm across the mouth")
                return True
            if travelled >= self.length and error < HAND_REACH_M:
                return True
            if self.elapsed_s >= (self.length + self.overshoot) / self.speed + HAND_INSERT_TIMEOUT_S:
                self.model_shortfall_m = float(np.linalg.norm(
                    self.position.target - context.frame_placement(frame).translation))
                self._output = (f"clamp_blocked: {self.limb} {error * 1e3:.0f} mm from its "
                                f"bar, {force:.0f} N on it")
                return True
            return False
        self.position.set_target(context.model_target(self.limb, self.target.frame, path_point,
                                                      sensed))
        if force >= self.threshold:
            return True
        if travelled >= self.length + self.overshoot:
            self._output = (f"no_contact: {self.limb} {self.overshoot * 1e3:.0f} mm past "
                            f"{self.target.surface} without {self.threshold:.0f} N")
            return True
        return False


class ShutClamp(TimedState):
    """Shuts ``limb``'s clamp on ``target`` (the planned contact), waits ``wait_s`` for the jaw
    to close, and confirms the grasp: the jaw has reached its stop (the plan's
    ``jaw_stop_rad``) within ``JAW_CONFIRM_RAD``. A jaw held further open, by the bar on the
    lip's edge or by a jam, is "grasp_unconfirmed" (the plan execution retries it). A jaw shut
    on nothing reaches its stop too: that the bar is inside is the approach's to confirm (the
    palm's touch)."""

    def __init__(self, limb: str, target: PlannedContact | None = None,
                 wait_s: float = 0.7) -> None:
        self.limb, self.target, self.wait_s = limb, target, wait_s
        self.name = f"shut_{limb}"

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        self.jaw_before_rad = float(context.controller.jaw_targets[JAW_INDEX[self.limb]])
        context.controller.set_gripper(HANDS[self.limb], shut=True)
        # Standing, the other hand's clamp on the same rung gives way too: the jaw squeezing
        # the bar turns both wrists against each other through the body (LadderMount-v0 at
        # 0.50 m: the left wrist pitch at its 16 N m, then the right one when only the
        # shutting clamp gave way). Its load control asks it for no force meanwhile.
        self.giving_way = [other for other in context.clamp_loads if other != self.limb]
        for other in self.giving_way:
            context.clamp_force_targets[other] = np.zeros(3)

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        self.give_way(context, sensed)
        if self.elapsed_s < self.wait_s:
            return False
        jaw = sensed_jaw_rad(context, sensed, self.limb)
        stop = context.plan.jaw_stop_rad
        if jaw > stop + JAW_CONFIRM_RAD:
            self._output = (f"grasp_unconfirmed: {self.limb} jaw at {jaw:.2f} rad, its stop "
                            f"at {stop:.2f} rad")
        return True

    def give_way(self, context: ClimbContext, sensed: dict) -> None:
        """The shutting clamp's position target moves with the force the world exerts on it
        (an admittance, as ForceAdmittance's towards zero): it settles on the bar. On the
        ladder too: on the 0.60 m climb the right clamp shutting on rung 5 pushed the body
        off the ladder, the left clamp's pull rose from 265 N to 367 N and its shoulder yaw's
        servo switched off."""
        if self.limb in context.limb_tasks:
            position, _ = context.limb_tasks[self.limb]
            position.set_target(position.target + FORCE_ADMITTANCE_M_PER_NS
                                * context.controller.dt
                                * context.external_force(self.limb, sensed))

    def teardown(self, context: ClimbContext) -> None:
        for other in self.giving_way:
            context.clamp_force_targets.pop(other, None)
        self.giving_way = []
        super().teardown(context)


class BackOff(TimedState):
    """Draws ``limb``'s clamp back from ``target`` to its approach start (HAND_BACK_OFF_M out
    of the bar's way) in ``duration_s``, after a grasp that did not confirm: the approach can
    then start again. Done at the end of the motion (the next approach measures how far)."""

    def __init__(self, limb: str, target: PlannedContact, duration_s: float = 1.0) -> None:
        self.limb, self.target, self.duration_s = limb, target, duration_s
        self.name = f"back_off_{limb}"

    def start(self, context: ClimbContext, sensed: dict) -> None:
        super().start(context, sensed)
        self.position, orientation = context.limb_task(self.limb, self.target.frame)
        orientation.weight = LIMB_ORIENTATION_WEIGHT  # a carried clamp's was lower
        self.begin = context.sensed_frame_position(self.target.frame, sensed)
        self.end = self.target.placement_world[:3, 3] + approach_offset(
            self.limb, self.target.placement_world)

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        self.tick(context)
        a = smoothstep(min(self.elapsed_s / self.duration_s, 1.0))
        self.position.set_target(context.model_target(
            self.limb, self.target.frame, self.begin + a * (self.end - self.begin), sensed))
        return self.elapsed_s >= self.duration_s


class AddContact(State):
    """Puts the planned contact in the QP where the model's frame is (the no-motion
    constraint holds it there), records where the real frame is sensed (an anchor of the
    sensed kinematics, :attr:`ClimbContext.anchors`) and drops the limb's own tasks."""

    def __init__(self, target: PlannedContact) -> None:
        self.target = target
        self.name = f"add_{target.limb}"

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        limb = self.target.limb
        context.reanchor_model(sensed)  # the new contact where the real frame is, not the model's
        context.anchors[self.target.frame] = context.sensed_frame_position(self.target.frame,
                                                                           sensed)
        context.drop_limb_tasks(limb)
        context.controller.add_contact(qp_contact(self.target, context.plan.ladder))
        if limb in HANDS:
            context.grip(limb)
        context.surfaces[limb] = self.target.surface
        context.exempt = [e for e in context.exempt if e.limb != limb]
        context.refresh_collision_pairs()
        context.apply_support_mode()
        return True


class SafeHold(State):
    """Holds the remaining contacts and the current posture for good: where the robot stops
    when a primitive fails (``reason``)."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        self.name = "safe_hold"

    def start(self, context: ClimbContext, sensed: dict) -> None:
        robot = context.robot
        context.posture.set_target(context.controller.q.copy())
        context.com.set_target(robot.data.com[0].copy())
        for position, orientation in context.limb_tasks.values():
            here = context.frame_placement(position.frame)
            position.set_target(here.translation)
            orientation.set_target(here.rotation)

    def run(self, context: ClimbContext, sensed: dict) -> bool:
        return False

    def output(self) -> str:
        return self.reason


def removal_force_targets(transition: PlannedStance, after: PlannedStance,
                          limb: str) -> dict[str, np.ndarray]:
    """limb -> (3,) [N, world]: the forces the shift into ``transition`` asks of the contacts
    before ``limb`` leaves: none on ``limb``, the soles' of the stance after the removal, the
    clamps' of the transition posture. The transition loads the same contacts as the stance
    after, but the planner leaves its split free (its force weight is 1e-6), and the soles'
    load controls make the real robot follow it. On the 0.50 m iso14122 climb the transition
    before the right hand first leaves rung 4 put 15 N on the right sole and 200 N on the left
    one (the stance after: 203 N and 251 N); the right sole's real load fell to 30 N, the body
    hung from the left clamp and sole, and the left shoulder yaw's servo switched off as the
    right hand left. The clamps keep the transition's forces: standing, their load controls
    follow them, and asked for the stance after's as the right foot left the floor of
    LadderMount-v0's 0.50 m preset (the left clamp's pull 118 N instead of 65 N), a servo
    reached its limit."""
    forces = {contact.limb: contact.forces_world.sum(axis=0) for contact in transition.contacts}
    for contact in after.contacts:
        if contact.limb in SOLE_FRAMES:
            forces[contact.limb] = contact.forces_world.sum(axis=0)
    forces[limb] = np.zeros(3)
    return forces


def change_states(plan: Plan, index: int) -> list[State]:
    """The states of the change from stance ``index - 1`` to stance ``index`` of ``plan``."""
    if not 1 <= index < len(plan.stances):
        raise ControllerError(f"change into stance {index}: the plan has stances 0 to "
                              f"{len(plan.stances) - 1}")
    before, after = plan.stances[index - 1], plan.stances[index]
    change = before.stance.change_to(after.stance)
    transition: PlannedStance | None = after.transition
    if transition is None:
        raise ControllerError(f"stance {index} of the plan has no transition posture "
                              "(plan it again with this version)")
    limb = change.contact.limb
    if change.kind == "remove":
        states: list[State] = [ShiftPosture(transition, name=f"shift_to_lift_{limb}",
                                            force_targets=removal_force_targets(transition,
                                                                               after, limb),
                                            unloaded=limb),
                               Unload(limb)]
        if limb in HANDS:
            states.append(OpenClamp(limb))
        return states
    target = after.contact(limb)
    source = next((plan.stances[i].stance.surface(limb) for i in range(index - 1, -1, -1)
                   if plan.stances[i].stance.surface(limb)), None)
    states = [Transfer(limb, source, target, transition), Approach(limb, target)]
    # A sole is loaded with its planned force (else the real robot keeps its weight where it
    # was). A clamp shut on the ladder is loaded towards its plan's force for a while, and
    # goes on from where it got to: its approach left the arm pushing the bar (on rung 5,
    # 135 N down on the hand where the plan has 131 N up), the other hand pulled three times
    # its share, and when it let go the body swung onto one sole. Standing (the mount), a clamp
    # is not loaded: it takes load as a foot leaves the floor.
    if limb in HANDS:
        states.append(ShutClamp(limb, target))
        if not after.stance.stands_on_ground:
            states.append(Load(target, required=False, timeout_s=HAND_LOAD_TIMEOUT_S))
    else:
        states.append(Load(target, admittance_m_per_ns=FOOT_LOAD_ADMITTANCE_M_PER_NS))
    states += [AddContact(target), ShiftPosture(after, name=f"shift_onto_{limb}")]
    return states
