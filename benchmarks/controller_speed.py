"""Time of one whole-body control tick with 2, 3 and 4 contacts, beside one MuJoCo step.

    python benchmarks/controller_speed.py [--ticks 2000] [--hand-change]

A tick is what the controller does every 5 ms: model update (kinematics, Jacobians, mass matrix,
nonlinear effects, CoM), task and constraint assembly, and the proxsuite solve (warm-started),
then integration into the model's configuration. Contacts: both soles flat on the floor (2), plus
the right clamp on a bar (3), plus the left one (4), and last 4 contacts with 10 collision pairs
(distances from coal, all active); tasks: CoM, waist orientation, posture. Each row is timed
twice: as the controller solves it (the contacts' no-motion equalities eliminated,
:mod:`expert.contact_null_space`) and with the full QP, and their ratio printed.
The robot stands in LadderClimb-v0 and the controller runs in closed loop on it. Printed: median
and 99th percentile [ms] of the tick, and of one ``mujoco.mj_step`` of the same scene (1 ms of
physics; one control period is 5 of them), and their ratio. The seed paper reports about 1 ms
for the whole tick with 3 or 4 contacts (LSSOL, i7 2.6 GHz); this project's goal is 0.5 ms
with 4 contacts. Last, the time the ankle bushes' stiffness estimate adds to a standing tick
(its sample of both level soles, :mod:`expert.ankle_stiffness_estimation`). ``--hand-change``
first times every tick of an on-ladder hand change (about 20 collision pairs within 5 cm of the
robot, the expert's climbing states; it plans first).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import mujoco
import numpy as np

import ladder_env  # noqa: F401
from expert.ankle_stiffness_estimation import SAMPLE_EVERY_TICKS
from expert.constraints import CollisionConstraint
from expert.contacts import clamp_on_bar, sole_on_plane, with_frictionless_walls
from expert.controller import Controller
from expert.plan_execution import PlanExecution
from expert.planner import plan_climb
from expert.tasks import ComTask, FrameOrientationTask, PostureTask
from ladder_env.initial_posture import planned_qpos
from models.hrp2 import GRIPPER_PRESETS
from models.ladder_spec import ladder_preset

# Collision pairs of a climbing stance: knees, shins and forearms against nearby rungs, the arms
# against the stringers.
COLLISION_PAIRS = [("r_knee_cover", "rung_2"), ("l_knee_cover", "rung_2"), ("r_shin", "rung_1"),
                   ("l_shin", "rung_1"), ("r_forearm", "rung_4"), ("l_forearm", "rung_4"),
                   ("r_forearm", "right_stringer"), ("l_forearm", "left_stringer"),
                   ("r_upper_arm", "right_stringer"), ("l_upper_arm", "left_stringer")]


def tick_times(n_contacts: int, ticks: int, with_collisions: bool = False,
               eliminate_contact_motion: bool = True,
               ankle_sample_times: list[float] | None = None) -> np.ndarray:
    """The ticks' times [s]; ``ankle_sample_times`` (if given) gets, per tick, the time of the
    ankle stiffness estimate's sample of both level soles (``AnkleStiffnessEstimator.observe``,
    what the expert adds to a standing tick)."""
    env = gym.make("LadderClimb-v0")
    obs, _ = env.reset(seed=0)
    controller = Controller()
    controller.qp.eliminate_contact_motion = eliminate_contact_motion
    controller.reset_standing(obs)
    robot = controller.robot
    contacts = [sole_on_plane("right_foot", "r", 1.0), sole_on_plane("left_foot", "l", 1.0),
                with_frictionless_walls(clamp_on_bar("right_hand", "r", 0.8)),
                with_frictionless_walls(clamp_on_bar("left_hand", "l", 0.8))]
    for contact in contacts[:n_contacts]:
        controller.add_contact(contact)
    if with_collisions:
        # Influence distance 0.3 m: every pair is active, each tick computes all distances.
        controller.qp.constraints.append(CollisionConstraint(
            COLLISION_PAIRS, influence_m=0.3, security_m=0.005, ladder=env.unwrapped.ladder))
    controller.add_task("com", ComTask(robot, robot.data.com[0].copy(), weight=100.0))
    controller.add_task("waist", FrameOrientationTask(robot, "waist", np.eye(3), weight=10.0))
    controller.add_task("posture", PostureTask(robot, controller.q.copy(), weight=1.0))
    controller.ankle_stiffness.sample_every_ticks = 1  # time a sample at each tick
    times = np.empty(ticks)
    for i in range(ticks):
        start = time.perf_counter()
        action = controller.step(obs)
        times[i] = time.perf_counter() - start
        obs, *_ = env.step(action)
        if ankle_sample_times is not None:
            sensed = controller.parse(obs)
            start = time.perf_counter()
            controller.ankle_stiffness.observe(sensed, ("r_sole", "l_sole"))
            ankle_sample_times.append(time.perf_counter() - start)
    env.close()
    if ankle_sample_times is not None:
        del ankle_sample_times[:ticks // 10]
    return times[ticks // 10:]  # leave out the first ticks (allocation, first factorization)


def mj_step_times(steps: int) -> np.ndarray:
    env = gym.make("LadderClimb-v0")
    env.reset(seed=0)
    model, data = env.unwrapped.model, env.unwrapped.data
    times = np.empty(steps)
    for i in range(steps):
        start = time.perf_counter()
        mujoco.mj_step(model, data)
        times[i] = time.perf_counter() - start
    env.close()
    return times


def hand_change_tick_times() -> tuple[np.ndarray, np.ndarray]:
    """(tick times [s], collision rows per tick) of the on-ladder hand change: the right clamp
    from rung 4 to rung 5 while the robot hangs from the left one, feet on rung 1 (the
    iso14122 preset planned with the planner's default settings, as by
    tests/test_expert_limb_transfer.py), from the planned stance to the last state's end."""
    # The planner's default settings, as the test's: within the expert's budget this plan
    # runs out of it at the repair of stance 14 (4994 of 5000 SQP iterations).
    plan = plan_climb(ladder_preset("iso14122"), jaw_stop_rad=GRIPPER_PRESETS["firm"].jaw_stop_rad,
                      target_rung=2)
    start = next(i for i in range(1, len(plan.stances) - 1)
                 if plan.stances[i - 1].stance.surface("right_hand") == "rung_4"
                 and plan.stances[i + 1].stance.surface("right_hand") == "rung_5") - 1
    env = gym.make("LadderClimb-v0", gripper="firm", ladder=plan.ladder,
                   max_episode_steps=100_000)
    env.reset(seed=0)
    stance = plan.stances[start]
    hands = {"right_hand": "right", "left_hand": "left"}
    obs, _ = env.reset(seed=0, options={
        "initial_qpos": planned_qpos(env.unwrapped.model, plan.joint_names, stance.q,
                                     plan.jaw_stop_rad),
        "shut_clamps": [hands[c.limb] for c in stance.contacts if c.limb in hands]})
    execution = PlanExecution(plan, start, start + 2, obs)
    times, rows = [], []
    while not (execution.finished or execution.failure):
        obs, _, terminated, _, _ = env.step(execution.act(obs))
        times.append(execution.controller.diagnostics.tick_time_s)
        rows.append(sum(1 for _ in execution.context.collision.distances))
        if terminated:
            break
    env.close()
    return np.array(times), np.array(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--hand-change", action="store_true",
                        help="also time the ticks of an on-ladder hand change (plans first)")
    args = parser.parse_args()
    if args.hand_change:
        times, pairs = hand_change_tick_times()
        print(f"on-ladder hand change: {times.size} ticks, median {1e3 * np.median(times):.3f} "
              f"ms, p99 {1e3 * np.percentile(times, 99):.3f} ms; pairs past the broad phase "
              f"median {np.median(pairs):.0f}")
    step = mj_step_times(args.ticks)
    step_median = np.median(step)
    print(f"{'contacts':<16}{'tick median [ms]':>18}{'tick p99 [ms]':>15}"
          f"{'mj_step median [ms]':>21}{'tick / mj_step':>16}{'full QP median [ms]':>21}"
          f"{'full / tick':>13}")
    ankle_samples: list[float] = []
    for n, collisions in ((2, False), (3, False), (4, False), (4, True)):
        tick = tick_times(n, args.ticks, collisions,
                          ankle_sample_times=ankle_samples if n == 2 else None)
        # The same QP with the contacts' equalities kept as rows (no null-space elimination).
        full = np.median(tick_times(n, args.ticks, collisions, eliminate_contact_motion=False))
        label = f"{n} + {len(COLLISION_PAIRS)} pairs" if collisions else str(n)
        print(f"{label:<16}{1e3 * np.median(tick):>18.3f}{1e3 * np.percentile(tick, 99):>15.3f}"
              f"{1e3 * step_median:>21.3f}{np.median(tick) / step_median:>16.1f}"
              f"{1e3 * full:>21.3f}{full / np.median(tick):>13.2f}")
        if n == 2:
            two_contact_tick = np.median(tick)
    print(f"ankle stiffness sample of both level soles: median "
          f"{1e3 * np.median(ankle_samples):.3f} ms, "
          f"{np.median(ankle_samples) / two_contact_tick:.2f} of the 2-contact tick (the expert "
          f"samples one tick in {SAMPLE_EVERY_TICKS})")


if __name__ == "__main__":
    main()
