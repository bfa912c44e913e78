"""The grasp attempts on the current target, as the mission runs them: each attempt's plan is
chosen by `retry.next_plan` from a perception update of the item's track newer than the last
failed attempt, applied to the approach (stand-off, side) and the grasp (mode, wrist turn,
ground height), and recorded with its outcome in the track's `attempts_detail`.

The controller calls `choose` while approaching (it does nothing until the track is fresh),
and `on_transition` before each transition's actions: the transition tells how the attempt
under way ended.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from binwalker.mission.approach import Approach
from binwalker.mission.arm import Arm
from binwalker.mission.behaviours import room_beyond
from binwalker.mission.config import ApproachConfig, GraspConfig, StationConfig
from binwalker.mission.interfaces import Proprio
from binwalker.mission.litter_kinds import kind_of
from binwalker.mission.navigation import MissionGrids
from binwalker.mission.retry import (
    HEADING_TOL,
    AttemptPlan,
    Limits,
    Observation,
    ground_under_item,
    next_plan,
    wrap,
)
from binwalker.mission.state_machine import State, Transition
from binwalker.mission.station import unload_due
from binwalker.mission.targets import Targets
from binwalker.mission.tracks import Track
from binwalker.world.litter import litter_spec

S = State
HEADINGS = 16  # sides tried round an item (as `behaviours.approach_pose`)
# [s] per grasp attempt of a revisit, walks aside, in the time check before one (`fits`)
REVISIT_ATTEMPT_S = 30.0
REVISIT_WALK_SPEED = 0.3  # [m/s] assumed for the walk to a revisited item


def observation(track: Track, pr: Proprio) -> Observation:
    """The track's latest estimate as the retry rule reads it (ground from depth)."""
    p = track.p_world
    spec = litter_spec(kind_of(track.kind))
    ground = ground_under_item(float(p[2]), spec.rest_height, float(pr.ground_z))
    has_axis = spec.has_axis and track.axis_world is not None
    bearing = math.atan2(float(p[1] - pr.p_world[1]), float(p[0] - pr.p_world[0]))
    item = (float(p[0]), float(p[1]), float(p[2]))
    return Observation(float(track.last_seen), item, ground, has_axis, bearing)


def free_headings(
    grids: MissionGrids, item: tuple[float, float], standoff: float, cfg: ApproachConfig
) -> tuple[float, ...]:
    """Base headings [rad] from which the item can be faced at `standoff` with the base on
    free ground of the walking map and, where any has it, room beyond the item for the
    loading sweep: the approach poses `behaviours.approach_pose` would walk to."""
    free = []
    for k in range(HEADINGS):
        h = wrap(2 * math.pi * k / HEADINGS)
        if grids.walk.is_free(item[0] - standoff * math.cos(h), item[1] - standoff * math.sin(h)):
            free.append(h)
    room = [room_beyond(grids.walk, item, h, cfg.sweep_m) for h in free]
    ok = [h for h, m in zip(free, room, strict=True) if m >= cfg.sweep_clearance]
    if ok or not free:
        return tuple(ok)
    return (free[int(np.argmax(room))],)


def outcome_of(tr: Transition, arm: Arm) -> str | None:
    """How the attempt under way ends on taking `tr` (None: it goes on)."""
    src, dst, guard = tr.source, tr.target, tr.guard
    if dst == S.STAND_UP:
        return "fell"
    if dst == S.ABORTED:
        return "aborted"
    if src == S.IK and guard.startswith("ik_failed"):
        return "ik_failed"
    if guard == "state_timeout":
        return "timeout"
    if guard in ("missed_retry", "missed_give_up"):
        return "dropped" if arm.grasp_failed("dropped") else "missed"
    if src == S.LITTER_LOADING and guard == "dropped":
        return "dropped"
    if src == S.OPEN_GRIPPER:
        return "held"
    return None


class Attempts:
    """Plans, applies and records the grasp attempts on `targets.target`."""

    def __init__(
        self,
        targets: Targets,
        approach: Approach,
        grids: MissionGrids,
        grasp: GraspConfig,
        approach_cfg: ApproachConfig,
    ) -> None:
        self._targets, self._approach, self._grids, self._grasp = targets, approach, grids, grasp
        self._approach_cfg = approach_cfg
        self._open: dict | None = None  # the record of the attempt under way

    def limits(self, item: tuple[float, float]) -> Limits:
        g = self._grasp
        lo, hi = g.workspace_x
        rng = (lo + 0.01, hi - 0.01)
        sides = free_headings(self._grids, item, g.grasp_x, self._approach_cfg)
        return Limits(g.grasp_x, rng, sides)

    def choose(self, pr: Proprio) -> bool:
        """Choose the target's next plan if it has none and its track is fresh, and apply it
        to the approach; True when a new plan was chosen. A target with no untried plan left
        is given up."""
        tr = self._targets.target
        if tr is None:
            return False
        new = False
        if tr.plan is None:
            if not tr.fresh:
                return False
            obs = observation(tr, pr)
            outcome = tr.last_outcome or "missed"
            plan = next_plan(tr.failed_plans, outcome, obs, self.limits(obs.item[:2]))
            if plan is None:
                self._targets.fail("no untried grasp plan left")
                return False
            tr.plan, new = plan, True
        if tr.failed_plans and not self._approach.strict:
            # a retry (or its approach begun again): the stand-off and side are waited for
            last = tr.failed_plans[-1].approach_heading
            turn = abs(wrap(tr.plan.approach_heading - last)) >= HEADING_TOL
            self._approach.use_plan(tr.plan.standoff, tr.plan.approach_heading if turn else None)
            new = True
        return new

    def ready(self, pr: Proprio) -> bool:
        """The target has a plan and the base stands as it says (`Approach.at_plan`)."""
        tr = self._targets.target
        return tr is not None and tr.plan is not None and self._approach.at_plan(pr)

    def on_transition(self, tr: Transition, pr: Proprio, arm: Arm) -> None:
        """Before `tr`'s actions: entering IK starts an attempt (its plan refreshed from the
        latest estimate); a transition that ends the attempt under way records its outcome."""
        target = self._targets.target
        if target is None or target.plan is None:
            return
        if tr.target == S.IK:
            obs = observation(target, pr)
            target.plan = replace(target.plan, item=obs.item, ground_z=obs.ground_z)
            if not self._approach.strict:  # the side was not chosen: the one walked to
                target.plan = replace(target.plan, approach_heading=wrap(pr.yaw))
            self._open = _record(target.plan, pr, bool(target.revisits))
            return
        outcome = outcome_of(tr, arm) if self._open is not None else None
        if outcome is None:
            return
        assert self._open is not None
        target.attempts_detail.append({**self._open, "outcome": outcome})
        self._open = None
        if outcome != "held":
            target.failed_plans.append(target.plan)
            target.last_outcome = outcome
            if outcome != "ik_failed":  # the item may have moved: see it again first
                target.t_failed = pr.t
        target.plan = None

    def drop_point(self, arm: Arm, pr: Proprio) -> np.ndarray:
        """Where a dropped item is to be looked for: below the gripper when it was lost, or
        under the base when the session does not say."""
        p = arm.lost_at
        if p is None:
            p = np.array([pr.p_world[0], pr.p_world[1], pr.ground_z])
        p = np.asarray(p, float).copy()
        target = self._targets.target
        kind = kind_of(target.kind) if target is not None else "bottle_500ml"
        p[2] = float(pr.ground_z) + litter_spec(kind).rest_height
        return p


def revisit_fits(
    t: float,
    walk_to_item_m: float,
    walk_to_station_m: float,
    time_limit_s: float,
    station: StationConfig,
    max_attempts: int,
) -> bool:
    """Whether a revisit still leaves the unloading deadline (`station.unload_due`) met: the
    walk to the item, `max_attempts` attempts, then the walk to the station and unloading."""
    spend = walk_to_item_m / REVISIT_WALK_SPEED + max_attempts * REVISIT_ATTEMPT_S
    return not unload_due(t + spend, walk_to_station_m, time_limit_s, station)


def _record(plan: AttemptPlan, pr: Proprio, revisit: bool) -> dict:
    return {
        "t": round(float(pr.t), 3),
        "mode": plan.mode,
        "wrist_yaw_deg": round(math.degrees(plan.wrist_yaw), 1),
        "standoff_m": round(plan.standoff, 3),
        "approach_heading_deg": round(math.degrees(plan.approach_heading), 1),
        "ground_z_m": round(plan.ground_z, 4),
        "revisit": revisit,
    }
