"""End to end with the real scene and physics, using whatever subsystems exist; the report must
say honestly which phases could not run."""

from __future__ import annotations

import itertools
import json
import math

import mujoco
import pytest

from binwalker.cli import main
from binwalker.locomotion.interface import StandingLegs
from binwalker.mission import scenario as scn
from binwalker.mission.adapters import Subsystems
from binwalker.mission.run import RunOptions, run_scenario
from binwalker.mission.scoring import Scorer
from binwalker.world.scene import build_scene


def _standing_only(scene) -> Subsystems:
    return Subsystems(
        StandingLegs(scene.model, scene.index),
        False,
        "no locomotion policy: cannot walk",
        None,
        "no manipulation layer",
        None,
        None,
        "no perception pipeline",
    )


def test_report_says_what_could_not_run() -> None:
    sc = scn.builtin("demo_picnic")
    scene = build_scene(sc.scene)
    rep = run_scenario(sc, RunOptions(subsystems=_standing_only(scene)))
    assert rep["total"] == 3 and rep["collected"] == 0 and rep["unloaded"] == 0
    assert rep["falls"] == 0 and rep["final_state"] == "done"
    assert any("cannot walk" in n for n in rep["notes"])
    assert any("no perception" in n for n in rep["notes"])
    assert all(it["failure"] == "never detected" for it in rep["items"])
    assert rep["rates_hz"] == {
        "physics": 500.0,
        "control": 50.0,
        "camera": 12.5,
        "camera_frames": 0,
    }
    for key in ("items", "unloaded", "collected", "total", "sim_time_s", "wall_time_s", "falls"):
        assert key in rep
    json.dumps(rep)


def test_scorer_counts_a_fall() -> None:
    sc = scn.builtin("demo_picnic")
    scene = build_scene(sc.scene)
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    scorer = Scorer(scene, data)
    scorer.observe(0.0, data)
    assert scorer.falls == 0
    data.qpos[scene.index.base_qpos[3:]] = (math.cos(0.7), math.sin(0.7), 0.0, 0.0)  # 80 deg roll
    mujoco.mj_forward(scene.model, data)
    scorer.observe(0.1, data)
    scorer.observe(0.2, data)
    assert scorer.falls == 1
    # a stand-up that lifts the base across the thresholds and back is the same fall ...
    upright = data.qpos.copy()
    upright[scene.index.base_qpos[3:]] = (1.0, 0.0, 0.0, 0.0)
    lying = data.qpos.copy()
    for t, q in ((0.5, upright), (0.6, lying), (1.5, upright), (2.0, lying)):
        data.qpos[:] = q
        mujoco.mj_forward(scene.model, data)
        scorer.observe(t, data)
    assert scorer.falls == 1
    # ... a fall after standing for 2 s is a new one
    for t, q in ((2.1, upright), (4.0, upright), (4.2, lying)):
        data.qpos[:] = q
        mujoco.mj_forward(scene.model, data)
        scorer.observe(t, data)
    assert scorer.falls == 2


def test_cli_run_rejects_a_bad_scenario(tmp_path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    text = scn.dump(scn.builtin("demo_picnic")).replace("terrain: flat", "terrain: lava")
    bad.write_text(text)
    assert main(["run", str(bad), "--json"]) == 2
    err = capsys.readouterr().err
    assert "terrain" in err and "flat" in err


def test_cli_benchmark_rejects_an_unknown_suite(capsys) -> None:
    assert main(["benchmark", "--suite", "easy"]) == 2
    assert "picnic" in capsys.readouterr().err
    with pytest.raises(SystemExit) as refused:  # argparse refuses the option's value
        main(["benchmark", "--suite", "picnic", "--jobs", "0"])
    assert refused.value.code == 2 and "--jobs" in capsys.readouterr().err


@pytest.mark.slow
def test_benchmark_in_two_processes_reports_every_scenario_in_order() -> None:
    from binwalker.mission.benchmark import benchmark

    out = benchmark(["reach"], limit=2, progress=False, segmenter="gt", jobs=2)["reach"]
    assert [r["scenario"] for r in out["runs"]] == ["reach_00", "reach_01"]
    assert out["scenarios"] == 2 and out["items"] == sum(r["total"] for r in out["runs"])
    for r in out["runs"]:  # no station in the reach suite: never walks there
        assert r["t_walk_to_station_s"] is None
        assert len(r["failures"]) == r["total"] - r["success"]


@pytest.mark.slow
def test_cli_run_prints_a_json_report(capsys) -> None:
    """`binwalker run --json` prints the whole report of a real run, and only that (progress
    goes nowhere with --json); the report agrees with the scenario and with itself."""
    from binwalker.mission.state_machine import TERMINAL

    sc = scn.builtin("demo_picnic")
    assert main(["run", "demo_picnic", "--json", "--time-limit", "5"]) == 1  # aborted: exit 1
    out, err = capsys.readouterr()
    rep = json.loads(out)
    assert err == ""
    assert rep["scenario"] == "demo_picnic"
    # one item per litter item of the scenario, of its types
    assert rep["total"] == len(sc.scene.litter) == len(rep["items"]) == 3
    assert sorted(i["type"] for i in rep["items"]) == sorted(it.type for it in sc.scene.litter)
    for it in rep["items"]:
        assert isinstance(it["collected"], bool) and isinstance(it["unloaded"], bool)
        assert isinstance(it["attempts"], int) and it["attempts"] >= 0
        assert it["cycle_time_s"] is None or isinstance(it["cycle_time_s"], float)
        assert it["failure"] is None or isinstance(it["failure"], str)
    assert rep["collected"] == sum(i["collected"] for i in rep["items"])
    # the scenario's area, all items inside it, and the share of its free ground seen in 5 s
    assert rep["area"] == {"source": "scenario", "vertices": sc.area.as_lists()}
    assert rep["area_m2"] == pytest.approx(sc.area.m2, abs=0.01) and rep["items_outside_area"] == 0
    assert 0.0 < rep["coverage"] < 1.0 and all(i["in_area"] for i in rep["items"])
    assert rep["unloaded"] == sum(i["unloaded"] for i in rep["items"])
    assert 0 <= rep["success"] <= rep["collected"] <= rep["total"]
    # 5 s of simulated time, cut by the time limit: aborted, as the last transition says
    assert 5.0 <= rep["sim_time_s"] <= 5.1 and rep["wall_time_s"] > 0
    assert rep["final_state"] in {s.value for s in TERMINAL}
    assert rep["final_state"] == "aborted" and rep["abort_reason"] == "scenario time limit reached"
    steps = rep["transitions"]
    assert steps and steps[0]["from"] == "search" and steps[-1]["to"] == rep["final_state"]
    for a, b in itertools.pairwise(steps):  # a chain of states, in time order
        assert a["to"] == b["from"] and 0.0 <= a["t"] <= b["t"] <= rep["sim_time_s"]
    assert all(isinstance(s["why"], str) for s in steps)
    assert isinstance(rep["falls"], int) and rep["falls"] == 0 and rep["stand_ups"] == 0
    assert rep["rates_hz"]["physics"] == 500.0 and rep["rates_hz"]["control"] == 50.0
    assert isinstance(rep["notes"], list) and rep["video"] is None
    assert isinstance(rep["locomotion"], str) and rep["segmenter"] in ("yolo", "gt", None)


def test_grasp_chain_with_real_perception_and_manipulation() -> None:
    """The item is already inside the grasp workspace: perception (ground-truth masks, noisy
    depth pipeline), the manipulation executor and the primitives collect it for real; without
    a walking policy the unloading cannot run, and the report says so."""
    pytest.importorskip("binwalker.perception.pipeline")
    pytest.importorskip("binwalker.manipulation.executor")
    from binwalker.mission.adapters import make_manipulator, make_perception

    def standing_with_arm_and_eyes(scene) -> Subsystems:
        manip, why_m = make_manipulator(scene, base_offset_bias=-0.0125)
        cam, perc, why_p = make_perception(scene, 320, 240, "gt")
        assert manip is not None and perc is not None, (why_m, why_p)
        return Subsystems(
            StandingLegs(scene.model, scene.index),
            False,
            "no locomotion policy: cannot walk",
            manip,
            "",
            cam,
            perc,
            "",
            segmenter="gt",
        )

    sc = scn.builtin("tests/reach_bottle")
    rep = run_scenario(sc, RunOptions(subsystems=standing_with_arm_and_eyes))
    item = rep["items"][0]
    assert item["collected"] and item["attempts"] == 1, rep["transitions"]
    assert 3.0 < item["cycle_time_s"] < 15.0
    assert not item["unloaded"] and item["failure"] == "still in the cabinet"
    assert rep["final_state"] == "aborted" and "cannot walk" in rep["abort_reason"]
    assert rep["falls"] == 0 and rep["segmenter"] == "gt"
    seq = [t["to"] for t in rep["transitions"]]
    assert seq[:9] == [
        "approach",
        "ik",
        "pre-grasp",
        "grasp",
        "verify",
        "litter-loading",
        "open-gripper",
        "rest-pose",
        "search",
    ]


def test_unloading_chain_beside_the_station() -> None:
    """Robot already in the unloading pose with a bottle dropped into the cabinet (test set-up):
    the unloading chain runs on the real cabinet, or the run aborts naming the primitive that
    the manipulation layer cannot produce."""
    pytest.importorskip("binwalker.manipulation.executor")
    import numpy as np

    from binwalker.manipulation.primitives import PrimitiveUnavailableError, make_primitive
    from binwalker.mission.adapters import make_manipulator
    from binwalker.mission.controller import MissionController, map_from_scene
    from binwalker.robot import constants as C

    sc = scn.builtin("tests/beside_station")
    scene = build_scene(sc.scene)
    d = mujoco.MjData(scene.model)
    _drop_a_bottle_into_the_cabinet(scene, d)
    legs = StandingLegs(scene.model, scene.index)
    legs.reset(d)
    manip, _ = make_manipulator(scene, -0.0125)
    world = map_from_scene(sc.scene.obstacles, sc.scene.station, sc.scene.robot)
    mission = MissionController(
        world,
        manip,
        time_limit_s=sc.time_limit_s,
        can_walk=False,
        walk_reason="no locomotion policy: cannot walk",
    )
    scorer = _run_carrying_the_bottle(scene, d, legs, mission, sc.time_limit_s)
    assert scorer.items[0].t_in_cabinet is not None  # the set-up worked
    try:
        make_primitive("box-reaching", np.append(C.ARM_REST_Q, 0.0))
    except PrimitiveUnavailableError:
        assert mission.state.value == "aborted" and "box-reaching" in mission.abort_reason
        return
    seq = [r.target for r in mission.history]
    assert seq[:7] == [
        "walk-to-station",
        "box-reaching",
        "close-gripper",
        "box-opening",
        "release",
        "unload-rest-pose",
        "search",
    ]
    assert scorer.items[0].in_station, "the bottle did not land in the station"


def test_item_reports_match_tracks_to_items_and_explain_failures() -> None:
    from typing import ClassVar

    import numpy as np

    from binwalker.mission.scoring import ItemTruth, item_reports
    from binwalker.mission.tracks import Track

    class FakeScorer:
        items: ClassVar[list[ItemTruth]] = [
            ItemTruth(
                "a", "bottle_500ml", np.array([1.0, 0.0, 0.03]), t_in_cabinet=20.0, in_station=True
            ),
            ItemTruth(
                "b", "can_330ml", np.array([3.0, 1.0, 0.03]), t_in_cabinet=50.0, in_cabinet_now=True
            ),
            ItemTruth("c", "bottle_500ml", np.array([4.0, -1.0, 0.03])),
            ItemTruth("d", "cup", np.array([0.0, 3.0, 0.03])),
            ItemTruth(
                "e",
                "can_330ml",
                np.array([2.0, 2.0, 0.03]),
                t_in_cabinet=70.0,
                t_left_cabinet=90.5,
                p_now=np.array([4.4, 0.1, 0.03]),
            ),
            ItemTruth(
                "f", "can_330ml", np.array([5.0, 3.0, 0.03]), t_in_cabinet=30.0, in_cabinet_now=True
            ),
            # collected and unloaded with no track near where it lay (picked up beside another
            # item, or moved before it was seen): a success, no failure
            ItemTruth(
                "g", "bottle_500ml", np.array([-3.0, 0.0, 0.03]), t_in_cabinet=80.0, in_station=True
            ),
        ]

    def track(k, p, t_targeted, attempts, failure=None):
        p = np.array(p, float)
        return Track(
            k,
            "x",
            p,
            None,
            1.0,
            2.0,
            p.copy(),
            attempts=attempts,
            failure=failure,
            t_targeted=t_targeted,
        )

    tracks = [
        track(0, [1.05, 0.02, 0.03], 12.0, 1),
        track(1, [2.9, 1.1, 0.03], 41.0, 2),
        track(2, [4.1, -1.0, 0.03], 60.0, 3, "missed grasp 3 times"),
        track(3, [2.0, 2.1, 0.03], 65.0, 1),
        track(4, [5.0, 3.05, 0.03], 99.0, 3, "missed grasp 3 times"),
    ]
    reps = item_reports(FakeScorer(), tracks, has_station=True)
    assert [r.collected for r in reps] == [True, True, False, False, True, True, True]
    assert [r.unloaded for r in reps] == [True, False, False, False, False, False, True]
    assert reps[6].failure is None and not reps[6].detected and reps[6].cycle_time_s is None
    # "f" went in at 30 s; the track matched to it was targeted at 99 s and failed: the report
    # says where the item is and gives no (negative) cycle time
    assert reps[5].failure == "still in the cabinet" and reps[5].cycle_time_s is None
    assert reps[4].failure == (
        "lost after collection: left the cabinet at t=90.5 s, rests at (4.40, 0.10, 0.03) m"
    )
    assert reps[0].cycle_time_s == 8.0 and reps[1].cycle_time_s == 9.0
    assert reps[1].failure == "still in the cabinet"
    assert reps[2].failure == "missed grasp 3 times" and reps[2].attempts == 3
    assert reps[3].failure == "never detected" and not reps[3].detected


@pytest.mark.slow
@pytest.mark.parametrize("start", [(3.4, 0.0, 0.0), (7.6, -0.6, math.pi)])
def test_the_shipped_policy_walks_to_the_station_and_unloads(start) -> None:
    """The real locomotion policy carries a bottle (dropped into the cabinet by the test) from
    a start a few metres away to the unloading pose, and the bottle lands in the station box.
    The time limit is short, so the mission goes to unload at once."""
    import dataclasses

    from binwalker.mission.adapters import make_legs, make_manipulator
    from binwalker.mission.controller import MissionConfig, MissionController, map_from_scene
    from binwalker.mission.run import _limits_from_policy
    from binwalker.world.scene import Pose2D

    pytest.importorskip("binwalker.manipulation.executor")
    base = scn.builtin("tests/beside_station")
    cfg = dataclasses.replace(base.scene, robot=Pose2D(*start), station=Pose2D(6.0, -2.2, 0.0))
    scene = build_scene(cfg)
    d = mujoco.MjData(scene.model)
    _drop_a_bottle_into_the_cabinet(scene, d)
    legs, can_walk, why = make_legs(scene)
    if not can_walk:
        pytest.skip(why)
    legs.reset(d)
    manip, _ = make_manipulator(scene, -0.0125)
    world = map_from_scene(cfg.obstacles, cfg.station, cfg.robot)
    cfg_m = _limits_from_policy(MissionConfig(), legs)  # as `binwalker run` sets them
    mission = MissionController(world, manip, time_limit_s=70.0, can_walk=True, cfg=cfg_m)
    scorer = _run_carrying_the_bottle(scene, d, legs, mission, 70.0)
    seq = [r.target for r in mission.history]
    assert seq[:2] == ["walk-to-station", "box-reaching"], mission.history[:3]
    assert mission.fall_count == 0
    assert scorer.items[0].in_station, "the bottle did not land in the station"


def _drop_a_bottle_into_the_cabinet(scene, d) -> None:
    """Reset `d` with the scene's first litter item just above the cabinet's inside (test
    set-up: the item falls in during the first steps)."""
    import numpy as np

    from binwalker.robot import constants as C

    m = scene.model
    scene.reset(d)
    mujoco.mj_forward(m, d)
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, C.CABINET_INSIDE_SITE)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, scene.litter_names[0])
    qa = m.jnt_qposadr[m.body_jntadr[body]]
    d.qpos[qa : qa + 3] = d.site_xpos[site] + np.array([0.0, 0.0, 0.1])


def _run_carrying_the_bottle(scene, d, legs, mission, t_end: float) -> Scorer:
    """Run `mission` for `t_end` s believing it carries that bottle; returns the scorer."""
    import numpy as np

    from binwalker.manipulation.sim import apply_arm_targets
    from binwalker.mission.tracks import Track, TrackStatus
    from binwalker.runtime.loop import Observer, RuntimeLoop

    tr = Track(
        0, "bottle_500ml", np.zeros(3), None, 0.0, 0.0, np.zeros(3), status=TrackStatus.LOADED
    )
    mission.tracks.append(tr)
    mission.carrying.append(tr)
    scorer = Scorer(scene, d)
    loop = RuntimeLoop(
        scene.model,
        d,
        scene.index,
        legs,
        mission,
        arm_servo=apply_arm_targets,
        observers=(Observer(0.1, lambda t, dd, lp: scorer.observe(t, dd)),),
        ground_z=scene.ground_height,
    )
    loop.run(t_end)
    return scorer


def test_cycle_phases_are_the_picking_states_time_per_item_collected() -> None:
    from binwalker.mission.scoring import cycle_phases

    tr = [
        {"t": 0.0, "to": "search"},
        {"t": 2.0, "to": "approach"},
        {"t": 6.0, "to": "ik"},
        {"t": 6.0, "to": "pre-grasp"},
        {"t": 8.0, "to": "grasp"},
        {"t": 9.0, "to": "verify"},
        {"t": 10.0, "to": "retreat"},  # a miss: retried
        {"t": 11.0, "to": "approach"},
        {"t": 13.0, "to": "litter-loading"},
        {"t": 17.0, "to": "open-gripper"},
        {"t": 18.0, "to": "rest-pose"},
    ]
    ph = cycle_phases(tr, 20.0, collected=2)
    assert ph["approach"] == 3.0 and ph["pre-grasp"] == 1.0 and ph["retreat"] == 0.5
    assert ph["litter-loading"] == 2.0 and ph["open-gripper"] == 0.5 and ph["ik"] == 0.0
    assert "search" not in ph and "rest-pose" not in ph
    assert cycle_phases(tr, 20.0, collected=0) is None
