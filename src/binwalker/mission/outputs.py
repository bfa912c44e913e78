"""Runs and benchmarks with their files: a run folder (report.json, the plots), the Rerun log,
progress bars.

`run_recorded(scenario, opts, Outputs(...))` runs one scenario and writes what `Outputs`
asks for; `benchmark_recorded(...)` does the same for the shipped suites. The report itself
is the one `run.run_scenario` / `benchmark.benchmark` return: the files are listed apart
(the return value's second part), never inside it.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from binwalker.mission.scenario import Scenario


@dataclass
class Outputs:
    """What a run writes besides its report.

    folder: the run folder (report.json, scenario.yaml, the plots); None: none. plots: the
    PNG plots in `folder`. rerun_file / rerun_live: a Rerun recording (FILE.rrd) / a viewer
    to stream to ("spawn" or a gRPC URL). bars: progress bars on stderr (a terminal)."""

    folder: Path | None = None
    plots: bool = True
    rerun_file: Path | None = None
    rerun_live: str | None = None
    bars: bool = False


def new_folder(parent: str | Path, prefix: str) -> Path:
    """A new run folder `parent/prefix-YYYYmmdd-HHMMSS` (a suffix when that exists)."""
    stem = Path(parent) / time.strftime(f"{prefix}-%Y%m%d-%H%M%S")
    folder, k = stem, 1
    while folder.exists():
        folder, k = stem.with_name(f"{stem.name}-{k}"), k + 1
    folder.mkdir(parents=True)
    return folder


def write_json(path: Path, value: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value, indent=2))
    return path


def run_recorded(scenario: Scenario, opts: Any, out: Outputs) -> tuple[dict[str, Any], list[Path]]:
    """Run `scenario` with `opts` (`run.RunOptions`) and write `out`'s files; returns the
    report and the files written (the video too, when `opts` asks for one)."""
    from binwalker.mission import scenario as scn
    from binwalker.mission.run import run_scenario
    from binwalker.viz.trace import RunTrace

    trace = RunTrace() if out.folder is not None and out.plots else None
    opts = dataclasses.replace(
        opts,
        trace=trace,
        rerun_file=out.rerun_file,
        rerun_live=out.rerun_live,
        progress_bar=out.bars,
        progress_total_s=scenario.time_limit_s,
    )
    report = run_scenario(scenario, opts)
    files: list[Path] = []
    if out.folder is not None:
        files.append(write_json(out.folder / "report.json", report))
        (out.folder / "scenario.yaml").write_text(scn.dump(scenario))
        files.append(out.folder / "scenario.yaml")
        if out.plots:
            from binwalker.viz import plots

            files.append(plots.run_map(out.folder / "map.png", scenario, report, trace))
    files += [p for p in (opts.video, out.rerun_file) if p is not None]
    return report, files


def benchmark_recorded(
    suites: list[str],
    limit: int | None,
    out: Outputs,
    segmenter: str = "auto",
    policy_dir: str | None = None,
    jobs: int = 1,
    ray: str | None = None,
    state: str = "estimator",
) -> tuple[dict[str, Any], list[Path]]:
    """`benchmark.benchmark` with a bar over the scenarios (`out.bars`; else one line per
    scenario as it ends) and, in `out.folder`, report.json and benchmark.png. `ray`: the Ray
    cluster to run the scenarios on (None: local processes)."""
    from binwalker.mission import scenario as scn
    from binwalker.mission.benchmark import benchmark
    from binwalker.viz import progress as pg

    total = sum(len(scn.suite(n)[: limit or None]) for n in suites)
    cycles: dict[str, list[float]] = {n: [] for n in suites}
    with pg.bar(total, "scenarios", out.bars, unit="run") as bar:

        def on_report(suite: str, sc: Scenario, rep: dict[str, Any]) -> None:
            cycles[suite] += [i["cycle_time_s"] for i in rep["items"] if i["cycle_time_s"]]
            if out.bars:  # the line `benchmark` prints without a bar, above the bar
                line = f"[{suite}] {sc.name}: {rep['success']}/{rep['total']}"
                bar.write(f"{line} (wall {rep['wall_time_s']} s)", file=sys.stderr)
            bar.update(1)

        result = benchmark(
            suites,
            limit,
            progress=not out.bars,
            segmenter=segmenter,
            policy_dir=policy_dir,
            jobs=jobs,
            on_report=on_report,
            ray=ray,
            state=state,
        )
    files: list[Path] = []
    if out.folder is not None:
        files.append(write_json(out.folder / "report.json", result))
        if out.plots:
            from binwalker.viz import plots

            files.append(plots.benchmark(out.folder / "benchmark.png", result, cycles))
    return result, files
