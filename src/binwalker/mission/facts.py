"""The `Facts` snapshot that the state machine's guards read, built from the mission's parts.

`build_facts` only queries the parts; it changes nothing. What the facts depend on but must
be updated first (the target's look, stale tracks sent back to the search, the walk estimate
to the station) is the controller's update step, run before each build.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from binwalker.mission.arm import Arm
from binwalker.mission.attempts import Attempts
from binwalker.mission.body import BodyMonitor
from binwalker.mission.config import MissionConfig
from binwalker.mission.interfaces import Proprio
from binwalker.mission.navigation import Navigator
from binwalker.mission.search import Search
from binwalker.mission.state_machine import ARM_STATES, Facts, State
from binwalker.mission.station import Station, unload_due
from binwalker.mission.station_tags import StationLocator
from binwalker.mission.targets import Targets
from binwalker.mission.teleop import Operator

S = State


@dataclass(frozen=True)
class MissionParts:
    """The mission's parts and fixed settings, as the facts read them."""

    cfg: MissionConfig
    body: BodyMonitor
    arm: Arm
    navigator: Navigator
    search: Search
    station: Station
    targets: Targets
    operator: Operator | None
    time_limit_s: float  # [s] of simulated time
    can_walk: bool
    can_stand_up: bool
    locator: StationLocator
    attempts: Attempts | None = None  # None: grasps start without a plan to wait for


def search_exhausted(parts: MissionParts, pr: Proprio, state: State, t_state: float) -> bool:
    """The search is over: the operator's count is collected, the operator is done, the robot
    (unable to walk) has looked from where it stands for `look_s`, or no view is left."""
    wanted = parts.cfg.search.collect_count
    targets = parts.targets
    if wanted is not None and len(targets.carrying) + len(targets.unloaded) >= wanted:
        return True
    if parts.operator is not None:
        return parts.operator.finished(pr.t)
    if not parts.can_walk:  # it can only look from where it stands, each time it searches
        return state == S.SEARCH and pr.t - t_state >= parts.cfg.search.look_s
    return parts.search.done


def time_to_unload(parts: MissionParts, pr: Proprio) -> bool:
    """Carrying litter, with only the walk to the station (its latest `walk_estimate`) and
    the reserve left before the time limit."""
    station, targets = parts.station, parts.targets
    if station.pose is None or not targets.carrying:
        return False
    assert station.estimate is not None  # the update step estimates it in this case
    return unload_due(pr.t, station.estimate.length_m, parts.time_limit_s, parts.cfg.station)


def build_facts(parts: MissionParts, pr: Proprio, state: State, t_state: float) -> Facts:
    """What the mission knows at `pr.t`, in state `state` (entered at `t_state` [s])."""
    cfg, st = parts.cfg, state
    targets, arm, body, target = parts.targets, parts.arm, parts.body, parts.targets.target
    approaching = st in (S.APPROACH, S.REPOSITION)
    exhausted = search_exhausted(parts, pr, st, t_state)
    # an item revisited before unloading (`MissionController._revisit`) is handled first
    revisiting = targets.revisit_open()
    unload_wanted = (exhausted and not revisiting) or time_to_unload(parts, pr)
    if parts.operator is not None and parts.operator.unload_requested(pr.t):
        unload_wanted = True
    in_workspace = (
        approaching
        and targets.in_workspace(pr, cfg.grasp.workspace_x, cfg.grasp.workspace_y)
        and body.settled(pr.t)
        and (parts.attempts is None or parts.attempts.ready(pr))
    )
    at_station = st == S.WALK_TO_STATION and parts.station.arrived(
        pr, body.settled(pr.t), parts.navigator.t_progress
    )
    localised = pr.fix_walk_m is not None and pr.fix_walk_m <= cfg.station.fix_walk_m
    chosen = parts.station.chosen
    near_station = chosen is not None and (
        math.hypot(chosen.x - pr.p_world[0], chosen.y - pr.p_world[1])
        <= cfg.station.locate_within_m
    )
    return Facts(
        has_target=targets.pick(pr) is not None if st == S.SEARCH else target is not None,
        target_visible=targets.visible(pr.t),
        in_workspace=in_workspace,
        ik_ok=st == S.IK and arm.phase_past("ik"),
        ik_failed=st == S.IK and arm.grasp_failed("ik"),
        reposition_left=cfg.grasp.max_repositions - target.repositions if target is not None else 0,
        motion_done=arm.motion_done(pr.t) or arm.phase_finished(st.value),
        holding=arm.holding,
        attempts_left=cfg.grasp.max_attempts - target.attempts if target is not None else 0,
        at_station=at_station,
        station_localised=localised,
        needs_station_fix=st == S.WALK_TO_STATION and near_station and not localised,
        tag_search_failed=st == S.LOCATE_STATION and parts.locator.exhausted,
        unload_wanted=unload_wanted,
        carrying=bool(targets.carrying),
        search_exhausted=exhausted,
        has_station=parts.station.pose is not None,
        fallen=body.fallen,
        can_stand_up=parts.can_stand_up,
        stood_up=st == S.STAND_UP and not body.fallen and body.upright_for(pr.t) > 1.0,
        stand_up_failed=st == S.STAND_UP and pr.t - t_state > cfg.safety.stand_up_timeout_s,
        time_up=pr.t >= parts.time_limit_s,
        walk_blocked=parts.navigator.blocked is not None,
        motion_failed=arm.motion_error is not None,
        state_timeout=st in ARM_STATES and pr.t - t_state > cfg.safety.state_timeout_s,
    )
