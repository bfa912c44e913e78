"""The main job: the mission demo on the built-in picnic scenario, written into a run folder."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from binwalker.mission.outputs import Outputs, new_folder, run_recorded
from binwalker.mission.scenario import Scenario

DEMO_COLLECT = 3  # the demo's operator asks for its three bottles


def run_demo(
    out: str | Path = "runs",
    seed: int = 0,
    segmenter: str = "auto",
    policy_dir: str | None = None,
    collect: int | None = DEMO_COLLECT,
    outputs: Outputs | None = None,
    state: str = "estimator",
) -> tuple[Path, dict[str, Any], list[Path]]:
    """The built-in picnic scenario (three bottles, unloading), headless, with progress on
    stderr; writes report.json, scenario.yaml, demo.mp4 and map.png into a new run folder
    under `out` and returns that folder, the report and the files written.

    collect: the search ends once this many items are collected (0 or None: it covers the
    whole picnic area, ~150 s more of simulated time, as the benchmark suites do).
    outputs: plots, Rerun log and progress bars (its `folder` is the new run folder).
    state: what the robot knows of its own state (`run.RunOptions.state`)."""
    from binwalker.mission import scenario as scn
    from binwalker.mission.run import RunOptions, mission_config
    from binwalker.world.scene import picnic_config

    sc = scn.builtin("demo_picnic")
    if seed != 0:
        # the same layout (and area), other bottles
        sc = Scenario(f"demo_picnic_seed{seed}", sc.time_limit_s, picnic_config(seed), area=sc.area)
    run_dir = new_folder(out, "demo")
    print(f"demo: scenario {sc.name}, run folder {run_dir}", file=sys.stderr, flush=True)
    print(sc.search_area.describe(), file=sys.stderr, flush=True)
    opts = RunOptions(
        video=run_dir / "demo.mp4",
        camera_period_s=0.1,  # 10 Hz: the low end of the camera rate, for wall time
        video_render_every=2,  # third-person view at 12.5 Hz, cross-faded to 25 frames/s
        progress=True,
        segmenter=segmenter,
        policy_dir=policy_dir,
        mission=mission_config(collect),
        state=state,
    )
    outputs = Outputs() if outputs is None else outputs
    report, files = run_recorded(sc, opts, _in_folder(outputs, run_dir))
    return run_dir, report, files


def _in_folder(outputs: Outputs, folder: Path) -> Outputs:
    from dataclasses import replace

    return replace(outputs, folder=folder)
