"""``ladder-climb``: the project's command line.

    ladder-climb demo      roll out a policy on a ladder, write a video, print a summary
    ladder-climb snapshot  render a picture of the robot at the ladder

Until the expert exists (issues 3 to 5), ``demo`` runs the hold policy: every servo keeps the
initial posture's target. It shows the scene and the physics (the robot standing on its
compliant ankles, or hanging on the ladder for LadderDescend-v0), not climbing.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import tempfile
import time

import numpy as np

VIDEO_FPS = 40  # one frame every 5 control steps (25 ms)
SUMMARY_LADDER_FIELDS = ("name", "angle_deg", "n_rungs", "pitch", "first_rung_height",
                         "clear_width", "rung_profile", "rung_diameter", "landing")


def _make_env(env_id: str, ladder: str | None, gripper: str, render: bool, camera: str,
              width: int, height: int):
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym

    import ladder_env  # noqa: F401  (registers the environments)

    kwargs = dict(gripper=gripper)
    if ladder is not None:
        kwargs["ladder"] = ladder
    if render:
        kwargs.update(render_mode="rgb_array", camera_name=camera, width=width, height=height)
    return gym.make(env_id, **kwargs)


def _write_atomically(path: pathlib.Path, write) -> None:
    """Writes through a temporary file in the same folder, renamed at the end: an interrupted
    run leaves no half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(fd)
    try:
        write(pathlib.Path(tmp))
        os.chmod(tmp, 0o644)  # mkstemp makes it private
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
        raise


def demo(args: argparse.Namespace) -> dict:
    import imageio.v2 as imageio
    from tqdm import tqdm

    env = _make_env(args.env, args.ladder, args.gripper, render=not args.no_video,
                    camera=args.camera, width=args.width, height=args.height)
    obs, info = env.reset(seed=args.seed)
    hold = env.unwrapped.action_mapping.to_action(env.unwrapped.data.ctrl.copy())
    n_steps = int(round(args.seconds / env.unwrapped.dt))
    frame_every = max(1, int(round(1.0 / (VIDEO_FPS * env.unwrapped.dt))))
    frames, total_reward, start = [], 0.0, time.perf_counter()
    terminated = truncated = False
    step = 0
    for step in tqdm(range(1, n_steps + 1), desc=f"{args.env} (hold policy)", unit="step",
                     disable=args.quiet):
        obs, reward, terminated, truncated, info = env.step(hold)
        total_reward += reward
        if not args.no_video and step % frame_every == 0:
            frames.append(env.render())
        if terminated or truncated:
            break
    wall_s = time.perf_counter() - start
    summary = {
        "env": args.env,
        "policy": "hold (the expert is not built yet)",
        "ladder": {key: value for key, value in info["ladder"].to_dict().items()
                   if key in SUMMARY_LADDER_FIELDS},
        "gripper": args.gripper,
        "seed": args.seed,
        "steps": step,
        "simulated_s": round(step * env.unwrapped.dt, 3),
        "wall_s": round(wall_s, 3),
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "success": bool(info["is_success"]),
        "failure": info["failure"],
        "return": round(total_reward, 3),
        "highest_rung": info["highest_rung"],
        "contacts": {k: list(v) for k, v in info["contacts"].items()},
        "grasping": info["grasping"],
        "waist_height_m": round(float(env.unwrapped.data.qpos[2]), 4),
    }
    if not args.no_video and frames:
        out = pathlib.Path(args.out)
        _write_atomically(out, lambda tmp: imageio.mimsave(tmp, frames, fps=VIDEO_FPS))
        summary["video"] = str(out)
    env.close()
    return summary


def snapshot(args: argparse.Namespace) -> dict:
    import imageio.v2 as imageio

    env = _make_env(args.env, args.ladder, args.gripper, render=True, camera=args.camera,
                    width=args.width, height=args.height)
    env.reset(seed=args.seed)
    hold = env.unwrapped.action_mapping.to_action(env.unwrapped.data.ctrl.copy())
    for _ in range(int(round(args.settle_s / env.unwrapped.dt))):
        env.step(hold)
    image = env.render()
    out = pathlib.Path(args.out)
    _write_atomically(out, lambda tmp: imageio.imwrite(tmp, image))
    env.close()
    return {"env": args.env, "image": str(out), "size": list(image.shape)}


def _common(parser: argparse.ArgumentParser, out: str) -> None:
    parser.add_argument("--env", default="LadderClimb-v0", help="registered environment id")
    parser.add_argument("--ladder", default=None, help="ladder preset (default: the env's)")
    parser.add_argument("--gripper", default="hrp2_2014", help="hrp2_2014 or firm")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--camera", default="side", help="side, front, back or track")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--out", default=out, help="output file")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ladder-climb", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    demo_parser = commands.add_parser("demo", help="roll out on a ladder, write a video")
    _common(demo_parser, "out/demo.mp4")
    demo_parser.add_argument("--seconds", type=float, default=3.0, help="simulated time [s]")
    demo_parser.add_argument("--no-video", action="store_true", help="skip rendering")
    demo_parser.add_argument("--quiet", action="store_true", help="no progress bar")
    demo_parser.set_defaults(run=demo)
    snap_parser = commands.add_parser("snapshot", help="render a picture of the scene")
    _common(snap_parser, "out/snapshot.png")
    snap_parser.add_argument("--settle-s", type=float, default=0.5,
                             help="simulated time [s] before the picture")
    snap_parser.set_defaults(run=snapshot)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if getattr(args, "seconds", 1.0) <= 0:
        print(f"ladder-climb: --seconds must be > 0, got {args.seconds}", file=sys.stderr)
        return 2
    summary = args.run(args)
    print(json.dumps(summary, indent=2, default=lambda o: np.asarray(o).tolist()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
