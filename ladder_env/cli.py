"""``ladder-climb``: the project's command line.

    ladder-climb demo      the expert (or another policy) on a ladder: video, plot, summary
    ladder-climb collect   record a policy's episodes as a Minari dataset
    ladder-climb bench     evaluate a policy on a versioned suite: markdown, JSON, plots
    ladder-climb snapshot  render a picture of the robot at the ladder
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys

from models.errors import LadderClimbError


def _ladder_option(env_id: str, preset: str | None, clear_width: float | None):
    """The ``ladder=`` option: the preset (default: the env's), made ``clear_width`` wide."""
    if clear_width is None:
        return preset
    import ladder_env
    from models.ladder_spec import ladder_preset

    if env_id not in ladder_env.ENV_IDS:
        return preset  # gym.make names the unknown id
    name = preset or ladder_env.ENV_IDS[env_id][0].get("ladder", "iso14122")
    return ladder_preset(name).replace(clear_width=clear_width)


def _make_env(env_id: str, ladder: str | None, gripper: str, render: bool, camera: str,
              width: int, height: int, randomize: bool = False,
              clear_width: float | None = None):
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym

    import ladder_env  # noqa: F401  (registers the environments)

    kwargs = dict(randomize=randomize)
    ladder = _ladder_option(env_id, ladder, clear_width)
    if ladder is not None:
        kwargs["ladder"] = ladder
    if gripper is not None:
        kwargs["gripper"] = gripper
    if render:
        kwargs.update(render_mode="rgb_array", camera_name=camera, width=width, height=height)
    return gym.make(env_id, **kwargs)


def demo(args: argparse.Namespace) -> int:
    from ladder_env.demo import SUMMARY_LADDER_FIELDS, run_demo, summary_text, write_summary
    from ladder_env.policies import load_policy

    out = pathlib.Path(args.out)
    env = _make_env(args.env, args.ladder, args.gripper, render=not args.no_video,
                    camera=args.camera, width=args.width, height=args.height,
                    randomize=args.randomize, clear_width=args.clear_width)
    if args.seconds is not None:
        from gymnasium.wrappers import TimeLimit

        env = TimeLimit(env, max(1, int(round(args.seconds / env.unwrapped.dt))))
    policy = load_policy(args.policy, env)
    video = None if args.no_video else out / "demo.mp4"
    plot = out / "demo.png"
    result, trace = run_demo(env, policy, args.seed, video=video, plot=plot,
                             progress=not args.quiet)
    env.close()
    files = {"plot": str(plot)} | ({"video": str(video)} if video else {})
    files["summary"] = str(out / "summary.json")
    summary = dict(env=args.env, policy=args.policy,
                   gripper=env.unwrapped.options.gripper_preset.name, seed=args.seed,
                   ladder={k: v for k, v in result.ladder.items() if k in SUMMARY_LADDER_FIELDS},
                   result=result.to_dict() | {"ladder": None}, states=trace.states, files=files)
    write_summary(summary, out / "summary.json")
    print(summary_text(summary))
    return 0


def collect(args: argparse.Namespace) -> int:
    from ladder_env.datasets import collect as collect_dataset

    options = dict(randomize=args.randomize)
    ladder = _ladder_option(args.env, args.ladder, args.clear_width)
    if ladder is not None:
        options["ladder"] = ladder
    if args.gripper is not None:
        options["gripper"] = args.gripper
    summary = collect_dataset(args.env, args.episodes, args.out, policy=args.policy,
                              env_options=options, seed=args.seed, workers=args.workers,
                              only_successful=args.only_successful, progress=not args.quiet,
                              author=args.author)
    print(json.dumps(summary, indent=1))
    return 0


def bench(args: argparse.Namespace) -> int:
    from ladder_env.benchmark import evaluate, markdown_table, write_report
    from ladder_env.suites import get_suite

    suite = get_suite(args.suite)
    if args.only is not None:
        suite = suite.only(args.only)
    report = evaluate(args.policy, suite, args.episodes, max_steps=args.max_steps,
                      workers=args.workers, plan_cache_dir=args.plan_cache,
                      progress=not args.quiet, stop_after_give_up_s=args.stop_after_give_up)
    paths = write_report(report, pathlib.Path(args.out))
    print(markdown_table(report))
    print("\n".join(f"{kind}: {path}" for kind, path in paths.items()))
    return 0


def snapshot(args: argparse.Namespace) -> int:
    import imageio.v2 as imageio

    from ladder_env.files import write_atomically

    env = _make_env(args.env, args.ladder, args.gripper, render=True, camera=args.camera,
                    width=args.width, height=args.height, clear_width=args.clear_width)
    env.reset(seed=args.seed)
    hold = env.unwrapped.action_mapping.to_action(env.unwrapped.data.ctrl.copy())
    for _ in range(int(round(args.settle_s / env.unwrapped.dt))):
        env.step(hold)
    image = env.render()
    out = pathlib.Path(args.out)
    write_atomically(out, lambda tmp: imageio.imwrite(tmp, image))
    env.close()
    print(json.dumps({"env": args.env, "image": str(out), "size": list(image.shape)}))
    return 0


def _positive(kind):
    def parse(text: str):
        value = kind(text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
        return value
    return parse


def _environment(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", default="LadderClimb-v0", help="registered environment id")
    parser.add_argument("--ladder", default=None, help="ladder preset (default: the env's)")
    parser.add_argument("--clear-width", type=_positive(float), default=None,
                        help="the preset made this wide between its stringers [m]")
    parser.add_argument("--gripper", default=None,
                        help="hrp2_2014 or firm (default: the env's, hrp2_2014)")
    parser.add_argument("--randomize", action="store_true", help="randomize=True")
    parser.add_argument("--seed", type=int, default=0, help="the (first) reset seed")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _camera(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--camera", default="side", help="side, front, back or track")
    parser.add_argument("--width", type=_positive(int), default=640)
    parser.add_argument("--height", type=_positive(int), default=480)


POLICY_HELP = "expert, hold, random, a stable-baselines3 .zip file, or module:factory"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ladder-climb", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    demo_parser = commands.add_parser("demo", help="a policy on a ladder: video, plot, summary")
    _environment(demo_parser)
    _camera(demo_parser)
    demo_parser.add_argument("--policy", default="expert", help=POLICY_HELP)
    demo_parser.add_argument("--seconds", type=_positive(float), default=None,
                             help="cut the episode after this simulated time [s]")
    demo_parser.add_argument("--no-video", action="store_true", help="skip rendering")
    demo_parser.add_argument("--out", default="out/demo", help="output folder")
    demo_parser.set_defaults(run=demo)

    collect_parser = commands.add_parser("collect", help="record episodes as a Minari dataset")
    _environment(collect_parser)
    collect_parser.add_argument("--policy", default="expert", help=POLICY_HELP)
    collect_parser.add_argument("--episodes", type=_positive(int), required=True)
    collect_parser.add_argument("--workers", type=_positive(int), default=1,
                                help="processes recording in parallel")
    collect_parser.add_argument("--only-successful", action="store_true",
                                help="keep the successful episodes only")
    collect_parser.add_argument("--author", default=None, help="the dataset's author")
    collect_parser.add_argument("--out", required=True, help="the dataset's folder")
    collect_parser.set_defaults(run=collect)

    bench_parser = commands.add_parser("bench", help="evaluate a policy on a suite")
    bench_parser.add_argument("--policy", default="expert", help=POLICY_HELP)
    bench_parser.add_argument("--suite", default="smoke-v0", help="a suite of ladder_env.suites")
    bench_parser.add_argument("--episodes", type=_positive(int), default=1,
                              help="episodes (seeds) per condition")
    bench_parser.add_argument("--max-steps", type=_positive(int), default=None,
                              help="cut every episode after this many steps")
    bench_parser.add_argument("--only", default=None,
                              help="run only the condition of this name, else those whose "
                                   "name contains this")
    bench_parser.add_argument("--workers", type=_positive(int), default=1,
                              help="processes running episodes in parallel")
    bench_parser.add_argument("--plan-cache", default=None,
                              help="folder keeping the expert's plans (shared, reused)")
    bench_parser.add_argument("--stop-after-give-up", type=_positive(float), default=None,
                              metavar="S",
                              help="end an episode S seconds after the policy gave up (the "
                                   "expert's safe hold; default: at the time limit)")
    bench_parser.add_argument("--out", default="out/bench", help="output folder")
    bench_parser.add_argument("--quiet", action="store_true", help="no progress bar")
    bench_parser.set_defaults(run=bench)

    snap_parser = commands.add_parser("snapshot", help="render a picture of the scene")
    _environment(snap_parser)
    _camera(snap_parser)
    snap_parser.add_argument("--settle-s", type=float, default=0.5,
                             help="simulated time [s] before the picture")
    snap_parser.add_argument("--out", default="out/snapshot.png", help="output file")
    snap_parser.set_defaults(run=snapshot)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except LadderClimbError as error:
        print(f"ladder-climb {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
