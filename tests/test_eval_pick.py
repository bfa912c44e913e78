"""`binwalker eval pick`: the single-item scene generator, the figures computed from trial
records, and small real runs in the mission loop (an intact and a deliberately broken grasp)."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np
import pytest
import yaml

from binwalker.errors import UserError
from binwalker.mission import pick_eval as pe
from binwalker.mission import pick_scenes as ps
from binwalker.mission.scenario import dump, load, parse
from binwalker.world.litter import LITTER_TYPES
from binwalker.world.scene import ground_heightfield

SEEDS = range(40)


@pytest.fixture(scope="module")
def layouts() -> dict[str, list[ps.PickLayout]]:
    return {t: [ps.pick_layout(s, t) for s in SEEDS] for t in ("flat", "rough")}


# --- the scene generator ----------------------------------------------------------------------
def test_generator_is_deterministic_and_pairs_types() -> None:
    for terrain in ("flat", "rough"):
        for seed in (0, 1, 3, 6):
            a = ps.pick_scenario(seed, terrain, "can_330ml")
            ps.pick_layout.cache_clear()  # computed anew, not remembered
            assert a == ps.pick_scenario(seed, terrain, "can_330ml")
            assert dump(a) == dump(ps.pick_scenario(seed, terrain, "can_330ml"))
            b = ps.pick_scenario(seed, terrain, "cup")  # the same layout, another item
            assert a.scene.obstacles == b.scene.obstacles and a.scene.station == b.scene.station
            assert (a.scene.litter[0].x, a.scene.litter[0].y) == (
                b.scene.litter[0].x,
                b.scene.litter[0].y,
            )
            assert a.name != b.name and b.scene.litter[0].type == "cup"
    assert ps.pick_scenario(0, "flat", "cup") != ps.pick_scenario(1, "flat", "cup")


def test_generator_ranges(layouts: dict[str, list[ps.PickLayout]]) -> None:
    for lays in layouts.values():
        dist = [math.hypot(lay.item.x, lay.item.y) for lay in lays]
        bearing = [math.atan2(lay.item.y, lay.item.x) for lay in lays]
        yaw = [lay.item.yaw for lay in lays]
        assert all(ps.DISTANCE_M[0] <= d <= ps.DISTANCE_M[1] for d in dist)
        assert min(dist) < 1.0 and max(dist) > 2.5  # spread over the range
        assert all(-math.pi <= v <= math.pi for v in bearing + yaw)
        quadrants = Counter(int((b + math.pi) // (math.pi / 2)) for b in bearing)
        assert len(quadrants) == 4  # items all round the robot
        assert max(yaw) - min(yaw) > 4.0


def test_near_leg_share_and_distance(layouts: dict[str, list[ps.PickLayout]]) -> None:
    for terrain, lays in layouts.items():
        near = [lay for lay in lays if lay.condition in ("near_bench", "near_table")]
        assert len(near) == len(SEEDS) // 4  # a fixed share: seed % 4 == 1
        kinds = Counter(lay.obstacle.type for lay in near if lay.obstacle is not None)
        assert kinds == {"bench": 5, "picnic_table": 5}, terrain
        for lay in near:
            ob = lay.obstacle
            assert ob is not None
            assert ps.leg_distance(ob, lay.item.x, lay.item.y) <= ps.NEAR_LEG_M
            fp = ps.footprint_of(ob)
            assert float(fp.signed_distance(lay.item.x, lay.item.y)) >= ps.FOOTPRINT_GAP_M
            assert float(fp.signed_distance(0.0, 0.0)) >= ps.START_CLEARANCE_M
        assert all(lay.obstacle is None for lay in lays if lay not in near)


def test_slope_share_on_rough_ground(layouts: dict[str, list[ps.PickLayout]]) -> None:
    assert not any(lay.condition == "slope" for lay in layouts["flat"])
    slope = [(s, lay) for s, lay in zip(SEEDS, layouts["rough"], strict=True) if s % 4 == 3]
    assert all(lay.condition == "slope" for _, lay in slope) and len(slope) == 10
    for seed, lay in slope:
        sc = ps.pick_scenario(seed, "rough", "bottle_500ml")
        hf = ground_heightfield(sc.scene)
        assert hf is not None and sc.seed == lay.scene_seed
        assert ps.ground_grade(hf, lay.item.x, lay.item.y) >= ps.SLOPE_MIN
        assert ps.on_ramp(hf, lay.item.x, lay.item.y)
        gx, gy = ps.ground_gradient(hf, lay.item.x, lay.item.y)  # the axis down the fall line
        off = abs(math.remainder(lay.item.yaw - math.atan2(gy, gx), math.pi))
        assert off <= ps.FALL_LINE_YAW_RAD + 0.01
    opens = [lay for s, lay in zip(SEEDS, layouts["rough"], strict=True) if s % 4 != 3]
    assert (
        all(
            lay.scene_seed == s
            for s, lay in zip(SEEDS, layouts["rough"], strict=True)
            if s % 4 != 3
        )
        and opens
    )


def test_every_scene_passes_the_site_checks() -> None:
    for terrain in ("flat", "rough"):
        for seed in range(12):
            for kind in LITTER_TYPES:
                sc = ps.pick_scenario(seed, terrain, kind)
                again = parse(yaml.safe_load(dump(sc)), default_name=sc.name)  # runs check_site
                assert again.warnings == () and again == sc


def test_every_type_and_terrain_appears_in_the_jobs() -> None:
    jobs = pe.pick_jobs(range(2))
    assert {j.litter_type for j in jobs} == set(LITTER_TYPES)
    assert {j.terrain for j in jobs} == {"flat", "rough"}
    assert len(jobs) == 2 * 2 * len(LITTER_TYPES)
    with pytest.raises(ValueError, match="--type"):
        pe.pick_jobs([0], types=("banana",))
    with pytest.raises(ValueError, match="terrain"):
        ps.pick_scenario(0, "ice", "cup")
    assert {j.state for j in jobs} == {"estimator"}  # the robot's own estimate by default
    assert {j.state for j in pe.pick_jobs([0], state="truth")} == {"truth"}
    with pytest.raises(UserError, match=r"'oracle'.*estimator, truth"):
        pe.pick_jobs([0], state="oracle")


# --- the figures, from synthetic trial records ------------------------------------------------
def _rec(success: bool, attempts: int, cycle: float | None, **kw: Any) -> dict[str, Any]:
    rec = {
        "terrain": "flat",
        "type": "cup",
        "condition": "open",
        "success": success,
        "collected": success,
        "first_attempt_success": success and attempts == 1,
        "attempts": attempts,
        "drops": 0,
        "cycle_time_s": cycle,
        "failure": None if success else "missed grasp 3 times",
    }
    rec.update(kw)
    return rec


def test_summarize_computes_rates_quantiles_and_failures() -> None:
    recs = [
        _rec(True, 1, 10.0),
        _rec(True, 2, 20.0, drops=1),
        _rec(True, 1, 30.0),
        _rec(True, 1, 40.0),
        _rec(False, 3, None),
        _rec(False, 0, None, failure="never detected"),
        _rec(False, 3, None),
        _rec(False, 5, None, collected=True, failure="collected over the retry budget"),
    ]
    s = pe.summarize(recs)
    assert s["trials"] == 8
    assert s["success"] == pytest.approx(4 / 8)
    assert s["collected"] == pytest.approx(5 / 8)
    assert s["first_attempt_success"] == pytest.approx(3 / 8)
    assert s["drops"] == 1
    assert s["attempts_mean"] == pytest.approx(16 / 8)
    assert s["cycle_time_s_median"] == pytest.approx(25.0)
    assert s["cycle_time_s_p90"] == pytest.approx(float(np.percentile([10, 20, 30, 40], 90)))
    assert s["cycle_time_s_p90"] == pytest.approx(37.0)
    assert s["failures"] == {
        "missed grasp 3 times": 2,
        "collected over the retry budget": 1,
        "never detected": 1,
    }
    assert list(s) == list(pe.STAT_FIELDS)
    empty = pe.summarize([])
    assert empty["trials"] == 0 and empty["success"] is None and empty["cycle_time_s_p90"] is None


def test_aggregate_groups_by_terrain_type_and_condition() -> None:
    recs = [
        _rec(True, 1, 12.0),
        _rec(False, 3, None, type="can_330ml"),
        _rec(True, 2, 18.0, terrain="rough", condition="slope"),
    ]
    agg = pe.aggregate(recs)
    assert set(agg) == {"by_terrain", "by_condition", "overall"}
    flat = agg["by_terrain"]["flat"]
    assert flat["by_type"]["cup"]["success"] == 1.0
    assert flat["by_type"]["can_330ml"]["success"] == 0.0
    assert flat["all"]["trials"] == 2
    assert agg["by_terrain"]["rough"]["by_type"]["cup"]["cycle_time_s_median"] == 18.0
    assert agg["by_condition"]["slope"]["trials"] == 1
    assert agg["overall"] == pe.summarize(recs)


def _report(transitions: list[str], collected: bool, failure: str | None) -> dict[str, Any]:
    item = {"collected": collected, "cycle_time_s": 14.5 if collected else None}
    return {
        "items": [{**item, "failure": failure, "attempts": 1}],
        "transitions": [{"t": float(k), "from": "x", "to": s} for k, s in enumerate(transitions)],
        "final_state": "done",
        "abort_reason": None,
        "falls": 0,
        "segmenter": "gt",
        "sim_time_s": 30.0,
        "wall_time_s": 9.0,
    }


def test_trial_record_counts_attempts_drops_and_failures() -> None:
    sc = ps.pick_scenario(2, "flat", "cup")
    job = pe.PickJob(sc, "cup", "flat", 2, "open")
    grasp = ["approach", "pre-grasp", "grasp", "verify"]
    ok = pe.trial_record(job, _report([*grasp, "litter-loading", "open-gripper"], True, None))
    assert ok["success"] and ok["first_attempt_success"] and ok["attempts"] == 1
    assert ok["drops"] == 0 and ok["cycle_time_s"] == 14.5 and ok["scenario_yaml"] is None
    dropped_then_ok = [*grasp, "litter-loading", "rest-pose", *grasp, "litter-loading"]
    rec = pe.trial_record(job, _report(dropped_then_ok, True, None))
    assert rec["success"] and not rec["first_attempt_success"]
    assert rec["attempts"] == 2 and rec["drops"] == 1
    four = pe.trial_record(job, _report([*grasp] * 4 + ["litter-loading"], True, None))
    assert four["collected"] and not four["success"] and four["attempts"] == 4
    assert four["failure"] == "collected over the retry budget" and four["cycle_time_s"] is None
    lost = pe.trial_record(job, _report([*grasp, "litter-loading"], False, "not collected"))
    assert not lost["success"] and lost["drops"] == 1
    assert lost["failure"] == "lost between grasp and cabinet"
    assert load_text(lost["scenario_yaml"]) == sc
    ik = pe.trial_record(
        job, _report(["approach", "ik"], False, "IK infeasible: tool error 12.3 mm (x)")
    )
    assert ik["failure"] == "IK infeasible" and ik["attempts"] == 0
    assert pe.failure_kind("no path to the item (from 1.25, -0.50)") == "no path to the item"
    assert pe.failure_kind("stalled 2.5 m short") == "stalled N m short"
    kind = "not handled: scenario time limit reached"
    assert pe.failure_kind(kind) == kind


def load_text(text: str):
    return parse(yaml.safe_load(text), default_name="replayed")


def test_write_outputs_gives_replayable_files(tmp_path) -> None:
    sc = ps.pick_scenario(5, "rough", "bottle_500ml_crushed")
    rec = pe.trial_record(
        pe.PickJob(sc, sc.scene.litter[0].type, "rough", 5, "near_bench"),
        _report(["approach"], False, "never detected"),
    )
    result = {"failed_trials": [pe._failed(rec)], "overall": {}}
    files = pe.write_outputs(result, tmp_path / "out")
    entry = result["failed_trials"][0]
    assert entry["file"] == str(files[0]) and files[-1].name == "report.json"
    assert load(files[0]).scene == sc.scene
    assert entry["replay"] == f"binwalker run {files[0]} --collect 1 --segmenter gt"
    on_truth = pe.trial_record(
        pe.PickJob(sc, sc.scene.litter[0].type, "rough", 5, "near_bench", state="truth"),
        _report(["approach"], False, "never detected"),
    )
    assert on_truth["state"] == "truth"
    assert pe._failed(on_truth)["replay"].endswith(" --segmenter gt --state truth")


# --- the trial log and --resume ----------------------------------------------------------------
def _logged_runs(monkeypatch, stop_after: int | None = None) -> list[str]:
    """Trials as synthetic reports (odd seeds miss); with `stop_after`, the evaluation is
    interrupted (Ctrl-C) when that many trials have ended. Returns the scenarios run."""
    grasp = ["approach", "pre-grasp", "grasp", "verify", "litter-loading", "open-gripper"]
    ran: list[str] = []

    def fake_trial(job: pe.PickJob) -> dict[str, Any]:
        if stop_after is not None and len(ran) == stop_after:
            raise KeyboardInterrupt
        ran.append(job.scenario.name)
        if job.seed % 2:
            return pe.trial_record(job, _report(["approach"], False, "never detected"))
        return pe.trial_record(job, _report(grasp, True, None))

    monkeypatch.setattr(pe, "run_trial", fake_trial)
    return ran


def _eval(out, **kw: Any) -> dict[str, Any]:
    return pe.eval_pick(
        trials=4, terrains=("flat",), types=("cup", "can_330ml"), progress=False, log_dir=out, **kw
    )


def test_an_interrupted_eval_pick_keeps_its_trials_and_resumes_with_the_rest(
    monkeypatch, tmp_path
) -> None:
    import json

    _logged_runs(monkeypatch)
    whole = _eval(tmp_path / "whole")
    lines = (tmp_path / "whole" / "trials.jsonl").read_text().splitlines()
    assert json.loads(lines[0])["eval_pick"]["state"] == "estimator"
    assert [json.loads(x)["scenario"] for x in lines[1:]] == [
        r["scenario"] for r in whole["records"]
    ]
    ran = _logged_runs(monkeypatch, stop_after=3)
    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        _eval(out)
    assert len((out / "trials.jsonl").read_text().splitlines()) == 1 + 3  # header + 3 ended
    with (out / "trials.jsonl").open("a") as f:
        f.write('{"scenario": "pick_fl')  # a line cut off as the process was killed
    ran = _logged_runs(monkeypatch)
    again = _eval(out, resume=True)
    assert len(ran) == 8 - 3 and again["resumed_trials"] == 3  # only the missing ones ran
    for key in ("overall", "by_terrain", "failed_trials", "seeds"):
        assert again[key] == whole[key], key
    assert [r["scenario"] for r in again["records"]] == [r["scenario"] for r in whole["records"]]
    # a resumed run must ask for what the log measured; a new run does not overwrite one
    with pytest.raises(UserError, match=r"other options \(state 'estimator' there, 'truth'"):
        _eval(out, resume=True, state="truth")
    with pytest.raises(UserError, match="--resume continues it"):
        _eval(out)
    with pytest.raises(UserError, match="not found"):
        _eval(tmp_path / "none", resume=True)
    assert len((out / "trials.jsonl").read_text().splitlines()) == 1 + 8


# --- small real runs in the mission loop ------------------------------------------------------
# open-ground flat seeds with the item 0.6-1 m away (0.91 m ahead, 0.81 m to the right)
NEAR_SEEDS = (11, 3)
SHORT_LIMIT_S = 30.0  # enough to see, approach, grasp and load a bottle 1 m away


class _OffsetGrasp:
    """The deployed manipulator with every grasp aimed 0.12 m beside the item's estimate
    (across its axis): the jaws close on nothing."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def start_grasp(
        self, kind: str, p_world: np.ndarray, axis_world: np.ndarray | None, attempt=None
    ):
        a = np.array([1.0, 0.0]) if axis_world is None else np.asarray(axis_world[:2], float)
        a = a / max(float(np.linalg.norm(a)), 1e-9)
        shift = 0.12 * np.array([-a[1], a[0], 0.0])
        p = np.asarray(p_world, float) + shift
        return self.inner.start_grasp(kind, p, axis_world, attempt=attempt)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _broken_grasp(scene):
    from binwalker.mission.adapters import make_all

    subs = make_all(scene, seed=scene.cfg.seed)
    subs.manipulator = _OffsetGrasp(subs.manipulator)
    return subs


def _run(seeds: tuple[int, ...] = NEAR_SEEDS, **kw: Any) -> dict[str, Any]:
    return pe.eval_pick(
        seeds=seeds,
        terrains=("flat",),
        types=("bottle_500ml",),
        time_limit_s=SHORT_LIMIT_S,
        progress=False,
        **kw,
    )


def _figures_from_records(result: dict[str, Any]) -> None:
    recs = result["records"]
    assert [r["seed"] for r in recs] == result["seeds"]
    overall = result["overall"]
    assert overall["success"] == sum(r["success"] for r in recs) / len(recs)
    assert overall["attempts_mean"] == sum(r["attempts"] for r in recs) / len(recs)
    assert result["by_terrain"]["flat"]["by_type"]["bottle_500ml"]["trials"] == len(recs)
    assert [f["scenario"] for f in result["failed_trials"]] == [
        r["scenario"] for r in recs if not r["success"]
    ]
    for f in result["failed_trials"]:
        assert load_text(f["scenario_yaml"]).name == f["scenario"]


@pytest.fixture(scope="module")
def intact() -> dict[str, Any]:
    return _run()


def test_small_eval_pick_figures_come_from_the_trials(intact: dict[str, Any]) -> None:
    _figures_from_records(intact)
    assert intact["overall"]["success"] > 0
    assert all(r["attempts"] >= 1 for r in intact["records"] if r["success"])
    assert intact["seeds"] == list(NEAR_SEEDS) and intact["time_limit_s"] == SHORT_LIMIT_S


def test_broken_grasp_lowers_the_figures(intact: dict[str, Any]) -> None:
    broken = _run(seeds=NEAR_SEEDS[:1], subsystems=_broken_grasp)  # one trial shows it
    _figures_from_records(broken)
    for key in ("success", "first_attempt_success"):
        assert broken["overall"][key] < intact["overall"][key]
    assert broken["overall"]["cycle_time_s_median"] is None
    assert sum(broken["overall"]["failures"].values()) == 1
    assert broken["records"][0]["attempts"] >= 1  # it tried, and missed


# --- the command ------------------------------------------------------------------------------
def test_cli_prints_strict_json_and_writes_the_failed_scenarios(monkeypatch, tmp_path, capsys):
    import json

    from binwalker.cli import main

    sc = ps.pick_scenario(1, "flat", "cup")
    failed = pe.trial_record(
        pe.PickJob(sc, "cup", "flat", 1, "near_bench"), _report(["approach"], False, None)
    )
    asked: dict[str, Any] = {}

    def fake_eval_pick(**kw: Any) -> dict[str, Any]:
        asked.update(kw)
        return {**pe.aggregate([failed]), "failed_trials": [pe._failed(failed)]}

    monkeypatch.setattr(pe, "eval_pick", fake_eval_pick)
    out_dir = tmp_path / "picks"
    argv = ["eval", "pick", "--json", "--trials", "3", "--terrain", "flat", "--type", "cup"]
    assert main([*argv, "--seed", "7", "--jobs", "2", "--out", str(out_dir)]) == 0
    out, err = capsys.readouterr()
    result = json.loads(out)
    assert asked["trials"] == 3 and asked["seed"] == 7 and asked["jobs"] == 2
    assert asked["terrains"] == ("flat",) and asked["types"] == ("cup",) and asked["ray"] is None
    assert asked["state"] == "estimator"
    assert asked["log_dir"] == str(out_dir) and asked["resume"] is False
    assert result["overall"]["success"] == 0.0
    replay = result["failed_trials"][0]["replay"]
    assert replay.startswith("binwalker run ") and replay.endswith(" --collect 1 --segmenter gt")
    assert load(result["failed_trials"][0]["file"]).scene == sc.scene
    assert replay in err and (out_dir / "report.json").is_file()
    assert main([*argv, "--out", str(out_dir), "--resume"]) == 0 and asked["resume"] is True
    capsys.readouterr()
    assert main(["eval", "pick", "--ray", "somewhere", "--out", str(out_dir)]) == 2
    assert "--ray 'somewhere'" in capsys.readouterr().err
