"""The `binwalker` command line: one subcommand per job; measuring commands take `--json`."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

Handler = Callable[[argparse.Namespace], int]


def _print(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(result, indent=2))
        return
    for key, value in result.items():
        print(f"{key}: {value}")


def cmd_inspect(args: argparse.Namespace) -> int:
    from binwalker.robot.inspect import robot_facts

    _print(robot_facts(), args.json)
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    import mujoco

    from binwalker.runtime.render import Views, colorize_depth, save_png, side_by_side
    from binwalker.world.scene import build_scene, picnic_config

    if args.scene != "picnic":
        print(f"error: --scene {args.scene!r} unknown; expected 'picnic'", file=sys.stderr)
        return 2
    out = Path(args.out)
    if out.suffix.lower() != ".png":
        print(f"error: --out {out} must end in .png", file=sys.stderr)
        return 2
    out.parent.mkdir(parents=True, exist_ok=True)
    scene = build_scene(picnic_config(seed=args.seed))
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    views = Views(scene.model)
    try:
        image = side_by_side(
            views.third_person(data),
            views.onboard_rgb(data),
            colorize_depth(views.onboard_depth(data)),
        )
    finally:
        views.close()
    save_png(str(out), image)
    print(f"wrote {out} ({image.shape[1]}x{image.shape[0]})")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The main job: the mission demo (built-in picnic scenario, report + video in a run folder)."""
    from binwalker.mission.cli import demo

    return demo(args.out, seed=args.seed, collect=args.collect)


def build_parser() -> argparse.ArgumentParser:
    from binwalker.mission.cli import DEMO_COLLECT, collect_count

    parser = argparse.ArgumentParser(prog="binwalker", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("inspect", help="print model facts (masses, sizes, joints, camera)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("render", help="render a scene: third-person, onboard RGB and depth")
    p.add_argument("--scene", default="picnic", help="scene name (picnic)")
    p.add_argument("--out", required=True, help="output PNG file")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("demo", help="the main job: the simulated litter-collection demo")
    p.add_argument("--out", default="runs", help="parent folder of the run folder")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--collect",
        type=collect_count,
        default=DEMO_COLLECT,
        help=f"end the search once N items are collected (default {DEMO_COLLECT}, the demo's "
        "bottles; 0: search the whole picnic area)",
    )
    p.set_defaults(func=cmd_demo)

    groups = {"top": sub}
    for group, help_text in (
        ("train", "train a model (locomotion policy, detector)"),
        ("eval", "evaluate a subsystem and print its metrics"),
        ("bench", "measure speeds"),
    ):
        g = sub.add_parser(group, help=help_text)
        groups[group] = g.add_subparsers(dest=f"{group}_what", required=True)
    p = groups["bench"].add_parser(
        "sim", help="mj_step steps/s of the robot, with and without cabinet and litter"
    )
    p.add_argument("--json", action="store_true")
    p.add_argument("--seconds", type=float, default=3.0, help="simulated seconds per case")
    p.set_defaults(func=cmd_bench_sim)
    p = groups["eval"].add_parser("cabinet", help="measure the cabinet mechanism on a test rig")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eval_cabinet)
    for register in _extra_commands():
        register(groups)
    return parser


def cmd_eval_cabinet(args: argparse.Namespace) -> int:
    from binwalker.robot.cabinet_rig import measure_cabinet

    _print(measure_cabinet(), args.json)
    return 0


def cmd_bench_sim(args: argparse.Namespace) -> int:
    from binwalker.runtime.bench_sim import bench_mj_step

    _print(bench_mj_step(args.seconds), args.json)
    return 0


def _extra_commands() -> list[Callable[[dict[str, Any]], None]]:
    """Subcommands contributed by the subsystems: each module's `register(groups)` adds parsers
    to the groups "top", "train", "eval" and "bench"."""
    registers: list[Callable[[dict[str, Any]], None]] = []
    for module in (
        "binwalker.locomotion.cli",
        "binwalker.manipulation.cli",
        "binwalker.perception.cli",
        "binwalker.mission.cli",
    ):
        try:
            mod = __import__(module, fromlist=["register"])
        except ModuleNotFoundError as exc:
            if exc.name == module:
                continue
            raise
        registers.append(mod.register)
    return registers


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    handler: Handler = args.func
    return handler(args)


if __name__ == "__main__":
    sys.exit(main())
