"""``ladder-climb demo``: a policy (the expert by default) in one environment, with a video, a
plot of height, contact forces and joint torques over time, and a one-screen summary."""

from __future__ import annotations

import json
import pathlib
from dataclasses import dataclass, field

import numpy as np

from ladder_env.files import write_atomically
from ladder_env.observation_layout import observation_structure
from ladder_env.rollout import EpisodeResult, run_episode
from models.hrp2 import GRIPPER_JOINTS

VIDEO_FPS = 40  # one frame every 5 control steps (25 ms)
LINGER_S = 2.0  # the demo shows this long of a policy's safe hold after it gave up
WRENCHES = ("right_ankle", "left_ankle", "right_wrist", "left_wrist")
SUMMARY_LADDER_FIELDS = ("name", "angle_deg", "n_rungs", "pitch", "first_rung_height",
                         "clear_width", "rung_profile", "rung_diameter", "landing")


@dataclass
class Trace:
    """What the plot shows, one row per control step."""

    time_s: list = field(default_factory=list)
    waist_height_m: list = field(default_factory=list)
    sole_heights_m: list = field(default_factory=list)  # (right, left)
    forces_n: list = field(default_factory=list)  # |force| at the four F/T sensors
    torque_fraction: list = field(default_factory=list)  # per limb: max |tau| / limit
    states: list = field(default_factory=list)  # (time, name) when the policy's state changes


LIMB_PREFIXES = {"right leg": "RLEG", "left leg": "LLEG", "right arm": "RARM",
                 "left arm": "LARM", "chest & head": ("CHEST", "HEAD")}


def _limb_actuators(model) -> dict[str, np.ndarray]:
    names = [model.actuator(i).name for i in range(model.nu)]
    groups = {}
    for limb, prefix in LIMB_PREFIXES.items():
        prefixes = prefix if isinstance(prefix, tuple) else (prefix,)
        groups[limb] = np.array([i for i, n in enumerate(names) if n.startswith(prefixes)
                                 and n not in GRIPPER_JOINTS])
    return groups


def run_demo(env, policy, seed: int, *, video: pathlib.Path | None, plot: pathlib.Path | None,
             progress: bool = True) -> tuple[EpisodeResult, Trace]:
    """One episode of ``policy`` in ``env`` (made with render_mode="rgb_array" for a video)."""
    import imageio.v2 as imageio
    from tqdm import tqdm

    sim = env.unwrapped
    structure = observation_structure(privileged=False)
    limbs = _limb_actuators(sim.model)
    limit = sim.model.actuator_forcerange[:, 1]
    soles = [sim.model.site(name).id for name in ("r_sole", "l_sole")]
    waist = sim.model.body("waist").id
    frame_every = max(1, int(round(1.0 / (VIDEO_FPS * sim.dt))))
    frames, trace = [], Trace()

    def record(step, action, obs, reward, terminated, truncated, info):
        data = sim.data
        trace.time_s.append(info["time"])
        trace.waist_height_m.append(float(data.xpos[waist, 2]))
        trace.sole_heights_m.append([float(data.site_xpos[s, 2]) for s in soles])
        trace.forces_n.append([float(np.linalg.norm(obs[structure[f"wrench_{w}"]][:3]))
                               for w in WRENCHES])
        trace.torque_fraction.append([float(np.max(np.abs(data.actuator_force[i]) / limit[i]))
                                      for i in limbs.values()])
        state = getattr(policy, "state_name", "")
        if state and (not trace.states or trace.states[-1][1] != state):
            trace.states.append((info["time"], state))
        if video is not None and step % frame_every == 0:
            frames.append(env.render())

    limit_steps = sim.spec.max_episode_steps if sim.spec is not None else None
    with tqdm(total=limit_steps, desc=f"{sim.spec.id if sim.spec else 'env'}", unit="step",
              disable=not progress) as bar:
        result = run_episode(env, policy, seed, on_step=record, progress=bar.update,
                             linger_after_policy_failure_s=LINGER_S)
    if video is not None and frames:
        write_atomically(video, lambda tmp: imageio.mimsave(tmp, frames, fps=VIDEO_FPS))
    if plot is not None and trace.time_s:
        plot_trace(trace, list(limbs), plot, title=f"{sim.spec.id if sim.spec else ''} "
                                                   f"seed {seed}")
    return result, trace


def plot_trace(trace: Trace, limb_names: list[str], path: pathlib.Path, title: str) -> None:
    """Height, contact forces and joint torques against time, with the policy's states."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(trace.time_s)
    figure, (height, force, torque) = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    height.plot(t, trace.waist_height_m, label="waist")
    soles = np.asarray(trace.sole_heights_m)
    height.plot(t, soles[:, 0], label="right sole")
    height.plot(t, soles[:, 1], label="left sole")
    height.set_ylabel("height [m]")
    height.legend(fontsize=8, loc="upper left")
    forces = np.asarray(trace.forces_n)
    for k, name in enumerate(WRENCHES):
        force.plot(t, forces[:, k], label=name.replace("_", " "))
    force.set_ylabel("|force| at the F/T sensor [N]")
    force.legend(fontsize=8, loc="upper left")
    torques = 100 * np.asarray(trace.torque_fraction)
    for k, name in enumerate(limb_names):
        torque.plot(t, torques[:, k], label=name)
    torque.axhline(100, color="k", lw=0.8, ls="--")
    torque.set_ylabel("max |torque| / limit [%]")
    torque.set_xlabel("time [s]")
    torque.legend(fontsize=8, loc="upper left")
    for start, name in trace.states:
        for axis in (height, force, torque):
            axis.axvline(start, color="0.85", lw=0.6, zorder=0)
        height.annotate(name, (start, 1.0), xycoords=("data", "axes fraction"), rotation=90,
                        fontsize=5, va="top", color="0.4")
    figure.suptitle(title)
    figure.tight_layout()
    write_atomically(path, lambda tmp: figure.savefig(tmp, dpi=100, format=path.suffix[1:]))
    plt.close(figure)


def summary_text(summary: dict) -> str:
    """The one-screen summary."""
    r = summary["result"]
    ladder = summary["ladder"]
    lines = [
        f"{summary['env']}  policy={summary['policy']}  gripper={summary['gripper']}  "
        f"seed={summary['seed']}",
        f"ladder {ladder['name']}: {ladder['n_rungs']} rungs, pitch {ladder['pitch']:.4f} m, "
        f"clear width {ladder['clear_width']:.3f} m, {ladder['angle_deg']:.0f} deg",
        f"outcome: {'SUCCESS' if r['success'] else 'no success'}  failure={r['failure']}"
        + (f"  policy stopped: {r['policy_failure']}" if r["policy_failure"] else "")
        + ("  (time limit)" if r["truncated"] else ""),
        f"rungs climbed {r['rungs_climbed']} (feet level {r['start_level']} -> "
        f"{r['end_level']})" + (f", {r['seconds_per_rung']:.1f} s per rung"
                                if r["seconds_per_rung"] else ""),
        f"simulated {r['simulated_s']:.2f} s in {r['wall_s']:.1f} s wall "
        f"(real-time factor {r['real_time_factor']:.2f})",
        f"peak torque {100 * r['peak_torque_fraction']:.0f}% of the limit, energy "
        f"{r['energy_j']:.0f} J, grasp losses {r['grasp_losses']}, servo-offs "
        f"{r['servo_offs']}",
    ]
    if summary.get("states"):
        lines.append("states: " + " > ".join(name for _, name in summary["states"][:12])
                     + (" ..." if len(summary["states"]) > 12 else ""))
    lines += [f"{kind}: {path}" for kind, path in summary.get("files", {}).items()]
    return "\n".join(lines)


def write_summary(summary: dict, path: pathlib.Path) -> None:
    write_atomically(path, lambda tmp: tmp.write_text(json.dumps(summary, indent=1,
                                                                 default=str)))
