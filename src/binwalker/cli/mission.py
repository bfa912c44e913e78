"""Mission commands: `demo`, `run SCENARIO`, `benchmark`, `states`."""

from __future__ import annotations

import argparse
import sys

from binwalker.cli import views
from binwalker.cli.common import (
    JOBS,
    SEED,
    Commands,
    add_json,
    add_ray,
    check_ray,
    collect_count,
    count,
    error,
    fields_of,
    output_file,
    positive,
    print_json,
)
from binwalker.estimation.onboard import STATE_SOURCES
from binwalker.mission.demo import DEMO_COLLECT
from binwalker.mission.scenario import SUITES

SEGMENTERS = ("auto", "yolo", "gt")  # auto: YOLO when a detector is installed, else gt


def add_state(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--state",
        choices=STATE_SOURCES,
        default="estimator",
        help="what the robot knows of its own state: its sensors, state estimator and tag "
        "fixes (default; the policy's velocities, the mission's pose) or the simulator's truth",
    )


def add_demo(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser("demo", help="the main job: the simulated litter-collection demo")
    p.add_argument("--out", default="runs", help="parent folder of the run folder")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument(
        "--collect",
        type=collect_count,
        default=DEMO_COLLECT,
        help=f"end the search once N items are collected (default {DEMO_COLLECT}, the demo's "
        "bottles; 0: search the whole picnic area)",
    )
    add_state(p)
    views.add_no_plots(p)
    views.add_rerun(p)
    p.set_defaults(func=cmd_demo)
    return p


def cmd_demo(args: argparse.Namespace) -> int:
    from binwalker.mission.demo import run_demo
    from binwalker.mission.report_text import run_summary

    run_dir, report, files = run_demo(
        args.out,
        seed=args.seed,
        collect=args.collect,
        outputs=views.outputs(args),
        state=args.state,
    )
    print(run_summary(report))
    print(f"demo output in {run_dir}: " + ", ".join(f.name for f in files))
    return 0 if report["final_state"] == "done" else 1


def add_run(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser("run", help="run a scenario file (or a built-in scenario name)")
    p.add_argument("scenario", help="SCENARIO.yaml, or a built-in name such as demo_picnic")
    add_json(p, "print the report as JSON")
    p.add_argument("--video", default=None, type=output_file(".mp4"), help="write a video")
    p.add_argument("--viewer", action="store_true", help="interactive MuJoCo viewer")
    p.add_argument(
        "--teleop",
        action="store_true",
        help="drive the base from the keyboard in the viewer (needs --viewer)",
    )
    p.add_argument(
        "--commands",
        default=None,
        help="scripted operator command list (YAML) instead of autonomous driving",
    )
    p.add_argument("--segmenter", default="auto", choices=SEGMENTERS, help="perception segmenter")
    p.add_argument(
        "--time-limit", type=positive(3600), default=None, help="override time_limit_s [s]"
    )
    p.add_argument(
        "--collect",
        type=collect_count,
        default=None,
        help="end the search once N items are collected (the operator's count; default: "
        "search the whole area)",
    )
    p.add_argument(
        "--policy",
        default=None,
        help="locomotion policy folder (policy.onnx + config.yaml; default: shipped)",
    )
    add_state(p)
    views.add_out(p, "report.json, scenario.yaml, map.png")
    views.add_rerun(p)
    p.set_defaults(func=cmd_run)
    return p


def cmd_run(args: argparse.Namespace) -> int:
    from binwalker.mission.launch import RunRequest, RunSetupError, prepare_run
    from binwalker.mission.outputs import run_recorded
    from binwalker.mission.report_text import run_summary
    from binwalker.mission.scenario import ScenarioError

    try:
        scenario, opts = prepare_run(
            RunRequest(**fields_of(RunRequest, args), progress=not args.json)
        )
    except (ScenarioError, RunSetupError) as exc:
        return error(str(exc))
    if not args.json:  # with --json the report's `area` says it; stderr stays quiet
        print(scenario.search_area.describe(), file=sys.stderr, flush=True)
    out = views.outputs(args, prefix=scenario.name.replace("/", "_"))
    report, files = run_recorded(scenario, opts, out)
    if args.json:
        print_json(report)
    else:
        print(run_summary(report))
    views.report_files(files, args.json)
    return 0 if report["final_state"] == "done" else 1


def add_benchmark(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser("benchmark", help="run the shipped scenario suites and print metrics")
    add_json(p)
    p.add_argument("--suite", default=None, help=f"one of {list(SUITES)} (default: all)")
    p.add_argument("--limit", type=count(), default=None, help="only the first N scenarios")
    p.add_argument("--jobs", type=JOBS, default=1, help="scenarios run at a time, one process each")
    p.add_argument("--segmenter", default="auto", choices=SEGMENTERS, help="perception segmenter")
    p.add_argument(
        "--policy",
        default=None,
        help="locomotion policy folder (policy.onnx + config.yaml; default: shipped)",
    )
    add_state(p)
    add_ray(p, "scenarios")
    views.add_out(p, "report.json, benchmark.png")
    p.set_defaults(func=cmd_benchmark)
    return p


def cmd_benchmark(args: argparse.Namespace) -> int:
    from binwalker.mission.benchmark import check_suites
    from binwalker.mission.outputs import benchmark_recorded
    from binwalker.mission.report_text import benchmark_summary

    try:
        names = check_suites(args.suite, args.limit, args.jobs)
    except ValueError as exc:
        return error(str(exc))
    check_ray(args.ray)
    result, files = benchmark_recorded(
        names,
        args.limit,
        views.outputs(args, prefix="benchmark"),
        segmenter=args.segmenter,
        policy_dir=args.policy,
        jobs=args.jobs,
        ray=args.ray,
        state=args.state,
    )
    if args.json:
        print_json(result)
    else:
        print(benchmark_summary(result))
    views.report_files(files, args.json)
    return 0


def add_states(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser("states", help="print the mission state machine (table or Graphviz)")
    p.add_argument("--dot", action="store_true", help="Graphviz text")
    p.set_defaults(func=cmd_states)
    return p


def cmd_states(args: argparse.Namespace) -> int:
    from binwalker.mission import state_machine as sm

    print(sm.to_dot() if args.dot else sm.describe())
    return 0
