"""The mission controller against test doubles: a kinematic base that integrates the commanded
twist, a perception double that reports items inside a camera-like field of view, and a
manipulation double. These test the mission's logic (search, approach, grasp chain, retries,
unloading, honest failure), not the physics."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

from binwalker.mission import state_machine as sm
from binwalker.mission.area import Area
from binwalker.mission.behaviours import View
from binwalker.mission.config import (
    ApproachConfig,
    CommandConfig,
    MissionConfig,
    NavigationConfig,
    SearchConfig,
)
from binwalker.mission.controller import MissionController, map_from_scene
from binwalker.mission.interfaces import GRASP_PHASES, ArmGoal, ArmMotion, ItemEstimate, Proprio
from binwalker.mission.planning import in_frame
from binwalker.mission.prior_map import MapInfo
from binwalker.mission.state_machine import State
from binwalker.mission.tracks import Track, TrackStatus
from binwalker.robot import constants as C
from binwalker.world.scene import Obstacle, Pose2D

S = State


def _linear(name: str, a: ArmGoal, b: ArmGoal, g0: float, g1: float, T: float = 0.6):
    def sample(t: float):
        s = min(max(t / T, 0.0), 1.0)
        return (
            a.q_arm + s * (b.q_arm - a.q_arm),
            g0 + s * (g1 - g0),
            a.height + s * (b.height - a.height),
            a.pitch + s * (b.pitch - a.pitch),
        )

    return ArmMotion(name, T, sample)


class FakeSession:
    """Steps through the grasp phases, 0.6 s each; plans from the item's base-frame position."""

    def __init__(self, owner: FakeManipulator, p_world: np.ndarray) -> None:
        self.owner, self.p_world = owner, p_world
        self.lost_at = p_world  # a dropped item falls back onto its spot (the world's)
        self.phase, self.failure, self.failure_kind = "ik", "", ""
        self.gripper = C.GRIPPER_Q_CLOSED
        self.t_phase = 0.0

    def _fail(self, kind: str, why: str) -> None:
        self.phase, self.failure_kind, self.failure = "failed", kind, why

    def update(self, dt: float, pr: Proprio) -> ArmGoal:
        if self.phase == "ik":
            p = pr.world_to_base(self.p_world)
            self.owner.calls.append("ik")
            if not 0.55 <= p[0] <= 0.78 or abs(p[1]) > 0.1:
                self._fail("ik", "out_of_reach")
            else:
                self.phase = "pre-grasp"
            return ArmGoal(C.ARM_REST_Q.copy())
        if self.phase in ("failed", "done"):
            return ArmGoal(C.ARM_REST_Q.copy())
        self.t_phase += dt
        if self.t_phase >= 0.6:
            self.t_phase = 0.0
            self.owner.calls.append(self.phase)
            if self.phase == "verify" and self.owner.misses > 0:
                self.owner.misses -= 1
                self._fail("missed", "grasp failed: gripper closed on air")
                return ArmGoal(C.ARM_REST_Q.copy())
            if self.phase == "litter-loading" and self.owner.drops > 0:
                self.owner.drops -= 1
                self._fail("dropped", "item lost while loading")
                return ArmGoal(C.ARM_REST_Q.copy())
            self.phase = GRASP_PHASES[GRASP_PHASES.index(self.phase) + 1]
        return ArmGoal(C.ARM_REST_Q + 0.1, -0.05, 0.1)


class FakeManipulator:
    def __init__(self, misses: int = 0, drops: int = 0) -> None:
        self.misses, self.drops = misses, drops
        self.calls: list[str] = []
        self.plans: list = []  # the attempt plan of each grasp session

    def start_grasp(self, kind: str, p_world: np.ndarray, axis_world, attempt=None) -> FakeSession:
        self.plans.append(attempt)
        return FakeSession(self, p_world)

    def primitive(self, name: str, start: ArmGoal, gripper: float) -> ArmMotion:
        self.calls.append(name)
        end = ArmGoal(C.ARM_REST_Q) if name == "rest-pose" else start
        g1 = {"open-gripper": C.GRIPPER_Q_OPEN, "close-gripper": C.GRIPPER_Q_CLOSED}.get(
            name, gripper
        )
        return _linear(name, start, end, gripper, g1)


class KinematicWorld:
    """Integrates the commanded twist; reports items in a 55 deg, 0.5-2.3 m field of view."""

    def __init__(self, items: list[tuple[float, float]], pose: Pose2D) -> None:
        self.items = [np.array([x, y, 0.0325]) for x, y in items]
        self.gone = [False] * len(items)
        self.x, self.y, self.yaw, self.t = pose.x, pose.y, pose.yaw, 0.0
        self.rng = np.random.default_rng(0)

    def proprio(self) -> Proprio:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return Proprio(
            self.t,
            np.array([self.x, self.y, 0.34]),
            self.yaw,
            0.0,
            0.0,
            C.ARM_REST_Q.copy(),
            0.0,
            R,
        )

    def detections(self, pr: Proprio) -> list[ItemEstimate]:
        out = []
        for k, p in enumerate(self.items):
            if self.gone[k]:
                continue
            pb = pr.world_to_base(p)
            if 0.5 <= pb[0] <= 2.3 and abs(math.atan2(pb[1], pb[0])) < math.radians(27):
                noisy = pb + self.rng.normal(0, 0.005, 3)
                out.append(ItemEstimate("bottle_500ml", noisy, np.array([0.0, 1.0, 0.0]), 0.9))
        return out

    def step(self, twist_vx: float, vy: float, wz: float, dt: float = 0.02) -> None:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        self.x += dt * (c * twist_vx - s * vy)
        self.y += dt * (s * twist_vx + c * vy)
        self.yaw += dt * wz
        self.t += dt


def _run(
    mission: MissionController,
    world: KinematicWorld,
    manip: FakeManipulator | None,
    t_end: float,
    until: Callable[[], bool] | None = None,
):
    """Tick the mission on the kinematic world until `t_end`, the end of the mission, or
    `until()` (checked after each step)."""
    k = 0
    while world.t < t_end and not mission.finished and not (until is not None and until()):
        pr = world.proprio()
        if k % 4 == 0 and mission.wants_perception:
            mission.on_detections(pr, None, world.detections(pr))
        act = mission.tick(pr)
        # an item disappears from view once it is loaded (it is in the cabinet)
        if mission.state == S.OPEN_GRIPPER and manip is not None:
            for tr in mission.tracks:
                if tr is mission.target:
                    j = int(
                        np.argmin([np.linalg.norm(p[:2] - tr.p_world[:2]) for p in world.items])
                    )
                    world.gone[j] = True
        world.step(act.base.vx, act.base.vy, act.base.wz)
        k += 1


OBSTACLES = (Obstacle("bench", 2.0, 1.2, 0.0), Obstacle("picnic_table", 2.6, -1.8, 0.0))
STATION = Pose2D(4.5, 0.8, 0.0)


# the items of the tests below (one at y 2.2, beyond the default area's y 2.0) in the area
ITEMS_AREA = Area.rectangle((-0.8, 5.3, -2.6, 2.6), "scenario")


def _mission(
    manip, can_walk=True, time_limit=400.0, area: Area | None = None, **kw
) -> MissionController:
    world = map_from_scene(OBSTACLES, STATION, Pose2D(), area=area)
    return MissionController(
        world,
        manip,
        time_limit_s=time_limit,
        can_walk=can_walk,
        walk_reason="no locomotion policy: cannot walk",
        **kw,
    )


def _carrying_one(
    world: MapInfo, start: Pose2D, **sections: object
) -> tuple[MissionController, KinematicWorld]:
    """A mission asked for one item (`collect_count` 1, other config `sections` as given)
    that carries one in the cabinet: its first tick starts the walk to the station."""
    cfg = MissionConfig(search=SearchConfig(collect_count=1), **sections)  # type: ignore[arg-type]
    mission = MissionController(
        world, FakeManipulator(), time_limit_s=400.0, can_walk=True, cfg=cfg
    )
    p = np.zeros(3)
    loaded = Track(0, "can_330ml", p, None, 0.0, 0.0, p.copy(), status=TrackStatus.LOADED)
    mission.tracks.append(loaded)
    mission.carrying.append(loaded)
    kin = KinematicWorld([], start)
    mission.tick(kin.proprio())
    assert mission.state == S.WALK_TO_STATION and mission.history[-1].guard == "go_unload"
    return mission, kin


def _aim_at(mission: MissionController, item: tuple[float, float], kind: str, pr: Proprio) -> Track:
    """Make a track at `item`, seen often enough, the mission's active target."""
    p = np.array([*item, 0.0])
    hits = mission.cfg.tracking.min_hits
    mission.tracks.append(
        Track(len(mission.tracks), kind, p, None, pr.t, pr.t, p.copy(), hits=hits)
    )
    return mission.targets.activate(pr)


def test_every_action_named_in_the_table_is_bound() -> None:
    mission = _mission(FakeManipulator())
    assert set(mission.actions) == sm.action_names()
    for t in (*sm.GLOBAL_TRANSITIONS, *sm.TRANSITIONS):
        assert all(a in mission.actions for a in t.actions), t
    for s in State:
        acts = sm.state_actions(s)
        assert all(a in mission.actions for a in (*acts.entry, *acts.exit)), s


def test_facts_change_nothing_and_the_tick_updates_what_they_read() -> None:
    """`facts()` is a pure read: asking twice gives the same answer and sends no stale track
    back to the search; the tick's update step does (before it builds the facts)."""
    mission = _mission(FakeManipulator())
    cfg = mission.cfg
    mission.search.coverage.seen[:] = True
    p = np.array([3.0, 0.5, 0.0])
    tr = Track(0, "can_330ml", p, None, 1.0, 1.0, p.copy(), hits=cfg.tracking.min_hits)
    mission.tracks.append(tr)
    pr = replace(KinematicWorld([], Pose2D()).proprio(), t=1.0 + 5 * cfg.tracking.detection_lost_s)
    seen = mission.search.coverage.seen.copy()
    assert mission.facts(pr) == mission.facts(pr)
    assert tr.relooks == 0 and (mission.search.coverage.seen == seen).all()
    mission.tick(pr)
    assert tr.relooks == 1 and not mission.search.coverage.seen.all()


def test_collects_every_item_and_unloads_at_the_station() -> None:
    manip = FakeManipulator(misses=1)
    mission = _mission(manip, area=ITEMS_AREA)
    world = KinematicWorld([(1.5, 0.1), (3.4, -0.4), (0.8, 2.2)], Pose2D())
    _run(mission, world, manip, 400.0)
    assert mission.state == S.DONE, mission.history[-3:]
    assert [tr.status for tr in mission.tracks] == [TrackStatus.UNLOADED] * 3
    assert sum(tr.attempts for tr in mission.tracks) == 4  # one missed grasp, retried
    visited = [r.target for r in mission.history]
    for s in (
        "approach",
        "ik",
        "pre-grasp",
        "grasp",
        "verify",
        "retreat",
        "litter-loading",
        "open-gripper",
        "rest-pose",
        "walk-to-station",
        "box-reaching",
        "close-gripper",
        "box-opening",
        "release",
        "unload-rest-pose",
        "done",
    ):
        assert s in visited
    # at the station: beside it with the station on the robot's right (-y of the base)
    pr = world.proprio()
    rel = pr.world_to_base(np.array([STATION.x, STATION.y, 0.34]))
    cfg = mission.cfg.station
    pose = mission.station.chosen
    assert pose is not None
    beside = math.hypot(pose.x - STATION.x, pose.y - STATION.y)  # offset + 0.05 on a long side
    assert beside in (pytest.approx(cfg.offset), pytest.approx(cfg.offset + 0.05))
    assert rel[1] == pytest.approx(-beside, abs=cfg.cross_tol + 0.02)
    assert abs(rel[0]) <= cfg.along_tol + 0.02


def test_an_operator_count_ends_the_search_once_that_many_are_collected() -> None:
    items = [(1.5, 0.1), (3.4, -0.4), (0.8, 2.2)]
    manip = FakeManipulator()
    full = _mission(manip, area=ITEMS_AREA)
    _run(full, KinematicWorld(items, Pose2D()), manip, 400.0)
    manip = FakeManipulator()
    counted = _mission(
        manip, area=ITEMS_AREA, cfg=MissionConfig(search=SearchConfig(collect_count=2))
    )
    world = KinematicWorld(items, Pose2D())
    _run(counted, world, manip, 400.0)
    assert full.state == counted.state == S.DONE
    statuses = [tr.status for tr in counted.tracks]
    assert statuses.count(TrackStatus.UNLOADED) == 2  # two collected, unloaded, then done
    assert TrackStatus.LOADED not in statuses
    assert world.t < full.history[-1].t  # done sooner than the search of the whole area
    assert counted.search.coverage.fraction_seen() < full.search.coverage.fraction_seen()
    assert MissionConfig.collecting(2) == MissionConfig(search=SearchConfig(collect_count=2))
    assert MissionConfig.collecting(0).search.collect_count is None


@pytest.mark.parametrize("drops", [1, 3])
def test_an_item_dropped_while_loading_is_tried_again_while_attempts_last(drops: int) -> None:
    # The item falls back onto its spot (the world leaves it there; the session says the
    # gripper lost it there); its track must stay open: failed, it took the new sightings and
    # the item was never tried again. Given up after its attempts, it is revisited once.
    manip = FakeManipulator(drops=drops)
    mission = _mission(manip)
    world = KinematicWorld([(1.5, 0.1)], Pose2D())
    _run(mission, world, manip, 300.0)
    (track,) = mission.tracks
    assert track.events.count("item dropped") == drops
    outcomes = [a["outcome"] for a in track.attempts_detail]
    assert outcomes == ["dropped"] * drops + ["held"]
    assert track.status == TrackStatus.UNLOADED
    if drops < mission.cfg.grasp.max_attempts:
        assert track.attempts == drops + 1 and track.revisits == 0
    else:  # given up after its attempts, then revisited once before unloading: held then
        assert track.events.count("revisit") == 1 and track.revisits == 1
        assert track.attempts_spent == mission.cfg.grasp.max_attempts and track.attempts == 1


def _first_loaded(mission: MissionController) -> bool:
    return bool(mission.tracks) and mission.tracks[0].status == TrackStatus.LOADED


def test_an_item_just_behind_a_bench_is_approached_round_it_not_through_it() -> None:
    """A crushed bottle 0.14 m behind a bench, 1 m ahead. The final servo (straight at the
    item, not on the map) starts only where its straight walk is clear: the robot goes round
    the bench instead of being pushed into it."""
    from binwalker.mission.planning import footprints

    bench = Obstacle("bench", 1.2, 0.0, math.pi / 2)  # across the way, x 0.99-1.41
    world_map = map_from_scene((bench,), None, Pose2D())
    manip = FakeManipulator()
    mission = MissionController(world_map, manip, time_limit_s=120.0, can_walk=True)
    kin = KinematicWorld([(1.55, 0.0)], Pose2D())
    (fp,) = footprints([bench], None)
    closest = [math.inf]
    step = kin.step

    def step_and_measure(vx: float, vy: float, wz: float, dt: float = 0.02) -> None:
        step(vx, vy, wz, dt)
        gap = float(fp.signed_distance(np.array(kin.x), np.array(kin.y)))
        closest[0] = min(closest[0], gap)

    kin.step = step_and_measure
    _run(mission, kin, manip, 120.0, until=lambda: _first_loaded(mission))
    assert _first_loaded(mission)
    closest = closest[0]
    assert closest > 0.25, f"the base centre came within {closest:.2f} m of the bench"


def test_an_item_behind_a_bench_end_is_reached_without_dithering() -> None:
    """A crushed bottle 0.14 m behind a bench, the robot on the near side, turning like the
    policy. It walks round the bench end and grasps within a minute, without the servo and
    the path taking turns near the approach pose (which this kinematic base cannot show for
    the real policy; the hard suite does)."""
    bench = Obstacle("bench", 4.2, 3.3, 0.0)
    world_map = map_from_scene((bench,), None, Pose2D(4.23, 2.49, 1.47))
    manip = FakeManipulator()
    mission = MissionController(world_map, manip, time_limit_s=120.0, can_walk=True)
    kin = KinematicWorld([(4.85, 3.65)], Pose2D(4.23, 2.49, 1.47))
    step = kin.step  # turning like the policy: in place at ~0.7 of the command, walking 0.8

    def policy_like(vx: float, vy: float, wz: float, dt: float = 0.02) -> None:
        step(0.85 * vx, 0.8 * vy, (0.68 if abs(vx) < 0.05 else 0.8) * wz, dt)

    kin.step = policy_like
    _run(mission, kin, manip, 120.0, until=lambda: _first_loaded(mission))
    assert _first_loaded(mission), (kin.t, mission.history[-3:])
    assert kin.t < 60.0


def test_the_walk_to_an_approach_pose_stops_short_where_it_is_free() -> None:
    """Walking round a bench on an old estimate to the approach pose (0.65 m before the item)
    would put a crushed bottle on the image's bottom edge, 0.60 m ahead: not seen again. The
    walk ends `lookback_m` further back along the same heading (the servo walks the rest on
    fresh detections), unless that point or the stretch is not free."""
    from binwalker.mission.behaviours import approach_pose

    bench = Obstacle("bench", 4.2, 3.3, 0.0)
    start = Pose2D(4.23, 2.49, 1.47)
    area = Area.rectangle((2.5, 5.5, 0.5, 4.5), "scenario")  # holds both items
    world = map_from_scene((bench,), None, start, area=area)
    mission = MissionController(world, FakeManipulator(), time_limit_s=90.0, can_walk=True)
    pr = KinematicWorld([], start).proprio()
    back = mission.cfg.approach.lookback_m
    assert back > 0.0
    approach = mission.approach
    for item in ((4.85, 3.65), (3.0, 1.0)):
        _aim_at(mission, item, "bottle_500ml_crushed", pr)
        pose = approach_pose(
            item, (start.x, start.y), approach.standoff, mission.grids.walk, sweep=0.35
        )
        goal = approach.goal(pr)
        assert goal is not None
        x, y, yaw = goal
        assert yaw == pytest.approx(pose[2])
        assert math.hypot(x - item[0], y - item[1]) == pytest.approx(approach.standoff + back)
        assert approach.end == pose
        mission.targets.forget()
    # an item in a narrow free gap: the point further back is not free, the pose is kept
    cfg = MissionConfig(approach=ApproachConfig(lookback_m=5.0))
    mission = MissionController(world, FakeManipulator(), time_limit_s=90.0, can_walk=True, cfg=cfg)
    _aim_at(mission, (4.85, 3.65), "can_330ml", pr)
    goal = mission.approach.goal(pr)
    assert goal is not None and goal == mission.approach.end


def test_a_pending_item_gone_stale_sends_the_search_back_once() -> None:
    """An item seen, then lost behind a bench on the way round, is neither chosen (not seen
    for 4 x detection_lost_s) nor looked for (its ground counted as seen). Its ground is made
    unseen again, `max_relooks` times per item, and the search is not over."""
    mission = _mission(FakeManipulator())
    search, cfg = mission.search, mission.cfg
    cov, lost_s = search.coverage, cfg.tracking.detection_lost_s
    cov.seen[:] = True
    p = np.array([3.0, 0.5, 0.0])
    tr = Track(0, "can_330ml", p, None, 1.0, 1.0, p.copy(), hits=cfg.tracking.min_hits)
    mission.tracks.append(tr)
    near = np.hypot(cov.px - p[0], cov.py - p[1]) <= cfg.search.relook_radius
    for t, relooks in ((1.0 + 3 * lost_s, 0), (1.0 + 5 * lost_s, 1)):
        search.done = True
        search.relook_stale_tracks(mission.tracks, t)
        assert tr.relooks == relooks and search.done == (relooks == 0)
        assert (not cov.seen[near].any()) == (relooks == 1)
    assert tr.events == ["not seen for a while: look again"]
    cov.seen[:] = True
    search.relook_stale_tracks(mission.tracks, 1.0 + 9 * lost_s)
    assert tr.relooks == 1 and cov.seen[near].all()  # once only


def test_a_target_remembered_from_a_while_ago_is_approached_not_dropped_at_once() -> None:
    """A track last seen 10 s ago (over detection_lost_s, under 4x it) becomes the target:
    the approach gets a fresh detection_lost_s to see it again instead of losing it at once."""
    manip = FakeManipulator()
    mission = _mission(manip)
    world = KinematicWorld([(1.5, 0.0)], Pose2D())
    for t in (0.0, 0.1):
        world.t = t
        pr = world.proprio()
        mission.on_detections(pr, None, world.detections(pr))
    world.t, world.yaw = 10.0, 1.2  # looking away: the item is out of view when chosen
    _run(mission, world, manip, 60.0)
    lost = [r for r in mission.history if r.guard == "detection_lost"]
    assert not lost, lost
    assert mission.tracks[0].status in (TrackStatus.LOADED, TrackStatus.UNLOADED)


def test_detection_is_lost_only_while_the_target_should_be_in_view() -> None:
    """A target the camera should see but does not is lost after detection_lost_s; one
    outside the camera's footprint (behind the robot, walking round a bench) is not."""
    for yaw, lost_expected in ((0.0, True), (math.pi, False)):
        mission = _mission(FakeManipulator())
        world = KinematicWorld([(1.5, 0.0)], Pose2D())
        for t in (0.0, 0.1):
            world.t = t
            pr = world.proprio()
            mission.on_detections(pr, None, world.detections(pr))
        world.items = []  # from now on perception reports nothing
        world.t, world.yaw = 0.2, yaw
        world.step = lambda vx, vy, wz, dt=0.02, w=world: setattr(w, "t", w.t + dt)  # stays put
        _run(mission, world, None, 15.0)
        lost = [r for r in mission.history if r.guard == "detection_lost"]
        assert bool(lost) == lost_expected, (yaw, mission.history[-3:])


def test_without_walking_items_out_of_reach_fail_with_the_reason() -> None:
    manip = FakeManipulator()
    mission = _mission(manip, can_walk=False)
    world = KinematicWorld([(1.5, 0.1)], Pose2D())
    _run(mission, world, manip, 60.0)
    assert mission.state == S.DONE
    assert mission.tracks[0].status == TrackStatus.FAILED
    assert "cannot walk" in mission.tracks[0].failure
    assert any("cannot walk" in n for n in mission.notes)
    assert world.x == 0.0 and world.y == 0.0  # never commanded a motion


def test_item_within_reach_is_collected_without_walking_then_station_unreachable() -> None:
    manip = FakeManipulator()
    mission = _mission(manip, can_walk=False)
    world = KinematicWorld([(0.62, 0.0)], Pose2D())
    world.detections = lambda pr: (
        [ItemEstimate("bottle_500ml", pr.world_to_base(world.items[0]), np.array([0.0, 1.0, 0.0]))]
        if not world.gone[0]
        else []
    )
    _run(mission, world, manip, 60.0)
    assert mission.tracks[0].status == TrackStatus.LOADED
    assert mission.state == S.ABORTED and "cannot walk" in mission.abort_reason


def test_no_manipulation_fails_items_with_the_reason() -> None:
    mission = _mission(None, manipulation_reason="no manipulation layer")
    world = KinematicWorld([(1.5, 0.1)], Pose2D())
    _run(mission, world, None, 120.0)
    assert mission.tracks[0].status == TrackStatus.FAILED
    assert "no manipulation layer" in mission.tracks[0].failure


def test_time_limit_aborts_and_reports() -> None:
    mission = _mission(FakeManipulator(), time_limit=5.0)
    world = KinematicWorld([(4.0, 2.5)], Pose2D())
    _run(mission, world, None, 10.0)
    assert mission.state == S.ABORTED and "time limit" in mission.abort_reason
    assert world.t == pytest.approx(5.0, abs=0.05)


def test_mission_never_reads_ground_truth() -> None:
    import inspect

    from binwalker.mission import (
        approach,
        arm,
        body,
        controller,
        facts,
        navigation,
        prior_map,
        search,
        station,
        targets,
        tracks,
    )

    parts = (approach, arm, body, controller, facts, navigation, prior_map, search, station)
    for mod in (*parts, targets, tracks):
        src = inspect.getsource(mod)
        assert "litter_ground_truth" not in src and ".litter" not in src, mod.__name__


def test_operator_drives_and_the_state_machine_grasps_on_its_own() -> None:
    from binwalker.mission.teleop import ScriptedOperator, Segment

    manip = FakeManipulator()
    op = ScriptedOperator([Segment(3.0, vx=0.3), Segment(20.0), Segment(1.0, action="finish")])
    mission = _mission(manip, operator=op)
    world = KinematicWorld([(1.55, 0.0)], Pose2D())
    _run(mission, world, manip, 40.0)
    # the operator walked 0.9 m; the item came into the workspace and the chain ran by itself
    assert world.x == pytest.approx(0.9, abs=0.05)
    assert mission.tracks[0].status == TrackStatus.LOADED
    # the operator finished without driving to the station: the run ends and says why
    assert mission.state == S.ABORTED
    assert "operator ended the run" in mission.abort_reason


@pytest.mark.slow
def test_every_shipped_map_is_searched_and_cleared_by_the_logic() -> None:
    """On every shipped picnic/hard map, with the kinematic base double, the search finds every
    item, the approach reaches each and the robot unloads at the station within the time limit
    (a check of the search, planner and unloading logic on the shipped layouts; on rough
    ground with the walks kept clear of step edges)."""
    from binwalker.mission import scenario as scn
    from binwalker.mission.planning import VelocityLimits
    from binwalker.world.scene import ground_heightfield

    cfg = MissionConfig(commands=CommandConfig(velocity=VelocityLimits(0.45, 0.22, 0.45)))
    for sc in [*scn.suite("picnic"), *scn.suite("hard"), scn.builtin("demo_picnic")]:
        rough = sc.scene.terrain == "rough"
        elevation = ground_heightfield(sc.scene)
        world = map_from_scene(
            sc.scene.obstacles, sc.scene.station, sc.scene.robot, elevation=elevation, area=sc.area
        )
        manip = FakeManipulator()
        mission = MissionController(
            world, manip, time_limit_s=sc.time_limit_s, can_walk=True, cfg=cfg
        )
        assert (mission.grids.step_cells > 0) == rough, sc.name
        kin = KinematicWorld([(it.x, it.y) for it in sc.scene.litter], sc.scene.robot)
        _run(mission, kin, manip, sc.time_limit_s)
        assert mission.state == S.DONE, (sc.name, mission.abort_reason)
        statuses = [tr.status for tr in mission.tracks]
        assert statuses.count(TrackStatus.UNLOADED) == len(sc.scene.litter), sc.name


def test_walks_keep_clear_of_step_edges_unless_disabled() -> None:
    from binwalker.world.terrain import Heightfield

    c = np.linspace(-10.0, 10.0, 401)
    X, Y = np.meshgrid(c, c)
    patch = np.where((np.abs(X - 1.5) < 0.6) & (np.abs(Y + 0.5) < 0.6), 0.04, 0.0)
    world = map_from_scene(OBSTACLES, STATION, Pose2D(), elevation=Heightfield(patch, 20.0, 0.05))
    kept = MissionController(world, None, time_limit_s=60.0, can_walk=True).grids
    assert kept.step_cells > 0 and not kept.walk.is_free(1.5, 0.05)  # 0.05 m from its edge
    assert not kept.station.is_free(1.5, 0.05) and not kept.approach.is_free(1.5, 0.05)
    assert kept.servo.is_free(1.5, 0.05)
    no_margin = MissionConfig(navigation=NavigationConfig(step_margin=0.0))
    off = MissionController(world, None, time_limit_s=60.0, can_walk=True, cfg=no_margin).grids
    assert off.step_cells == 0 and off.walk.is_free(1.5, 0.05)


def test_a_stuck_base_gives_search_views_up_instead_of_freezing() -> None:
    """A stalled walk in the search gives the viewpoint up; it does not stop for good."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    cfg = MissionConfig(navigation=NavigationConfig(stall_s=1.0))
    mission = MissionController(
        world, FakeManipulator(), time_limit_s=400.0, can_walk=True, cfg=cfg
    )
    kin = KinematicWorld([], Pose2D())
    kin.step = lambda vx, vy, wz, dt=0.02: setattr(kin, "t", kin.t + dt)  # never moves
    _run(mission, kin, None, 400.0)
    assert mission.state == S.DONE and mission.search.done and mission.search.views_visited == 0
    assert kin.t < 0.5 * 400.0


def test_a_fall_aborts_or_waits_for_the_controller_to_stand_up() -> None:
    manip = FakeManipulator()
    for can_stand in (False, True):
        mission = _mission(manip, can_stand_up=can_stand)
        kin = KinematicWorld([], Pose2D())
        pr = kin.proprio()
        mission.tick(pr)
        fallen = Proprio(
            pr.t + 0.02, np.array([0.0, 0.0, 0.1]), 0.0, 0.0, 1.4, pr.q_arm, 0.0, pr.R_world_base
        )
        mission.tick(fallen)
        assert mission.fall_count == 1
        if not can_stand:
            assert mission.state == S.ABORTED and "no stand-up" in mission.abort_reason
            continue
        assert mission.state == S.STAND_UP
        assert not mission.tick(fallen).base.stand_up  # a stumble the policy may still catch
        t = fallen.t
        for _ in range(60):  # down for more than stand_up_delay_s: the legs are asked
            t += 0.02
            act = mission.tick(replace(fallen, t=t))
        assert act.base.stand_up
        for _ in range(80):  # upright again for more than 1 s
            t += 0.02
            mission.tick(
                Proprio(
                    t, np.array([0.0, 0.0, 0.34]), 0.0, 0.0, 0.0, pr.q_arm, 0.0, pr.R_world_base
                )
            )
        assert mission.state == S.SEARCH
        assert not mission.tick(kin.proprio()).base.stand_up


def test_a_robot_that_stays_down_gives_up_after_the_stand_up_timeout() -> None:
    mission = _mission(FakeManipulator(), can_stand_up=True)
    pr = KinematicWorld([], Pose2D()).proprio()
    t = 0.0
    while t < 30.0 and not mission.finished:
        lying = Proprio(t, np.array([0.0, 0.0, 0.1]), 0.0, 0.0, 1.4, pr.q_arm, 0.0, pr.R_world_base)
        act = mission.tick(lying)
        assert mission.finished or mission.state == S.STAND_UP
        stand_up_due = t >= mission.cfg.safety.stand_up_delay_s
        assert act.base.stand_up == (not mission.finished and stand_up_due)
        t += 0.02
    assert mission.state == S.ABORTED and "could not stand up" in mission.abort_reason
    assert t == pytest.approx(mission.cfg.safety.stand_up_timeout_s, abs=0.1)


def _behind_an_invisible_wall() -> tuple[MissionController, KinematicWorld, list[float]]:
    """A mission (unstick after 2 s, stall after 60 s) whose base cannot pass x = 1 m, an
    obstacle the map does not show; returns it, the world and the list of commanded vx."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    cfg = MissionConfig(navigation=NavigationConfig(unstick_s=2.0, stall_s=60.0))
    mission = MissionController(
        world, FakeManipulator(), time_limit_s=400.0, can_walk=True, cfg=cfg
    )
    kin = KinematicWorld([], Pose2D())
    step = kin.step
    commands: list[float] = []

    def blocked_step(vx: float, vy: float, wz: float, dt: float = 0.02) -> None:
        commands.append(vx)
        step(vx, vy, wz, dt)
        kin.x = min(kin.x, 1.0)

    kin.step = blocked_step
    return mission, kin, commands


def test_a_base_pressed_against_an_unmapped_obstacle_backs_off_and_replans() -> None:
    """An invisible wall at x = 1 blocks forward motion: after `unstick_s` without progress the
    base walks backwards for `unstick_backup_s`, then follows a fresh plan."""
    mission, kin, commands = _behind_an_invisible_wall()
    cfg = mission.cfg.navigation
    _run(mission, kin, None, 30.0)
    assert mission.navigator.unstick_count >= 1
    # commands ramp at the smoother's rate (0.6 m/s^2: 0.4 s from 0 to -0.25 m/s)
    backing = [v for v in commands if v < -0.5 * cfg.unstick_speed]
    assert len(backing) >= int((cfg.unstick_backup_s - 0.5) / 0.02)
    assert min(commands) == pytest.approx(-cfg.unstick_speed)


def test_time_to_unload_counts_the_planned_walk_around_obstacles() -> None:
    """The unload deadline uses the planned path to the unloading pose, not the straight line
    (which would run missions out of time behind tables): carrying an item, the search goes to
    unload once only the walk at `walk_speed` and the reserve are left."""
    from binwalker.mission.behaviours import unloading_pose

    station = Pose2D(4.5, 0.0, 0.0)
    table = Obstacle("picnic_table", 2.3, 0.0, math.pi / 2)  # across the straight line
    world = map_from_scene((table,), station, Pose2D())
    cfg = MissionConfig().station
    pr = KinematicWorld([], Pose2D()).proprio()
    t_unload = None
    for t_offset, goes in ((-1.0, False), (1.0, True)):
        mission = MissionController(world, FakeManipulator(), time_limit_s=300.0, can_walk=True)
        pose = unloading_pose(station, mission.grids.station, cfg.offset, (0.0, 0.0))
        assert pose is not None
        walk = mission.station.walk_estimate(pr).length_m
        assert walk > math.hypot(pose.x, pose.y) + 0.3
        t_unload = 300.0 - walk / cfg.walk_speed - cfg.reserve_s
        p = np.zeros(3)
        loaded = Track(0, "can_330ml", p, None, 0.0, 0.0, p.copy(), status=TrackStatus.LOADED)
        mission.carrying.append(loaded)
        mission.tick(replace(pr, t=t_unload + t_offset))
        assert (mission.state == S.WALK_TO_STATION) == goes, (t_offset, mission.history)
    assert t_unload is not None and t_unload > 100.0


def test_between_rankings_the_walk_estimate_replans_only_the_best_side() -> None:
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    mission = MissionController(world, FakeManipulator(), time_limit_s=300.0, can_walk=True)
    station = mission.station
    pr = KinematicWorld([], Pose2D()).proprio()
    est = station.walk_estimate(pr)
    assert est.best is not None and est.t_ranked == 0.0  # a side was ranked best
    assert station.estimate == est
    calls = []
    rank = station.ranked_poses
    station.ranked_poses = lambda robot: calls.append(robot) or rank(robot)  # type: ignore[method-assign]
    # 1 s later: the estimate itself is kept
    assert station.walk_estimate(replace(pr, t=1.0)) is est
    # 4 s later, same spot: re-planned to the same side only, same length
    later = station.walk_estimate(replace(pr, t=4.0))
    assert later.length_m == pytest.approx(est.length_m) and later.t == 4.0
    assert calls == [] and later.best == est.best and later.t_ranked == 0.0
    ranked = station.walk_estimate(replace(pr, t=10.5))  # 10 s after the ranking: ranked again
    assert len(calls) == 1 and ranked.t_ranked == 10.5


def _set_view(mission: MissionController, x: float, y: float, yaw: float) -> View:
    view = View(x, y, yaw, 0, 0.0)
    view = View(x, y, yaw, mission.search.views.gain(view), 0.0)
    mission.search.visit(view)
    return view


def test_a_search_view_needing_two_unsticks_is_given_up() -> None:
    """Pressed against something unmapped on the way to a search viewpoint: after
    `skip_after_unsticks` back-offs the view is given up (not after the 25 s stall), its
    cells counted as looked at so that it is not chosen again."""
    mission, kin, _ = _behind_an_invisible_wall()
    cfg = mission.cfg.search
    view = _set_view(mission, 3.0, 0.0, 0.0)
    assert view.gain > 20
    _run(mission, kin, None, 15.0)
    assert mission.search.view != view, "the unreachable view is still pending"
    assert mission.search.views.gain(view) == 0
    assert mission.navigator.unstick_count >= cfg.skip_after_unsticks


def test_walk_to_station_retries_before_giving_up() -> None:
    """No progress toward the unloading pose: two retries (another side of the station), then
    the mission aborts with the reason."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    nav = NavigationConfig(stall_s=4.0, unstick_s=100.0)
    mission, kin = _carrying_one(world, Pose2D(), navigation=nav)
    kin.step = lambda vx, vy, wz, dt=0.02: setattr(kin, "t", kin.t + dt)  # the base never moves
    goals = [mission.navigator.goal]
    for _ in range(int(20.0 / 0.02)):
        mission.tick(kin.proprio())
        kin.step(0, 0, 0)
        goal = mission.navigator.goal
        if goal is not None and goal != goals[-1]:
            goals.append(goal)
        if mission.finished:
            break
    retries = [n for n in mission.notes if "retrying" in n]
    assert len(retries) == 2 and len(goals) >= 2 and mission.station.retries == 2
    assert mission.state == S.ABORTED and "no progress" in mission.abort_reason
    assert mission.history[-1].guard == "walk_blocked"
    assert 3 * nav.stall_s <= kin.t <= 3 * nav.stall_s + 1.0


def test_the_robot_arrives_at_the_unloading_pose_already_aligned() -> None:
    """The last `station_approach_m` of the walk to the station is straight along the
    unloading heading: within 0.35 m of the pose the heading error is already small. Before
    that stretch the robot's centre keeps `station_clearance` from the box (a path cutting
    past its corner pushed the robot's nose against the wall)."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    box = next(f for f in world.footprints if abs(f.x - STATION.x) + abs(f.y - STATION.y) < 1e-9)
    starts = (
        Pose2D(0.0, 0.0, 0.0),
        Pose2D(6.5, -1.5, math.pi),
        Pose2D(4.5, 3.0, -1.5),
        Pose2D(5.6, -0.3, math.pi / 2),  # the far side: the walk goes round the box
    )
    for start in starts:
        mission, kin = _carrying_one(world, start)
        cfg = mission.cfg.station
        goal = mission.station.chosen
        assert goal is not None
        err = None
        for _ in range(int(120.0 / 0.02)):
            act = mission.tick(kin.proprio())
            kin.step(act.base.vx, act.base.vy, act.base.wz)
            to_goal = math.hypot(kin.x - goal.x, kin.y - goal.y)
            if to_goal > cfg.approach_m + 0.1:
                gap = float(box.signed_distance(np.array([kin.x]), np.array([kin.y]))[0])
                assert gap > cfg.clearance - 0.15, (start, kin.x, kin.y, gap)
            if err is None and to_goal < 0.35:
                err = abs((kin.yaw - goal.yaw + math.pi) % (2 * math.pi) - math.pi)
            if mission.state != S.WALK_TO_STATION:
                break
        assert mission.state == S.BOX_REACHING, (start, mission.history[-2:])
        assert err is not None and err < 0.35, (start, err)


def test_a_slow_turn_in_place_is_progress_not_a_reason_to_unstick() -> None:
    """A base that turns in place at 0.1 rad/s toward a waypoint behind it (a half turn takes
    ~30 s) neither backs off nor skips the waypoint."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    cfg = MissionConfig(navigation=NavigationConfig(unstick_s=6.0))
    mission = MissionController(
        world, FakeManipulator(), time_limit_s=400.0, can_walk=True, cfg=cfg
    )
    view = _set_view(mission, 3.0, 0.0, 0.0)
    kin = KinematicWorld([], Pose2D(0.0, 0.0, math.pi))  # the viewpoint is behind
    step = kin.step
    kin.step = lambda vx, vy, wz, dt=0.02: step(vx, vy, float(np.clip(wz, -0.1, 0.1)), dt)
    _run(mission, kin, None, 35.0)
    assert mission.navigator.unstick_count == 0 and mission.search.view == view


@pytest.mark.parametrize("turn_clearance", [0.75, 0.0])
def test_a_turn_in_place_beside_a_table_first_steps_clear_of_it(turn_clearance: float) -> None:
    """0.6 m from a table's end, facing it, with the next viewpoint to its left: the base
    steps straight back until `turn_clearance` from the table (the gripper's sweep), then
    turns and walks there; with no clearance asked for it turns where it stands."""
    from binwalker.mission.planning import distance_to

    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    cfg = MissionConfig(navigation=NavigationConfig(turn_clearance=turn_clearance))
    mission = MissionController(
        world, FakeManipulator(), time_limit_s=400.0, can_walk=True, cfg=cfg
    )
    table = world.footprints[1]
    x0 = table.x - table.hx - 0.6
    kin = KinematicWorld([], Pose2D(x0, table.y, 0.0))
    _set_view(mission, x0, 0.3, math.pi / 2)
    at_turn: list[tuple[float, float]] = []  # (distance to the table, x) as the turn starts
    step = kin.step

    def logged_step(vx: float, vy: float, wz: float, dt: float = 0.02) -> None:
        step(vx, vy, wz, dt)
        if not at_turn and abs(kin.yaw) > 0.2:
            at_turn.append((distance_to([table], kin.x, kin.y), kin.x))

    kin.step = logged_step
    _run(mission, kin, None, 30.0, until=lambda: kin.y > -0.5)
    assert kin.y > -0.5 and mission.navigator.unstick_count == 0
    if turn_clearance > 0:
        assert at_turn[0][0] >= turn_clearance - 0.02
        assert at_turn[0][1] < x0 - 0.1  # it stepped back, away from the table
    else:
        assert at_turn[0][0] == pytest.approx(0.6, abs=0.02)


def test_the_last_stretch_keeps_off_the_box_then_side_steps_onto_the_pose() -> None:
    """The policy drifts sideways while walking (about 0.02 m/s at 0.3 m/s): a base drifting
    toward the box walks the last stretch `station_side_step` to the left of the pose and
    steps right onto it at the end, so its centre never comes closer to the box than the pose
    itself (the front leg would catch the box's corner)."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    box = next(f for f in world.footprints if abs(f.x - STATION.x) + abs(f.y - STATION.y) < 1e-9)
    mission, kin = _carrying_one(world, Pose2D(0.0, 0.0, 0.0))
    goal = mission.station.chosen
    assert goal is not None
    gap_goal = float(box.signed_distance(np.array([goal.x]), np.array([goal.y]))[0])
    side = math.inf  # how the pose was approached: the base's last lateral offset from it
    for _ in range(int(120.0 / 0.02)):
        act = mission.tick(kin.proprio())
        b = act.base
        # drift toward the box, which is on the robot's right on the final stretch
        kin.step(b.vx, b.vy - 0.07 * abs(b.vx), b.wz)
        gap = float(box.signed_distance(np.array([kin.x]), np.array([kin.y]))[0])
        assert gap > gap_goal - 0.03, (kin.x, kin.y, gap)
        along, cross = in_frame(goal, kin.x, kin.y)
        if abs(along) < 0.3:
            side = min(side, cross) if mission.navigator.side_stepping else cross
        if mission.state != S.WALK_TO_STATION:
            break
    assert mission.state == S.BOX_REACHING, mission.history[-2:]
    assert abs(side) <= mission.cfg.station.cross_tol


def test_after_unloading_the_robot_steps_away_from_the_box_before_turning() -> None:
    """Turning in place beside the box sweeps the rear legs into its wall: the search that
    follows the unloading first steps straight away from the box."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    box = next(f for f in world.footprints if abs(f.x - STATION.x) + abs(f.y - STATION.y) < 1e-9)
    mission = MissionController(world, FakeManipulator(), time_limit_s=400.0, can_walk=True)
    leave_m = mission.cfg.station.leave_m
    pose = mission.station.choose_pose(Pose2D())
    assert pose is not None and mission.station.chosen == pose
    kin = KinematicWorld([], pose)
    gap0 = float(box.signed_distance(np.array([kin.x]), np.array([kin.y]))[0])
    assert gap0 < leave_m
    for _ in range(int(10.0 / 0.02)):
        act = mission.tick(kin.proprio())
        gap = float(box.signed_distance(np.array([kin.x]), np.array([kin.y]))[0])
        if gap < leave_m - 0.01:
            assert act.base.wz == 0.0 and act.base.vy >= 0.0, (gap, act.base)
        kin.step(act.base.vx, act.base.vy, act.base.wz)
    assert mission.state == S.SEARCH
    gap = float(box.signed_distance(np.array([kin.x]), np.array([kin.y]))[0])
    assert gap >= leave_m - 0.05


def test_a_search_interrupted_on_its_way_to_a_viewpoint_walks_on_to_it() -> None:
    """Leaving the search (to grasp, to unload) clears the walk goal; back in the search, the
    robot walks on to the unseen region's viewpoint instead of standing still until the time
    limit (beside the station box, after unloading)."""
    world = map_from_scene(OBSTACLES, STATION, Pose2D())
    mission = MissionController(world, FakeManipulator(), time_limit_s=400.0, can_walk=True)
    kin = KinematicWorld([], Pose2D())
    for _ in range(50):
        act = mission.tick(kin.proprio())
        kin.step(act.base.vx, act.base.vy, act.base.wz)
    v, nav = mission.search.view, mission.navigator
    assert v is not None and nav.goal is not None
    view = (v.x, v.y, v.yaw)
    # what re-entering the search (here after the arm came to rest) does, as the table says
    back = sm.Transition(S.REST_POSE, "motion_done", S.SEARCH)
    for name in sm.actions_on(back):
        mission.actions[name](kin.proprio(), back)
    assert nav.goal is None and mission.search.view == v
    x0, y0 = kin.x, kin.y
    act = mission.tick(kin.proprio())
    assert nav.goal == view and act.base.vx > 0.0
    for _ in range(50):
        kin.step(act.base.vx, act.base.vy, act.base.wz)
        act = mission.tick(kin.proprio())
    assert math.hypot(kin.x - x0, kin.y - y0) > 0.2
