"""Retries that change something: the attempt plans and the rule choosing the next one
(`mission.retry`), the wait for a fresh sighting, drops sent back to where they fell, the one
revisit before unloading, and each attempt in the report."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from binwalker.mission.attempts import outcome_of, revisit_fits
from binwalker.mission.config import StationConfig
from binwalker.mission.retry import (
    FLAT_TOL,
    HEADING_TOL,
    OUTCOMES,
    SIDE_MIN_TURN,
    AttemptPlan,
    Limits,
    Observation,
    differs_from_all,
    first_plan,
    ground_under_item,
    next_plan,
    wrap,
)
from binwalker.mission.scoring import ItemTruth, item_reports
from binwalker.mission.state_machine import State, Transition
from binwalker.mission.tracks import Track, TrackStatus
from binwalker.world.scene import Pose2D
from test_mission_controller import FakeManipulator, KinematicWorld, _mission, _run

S = State
ALL_SIDES = tuple(wrap(2 * math.pi * k / 16) for k in range(16))
LIMITS = Limits(0.65, (0.58, 0.74), ALL_SIDES)


def _obs(t: float = 1.0, has_axis: bool = True, item=(1.0, 0.5, 0.033)) -> Observation:
    return Observation(t, item, 0.0, has_axis, 0.3)


def _chain(outcome: str, n: int, obs: Observation, limits: Limits = LIMITS) -> list[AttemptPlan]:
    """`n` plans, each chosen after all earlier ones failed with `outcome`."""
    failed: list[AttemptPlan] = []
    for _ in range(n):
        plan = next_plan(failed, outcome, obs, limits)
        assert plan is not None
        failed.append(plan)
    return failed


def test_the_first_plan_is_the_default_grasp_from_where_the_robot_is() -> None:
    p = first_plan(_obs(), LIMITS)
    assert (p.mode, p.wrist_yaw, p.standoff) == ("axis", 0.0, 0.65)
    assert p.approach_heading == pytest.approx(0.3) and p.item == (1.0, 0.5, 0.033)
    assert first_plan(_obs(has_axis=False), LIMITS).mode == "centroid"
    assert next_plan([], "missed", _obs(), LIMITS) == p


@pytest.mark.parametrize("outcome", ["missed", "dropped", "timeout", "ik_failed", "fell"])
def test_a_failure_is_never_followed_by_an_unchanged_attempt(outcome: str) -> None:
    # however often it fails and whatever the item does, each plan differs from all before it
    rng = np.random.default_rng(3)
    failed: list[AttemptPlan] = []
    for k in range(24):
        item = (1.0 + rng.normal(0, 0.05), 0.5 + rng.normal(0, 0.05), 0.033)
        obs = _obs(t=float(k), has_axis=bool(k % 3), item=item)
        plan = next_plan(failed, outcome, obs, LIMITS)
        assert plan is not None
        assert differs_from_all(plan, failed)
        assert plan.item == item  # derived from this observation
        failed.append(plan)


def test_after_misses_the_choices_alternate_jaws_stand_off_side_mode() -> None:
    a, b, c, d, e, f = _chain("missed", 6, _obs())
    # the first retry turns the jaws to the opposite orientation, nothing else
    assert abs(wrap(b.wrist_yaw - math.pi)) < 1e-9
    assert (b.standoff, b.mode, b.approach_heading) == (a.standoff, a.mode, a.approach_heading)
    # then the stand-off changes (nearer), then the side, then the mode, then the jaws again
    assert c.standoff == pytest.approx(0.58) and c.wrist_yaw == b.wrist_yaw
    assert abs(wrap(d.approach_heading - c.approach_heading)) >= SIDE_MIN_TURN  # another side
    assert d.standoff == c.standoff and d.mode == c.mode
    assert (e.mode, f.mode) == ("centroid", "centroid") and a.mode == "axis"
    assert abs(wrap(f.wrist_yaw - e.wrist_yaw)) >= math.radians(29)


def test_after_an_ik_failure_the_stand_off_changes_first_then_the_side() -> None:
    a, b, c = _chain("ik_failed", 3, _obs())
    assert b.standoff == pytest.approx(0.58) and b.wrist_yaw == a.wrist_yaw
    assert abs(wrap(c.approach_heading - a.approach_heading)) >= SIDE_MIN_TURN


def test_after_an_ik_failure_of_a_turned_wrist_the_wrist_changes_first() -> None:
    a = first_plan(_obs(), LIMITS)
    b = next_plan([a], "missed", _obs(), LIMITS)  # the opposite jaw orientation
    assert b is not None and abs(b.wrist_yaw) == pytest.approx(math.pi)
    c = next_plan([a, b], "ik_failed", _obs(), LIMITS)  # out of the wrist's reach
    assert c is not None and c.wrist_yaw == pytest.approx(math.radians(30))
    assert (c.standoff, c.approach_heading) == (b.standoff, b.approach_heading)
    assert all(LIMITS.standoff_range[0] <= p.standoff <= LIMITS.standoff_range[1] for p in (b, c))


def test_mode_stand_off_and_heading_all_change_within_a_few_retries() -> None:
    plans = _chain("missed", 12, _obs())
    assert {p.mode for p in plans} == {"axis", "centroid"}
    assert len({round(p.standoff, 3) for p in plans}) >= 2
    assert len({round(p.wrist_yaw, 3) for p in plans}) >= 3
    headings = {round(p.approach_heading, 3) for p in plans}
    assert len(headings) >= 2
    # a new side is another side of the item, not a nudge of the same one
    for p in plans[1:]:
        d = abs(wrap(p.approach_heading - plans[0].approach_heading))
        assert d < 1e-9 or d >= HEADING_TOL


def test_a_new_side_is_only_one_clear_of_the_map() -> None:
    free = (wrap(math.pi), wrap(math.pi / 2))
    plans = _chain("timeout", 8, _obs(), Limits(0.65, (0.58, 0.74), free))
    first = round(plans[0].approach_heading, 6)
    sides = {round(p.approach_heading, 6) for p in plans[1:]} - {first}
    assert sides and sides <= {round(h, 6) for h in free}


def test_without_an_axis_the_grasp_is_about_the_centroid() -> None:
    a = first_plan(_obs(), LIMITS)
    b = next_plan([a], "missed", _obs(has_axis=False), LIMITS)
    assert b is not None and b.mode == "centroid" and differs_from_all(b, [a])


def test_with_every_choice_tried_no_plan_is_left() -> None:
    tight = Limits(0.65, (0.65, 0.65), ())  # one stand-off, no other side
    plans = _chain("missed", 4, _obs(has_axis=False), tight)  # centroid only: 4 wrist turns
    assert len({round(p.wrist_yaw, 3) for p in plans}) == 4
    assert next_plan(plans, "missed", _obs(has_axis=False), tight) is None


def test_bad_plans_and_outcomes_are_refused() -> None:
    with pytest.raises(ValueError, match="mode"):
        AttemptPlan("pinch", 0.0, 0.65, 0.0, (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="finite"):
        AttemptPlan("axis", math.nan, 0.65, 0.0, (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="standoff"):
        AttemptPlan("axis", 0.0, 0.0, 0.0, (0.0, 0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="outcome"):
        next_plan([], "lucky", _obs(), LIMITS)
    assert "held" in OUTCOMES and "ik_failed" in OUTCOMES


def test_the_ground_under_an_item_comes_from_depth_where_it_departs_from_the_map() -> None:
    assert ground_under_item(0.0325 + 0.01, 0.0325, 0.0) == 0.0  # within depth's noise
    assert ground_under_item(0.0325 + 0.06, 0.0325, 0.0) == pytest.approx(0.06)  # on a bump
    assert ground_under_item(0.0325 - 0.05, 0.0325, 0.0) == pytest.approx(-0.05)
    # 9.5 cm up: not a bottle lying on the ground (on end, or seen in the jaws): the map's
    assert ground_under_item(0.0325 + 0.095, 0.0325, 0.0) == 0.0
    assert ground_under_item(0.0325 + 0.095, 0.0325, 0.04) == pytest.approx(0.095)
    assert FLAT_TOL < 0.05


def test_how_an_attempt_ends_is_read_from_its_transition() -> None:
    arm = SimpleNamespace(grasp_failed=lambda kind: kind == "dropped")
    assert outcome_of(Transition(S.IK, "ik_failed_retry", S.REPOSITION), arm) == "ik_failed"
    assert outcome_of(Transition(S.GRASP, "state_timeout", S.RETREAT), arm) == "timeout"
    assert outcome_of(Transition(S.VERIFY, "missed_retry", S.RETREAT), arm) == "dropped"
    missed = SimpleNamespace(grasp_failed=lambda kind: False)
    assert outcome_of(Transition(S.VERIFY, "missed_retry", S.RETREAT), missed) == "missed"
    assert outcome_of(Transition(S.LITTER_LOADING, "dropped", S.REST_POSE), arm) == "dropped"
    assert outcome_of(Transition(S.OPEN_GRIPPER, "motion_done", S.REST_POSE), arm) == "held"
    assert outcome_of(Transition(S.GRASP, "fallen_and_can_stand", S.STAND_UP), arm) == "fell"
    assert outcome_of(Transition(S.IK, "ik_ok", S.PRE_GRASP), arm) is None


def test_a_revisit_fits_only_with_time_left_for_it_and_the_unloading() -> None:
    cfg = StationConfig()
    assert revisit_fits(10.0, 2.0, 5.0, 400.0, cfg, 3)
    assert not revisit_fits(300.0, 2.0, 5.0, 400.0, cfg, 3)
    late = 400.0 - cfg.reserve_s - 5.0 / cfg.walk_speed - 1.0
    assert not revisit_fits(late, 0.0, 5.0, 400.0, cfg, 1)


# --- in the mission (kinematic world, manipulation double) -------------------------------------
class _SeenAt(KinematicWorld):
    """Records when perception reported the item."""

    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self.sightings: list[float] = []

    def detections(self, pr):
        out = super().detections(pr)
        if out:
            self.sightings.append(pr.t)
        return out


def test_after_a_miss_the_next_plan_waits_for_a_fresh_sighting_and_differs() -> None:
    manip = FakeManipulator(misses=2)
    mission = _mission(manip)
    world = _SeenAt([(1.5, 0.1)], Pose2D())
    _run(mission, world, manip, 200.0)
    (track,) = mission.tracks
    detail = track.attempts_detail
    assert [a["outcome"] for a in detail] == ["missed", "missed", "held"]
    plans = manip.plans
    assert len(plans) == 3 and all(p is not None for p in plans)
    for k in range(1, 3):
        assert differs_from_all(plans[k], plans[:k])
        # a sighting between the miss and the next grasp session: the plan is from it
        miss_t = next(
            r.t
            for r in mission.history
            if r.source == "verify" and r.target == "retreat" and r.t > detail[k - 1]["t"]
        )
        assert any(miss_t < t <= detail[k]["t"] for t in world.sightings)
    assert track.status == TrackStatus.UNLOADED and track.revisits == 0


def test_a_miss_with_the_item_out_of_sight_waits_and_does_not_grasp() -> None:
    manip = FakeManipulator(misses=1)
    mission = _mission(manip)
    world = KinematicWorld([(1.5, 0.1)], Pose2D())

    def missed() -> bool:
        return any(r.target == "retreat" for r in mission.history)

    _run(mission, world, manip, 200.0, until=missed)
    world.gone[0] = True  # the item is no longer seen
    t_miss = world.t
    _run(mission, world, manip, t_miss + 30.0)
    after = [r for r in mission.history if r.t > t_miss]
    assert not any(r.target == "ik" for r in after)  # no grasp on the old estimate
    (track,) = mission.tracks
    assert track.plan is None and not track.fresh


def test_an_item_given_up_is_revisited_once_before_unloading() -> None:
    manip = FakeManipulator(misses=99)  # every attempt misses
    mission = _mission(manip)
    world = KinematicWorld([(1.5, 0.1), (3.4, -0.4)], Pose2D())
    _run(mission, world, manip, 600.0)
    missed = [tr for tr in mission.tracks if tr.attempts_detail]
    assert missed
    first = missed[0]
    assert first.events.count("revisit") == 1 and first.revisits == 1
    assert first.status == TrackStatus.FAILED
    n = mission.cfg.grasp.max_attempts
    assert first.attempts_spent == n and first.attempts == n  # counters restarted for it
    revisit = [a for a in first.attempts_detail if a["revisit"]]
    assert len(revisit) >= 1
    assert any("revisiting item" in note for note in mission.notes)
    # every plan on the item differed from all earlier ones, across the revisit too
    plans = first.failed_plans
    assert all(differs_from_all(p, plans[:k]) for k, p in enumerate(plans))


def test_no_revisit_without_the_time_for_it() -> None:
    manip = FakeManipulator(misses=3)
    mission = _mission(manip, time_limit=140.0)
    world = KinematicWorld([(1.5, 0.1)], Pose2D())
    _run(mission, world, manip, 140.0)
    (track,) = mission.tracks
    assert track.status == TrackStatus.FAILED and track.revisits == 0
    assert "revisit" not in track.events


def test_a_drop_sends_the_track_where_the_gripper_lost_the_item() -> None:
    from binwalker.mission.config import MissionConfig

    mission = _mission(FakeManipulator())
    p = np.array([1.0, 0.0, 0.03])
    tr = Track(0, "can_330ml", p, None, 0.0, 0.0, p.copy(), status=TrackStatus.ACTIVE)
    mission.targets.tracks.append(tr)
    mission.targets.target = tr
    tr.attempts = 1
    mission.arm.session = SimpleNamespace(lost_at=np.array([0.2, 0.3, 0.5]), phase="failed")
    pr = KinematicWorld([], Pose2D()).proprio()
    mission.actions["drop_target"](pr, Transition(S.LITTER_LOADING, "dropped", S.REST_POSE))
    assert tr.status == TrackStatus.PENDING and "item dropped" in tr.events
    assert tr.p_world[:2] == pytest.approx([0.2, 0.3])  # looked for there, not forgotten
    assert tr.p_world[2] < 0.1  # on the ground under the gripper
    assert not mission.search.done
    assert MissionConfig().grasp.max_attempts > 1


def test_the_report_lists_each_attempt_and_the_revisit() -> None:
    p = np.array([1.0, 0.0, 0.03])
    tr = Track(0, "can_330ml", p, None, 0.0, 5.0, p.copy(), status=TrackStatus.FAILED)
    tr.attempts, tr.attempts_spent, tr.revisits = 2, 3, 1
    rec = {"t": 3.0, "mode": "axis", "wrist_yaw_deg": 0.0, "standoff_m": 0.65,
           "approach_heading_deg": 10.0, "ground_z_m": 0.0, "revisit": False,
           "outcome": "missed"}  # fmt: skip
    tr.attempts_detail = [rec, {**rec, "t": 9.0, "wrist_yaw_deg": -180.0, "revisit": True}]
    scorer = SimpleNamespace(items=[ItemTruth("can0", "can_330ml", p.copy())])
    (item,) = item_reports(scorer, [tr], has_station=True)
    assert item.attempts == 5 and item.revisited
    assert [a["t"] for a in item.attempts_detail] == [3.0, 9.0]
    keys = {"t", "mode", "wrist_yaw_deg", "standoff_m", "approach_heading_deg", "ground_z_m"}
    assert all(keys | {"outcome"} <= a.keys() for a in item.attempts_detail)
    assert item.failure is not None  # the existing keys as before


def test_the_executor_grasps_as_the_attempt_says_and_sees_a_drop_while_loading() -> None:
    from binwalker.manipulation.executor import GraspExecutor, GraspOptions
    from binwalker.manipulation.sim import RobotObs
    from binwalker.robot import constants as C

    item, axis = np.array([0.62, 0.0, 0.0325 + 0.04]), np.array([0.0, 1.0, 0.0])
    obs = RobotObs(C.ARM_REST_Q.copy(), C.GRIPPER_Q_CLOSED, np.array([0.0, 0.0, 0.35]), np.eye(3))
    plain = GraspExecutor("bottle_500ml", item, axis)
    opt = GraspOptions(centroid=True, wrist_offset=math.pi, ground_z_world=0.04)
    chosen = GraspExecutor("bottle_500ml", item, axis, ik=plain.ik, grasp_options=opt)
    a, b = plain._plan_here(obs), chosen._plan_here(obs)
    assert a.axis is not None and b.axis is None  # centroid: the axis is not used
    assert b.grasp.p_ground[2] - a.grasp.p_ground[2] == pytest.approx(0.04)
    # loading: the jaws meeting mid-swing is a drop there and then
    chosen.update(0.002, obs)  # the plan step (its result does not matter here)
    chosen.state, chosen._q_cmd = "load", np.append(C.ARM_REST_Q, 0.1)
    chosen._start_primitive("litter-loading")
    held = RobotObs(C.ARM_REST_Q.copy(), -0.6, np.array([0.0, 0.0, 0.35]), np.eye(3))
    chosen.update(0.002, held)
    assert chosen.state == "load"
    chosen.update(0.002, RobotObs(C.ARM_REST_Q.copy(), 0.0, np.array([0.0, 0.0, 0.35]), np.eye(3)))
    assert chosen.state == "failed" and "lost while loading" in chosen.failure
