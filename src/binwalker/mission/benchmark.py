"""The shipped scenario suites run end to end and scored: `benchmark(["picnic", "hard"])`."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from typing import Any

from binwalker.mission.scenario import SUITES, Scenario

# one benchmark job: the scenario, the segmenter name, the locomotion policy folder (or None)
Job = tuple[Scenario, str, str | None, str]  # scenario, segmenter, policy folder, state

# the report fields copied into a benchmark row, in this order
ROW_FIELDS = (
    "scenario",
    "success",
    "collected",
    "unloaded",
    "total",
    "items_outside_area",
    "area_m2",
    "coverage",
    "falls",
    "stand_ups",
    "sim_time_s",
    "wall_time_s",
    "final_state",
    "abort_reason",
)


def check_suites(suite: str | None, limit: int | None, jobs: int) -> list[str]:
    """The suites to run for a `--suite` choice (None: all); ValueError names the bad argument."""
    names = list(SUITES) if suite is None else [suite]
    for n in names:
        if n not in SUITES:
            raise ValueError(f"--suite {n!r} unknown; expected one of {list(SUITES)}")
    if limit is not None and limit <= 0:
        raise ValueError("--limit must be a positive number of scenarios")
    if jobs <= 0:
        raise ValueError("--jobs must be a positive number of processes")
    return names


def run_one(job: Job) -> dict[str, Any]:
    """One benchmark scenario (a top-level function: it runs in worker processes too)."""
    from binwalker.mission.run import RunOptions, run_scenario

    sc, segmenter, policy_dir, state = job
    return run_scenario(sc, RunOptions(segmenter=segmenter, policy_dir=policy_dir, state=state))


def reports(jobs: list[Job], n_jobs: int, ray: str | None = None) -> Iterator[dict[str, Any]]:
    """Scenario reports in order, from `n_jobs` worker processes (1: in this process), or
    from the Ray cluster at `ray` (`runtime.executor.map_jobs`)."""
    from binwalker.runtime.executor import map_jobs

    yield from map_jobs(run_one, jobs, jobs=n_jobs, ray=ray)


def benchmark_row(rep: dict[str, Any]) -> dict[str, Any]:
    """One scenario's row of the benchmark: the report's headline fields, why the items that
    did not reach the station failed, and when unloading began."""
    row = {k: rep[k] for k in ROW_FIELDS}
    row["failures"] = [i["failure"] for i in rep["items"] if i.get("failure")]
    starts = [h["t"] for h in rep["transitions"] if h["to"] == "walk-to-station"]
    row["t_walk_to_station_s"] = starts[0] if starts else None
    row["state"] = rep.get("state")
    row["estimation"] = rep.get("estimation")
    row["cycle_phases_s"] = rep.get("cycle_phases_s")
    return row


def phases_totals(reps: list[dict[str, Any]]) -> dict[str, float] | None:
    """A suite's picking time per item collected in each phase [s]: the runs' `cycle_phases_s`
    weighted by their items collected (None: nothing collected)."""
    runs = [(rep["cycle_phases_s"], rep["collected"]) for rep in reps if rep.get("cycle_phases_s")]
    n = sum(c for _, c in runs)
    if not n:
        return None
    return {k: round(sum(p[k] * c for p, c in runs) / n, 2) for k in runs[0][0]}


def estimation_totals(reps: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Over a suite's runs on the estimator: the largest final and overall position error
    [m], the largest final yaw error [deg] and the tag fixes (None: no run on it)."""
    ests = [rep["estimation"] for rep in reps if rep.get("estimation")]
    if not ests:
        return None
    return {
        "position_error_m_final_max": max(e["position_error_m_final"] for e in ests),
        "position_error_m_max": max(e["position_error_m_max"] for e in ests),
        "yaw_error_deg_final_max": max(abs(e["yaw_error_deg_final"]) for e in ests),
        "tag_fixes": sum(e["tag_fixes"] for e in ests),
    }


def suite_totals(
    scenarios: list[Scenario], rows: list[dict[str, Any]], reps: list[dict[str, Any]]
) -> dict[str, Any]:
    """A suite's summary from its scenarios' reports (`rows`: their benchmark rows). The rates
    count the items placed inside the area to clean only (`items_outside_area` are not
    looked for); `coverage_mean` is the mean of the runs' `coverage`."""
    outside = [i for rep in reps for i in rep["items"] if not i.get("in_area", True)]
    out_success = sum(bool(i["collected"]) and i["failure"] is None for i in outside)
    success = sum(rep["success"] for rep in reps) - out_success
    collected = sum(rep["collected"] for rep in reps) - sum(bool(i["collected"]) for i in outside)
    total = sum(rep["total"] for rep in reps) - len(outside)
    covered = [rep["coverage"] for rep in reps if rep["coverage"] is not None]
    cycles = [
        i["cycle_time_s"] for rep in reps for i in rep["items"] if i["cycle_time_s"] is not None
    ]
    wall = sim = 0.0
    for rep in reps:  # added one by one (sum() of floats rounds differently from 3.12)
        wall += rep["wall_time_s"]
        sim += rep["sim_time_s"]
    notes = {note for rep in reps for note in rep["notes"]}
    return {
        "scenarios": len(scenarios),
        "items": total + len(outside),
        "items_outside_area": len(outside),
        "items_success_rate": success / total if total else None,
        "items_collected_rate": collected / total if total else None,
        "coverage_mean": round(sum(covered) / len(covered), 4) if covered else None,
        "cycle_time_s_mean": sum(cycles) / len(cycles) if cycles else None,
        "cycle_phases_s": phases_totals(reps),
        "falls": sum(rep["falls"] for rep in reps),
        "stand_ups": sum(rep["stand_ups"] for rep in reps),
        "sim_time_s": round(sim, 1),
        "wall_time_s": round(wall, 1),
        "notes": sorted(notes),
        "state": reps[0].get("state") if reps else None,
        "estimation": estimation_totals(reps),
        "runs": rows,
    }


def benchmark(
    suite_names: list[str],
    limit: int | None = None,
    progress: bool = True,
    segmenter: str = "auto",
    policy_dir: str | None = None,
    jobs: int = 1,
    on_report: Callable[[str, Scenario, dict[str, Any]], None] | None = None,
    ray: str | None = None,
    state: str = "estimator",
) -> dict[str, Any]:
    """Run the shipped suites; per suite: items_success_rate (collected and unloaded, of the
    items inside the area to clean), cycle_time_s_mean, coverage_mean, scenarios, plus totals
    and one row per scenario (with its area_m2, coverage, items_outside_area). `jobs` scenarios run
    at a time, each in its own process (simulated time is unaffected; wall times per
    scenario grow when the processes share cores). `progress`: one line per scenario on
    stderr as it ends; `on_report(suite, scenario, report)` is called then too. `ray`: run
    the scenarios on that Ray cluster instead (`runtime.executor.map_jobs`; the same
    reports). `state`: what the robot knows of its own state (`run.RunOptions.state`)."""
    from binwalker.mission import scenario as scn

    out: dict[str, Any] = {}
    for name in suite_names:
        scenarios = scn.suite(name)[: limit or None]
        rows, reps = [], []
        suite_jobs = [(sc, segmenter, policy_dir, state) for sc in scenarios]
        # the local pool is `reports(jobs, n)`, as test doubles of `reports` take it
        reps_in_order = reports(suite_jobs, jobs, ray)
        for sc, rep in zip(scenarios, reps_in_order, strict=True):
            reps.append(rep)
            rows.append(benchmark_row(rep))
            if on_report is not None:
                on_report(name, sc, rep)
            if progress:
                print(
                    f"[{name}] {sc.name}: {rep['success']}/{rep['total']} "
                    f"(wall {rep['wall_time_s']} s)",
                    file=sys.stderr,
                    flush=True,
                )
        out[name] = suite_totals(scenarios, rows, reps)
    return out
