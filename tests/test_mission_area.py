"""The area to clean: polygon geometry and validation, the default area, the search restricted
to it, coverage from the camera's frames, and items outside it in the report."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from binwalker.mission import benchmark as bm
from binwalker.mission import scenario as scn
from binwalker.mission import suites
from binwalker.mission.area import DEFAULT_MARGIN_M, Area, default_area, polygon_problem
from binwalker.mission.behaviours import Coverage, ViewPlanner
from binwalker.mission.planning import footprints
from binwalker.mission.prior_map import map_from_scene
from binwalker.mission.scoring import ItemTruth, item_reports
from binwalker.world.scene import Obstacle, Pose2D
from scenario_data import good_scenario

SQUARE = Area(((0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)))
# an L: the 3 x 3 square less its top-right 2 x 2 corner (area 5), listed clockwise
ELL = Area(((0.0, 0.0), (0.0, 3.0), (1.0, 3.0), (1.0, 1.0), (3.0, 1.0), (3.0, 0.0)))
AREA_KEY = [[-1.0, -3.0], [5.0, -3.0], [5.0, 3.0], [-1.0, 3.0]]


def test_area_of_convex_and_concave_polygons_in_either_orientation() -> None:
    assert SQUARE.m2 == pytest.approx(4.0)
    assert ELL.m2 == pytest.approx(5.0)
    assert Area(tuple(reversed(ELL.vertices))).m2 == pytest.approx(5.0)
    assert Area(((0.0, 0.0), (4.0, 0.0), (0.0, 3.0))).m2 == pytest.approx(6.0)
    assert ELL.bounds == (0.0, 3.0, 0.0, 3.0)


def test_point_in_convex_and_concave_polygons() -> None:
    assert SQUARE.contains(1.0, 1.0) and not SQUARE.contains(2.5, 1.0)
    assert SQUARE.contains(2.0, 1.0)  # the boundary counts as inside
    assert not SQUARE.contains(2.05, 1.0) and SQUARE.contains(2.05, 1.0, tolerance=0.1)
    inside = [(0.5, 0.5), (0.5, 2.5), (2.5, 0.5), (0.9, 1.2)]
    outside = [(2.0, 2.0), (1.5, 1.5), (2.5, 2.5), (-0.1, 1.0), (3.1, 0.5)]  # the notch, beyond
    for x, y in inside:
        assert ELL.contains(x, y), (x, y)
    for x, y in outside:
        assert not ELL.contains(x, y), (x, y)
    xs = np.array([p[0] for p in inside + outside])
    ys = np.array([p[1] for p in inside + outside])
    assert ELL.contains(xs, ys).tolist() == [True] * 4 + [False] * 5  # arrays too


@pytest.mark.parametrize(
    ("vertices", "expected"),
    [
        ([(0, 0), (1, 0)], "at least 3 vertices"),
        ([(0, 0), (1, 0), (1, 0), (0, 1)], "distinct vertices"),
        ([(0, 0), (2, 2), (2, 0), (0, 2)], "cross or touch"),  # a bow tie
        ([(0, 0), (1, 0), (2, 0)], "fold back"),  # collinear: no area
        ([(0, 0), (4, 0), (4, 4), (2, 0.0), (0, 4)], "cross or touch"),  # touches an edge
    ],
)
def test_polygon_problems_are_named(vertices, expected: str) -> None:
    problem = polygon_problem([(float(x), float(y)) for x, y in vertices])
    assert problem is not None and expected in problem
    assert polygon_problem(ELL.vertices) is None and polygon_problem(SQUARE.vertices) is None


@pytest.mark.parametrize(
    ("area", "field", "expected"),
    [
        ({"x": 0}, "area", "a list of at least 3 [x, y] vertices"),
        ([[0, 0], [1, 0]], "area", "at least 3 vertices"),
        ([[0, 0], [1, 0], [1]], "area[2]", "an [x, y] pair"),
        ([[0, 0], [1, 0], "1, 1"], "area[2]", "an [x, y] pair"),
        ([[0, 0], [1, "a"], [1, 1]], "area[1][1]", "a number"),
        ([[0, 0], [1, float("inf")], [1, 1]], "area[1][1]", "a finite number"),
        ([[0, 0], [1, True], [1, 1]], "area[1][1]", "a number"),
        ([[0, 0], [2, 2], [2, 0], [0, 2]], "area", "a simple polygon"),
        ([[0, 0], [1, 1], [2, 2]], "area", "fold back"),
        ([[0, 0], [1, 0], [0, 0], [0, 1]], "area", "distinct vertices"),
        ([[0, 0], [150, 0], [0, 3]], "area[1]", "within 100 m"),
        ([[-1, -1], [22, -1], [22, 3], [-1, 3]], "area[", "at most 20 m"),
    ],
)
def test_bad_areas_name_the_file_the_key_and_what_is_expected(area, field, expected) -> None:
    with pytest.raises(scn.ScenarioError) as err:
        scn.parse(good_scenario(area=area), source="site.yaml")
    msg = str(err.value)
    assert "site.yaml" in msg and f"`{field}" in msg and expected in msg, msg


def test_an_area_key_round_trips_and_litter_outside_it_is_warned_about() -> None:
    sc = scn.parse(good_scenario(area=AREA_KEY))
    assert sc.area is not None and sc.area.source == "scenario"
    assert sc.search_area.vertices == tuple(tuple(v) for v in AREA_KEY)
    assert scn.parse(yaml.safe_load(scn.dump(sc))) == sc and not sc.warnings
    data = good_scenario(area=AREA_KEY)
    data["litter"].append({"type": "can_330ml", "x": 6.0, "y": 0.0})
    (warning,) = scn.parse(data).warnings
    assert "litter[1]" in warning and "outside the area" in warning


def test_without_an_area_key_the_default_is_the_layout_grown_by_the_margin() -> None:
    sc = scn.parse(good_scenario())  # robot (0, 0), station (4, -2), a bench at (2, 2)
    assert sc.area is None and "area" not in sc.to_dict()
    a = sc.search_area
    m = DEFAULT_MARGIN_M
    assert a.source == "default" and a.bounds == pytest.approx((-m, 4 + m, -2 - m, 2 + m))
    assert a.m2 == pytest.approx((4 + 2 * m) * (4 + 2 * m))
    line = a.describe()
    assert "default" in line and f"{a.m2:.1f} m^2" in line and "\n" not in line
    world = map_from_scene(sc.scene.obstacles, sc.scene.station, sc.scene.robot)
    assert world.search_area == a


def test_the_map_reaches_beyond_a_larger_area() -> None:
    obstacles = (Obstacle("bench", 2.0, 2.0, 0.0),)
    plain = map_from_scene(obstacles, None, Pose2D())
    assert plain.bounds == map_from_scene(obstacles, None, Pose2D(), area=SQUARE).bounds
    wide = Area.rectangle((-1.0, 9.0, -1.0, 3.0), "scenario")
    b = map_from_scene(obstacles, None, Pose2D(), area=wide).bounds
    assert plain.bounds == pytest.approx((-1.5, 3.5, -1.5, 3.5))
    assert b == pytest.approx((-1.7, 9.7, -1.7, 3.7))  # the area grown by 0.7 m


def test_coverage_cells_and_viewpoints_lie_inside_a_concave_area() -> None:
    from binwalker.mission.planning import OccupancyGrid

    area = Area(((0.0, 0.0), (0.0, 6.0), (2.0, 6.0), (2.0, 2.0), (6.0, 2.0), (6.0, 0.0)))
    prints = footprints([Obstacle("bench", 4.0, 1.0, 0.0)], None)
    cov = Coverage(area, prints)
    assert cov.candidate.any()
    assert area.contains(cov.px[cov.candidate], cov.py[cov.candidate]).all()
    under = np.min([fp.signed_distance(cov.px, cov.py) for fp in prints], axis=0) <= 0
    assert under.any() and not (cov.candidate & under).any()  # under the bench: not free
    grid = OccupancyGrid(np.zeros((40, 40), bool), -1.0, -1.0, 0.2, np.full((40, 40), 9.0))
    planner = ViewPlanner(cov, grid)
    assert len(planner.nodes) > 10
    assert area.contains(planner.nodes[:, 0], planner.nodes[:, 1]).all()
    assert (
        not area.contains(5.0, 5.0)
        and not (
            (np.abs(planner.nodes[:, 0] - 5.0) < 1.0) & (np.abs(planner.nodes[:, 1] - 5.0) < 1.0)
        ).any()
    )  # nothing in the notch


def test_coverage_counts_the_cameras_frames_only() -> None:
    cov = Coverage(SQUARE, [])
    assert cov.coverage() == 0.0  # nothing seen yet
    cov.seen[:] = True  # the search giving views up counts for the search, not the coverage
    assert cov.coverage() == 0.0
    cov.mark_view(-1.0, 1.0, 0.0)
    looked = cov.view(-1.0, 1.0, 0.0) & cov.candidate
    assert 0 < looked.sum() < cov.candidate.sum()
    assert cov.coverage() == pytest.approx(looked.sum() / cov.candidate.sum())
    cov.forget(1.0, 1.0, 5.0)  # made unseen to look again: the camera saw it all the same
    assert cov.coverage() == pytest.approx(looked.sum() / cov.candidate.sum())
    assert Coverage(SQUARE, footprints([Obstacle("picnic_table", 1, 1, 0)], None)).coverage() in (
        0.0,
        None,
    )


def test_items_outside_the_area_are_scored_apart() -> None:
    from types import SimpleNamespace

    scored = SimpleNamespace(
        items=[
            ItemTruth("a", "can_330ml", np.array([1.0, 1.0, 0.03]), t_in_cabinet=5.0),
            ItemTruth("b", "can_330ml", np.array([4.0, 1.0, 0.03])),
        ]
    )
    reps = item_reports(scored, [], has_station=False, area=SQUARE)
    assert [r.in_area for r in reps] == [True, False]
    assert reps[0].failure is None and "outside the area" in (reps[1].failure or "")
    assert all(r.in_area for r in item_reports(scored, [], has_station=False))


def _report(name: str, coverage: float | None, items: list[dict]) -> dict:
    return {
        "scenario": name,
        "success": sum(i["collected"] and i["failure"] is None for i in items),
        "collected": sum(i["collected"] for i in items),
        "unloaded": 0,
        "total": len(items),
        "items_outside_area": sum(not i["in_area"] for i in items),
        "area_m2": 30.0,
        "coverage": coverage,
        "falls": 0,
        "stand_ups": 0,
        "sim_time_s": 10.0,
        "wall_time_s": 1.0,
        "final_state": "done",
        "abort_reason": None,
        "notes": [],
        "items": items,
        "transitions": [],
    }


def test_benchmark_rates_leave_out_items_outside_the_area() -> None:
    got = {"collected": True, "failure": None, "in_area": True, "cycle_time_s": 9.0}
    missed = {"collected": False, "failure": "never detected", "in_area": True}
    away = {"collected": False, "failure": "outside the area: not looked for", "in_area": False}
    for it in (missed, away):
        it["cycle_time_s"] = None
    reps = [_report("a", 0.8, [got, away]), _report("b", 0.6, [missed])]
    rows = [bm.benchmark_row(r) for r in reps]
    totals = bm.suite_totals(reps, rows, reps)  # type: ignore[arg-type]
    assert totals["items"] == 3 and totals["items_outside_area"] == 1
    assert totals["items_success_rate"] == 0.5 and totals["items_collected_rate"] == 0.5
    assert totals["coverage_mean"] == pytest.approx(0.7)
    assert rows[0]["coverage"] == 0.8 and rows[0]["items_outside_area"] == 1
    assert json.dumps(totals)


def test_every_shipped_scenario_states_an_area_holding_its_items() -> None:
    root = Path(scn.__file__).parent.parent / "scenarios"
    files = sorted(root.rglob("*.yaml"))
    assert len(files) >= 45
    for path in files:
        sc = scn.load(path)
        assert sc.area is not None and sc.area.source == "scenario", path
        for it in sc.scene.litter:
            assert sc.area.contains(it.x, it.y), (path, it)
        assert not any("outside the area" in w for w in sc.warnings), path
    for sc in suites.all_scenarios().values():
        assert sc.area is not None and all(sc.area.contains(i.x, i.y) for i in sc.scene.litter)


def test_generated_pick_scenes_state_an_area_holding_their_item() -> None:
    from binwalker.mission import pick_scenes as ps

    for seed in range(8):
        for terrain in ("flat", "rough"):
            sc = ps.pick_scenario(seed, terrain, "can_330ml")
            assert sc.area is not None and sc.area.source == "scenario"
            (it,) = sc.scene.litter
            assert sc.area.contains(it.x, it.y), sc.name
            assert scn.parse(yaml.safe_load(scn.dump(sc)), default_name=sc.name).area == sc.area


def test_default_area_of_a_layout() -> None:
    a = default_area([Obstacle("bench", 3.0, 1.0, 0.0)], Pose2D(1.0, -2.0), Pose2D(), margin=0.5)
    assert a.bounds == pytest.approx((-0.5, 3.5, -2.5, 1.5)) and a.source == "default"
    assert copy.deepcopy(a) == a


def test_an_item_outside_the_area_is_neither_looked_for_nor_picked() -> None:
    """The kinematic base double of the controller tests: the item inside the area is collected
    and unloaded; the one beyond it (0.4, 1.3), in view from inside, is never targeted, and
    every viewpoint the search walks to lies inside the area."""
    from binwalker.mission.controller import MissionController
    from binwalker.mission.state_machine import State
    from binwalker.mission.tracks import TrackStatus
    from test_mission_controller import OBSTACLES, STATION, FakeManipulator, KinematicWorld, _run

    area = Area.rectangle((-0.8, 5.3, -2.6, 0.6), "scenario")
    world = map_from_scene(OBSTACLES, STATION, Pose2D(), area=area)
    manip = FakeManipulator()
    mission = MissionController(world, manip, time_limit_s=400.0, can_walk=True)
    views = []
    visit = mission.search.visit
    mission.search.visit = lambda v: (views.append(v), visit(v))  # type: ignore[method-assign]
    kin = KinematicWorld([(1.5, 0.1), (0.4, 1.3)], Pose2D())
    _run(mission, kin, manip, 400.0)
    assert mission.state == State.DONE, mission.history[-3:]
    inside = [tr for tr in mission.tracks if area.contains(tr.p_world[0], tr.p_world[1])]
    outside = [tr for tr in mission.tracks if tr not in inside]
    assert [tr.status for tr in inside] == [TrackStatus.UNLOADED]
    assert outside and all(tr.t_targeted is None and tr.attempts == 0 for tr in outside)
    assert views and all(area.contains(v.x, v.y) for v in views)
    assert 0.5 < mission.search.coverage.coverage() <= 1.0


def test_run_prints_the_area_as_it_starts(monkeypatch, capsys) -> None:
    """`binwalker run` prints one line with the area's vertices and m^2 on stderr before the
    run (the run itself replaced here); with --json only the report is printed."""
    from binwalker.cli import main
    from binwalker.mission import outputs

    rep = {
        "scenario": "reach_bottle",
        "collected": 0,
        "total": 1,
        "unloaded": 0,
        "falls": 0,
        "stand_ups": 0,
        "sim_time_s": 1.0,
        "wall_time_s": 1.0,
        "final_state": "done",
        "abort_reason": None,
        "notes": [],
        "items": [],
        "area_m2": 20.16,
        "coverage": 0.0,
        "items_outside_area": 0,
    }
    order = []

    def fake_run(scenario, opts, out):
        order.append(capsys.readouterr().err)  # what was printed before the run
        return rep, []

    monkeypatch.setattr(outputs, "run_recorded", fake_run)
    assert main(["run", "tests/reach_bottle"]) == 0
    (line,) = order[0].splitlines()
    assert line.startswith("area (from the scenario): 4 vertices (-0.8, -2.8), (4.8, -2.8)")
    assert line.endswith("20.2 m^2")
    out, _ = capsys.readouterr()
    assert "area 20.16 m^2, coverage 0.0" in out
    assert main(["run", "tests/reach_bottle", "--json"]) == 0
    assert order[1] == "" and json.loads(capsys.readouterr().out) == rep
