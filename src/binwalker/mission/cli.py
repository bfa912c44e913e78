"""CLI: `binwalker run SCENARIO`, `binwalker benchmark`, `binwalker states`; `demo` lives here
too and is called by `binwalker demo` (see `binwalker.cli.cmd_demo`)."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from binwalker.mission.scenario import SUITES, Scenario, ScenarioError


def _load_scenario(arg: str) -> Scenario:
    from binwalker.mission import scenario as scn

    path = Path(arg)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return scn.load(path)
    return scn.builtin(arg)


def _summary(report: dict[str, Any]) -> str:
    lines = [
        f"scenario {report['scenario']}: collected {report['collected']}/{report['total']}, "
        f"unloaded {report['unloaded']}, falls {report['falls']} "
        f"(stood up {report['stand_ups']} times), "
        f"sim {report['sim_time_s']} s, wall {report['wall_time_s']} s, "
        f"final state {report['final_state']}"
    ]
    if report.get("abort_reason"):
        lines.append(f"aborted: {report['abort_reason']}")
    for note in report["notes"]:
        lines.append(f"note: {note}")
    for k, it in enumerate(report["items"]):
        lines.append(
            f"  item {k} {it['type']}: collected={it['collected']} unloaded={it['unloaded']} "
            f"attempts={it['attempts']} cycle_time_s={it['cycle_time_s']} failure={it['failure']}"
        )
    return "\n".join(lines)


def cmd_run(args: argparse.Namespace) -> int:
    from binwalker.mission.run import RunOptions, run_scenario
    from binwalker.mission.teleop import KeyboardOperator, ScriptedOperator, load_segments

    try:
        scenario = _load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.time_limit is not None:
        if args.time_limit <= 0:
            print("error: --time-limit must be > 0 s", file=sys.stderr)
            return 2
        scenario = Scenario(scenario.name, args.time_limit, scenario.scene)
    operator, key_cb = None, None
    if args.commands:
        try:
            operator = ScriptedOperator(load_segments(args.commands))
        except (OSError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    elif args.teleop:
        if not args.viewer:
            print(
                "error: --teleop drives the base from the keyboard: it needs --viewer "
                "(or use --commands FILE for a scripted command list)",
                file=sys.stderr,
            )
            return 2
        kb = KeyboardOperator()
        operator, key_cb = kb, kb.key_callback
    if args.viewer and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        print(
            "error: --viewer opens the interactive MuJoCo viewer and needs a display "
            "(DISPLAY is not set); run headless without it, e.g. with --video FILE.mp4",
            file=sys.stderr,
        )
        return 2
    if args.video is not None and not str(args.video).endswith(".mp4"):
        print(f"error: --video {args.video} must end in .mp4", file=sys.stderr)
        return 2
    opts = RunOptions(
        operator=operator,
        video=None if args.video is None else Path(args.video),
        viewer=args.viewer,
        key_callback=key_cb,
        segmenter=args.segmenter,
        progress=not args.json,
        policy_dir=args.policy,
        mission=_mission_cfg(args.collect),
    )
    report = run_scenario(scenario, opts)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(_summary(report))
    return 0


def collect_count(text: str) -> int:
    """argparse type of `--collect`: a whole number >= 0 (0: search the whole area)."""
    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(
            f"expected a whole number >= 0 (0: search the whole area), got {text!r}"
        )
    return n


def _mission_cfg(collect: int | None) -> Any:
    """The mission settings of `--collect N` (0 or None: search the whole area)."""
    from binwalker.mission.controller import MissionConfig

    if collect is not None and collect < 0:
        raise ValueError(f"--collect must be >= 0 (0: search the whole area), got {collect}")
    return MissionConfig(collect_count=collect or None)


def _run_one(job: tuple[Any, str, str | None]) -> dict[str, Any]:
    """One benchmark scenario (a top-level function: it runs in worker processes too)."""
    from binwalker.mission.run import RunOptions, run_scenario

    sc, segmenter, policy_dir = job
    return run_scenario(sc, RunOptions(segmenter=segmenter, policy_dir=policy_dir))


def _reports(jobs: list[tuple[Any, str, str | None]], n_jobs: int):
    """Scenario reports in order, from `n_jobs` worker processes (1: in this process)."""
    from binwalker.runtime.processes import map_in_processes

    yield from map_in_processes(_run_one, jobs, n_jobs)


def benchmark(
    suite_names: list[str],
    limit: int | None = None,
    progress: bool = True,
    segmenter: str = "auto",
    policy_dir: str | None = None,
    jobs: int = 1,
) -> dict[str, Any]:
    """Run the shipped suites; per suite: items_success_rate (collected and unloaded),
    cycle_time_s_mean, scenarios, plus totals and one row per scenario. `jobs` scenarios run
    at a time, each in its own process (simulated time is unaffected; wall times per
    scenario grow when the processes share cores)."""
    from binwalker.mission import scenario as scn

    out: dict[str, Any] = {}
    for name in suite_names:
        scenarios = scn.suite(name)[: limit or None]
        rows, success, total, cycles, falls, wall, sim = [], 0, 0, [], 0, 0.0, 0.0
        collected = stand_ups = 0
        notes: set[str] = set()
        reports = _reports([(sc, segmenter, policy_dir) for sc in scenarios], jobs)
        for sc, rep in zip(scenarios, reports, strict=True):
            success += rep["success"]
            collected += rep["collected"]
            total += rep["total"]
            cycles += [i["cycle_time_s"] for i in rep["items"] if i["cycle_time_s"] is not None]
            falls += rep["falls"]
            stand_ups += rep["stand_ups"]
            wall += rep["wall_time_s"]
            sim += rep["sim_time_s"]
            notes.update(rep["notes"])
            rows.append(
                {
                    k: rep[k]
                    for k in (
                        "scenario",
                        "success",
                        "collected",
                        "unloaded",
                        "total",
                        "falls",
                        "stand_ups",
                        "sim_time_s",
                        "wall_time_s",
                        "final_state",
                        "abort_reason",
                    )
                }
            )
            # why the items that did not reach the station failed, and when unloading began
            rows[-1]["failures"] = [i["failure"] for i in rep["items"] if i.get("failure")]
            starts = [h["t"] for h in rep["transitions"] if h["to"] == "walk-to-station"]
            rows[-1]["t_walk_to_station_s"] = starts[0] if starts else None
            if progress:
                print(
                    f"[{name}] {sc.name}: {rep['success']}/{rep['total']} "
                    f"(wall {rep['wall_time_s']} s)",
                    file=sys.stderr,
                    flush=True,
                )
        out[name] = {
            "scenarios": len(scenarios),
            "items": total,
            "items_success_rate": success / total if total else None,
            "items_collected_rate": collected / total if total else None,
            "cycle_time_s_mean": sum(cycles) / len(cycles) if cycles else None,
            "falls": falls,
            "stand_ups": stand_ups,
            "sim_time_s": round(sim, 1),
            "wall_time_s": round(wall, 1),
            "notes": sorted(notes),
            "runs": rows,
        }
    return out


def cmd_benchmark(args: argparse.Namespace) -> int:
    names = list(SUITES) if args.suite is None else [args.suite]
    for n in names:
        if n not in SUITES:
            print(f"error: --suite {n!r} unknown; expected one of {list(SUITES)}", file=sys.stderr)
            return 2
    if args.limit is not None and args.limit <= 0:
        print("error: --limit must be a positive number of scenarios", file=sys.stderr)
        return 2
    if args.jobs <= 0:
        print("error: --jobs must be a positive number of processes", file=sys.stderr)
        return 2
    result = benchmark(
        names,
        args.limit,
        progress=True,
        segmenter=args.segmenter,
        policy_dir=args.policy,
        jobs=args.jobs,
    )
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for n, r in result.items():
            print(
                f"{n}: items_success_rate={r['items_success_rate']} "
                f"cycle_time_s_mean={r['cycle_time_s_mean']} scenarios={r['scenarios']}"
            )
            for note in r["notes"]:
                print(f"  note: {note}")
    return 0


DEMO_COLLECT = 3  # the demo's operator asks for its three bottles


def demo(
    out: str | Path = "runs",
    seed: int = 0,
    segmenter: str = "auto",
    policy_dir: str | None = None,
    collect: int | None = DEMO_COLLECT,
) -> int:
    """The main job: the built-in picnic scenario (three bottles, unloading), headless, with
    progress; writes report.json, scenario.yaml and demo.mp4 into a new run folder.

    collect: the search ends once this many items are collected (0 or None: it covers the
    whole picnic area, ~150 s more of simulated time, as the benchmark suites do)."""
    from binwalker.mission import scenario as scn
    from binwalker.mission.run import RunOptions, run_scenario
    from binwalker.world.scene import picnic_config

    sc = scn.builtin("demo_picnic")
    if seed != 0:
        sc = Scenario(f"demo_picnic_seed{seed}", sc.time_limit_s, picnic_config(seed))
    run_dir = Path(out) / time.strftime("demo-%Y%m%d-%H%M%S")
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "scenario.yaml").write_text(scn.dump(sc))
    print(f"demo: scenario {sc.name}, run folder {run_dir}", file=sys.stderr, flush=True)
    opts = RunOptions(
        video=run_dir / "demo.mp4",
        video_fps=4.0,
        camera_period_s=0.1,  # 10 Hz: the low end of the camera rate, for wall time
        progress=True,
        segmenter=segmenter,
        policy_dir=policy_dir,
        mission=_mission_cfg(collect),
    )
    report = run_scenario(sc, opts)
    (run_dir / "report.json").write_text(json.dumps(report, indent=2))
    print(_summary(report))
    print(f"demo output in {run_dir} (report.json, demo.mp4, scenario.yaml)")
    return 0


def cmd_states(args: argparse.Namespace) -> int:
    from binwalker.mission import state_machine as sm

    print(sm.to_dot() if args.dot else sm.describe())
    return 0


def register(groups: dict[str, Any]) -> None:
    top = groups["top"]
    p = top.add_parser("run", help="run a scenario file (or a built-in scenario name)")
    p.add_argument("scenario", help="SCENARIO.yaml, or a built-in name such as demo_picnic")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--video", default=None, help="write a video (FILE.mp4)")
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
    p.add_argument("--segmenter", default="auto", help="perception segmenter: auto|yolo|gt")
    p.add_argument("--time-limit", type=float, default=None, help="override time_limit_s [s]")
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
    p.set_defaults(func=cmd_run)

    p = top.add_parser("benchmark", help="run the shipped scenario suites and print metrics")
    p.add_argument("--json", action="store_true")
    p.add_argument("--suite", default=None, help=f"one of {list(SUITES)} (default: all)")
    p.add_argument("--limit", type=int, default=None, help="only the first N scenarios")
    p.add_argument("--jobs", type=int, default=1, help="scenarios run at a time, one process each")
    p.add_argument("--segmenter", default="auto", help="perception segmenter: auto|yolo|gt")
    p.add_argument(
        "--policy",
        default=None,
        help="locomotion policy folder (policy.onnx + config.yaml; default: shipped)",
    )
    p.set_defaults(func=cmd_benchmark)

    p = top.add_parser("states", help="print the mission state machine (table or Graphviz)")
    p.add_argument("--dot", action="store_true", help="Graphviz text")
    p.set_defaults(func=cmd_states)
