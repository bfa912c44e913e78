"""Picking measured in the mission loop: `binwalker eval pick`.

Each trial runs one generated single-item scene (`pick_scenes.pick_scenario`) through the
whole mission with the deployed subsystems (perception's estimate, the approach, IK, the
grasp, its check, the loading), the search ending once one item is collected
(`MissionConfig.collecting(1)`). A trial measures up to the item inside the cabinet, as the
simulator's ground truth scores it (`scoring.Scorer`); the walk to the station and the
unloading that follow, until the scene's time limit, are not part of it.

Per trial (`trial_record`), from the run report:

- `attempts`: grasp attempts in the run (entries into pre-grasp; one item in the scene, so
  they were all at it, or at a false detection). The mission's budget is
  `GraspConfig.max_attempts` per track, but an item pushed out of its track's gate by a
  missed grasp is seen again as a new track and tried again.
- `collected`: the item entered the cabinet within the time limit, after any number of
  attempts; `success`: collected within the retry budget (at most `max_attempts` attempts).
- `first_attempt_success`: success with one attempt and no drop.
- `drops`: grasps verified as holding (entries into litter-loading) after which the item did
  not reach the cabinet: lost in the lift or the carry, or released beside the cabinet.
- `attempts_detail` / `revisited`: the item's per-attempt plans and outcomes and whether it
  was revisited, from the run report (`scoring.ItemReport`).
- `cycle_time_s`: from choosing the item as target to the item inside the cabinet [s of
  simulated time] (None when the item was collected under no track of its own).
- `failure` / `failure_detail`: why a failed trial failed (the item's failure in the report,
  or the run's end), as a category (`failure_kind`) and in full.

`summarize` turns trial records into the figures (pure: rates, means, median and 90th
percentile of the cycle times); `eval_pick` runs the trials and groups them by terrain and
type, by condition and overall. The scenario YAML of every failed trial comes back with the
result (`failed_trials`); `write_outputs` writes them for `binwalker run FILE --collect 1`.
With an output folder, each record is also logged as its trial ends (`pick_log`), and a
resumed evaluation runs only the trials missing there.
"""

from __future__ import annotations

import math
import re
import sys
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from binwalker.estimation.onboard import check_state_source
from binwalker.mission.config import GraspConfig
from binwalker.mission.pick_log import LOG_NAME, TrialLog
from binwalker.mission.pick_scenes import PICK_TIME_LIMIT_S, condition_of, pick_scenario
from binwalker.mission.scenario import Scenario, dump
from binwalker.world.litter import LITTER_TYPES
from binwalker.world.terrain import TERRAINS

COLLECT = 1  # the search ends once this many items are collected
RETRY_BUDGET = GraspConfig().max_attempts  # grasp attempts per item
REPLAY = "binwalker run {file} --collect 1"  # how a failed trial's scenario file is replayed
STAT_FIELDS = (
    "trials",
    "first_attempt_success",
    "success",
    "collected",
    "drops",
    "attempts_mean",
    "cycle_time_s_median",
    "cycle_time_s_p90",
    "failures",
)


@dataclass(frozen=True)
class PickJob:
    """One trial: its scene, the condition the generator gave it, and how to run it.
    `subsystems`: a factory scene -> `adapters.Subsystems` replacing the deployed ones (an
    ablation or a test's broken grasp; a module-level function when trials run in workers)."""

    scenario: Scenario
    litter_type: str
    terrain: str
    seed: int
    condition: str
    segmenter: str = "auto"
    policy_dir: str | None = None
    subsystems: Callable[[Any], Any] | None = None
    state: str = "estimator"  # what the robot knows of itself (`RunOptions.state`)


def pick_jobs(
    seeds: Sequence[int],
    terrains: Sequence[str] = TERRAINS,
    types: Sequence[str] = LITTER_TYPES,
    time_limit_s: float = PICK_TIME_LIMIT_S,
    segmenter: str = "auto",
    policy_dir: str | None = None,
    subsystems: Callable[[Any], Any] | None = None,
    state: str = "estimator",
) -> list[PickJob]:
    """The trials of every seed for every terrain and litter type (terrain, then type, then
    seed order)."""
    for t in terrains:
        if t not in TERRAINS:
            raise ValueError(f"--terrain {t!r} unknown; expected one of {list(TERRAINS)}")
    for ty in types:
        if ty not in LITTER_TYPES:
            raise ValueError(f"--type {ty!r} unknown; expected one of {list(LITTER_TYPES)}")
    check_state_source(state)
    return [
        PickJob(
            pick_scenario(s, t, ty, time_limit_s),
            ty,
            t,
            s,
            condition_of(s, t),
            segmenter,
            policy_dir,
            subsystems,
            state,
        )
        for t in terrains
        for ty in types
        for s in seeds
    ]


def run_trial(job: PickJob) -> dict[str, Any]:
    """Run one trial and return its record (a top-level function: it runs in workers too)."""
    from binwalker.mission.config import MissionConfig
    from binwalker.mission.run import RunOptions, run_scenario

    opts = RunOptions(
        segmenter=job.segmenter,
        policy_dir=job.policy_dir,
        mission=MissionConfig.collecting(COLLECT),
        subsystems=job.subsystems,
        state=job.state,
    )
    return trial_record(job, run_scenario(job.scenario, opts))


def _entries(report: dict[str, Any], state: str) -> int:
    return sum(1 for h in report["transitions"] if h["to"] == state)


def trial_record(job: PickJob, report: dict[str, Any]) -> dict[str, Any]:
    """A trial's figures from its run report (see the module docstring)."""
    item = report["items"][0]
    collected = bool(item["collected"])
    attempts = _entries(report, "pre-grasp")
    success = collected and attempts <= RETRY_BUDGET
    drops = max(_entries(report, "litter-loading") - int(collected), 0)
    detail = kind = None
    if collected and not success:
        detail = f"collected after {attempts} attempts (retry budget {RETRY_BUDGET})"
        kind = "collected over the retry budget"
    elif not collected:
        detail = _failure_detail(report, drops)
        kind = failure_kind(detail)
    it = job.scenario.scene.litter[0]
    return {
        "scenario": job.scenario.name,
        "type": job.litter_type,
        "terrain": job.terrain,
        "seed": job.seed,
        "condition": job.condition,
        "distance_m": round(math.hypot(it.x, it.y), 3),
        "collected": collected,
        "success": success,
        "first_attempt_success": success and attempts == 1 and drops == 0,
        "attempts": attempts,
        "drops": drops,
        "cycle_time_s": item["cycle_time_s"] if success else None,
        "failure": kind,
        "failure_detail": detail,
        "final_state": report["final_state"],
        "state": job.state,
        "falls": report["falls"],
        "segmenter": report["segmenter"],
        "policy_dir": job.policy_dir,
        "sim_time_s": report["sim_time_s"],
        "wall_time_s": report["wall_time_s"],
        "scenario_yaml": None if success else dump(job.scenario),
        # each attempt's plan and outcome on the item, and whether it was revisited
        "attempts_detail": list(item.get("attempts_detail", [])),
        "revisited": bool(item.get("revisited", False)),
    }


def _failure_detail(report: dict[str, Any], drops: int) -> str:
    """Why the item of a failed trial was not collected."""
    if report["final_state"] in ("unstable", "interrupted"):
        return f"run {report['final_state']}: {report['abort_reason']}"
    failure = report["items"][0]["failure"] or "not collected"
    if failure == "not collected" and drops:
        return "lost between grasp and cabinet"
    return failure


def failure_kind(detail: str | None) -> str | None:
    """A failure's category for counting: the detail without what varies from run to run
    (parenthesised remarks, numbers with decimals, the text after `IK infeasible:`)."""
    if detail is None:
        return None
    text = re.sub(r"\s*\([^)]*\)", "", detail)
    text = re.sub(r"-?\d+\.\d+", "N", text)
    if text.startswith("IK infeasible"):
        return "IK infeasible"
    return text.strip()


def _quantile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    return round(float(np.percentile(np.asarray(values, float), q)), 3)


def summarize(records: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """The figures of a group of trial records: first-attempt success, success and collected
    rates, drops (count), mean attempts over all trials, median and 90th percentile (linear
    interpolation) of the successful trials' cycle times [s], failures (trials without
    success) counted by category, most frequent first. Rates and means are None for no
    trials."""
    recs = list(records)
    n = len(recs)
    cycles = [r["cycle_time_s"] for r in recs if r["success"] and r["cycle_time_s"] is not None]
    kinds = Counter(r["failure"] for r in recs if not r["success"])
    return {
        "trials": n,
        "first_attempt_success": sum(r["first_attempt_success"] for r in recs) / n if n else None,
        "success": sum(r["success"] for r in recs) / n if n else None,
        "collected": sum(r["collected"] for r in recs) / n if n else None,
        "drops": sum(r["drops"] for r in recs),
        "attempts_mean": sum(r["attempts"] for r in recs) / n if n else None,
        "cycle_time_s_median": _quantile(cycles, 50),
        "cycle_time_s_p90": _quantile(cycles, 90),
        "failures": dict(sorted(kinds.items(), key=lambda kv: (-kv[1], str(kv[0])))),
    }


def aggregate(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Trial records grouped: `by_terrain` -> terrain -> `by_type` -> type -> figures (and
    `all`: the terrain's trials), `by_condition` -> condition -> figures, `overall`."""
    by_terrain: dict[str, Any] = {}
    for t in dict.fromkeys(r["terrain"] for r in records):
        rows = [r for r in records if r["terrain"] == t]
        types = dict.fromkeys(r["type"] for r in rows)
        by_terrain[t] = {
            "by_type": {ty: summarize(r for r in rows if r["type"] == ty) for ty in types},
            "all": summarize(rows),
        }
    conditions = dict.fromkeys(r["condition"] for r in records)
    return {
        "by_terrain": by_terrain,
        "by_condition": {
            c: summarize(r for r in records if r["condition"] == c) for c in conditions
        },
        "overall": summarize(records),
    }


def eval_pick(
    trials: int = 40,
    terrains: Sequence[str] = TERRAINS,
    types: Sequence[str] = LITTER_TYPES,
    seed: int = 0,
    jobs: int = 1,
    ray: str | None = None,
    seeds: Sequence[int] | None = None,
    progress: bool = True,
    log_dir: str | Path | None = None,
    resume: bool = False,
    **job_options: Any,
) -> dict[str, Any]:
    """Run `trials` trials (seeds `seed` .. `seed + trials - 1`, or `seeds`) per terrain and
    litter type through the executor (`runtime.executor.map_jobs`: `jobs` local processes, or
    Ray) and aggregate them. `job_options`: `pick_jobs`' time_limit_s, segmenter, policy_dir,
    subsystems, state. `progress`: one line per trial on stderr as it ends. `log_dir`: each
    trial's record goes to its trial log (`pick_log`) as it ends; `resume`: the trials that
    log holds are not run again."""
    from binwalker.runtime.executor import map_jobs

    if trials < 1:
        raise ValueError(f"--trials must be >= 1, got {trials}")
    seed_list = list(range(seed, seed + trials)) if seeds is None else list(seeds)
    jobs_list = pick_jobs(seed_list, terrains, types, **job_options)
    log = None
    if log_dir is not None:
        j0 = jobs_list[0]
        options = {
            "time_limit_s": j0.scenario.time_limit_s,
            "segmenter": j0.segmenter,
            "state": j0.state,
            "policy_dir": j0.policy_dir,
        }
        log = TrialLog(Path(log_dir) / LOG_NAME, options, resume)
    done = {} if log is None else dict(log.done)
    todo = [j for j in jobs_list if j.scenario.name not in done]
    for rec in map_jobs(run_trial, todo, jobs=jobs, ray=ray):
        if log is not None:
            log.add(rec)
        done[rec["scenario"]] = rec
        if progress:
            print(trial_line(rec), file=sys.stderr, flush=True)
    records = [done[j.scenario.name] for j in jobs_list]
    result = {
        "trials_per_type": len(seed_list),
        "seeds": seed_list,
        "time_limit_s": jobs_list[0].scenario.time_limit_s,
        "collect": COLLECT,
        "segmenter": sorted({str(r["segmenter"]) for r in records}),
        "state": jobs_list[0].state,
        **aggregate(records),
        "failed_trials": [_failed(r) for r in records if not r["success"]],
        "records": [{k: v for k, v in r.items() if k != "scenario_yaml"} for r in records],
        "wall_time_s": round(sum(r["wall_time_s"] for r in records), 1),
        "resumed_trials": len(jobs_list) - len(todo),
    }
    return result


def _failed(rec: dict[str, Any]) -> dict[str, Any]:
    """A failed trial's entry: what failed, its scenario YAML, where it is written (`file`,
    None until `write_outputs`) and the command replaying it (`replay`)."""
    keys = ("scenario", "type", "terrain", "seed", "condition", "failure", "failure_detail")
    flags = " --segmenter gt" if rec["segmenter"] == "gt" else ""
    if rec["state"] != "estimator":
        flags += f" --state {rec['state']}"
    if rec["policy_dir"] is not None:
        flags += f" --policy {rec['policy_dir']}"
    return {
        **{k: rec[k] for k in keys},
        "scenario_yaml": rec["scenario_yaml"],
        "file": None,
        "replay": REPLAY + flags,
    }


def trial_line(rec: dict[str, Any]) -> str:
    """One trial's progress line."""
    head = f"[pick] {rec['scenario']} ({rec['condition']}, {rec['distance_m']:.2f} m):"
    if rec["success"]:
        return (
            f"{head} ok, {rec['attempts']} attempt(s), cycle {rec['cycle_time_s']} s "
            f"(wall {rec['wall_time_s']} s)"
        )
    return f"{head} FAILED: {rec['failure_detail']} (wall {rec['wall_time_s']} s)"


def write_outputs(result: dict[str, Any], out_dir: str | Path) -> list[Path]:
    """Write each failed trial's scenario (`out_dir/NAME.yaml`, filling its `file` and
    `replay` in `result`) and the result itself (`out_dir/report.json`); returns the paths."""
    import json

    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for f in result["failed_trials"]:
        path = folder / f"{f['scenario']}.yaml"
        path.write_text(f["scenario_yaml"])
        f["file"] = str(path)
        f["replay"] = f["replay"].replace("{file}", str(path))
        paths.append(path)
    report = folder / "report.json"
    report.write_text(json.dumps(result, indent=2))
    return [*paths, report]


def pick_table(result: dict[str, Any]) -> str:
    """The figures as a text table (one row per terrain and type, then overall) and the
    failed trials with their replay commands."""
    cols = f"{'n':>3} {'first':>6} {'succ':>6} {'coll':>6} {'drops':>5} {'att':>5}"
    lines = [f"{'terrain':<7} {'type':<21} {cols} {'cyc50':>6} {'cyc90':>6}  failures"]

    def f(v: float | None, spec: str) -> str:
        width = int(spec.split(".")[0])
        return "-".rjust(width) if v is None else format(v, spec)

    def row(terrain: str, kind: str, s: dict[str, Any]) -> str:
        fails = ", ".join(f"{k} x{v}" for k, v in s["failures"].items())
        rates = " ".join(f(s[k], "6.3f") for k in ("first_attempt_success", "success", "collected"))
        return (
            f"{terrain:<7} {kind:<21} {s['trials']:>3} {rates} {s['drops']:>5} "
            f"{f(s['attempts_mean'], '5.2f')} {f(s['cycle_time_s_median'], '6.1f')} "
            f"{f(s['cycle_time_s_p90'], '6.1f')}  {fails}"
        )

    for t, block in result["by_terrain"].items():
        lines += [row(t, ty, s) for ty, s in block["by_type"].items()]
    lines.append(row("all", "", result["overall"]))
    for fl in result["failed_trials"]:
        replay = fl["replay"] if fl["file"] else "(scenario not written)"
        lines.append(f"failed: {fl['scenario']}: {fl['failure_detail']}; replay: {replay}")
    return "\n".join(lines)
