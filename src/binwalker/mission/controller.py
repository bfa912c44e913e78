"""The mission controller: runs the state machine of `state_machine.py` on simulated time.

It knows the prior map (obstacles, station pose) and what perception reports; it never reads
the litter's true poses. Each tick (50 Hz) it updates what the facts depend on, builds a
`Facts` snapshot (`facts.build_facts`), lets the table pick a transition, runs the actions the
table names for it (bound to methods in `_bind_actions`), and returns an `Actuation`: a base
velocity + height/pitch command for the leg controller and joint targets for the arm and
gripper PD. The parts do the work: `Targets`, `Search`, `Approach`, `Navigator`, `Station`,
`Arm` and `BodyMonitor`.

Phases that cannot run with the subsystems at hand (no manipulation module, a leg controller
that cannot walk) are not faked: the affected items fail with that reason and the reason is
listed in `notes`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from binwalker.estimation.localisation import shift_axis, shift_point
from binwalker.locomotion.interface import BaseCommand
from binwalker.mission.approach import Approach
from binwalker.mission.arm import Arm
from binwalker.mission.attempts import Attempts, revisit_fits
from binwalker.mission.body import BodyMonitor
from binwalker.mission.config import MissionConfig
from binwalker.mission.facts import MissionParts, build_facts, search_exhausted
from binwalker.mission.interfaces import CameraFrame, ItemEstimate, Manipulator, Proprio
from binwalker.mission.navigation import Navigator, build_grids
from binwalker.mission.planning import CommandSmoother, Twist, wrap
from binwalker.mission.prior_map import MapInfo, map_from_scene
from binwalker.mission.search import Search
from binwalker.mission.state_machine import (
    PERCEPTION_STATES,
    TERMINAL,
    WALK_STATES,
    Facts,
    State,
    Transition,
    action_names,
    actions_on,
    next_state,
)
from binwalker.mission.station import Station
from binwalker.mission.station_tags import StationLocator, tag_views
from binwalker.mission.targets import Targets
from binwalker.mission.teleop import Operator
from binwalker.mission.tracks import Track, TrackStatus
from binwalker.robot import constants as C
from binwalker.runtime.loop import Actuation
from binwalker.world.scene import Pose2D

__all__ = ["MapInfo", "MissionConfig", "MissionController", "TransitionRecord", "map_from_scene"]

S = State
# an action of the table: run with this tick's proprio and the transition being taken
Action = Callable[[Proprio, Transition], None]


@dataclass(frozen=True)
class TransitionRecord:
    """A transition taken at `t` [s]: state values `source` -> `target`, its guard and note,
    and the id of the target track at the time (None: no target)."""

    t: float
    source: str
    target: str
    guard: str
    note: str
    target_id: int | None


class MissionController:
    """Litter collection and unloading. Use as the runtime loop's `Brain`."""

    def __init__(
        self,
        world: MapInfo,
        manipulator: Manipulator | None,
        *,
        time_limit_s: float,
        can_walk: bool,
        walk_reason: str = "",
        manipulation_reason: str = "",
        can_stand_up: bool = False,
        operator: Operator | None = None,
        cfg: MissionConfig | None = None,
    ) -> None:
        self.cfg = cfg or MissionConfig()
        self.world = world
        self.time_limit_s = time_limit_s
        self.can_walk, self.walk_reason = can_walk, walk_reason or "leg controller cannot walk"
        self.can_stand_up = can_stand_up
        self.operator = operator
        self.state, self.t_state = S.SEARCH, 0.0
        self.history: list[TransitionRecord] = []
        self.notes: list[str] = []
        self.abort_reason: str | None = None
        self.smoother = CommandSmoother(self.cfg.commands.accel)
        self._t_act: float | None = None  # time of the last actuation
        self._build_parts(manipulator, manipulation_reason or "no manipulation module")
        self._actions = self._bind_actions()
        if not can_walk:
            self.notes.append(self.walk_reason)
        if manipulator is None:
            self.notes.append(self.arm.manipulation_reason)

    def _build_parts(self, manipulator: Manipulator | None, manipulation_reason: str) -> None:
        cfg, world, velocity = self.cfg, self.world, self.cfg.commands.velocity
        self.body = BodyMonitor(cfg.navigation, cfg.safety)
        self.arm = Arm(manipulator, manipulation_reason)
        self.grids = build_grids(world, cfg)
        self.navigator = Navigator(self.grids, cfg.navigation, cfg.station, velocity, self.body)
        self.station = Station(world.station, world.start, self.grids, cfg.station)
        self.search = Search(world, self.navigator, cfg.search, cfg.tracking, velocity)
        self.targets = Targets(cfg.tracking, self.search.coverage, self.station)
        self.approach = Approach(self.targets, self.navigator, cfg.grasp, cfg.approach, velocity)
        self.locator = StationLocator(cfg.station.tag_look_s)
        self.attempts = Attempts(self.targets, self.approach, self.grids, cfg.grasp, cfg.approach)
        self._parts = MissionParts(
            cfg,
            self.body,
            self.arm,
            self.navigator,
            self.search,
            self.station,
            self.targets,
            self.operator,
            self.time_limit_s,
            self.can_walk,
            self.can_stand_up,
            self.locator,
            attempts=self.attempts,
        )

    # --- Brain protocol ------------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.state in TERMINAL

    @property
    def wants_perception(self) -> bool:
        return self.state in PERCEPTION_STATES

    def on_detections(
        self, proprio: Proprio, frame: CameraFrame, detections: list[ItemEstimate]
    ) -> None:
        """Perception's output for a frame captured at `proprio.t` (base pose at capture)."""
        self.search.mark_seen(proprio)
        self.targets.observe(proprio, detections)

    def tick(self, proprio: Proprio) -> Actuation:
        self._update_body(proprio)
        for _ in range(4):  # allow a few immediate transitions in one tick
            self._update_for_facts(proprio)
            tr = next_state(self.state, self.facts(proprio))
            if tr is None:
                break
            self._enter(tr, proprio)
            if self.finished:
                break
        return self._act(proprio)

    def shift_map(self, D: np.ndarray) -> None:
        """A tag fix moved the map frame by the planar transform D (3, 3): the litter tracks,
        held in the odometry frame, move with it (the prior map stays in the map frame)."""
        for tr in self.targets.tracks:
            tr.p_world = shift_point(D, tr.p_world)
            tr.first_p_world = shift_point(D, tr.first_p_world)
            tr.axis_world = shift_axis(D, tr.axis_world)

    # --- what the mission holds ----------------------------------------------------------------
    @property
    def tracks(self) -> list[Track]:
        return self.targets.tracks

    @property
    def target(self) -> Track | None:
        return self.targets.target

    @property
    def carrying(self) -> list[Track]:
        """The tracks in the cabinet since the last unloading."""
        return self.targets.carrying

    @property
    def fall_count(self) -> int:
        return self.body.fall_count

    @property
    def actions(self) -> Mapping[str, Action]:
        """The table's action names bound to what they do."""
        return MappingProxyType(self._actions)

    # --- facts ---------------------------------------------------------------------------------
    def facts(self, pr: Proprio) -> Facts:
        """What the mission knows at `pr.t` (changes nothing)."""
        return build_facts(self._parts, pr, self.state, self.t_state)

    def _update_for_facts(self, pr: Proprio) -> None:
        """Bring what the facts read up to date, before each build (the order fixes the
        outcome): the target's look, stale tracks sent back to the search, then the walk
        estimate to the station when the unloading deadline is to be checked."""
        if self.state in (S.APPROACH, S.REPOSITION):
            self.targets.keep_looking(pr)
            if self.attempts.choose(pr):  # a retry's plan, from a fresh sighting
                self.navigator.set_goal(None)
        self.search.relook_stale_tracks(self.targets.tracks, pr.t)
        exhausted = search_exhausted(self._parts, pr, self.state, self.t_state)
        if self.state == S.SEARCH and exhausted:
            self._revisit(pr)
        if not exhausted and self.station.pose is not None and self.targets.carrying:
            self.station.walk_estimate(pr)

    def _update_body(self, pr: Proprio) -> None:
        """Speed and falls; the operator ending the run; walking progress and stalls."""
        self.body.update(pr)
        nav = self.navigator
        if (
            self.operator is not None
            and self.state in (S.WALK_TO_STATION, S.APPROACH, S.REPOSITION)
            and self.operator.finished(pr.t)
            and nav.blocked is None
        ):
            nav.block("the operator ended the run before getting there")
        if self.state in WALK_STATES and self.operator is None and nav.track_progress(pr):
            stall_s = self.cfg.navigation.stall_s
            if self.state == S.WALK_TO_STATION and self.station.can_retry:
                self._retry_station(pr, stall_s)  # the only way to unload: try another side
            else:
                nav.block(f"no progress toward the goal for {stall_s:.0f} s")

    def _revisit(self, pr: Proprio) -> None:
        """Before unloading (or ending), an item given up is revisited once where the time
        limit still allows it (`attempts.revisit_fits`)."""
        if self.targets.revisit_open() or self.operator is not None or not self.can_walk:
            return
        st = self.station
        walk_m = 0.0
        if st.pose is not None:
            walk_m = (
                st.estimate.length_m
                if st.estimate is not None
                else math.hypot(st.pose.x - pr.p_world[0], st.pose.y - pr.p_world[1])
            )
        failed = TrackStatus.FAILED
        open_ = [tr for tr in self.targets.tracks if tr.revisitable and tr.status == failed]
        if not open_:
            return
        near = min(math.hypot(*(tr.p_world[:2] - pr.p_world[:2])) for tr in open_)
        g = self.cfg.grasp
        if revisit_fits(pr.t, near, walk_m, self.time_limit_s, self.cfg.station, g.max_attempts):
            tr = self.targets.revisit(pr)
            if tr is not None:
                self.notes.append(f"t={pr.t:.1f} s: revisiting item {tr.id} given up before")

    def _retry_station(self, pr: Proprio, stall_s: float) -> None:
        robot = Pose2D(float(pr.p_world[0]), float(pr.p_world[1]), pr.yaw)
        p = self.station.retry_pose(robot)
        if p is None:
            self.navigator.block("no free unloading pose beside the station (map)")
            return
        self.notes.append(
            f"t={pr.t:.1f} s: no progress toward the station for {stall_s:.0f} s, "
            f"retrying from ({p.x:.2f}, {p.y:.2f})"
        )
        self.navigator.set_goal((p.x, p.y, p.yaw))

    # --- transitions ---------------------------------------------------------------------------
    def _enter(self, tr: Transition, pr: Proprio) -> None:
        """Take transition `tr`: record it, switch state, run its actions (`actions_on`)."""
        target = self.targets.target
        self.history.append(
            TransitionRecord(
                pr.t,
                self.state.value,
                tr.target.value,
                tr.guard,
                tr.note,
                None if target is None else target.id,
            )
        )
        self.attempts.on_transition(tr, pr, self.arm)
        self.state, self.t_state = tr.target, pr.t
        self.arm.stop_motion()
        self.navigator.unblock()
        for name in actions_on(tr):
            self._actions[name](pr, tr)

    def _bind_actions(self) -> dict[str, Action]:
        """Every action the table names, bound; the names must match the table's exactly."""
        targets, arm, nav = self.targets, self.arm, self.navigator
        n = self.cfg.grasp.max_attempts
        actions: dict[str, Action] = {
            # the target: choosing it, and how it ends
            "activate_target": lambda pr, tr: targets.activate(pr),
            "forget_target": lambda pr, tr: targets.forget(),
            "count_attempt": lambda pr, tr: targets.count_attempt(),
            "count_reposition": lambda pr, tr: targets.count_reposition(),
            "lose_target": lambda pr, tr: targets.lose("detection lost"),
            # (given up, these are revisited once before unloading: `_revisit`)
            "fail_target_unreachable": lambda pr, tr: targets.fail(
                nav.last_block or "walk blocked", revisitable=True
            ),
            "fail_target_lost": lambda pr, tr: targets.fail("detection lost"),
            "fail_target_no_reposition": lambda pr, tr: targets.fail(
                "cannot reposition the base", revisitable=True
            ),
            "fail_target_ik": lambda pr, tr: targets.fail(
                f"IK infeasible: {arm.failure}", revisitable=True
            ),
            "fail_target_timeouts": lambda pr, tr: targets.fail(
                f"grasp failed {n} times (timeouts)", revisitable=True
            ),
            "fail_target_missed": lambda pr, tr: targets.fail(
                f"missed grasp {n} times", revisitable=True
            ),
            "drop_target": self._drop_target,
            "load_target": lambda pr, tr: targets.load(),
            "mark_unloaded": lambda pr, tr: targets.unload_all(),
            "release_target_fell": lambda pr, tr: targets.release("robot fell"),
            "fail_open_tracks": lambda pr, tr: targets.fail_open(
                self.abort_reason or "mission ended"
            ),
            # walking
            "clear_walk_goal": lambda pr, tr: nav.set_goal(None),
            "plan_approach": self._plan_approach,
            "plan_reposition": self._plan_reposition,
            "plan_station_walk": self._plan_station_walk,
            "plan_tag_view": self._plan_tag_view,
            "search_around_fall": lambda pr, tr: self.search.look_again_around(
                float(pr.p_world[0]), float(pr.p_world[1])
            ),
            # the arm
            "start_grasp_session": lambda pr, tr: arm.start_grasp(targets.target, pr),
            "end_grasp_session": lambda pr, tr: arm.end_session(),
            "open_and_rest_arm": lambda pr, tr: arm.start_primitive(
                "rest-pose", C.GRIPPER_Q_OPEN, pr.t
            ),
            "rest_arm_after_loading": lambda pr, tr: arm.rest_after_loading(pr.t),
            "rest_arm": lambda pr, tr: arm.rest(pr.t),
            "start_box_reaching": self._primitive("box-reaching"),
            "start_close_gripper": self._primitive("close-gripper"),
            "start_box_opening": self._primitive("box-opening"),
            "start_release": self._primitive("release"),
            # ending the mission
            "abort": lambda pr, tr: self._abort(tr.note),
            "abort_blocked": lambda pr, tr: self._abort(f"{tr.note}: {nav.last_block}"),
            "abort_motion_failed": lambda pr, tr: self._abort(f"{tr.note}: {arm.motion_error}"),
        }
        missing, unknown = action_names() - actions.keys(), actions.keys() - action_names()
        if missing or unknown:
            raise ValueError(f"actions not bound: {sorted(missing)}; not in the table: {unknown}")
        return actions

    def _drop_target(self, pr: Proprio, tr: Transition) -> None:
        """The item fell while loading: its track goes where it fell, to be looked for."""
        where = self.attempts.drop_point(self.arm, pr)
        self.targets.drop(self.cfg.grasp.max_attempts, where)
        self.search.look_again_around(float(where[0]), float(where[1]))

    def _abort(self, reason: str) -> None:
        self.abort_reason = reason

    def _plan_approach(self, pr: Proprio, tr: Transition) -> None:
        """A fresh approach: none needed with the item already in the workspace; blocked if
        the robot cannot walk; the operator walks it himself."""
        self.approach.restart()
        self.attempts.choose(pr)  # the plan (a retry's waits for a fresh sighting)
        g = self.cfg.grasp
        if self.targets.in_workspace(pr, g.workspace_x, g.workspace_y):
            self.navigator.set_goal(None)
        elif not self.can_walk:
            self.navigator.block(self.walk_reason)
        elif self.operator is None:
            self.approach.plan(pr, "no free pose to grasp the item from (map)")

    def _plan_reposition(self, pr: Proprio, tr: Transition) -> None:
        """After an IK failure: the approach of the next attempt's plan (another stand-off
        or side, `retry.next_plan`)."""
        self.attempts.choose(pr)
        if not self.can_walk:
            self.navigator.block(self.walk_reason)
            return
        self.approach.plan(pr, "no free pose to reposition to")

    def _plan_station_walk(self, pr: Proprio, tr: Transition) -> None:
        """Choose the unloading pose and walk there (standing at it already: no walk needed
        even without walking)."""
        here = Pose2D(float(pr.p_world[0]), float(pr.p_world[1]), pr.yaw)
        pose = self.station.choose_pose(near=here)
        if pose is None:
            self.navigator.block("no free unloading pose beside the station (map)")
            return
        if self.operator is not None:
            return
        near = math.hypot(pose.x - pr.p_world[0], pose.y - pr.p_world[1])
        near = near <= self.cfg.station.along_tol
        if not self.can_walk and not (near and abs(wrap(pose.yaw - pr.yaw)) <= 0.08):
            self.navigator.block(self.walk_reason)
            return
        self.navigator.set_goal((pose.x, pose.y, pose.yaw))

    def _plan_tag_view(self, pr: Proprio, tr: Transition) -> None:
        """Walk to the first view of a station tag (`station_tags.tag_views`)."""
        views = tag_views(
            self.world.tags, self.grids.walk, self.cfg.station.tag_view_m, self.station.chosen
        )
        view = self.locator.start(views)
        walked = "no tag fix yet" if pr.fix_walk_m is None else f"{pr.fix_walk_m:.1f} m"
        if view is None:
            self.navigator.block("no free view of the station's tags on the map")
            return
        self.notes.append(
            f"t={pr.t:.1f} s: near the station without a fresh tag fix ({walked}): looking at "
            f"tag {view.tag_id} from ({view.pose.x:.2f}, {view.pose.y:.2f})"
        )
        if not self.can_walk:
            return
        self.navigator.set_goal((view.pose.x, view.pose.y, view.pose.yaw))

    def _locate_walk(self, pose: Pose2D, pr: Proprio) -> Twist:
        """Walk to the current tag view; standing there, wait for a fix, then the next view."""
        nav = self.navigator
        if self.locator.current is None:
            return Twist()
        twist = nav.follow(pose, self.grids.walk, final_tol=0.1, yaw_tol=0.08)
        if not nav.arrived:
            return twist
        before = self.locator.current
        view = self.locator.at_view(pr.t)
        if view is not None and view is not before:
            self.notes.append(
                f"t={pr.t:.1f} s: tag {before.tag_id} not seen: trying tag {view.tag_id}"
            )
            nav.set_goal((view.pose.x, view.pose.y, view.pose.yaw))
        return Twist()

    def _primitive(self, name: str) -> Action:
        return lambda pr, tr: self.arm.start_primitive(name, self.arm.gripper, pr.t)

    # --- actuation -----------------------------------------------------------------------------
    def _act(self, pr: Proprio) -> Actuation:
        dt = 0.0 if self._t_act is None else max(0.0, pr.t - self._t_act)
        self._t_act = pr.t
        self.arm.update(pr, dt, self.state.value)
        twist = self._walk(pr) if self.state in WALK_STATES else Twist()
        twist = self.smoother.step(twist, dt)  # operator commands too: keys jump by 0.1
        goal = self.arm.goal
        cmd = BaseCommand(
            vx=twist.vx,
            vy=twist.vy,
            wz=twist.wz,
            height=goal.height,
            pitch=goal.pitch,
            stand_up=self.state == S.STAND_UP and self.body.stand_up_due(),
        )
        return Actuation(cmd, goal.q_arm.copy(), self.arm.gripper)

    def _walk(self, pr: Proprio) -> Twist:
        if self.operator is not None:
            return self.operator.command(pr.t)
        if not self.can_walk:
            return Twist()
        pose = Pose2D(float(pr.p_world[0]), float(pr.p_world[1]), pr.yaw)
        if self.state != S.WALK_TO_STATION:
            away = self.navigator.leave_station(pose)
            if away is not None:
                return away
        if self.state == S.SEARCH:  # a blocked search viewpoint is given up, not a dead end
            return self.search.walk(pose)
        if self.navigator.blocked is not None:
            return Twist()
        if self.state in (S.APPROACH, S.REPOSITION):
            return self.approach.walk(pr, pose)
        if self.state == S.LOCATE_STATION:
            return self._locate_walk(pose, pr)
        return self.navigator.walk_to_unloading_pose(pose)
