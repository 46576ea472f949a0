"""The closed-loop whole-body controller: observation in, servo targets out, every 5 ms.

At each tick: check the observation, update the model at the controller's configuration,
solve the QP (tasks, contacts, constraints), integrate the accelerations into the model's
configuration, and send its joint angles as the stiff servos' targets, as on HRP-2 (seed paper,
III-A). A QP that fails never raises here: the controller damps the model's motion for that tick
(a damped posture hold), counts it in ``diagnostics`` and goes on with the QP at the next tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from expert.compliance import ComplianceCompensation, rocking_max_offset_m
from expert.constraints import (
    CollisionConstraint,
    ContactConstraint,
    DynamicsConstraint,
    JointLimitConstraint,
)
from expert.contacts import Contact
from expert.robot_model import RobotModel
from expert.ankle_stiffness_estimation import AnkleStiffnessEstimator
from expert.sensed_kinematics import SensedKinematics, waist_rotation_from_imu
from expert.servo_sag import ServoSagFeedForward
from expert.servo_torque_guard import ServoTorqueGuard
from expert.tasks import Task
from expert.whole_body_qp import QPSolution, QPStatus, WholeBodyQP
from ladder_env.actions import ActionMapping
from ladder_env.observation_layout import observation_structure
from models.errors import ControllerError, InvalidObservationError
from models.hrp2 import servo_command_ranges
from models.ladder_spec import LadderSpec
from models.stance_geometry import LadderStance, foot_half_spacing, sole_on_rung_position

CONTROL_PERIOD_S = 0.005
FALLBACK_DAMPING = 0.2  # fraction of the model's velocity removed per tick when the QP fails
JAW_OPEN_RAD = 1.6
# The jaws' servo targets move at most this fast [rad/s] towards the commanded angle: a jaw sent
# straight to its target swings at the servo's full torque and strikes its stop and the bar
# (1.3 kN at the wrist for a tick, the arm's servos at their limits).
JAW_SPEED_RAD_S = 4.0


@dataclass
class Diagnostics:
    """What the last tick did."""

    status: QPStatus = QPStatus.SOLVED
    fallbacks: int = 0  # ticks on the fallback since reset
    tick_time_s: float = 0.0  # model update, assembly and solve of the last tick [s]
    qp_iterations: int = 0
    solution: QPSolution | None = None
    torque_guarded: int = 0  # body servos whose targets the torque guard bounded


class Controller:
    """The whole-body QP controller.

    Args:
        dt: control period [s] (the environment's step).
    """

    def __init__(self, dt: float = CONTROL_PERIOD_S) -> None:
        self.dt = dt
        self.robot = RobotModel.load()
        self.qp = WholeBodyQP(self.robot, dt)
        torque_limit = self.robot.model.effortLimit[6:]
        self.qp.constraints = [DynamicsConstraint(torque_limit), ContactConstraint(),
                               JointLimitConstraint()]
        self.action_mapping = ActionMapping(servo_command_ranges())
        self.structure = observation_structure(privileged=False)
        self.observation_size = self.structure["ladder"].stop
        self.q = None  # the controller's model configuration (nq,)
        self.v = np.zeros(self.robot.nv)
        self.jaw_targets = np.full(2, JAW_OPEN_RAD)  # the commanded jaw angles
        self.jaw_commands = self.jaw_targets.copy()  # the servo targets sent, moving to them
        self.compensation = ComplianceCompensation(self.robot)
        self.sensed_kinematics = SensedKinematics()  # where the real frames are, on demand
        # The ankle bushes' stiffness the sensed kinematics reads them with, from the level soles.
        self.ankle_stiffness = AnkleStiffnessEstimator(self.sensed_kinematics)
        self.force_controls: list = []  # GripperForceControl, SoleLoadControl: updated every tick
        # The body servos' targets bounded by their torque limits (None sends the model's q).
        self.torque_guard: ServoTorqueGuard | None = ServoTorqueGuard(
            self.robot.servo_of_body_joint, tick_s=dt)
        # The body servos' targets lead the model by their sag under the QP's torques (None:
        # the model's angles are sent as they are).
        self.sag_feedforward: ServoSagFeedForward | None = None
        self.diagnostics = Diagnostics()

    # -- set-up -------------------------------------------------------------------------------
    def add_task(self, name: str, task: Task) -> None:
        self.qp.add_task(name, task)

    def remove_task(self, name: str) -> None:
        self.qp.remove_task(name)

    def add_contact(self, contact: Contact) -> None:
        self.qp.add_contact(contact)

    def remove_contact(self, name: str) -> None:
        self.qp.remove_contact(name)

    def set_gripper(self, hand: str, shut: bool) -> None:
        """Shut (press with the full grip torque) or open the clamp of "right" or "left"."""
        index = {"right": 0, "left": 1}[hand]
        low = self.action_mapping.center - self.action_mapping.half_range
        servo = self.robot.gripper_servos[index]
        self.jaw_targets[index] = low[servo] if shut else JAW_OPEN_RAD

    def set_jaw_target(self, hand: str, angle_rad: float) -> None:
        """Sends the jaw of "right" or "left" to ``angle_rad`` (partly open, for instance)."""
        self.jaw_targets[{"right": 0, "left": 1}[hand]] = float(angle_rad)

    def reset_standing(self, observation: np.ndarray) -> None:
        """Starts the model from the sensed joint angles, standing on the floor: the waist above
        the origin (the environments' start), attitude from the IMU, soles on z = 0."""
        def on_floor(soles: list[np.ndarray]) -> np.ndarray:
            return np.array([0.0, 0.0, -np.mean([p[2] for p in soles])])

        self._reset(observation, on_floor)

    def reset_on_ladder(self, observation: np.ndarray, ladder: LadderSpec,
                        stance: LadderStance) -> None:
        """Starts the model from the sensed joint angles on the ladder, in the known starting
        stance: attitude from the IMU, the soles' sites where that stance puts them."""
        y = foot_half_spacing(ladder)
        targets = [sole_on_rung_position(ladder, stance.right_foot, -y),
                   sole_on_rung_position(ladder, stance.left_foot, y)]

        def on_rungs(soles: list[np.ndarray]) -> np.ndarray:
            return np.mean(targets, axis=0) - np.mean(soles, axis=0)

        self._reset(observation, on_rungs)

    def reset_in_contacts(self, observation: np.ndarray,
                          frame_positions_world: dict[str, np.ndarray]) -> None:
        """Starts the model from the sensed joint angles in a known stance (a planned one): the
        attitude from the IMU, translated so that the contact frames' mean is at the mean of
        ``frame_positions_world`` (frame name -> its known world position [m])."""
        if not frame_positions_world:
            raise ControllerError("reset_in_contacts needs at least one contact frame")
        frames = list(frame_positions_world)
        known = np.mean([np.asarray(frame_positions_world[f], float) for f in frames], axis=0)

        def onto_contacts(_soles: list[np.ndarray]) -> np.ndarray:
            data = self.robot.data
            return known - np.mean([data.oMf[self.robot.frame_id(f)].translation
                                    for f in frames], axis=0)

        self._reset(observation, onto_contacts)

    def sensed_posture(self, observation: np.ndarray) -> np.ndarray:
        """(nq,) the model's configuration from the sensed joint angles, the waist's attitude
        from the IMU (carried from the chest to the waist by the kinematics), the waist at the
        origin. Leaves the model's frames at it."""
        return self._sensed_posture(self.parse(observation))

    def _sensed_posture(self, sensed: dict[str, np.ndarray]) -> np.ndarray:
        q = pin.neutral(self.robot.model)
        q[self.robot.body_joint_q] = sensed["joint_position"][self.robot.servo_of_body_joint]
        model, data = self.robot.model, self.robot.data
        pin.framesForwardKinematics(model, data, q)
        imu = data.oMf[self.robot.frame_id("imu")]
        q[3:7] = pin.Quaternion(waist_rotation_from_imu(sensed["imu_orientation"],
                                                        imu.rotation)).coeffs()
        pin.framesForwardKinematics(model, data, q)
        return q

    def _reset(self, observation: np.ndarray, translation_of_soles) -> None:
        sensed = self.parse(observation)
        q = self._sensed_posture(sensed)
        self.jaw_targets = sensed["joint_position"][self.robot.gripper_servos].copy()
        self.jaw_commands = self.jaw_targets.copy()
        data = self.robot.data
        soles = [data.oMf[self.robot.frame_id(s)].translation.copy() for s in ("r_sole", "l_sole")]
        q[:3] += translation_of_soles(soles)
        self.q = q
        if self.sag_feedforward is not None:
            self.sag_feedforward.reset()
        self.v = np.zeros(self.robot.nv)
        self.robot.update(self.q, self.v)
        self.ankle_stiffness.reset()
        self.diagnostics = Diagnostics()

    # -- the loop -----------------------------------------------------------------------------
    def parse(self, observation) -> dict[str, np.ndarray]:
        """The observation's sensed fields by name; raises InvalidObservationError if malformed."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.ndim != 1 or obs.size < self.observation_size:
            raise InvalidObservationError(
                f"observation must be a vector of at least {self.observation_size} values "
                f"(the sensed and task fields), got shape {obs.shape}")
        fields = {name: obs[s] for name, s in self.structure.items()}
        if not np.isfinite(obs[:self.observation_size]).all():  # one check; names on failure
            bad = [name for name, values in fields.items() if not np.all(np.isfinite(values))]
            raise InvalidObservationError(f"observation fields {bad} hold NaN or infinite values")
        return fields

    def step(self, observation, sensed: dict[str, np.ndarray] | None = None) -> np.ndarray:
        """One control tick: the normalized action (30,) float32 for the environment.
        ``sensed``: ``parse(observation)`` when the caller has it already (not parsed twice)."""
        if sensed is None:
            sensed = self.parse(observation)  # checked before anything reaches the servos
        if self.q is None:
            self.reset_standing(observation)
        start = time.perf_counter()
        self.robot.update(self.q, self.v)
        jaws = sensed["joint_position"][self.robot.gripper_servos]
        for constraint in self.qp.constraints:
            if isinstance(constraint, CollisionConstraint):  # its jaw geoms, at the sensed angles
                constraint.geometry.set_jaw_angles(jaws)
        for force_control in self.force_controls:
            force_control.update(sensed)
        # The estimate turns the model about its supports: the soles, and on the ladder the
        # clamps too (a body hanging from its hands turns about them as much as about a foot).
        pivots = [c.frame for c in self.qp.contacts.values()]
        self.compensation.rocking_max_offset_m = rocking_max_offset_m(
            self.ankle_stiffness.softest_stiffness_nm_per_rad)
        self.compensation.update(self.qp.tasks, sensed["imu_orientation"], pivots, self.dt,
                                 sensed["imu_gyro"])
        solution = self.qp.solve()
        elapsed = time.perf_counter() - start
        if solution.status is QPStatus.SOLVED:
            qdd = solution.qdd
            if self.sag_feedforward is not None:
                self.sag_feedforward.update(solution.torque)
        else:
            qdd = -FALLBACK_DAMPING * self.v / self.dt
            self.diagnostics.fallbacks += 1
        self.diagnostics.status = solution.status
        self.diagnostics.tick_time_s = elapsed
        self.diagnostics.qp_iterations = solution.iterations
        self.diagnostics.solution = solution
        self.v = self.v + qdd * self.dt
        self.q = pin.integrate(self.robot.model, self.q, self.v * self.dt)
        step = JAW_SPEED_RAD_S * self.dt
        self.jaw_commands += np.clip(self.jaw_targets - self.jaw_commands, -step, step)
        return self.action(sensed)

    def action(self, sensed: dict[str, np.ndarray]) -> np.ndarray:
        """The servo targets of the model's configuration and the jaw commands, normalized;
        the body's bounded by the torque guard from ``sensed``'s joints."""
        targets = np.empty(self.action_mapping.size)
        body = self.q[self.robot.body_joint_q]
        if self.sag_feedforward is not None:
            body = body + self.sag_feedforward.lead_rad()
        if self.torque_guard is not None:
            servos = self.robot.servo_of_body_joint
            body = self.torque_guard.bound(body, sensed["joint_position"][servos],
                                           sensed["joint_velocity"][servos])
            self.diagnostics.torque_guarded = int(self.torque_guard.bounded.sum())
        targets[self.robot.servo_of_body_joint] = body
        targets[self.robot.gripper_servos] = self.jaw_commands
        return self.action_mapping.to_action(targets)
