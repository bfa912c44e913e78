"""The mission controller: runs the state machine of `state_machine.py` on simulated time.

It knows the prior map (obstacles, station pose) and what perception reports; it never reads
the litter's true poses. Each tick (50 Hz) it fills a `Facts` snapshot, lets the table pick a
transition, runs the entered state's set-up (IK, a primitive, a path), and returns an
`Actuation`: a base velocity + height/pitch command for the leg controller and joint targets for
the arm and gripper PD.

Phases that cannot run with the subsystems at hand (no manipulation module, a leg controller
that cannot walk) are not faked: the affected items fail with that reason and the reason is
listed in `notes`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from binwalker.locomotion.interface import BaseCommand
from binwalker.mission.behaviours import (
    Coverage,
    View,
    ViewPlanner,
    approach_pose,
    room_beyond,
    search_area,
    servo_to_item,
    unloading_pose,
    unloading_poses,
)
from binwalker.mission.interfaces import (
    GRASP_PHASES,
    ArmGoal,
    ArmMotion,
    CameraFrame,
    GraspSession,
    ItemEstimate,
    Manipulator,
    Proprio,
)
from binwalker.mission.planner import (
    TURN_DRIFT,
    AccelLimits,
    CommandSmoother,
    Footprint,
    OccupancyGrid,
    Twist,
    VelocityLimits,
    add_soft,
    approach_beside,
    astar,
    away_from,
    build_grid,
    distance_to,
    follow_path,
    in_frame,
    line_free,
    near_steps,
    remaining_length,
    side_pose,
    wrap,
)
from binwalker.mission.state_machine import TERMINAL, Facts, State, next_state
from binwalker.mission.teleop import Operator
from binwalker.mission.tracks import Track, TrackStatus, update_tracks
from binwalker.robot import constants as C
from binwalker.runtime.loop import Actuation
from binwalker.world.scene import Pose2D
from binwalker.world.terrain import Heightfield

S = State
WALK_STATES = frozenset({S.SEARCH, S.APPROACH, S.REPOSITION, S.WALK_TO_STATION})
PERCEPTION_STATES = frozenset({S.SEARCH, S.APPROACH, S.REPOSITION, S.IK, S.RETREAT})
ARM_STATES = frozenset(
    {
        S.PRE_GRASP,
        S.GRASP,
        S.VERIFY,
        S.RETREAT,
        S.LITTER_LOADING,
        S.OPEN_GRIPPER,
        S.REST_POSE,
        S.BOX_REACHING,
        S.CLOSE_GRIPPER,
        S.BOX_OPENING,
        S.RELEASE,
        S.UNLOAD_REST_POSE,
    }
)


@dataclass(frozen=True)
class MissionConfig:
    """Tunable parameters. Lengths [m], times [s] of simulated time, angles [rad]."""

    grasp_x: float = 0.65  # where the approach puts the item, base frame x
    workspace_x: tuple[float, float] = (0.57, 0.75)  # grasp workspace on the ground, base x
    workspace_y: float = 0.08  # |base y| of the item
    # the final servo walks straight at the item only where that stretch keeps the base centre
    # this far from every footprint (half-width 0.19 m + margin) and the nose off them; else
    # the robot walks the grid to a free approach pose (hard_02: a crushed bottle 0.14 m
    # behind a bench, and the servo pushed the robot into the bench's near side for 20 s)
    servo_clearance: float = 0.3
    # the approach prefers headings with the ground this far beyond the item clear of the map
    # by `approach_sweep_clearance` (the loading motion's gripper swings out there)
    approach_sweep_m: float = 0.35
    approach_sweep_clearance: float = 0.08
    # the walk to an approach pose stops this much farther back than the stand-off, where
    # free: at the stand-off the item lies on the image's bottom edge, and after a walk round
    # a bench on a stale estimate it was cut off there and never seen again (hard_02)
    approach_lookback_m: float = 0.25
    settle_speed: float = 0.05  # base speed [m/s] below which the base counts as settled
    settle_s: float = 0.5
    detection_lost_s: float = 6.0
    max_losses: int = 3
    max_attempts: int = 3  # grasp attempts per item
    max_repositions: int = 2  # IK failures answered by moving the base
    min_hits: int = 2  # sightings before a track becomes a target
    min_score: float = 0.5
    track_gate_m: float = 0.3
    # Station centre to base centre along base -y, for the 0.60 m side. The litter slides out
    # of the right door and drops just past the box's near wall. With the robot standing
    # beside the box (the unloading chain of tests/beside_station, box moved) the bottle
    # landed in the box for offsets 0.45-0.52 m and along-offsets -0.1..+0.15 m, and was
    # thrown out from 0.53 m (wedged between the opening door and the wall). Closer than
    # 0.49 m the right feet (0.17 m from the centre line) touch the 0.20 m wall clearance.
    station_offset: float = 0.50
    station_tol: float = 0.15  # [m] along the box side (the box is 0.6-0.7 m long)
    station_cross_tol: float = 0.02  # [m] across it: 0.48-0.52 m from the box centre
    station_goal_tol: float = 0.02  # [m] the walk's end tolerance (inside the cross window)
    station_yaw_tol: float = 0.12
    inflation: float = 0.55  # robot half-length (0.45 m) + 0.1 m for path-following error
    station_inflation: float = 0.1  # around the station (the robot must stand next to it)
    # the walk to the station keeps the robot's centre this far from the box (half-length
    # 0.33 m + 0.12 m) until the final straight approach: with only `station_inflation` the
    # path cut past the box's corner and the robot's nose pushed against its wall for 25 s
    station_clearance: float = 0.45
    search_margin: float = 0.8  # search area: bounding box of the map's objects grown by this
    # how many items the operator asks for (`binwalker run --collect N`, the demo's three
    # bottles): once that many are in the cabinet or unloaded, the search ends (then the
    # unloading, then done). None: the search covers the whole area, as in the benchmarks
    collect_count: int | None = None
    # next-best-view search (`ViewPlanner`): lattice of viewpoints, views showing fewer unseen
    # 0.25 m cells than `view_min_cells` are not worth walking to (the search is then done)
    view_spacing: float = 0.5
    view_headings: int = 12
    view_min_cells: int = 6
    # a view is dropped once the walk there has shown all but this share of its cells
    view_keep_fraction: float = 0.25
    # a pending item not seen for 4 x detection_lost_s: its ground (this radius [m]) is made
    # unseen again, so the search goes back to look, at most `max_relooks` times per item
    relook_radius: float = 0.45
    max_relooks: int = 1
    stall_s: float = 25.0  # no progress toward a walk goal for this long: blocked
    unstick_s: float = 6.0  # no progress for this long, far from the goal: back off and replan
    unstick_backup_s: float = 1.5  # how long to walk backwards when unsticking
    unstick_speed: float = 0.25  # [m/s]
    skip_after_unsticks: int = 2  # a search viewpoint needing this many unsticks is skipped
    # Turning in place mid-walk, the gripper at its rest pose (0.73 m ahead of the base
    # centre, 0.7 m up) sweeps a circle into a table top that `inflation` keeps clear only of
    # the legs: closer than this to an obstacle the base first steps straight away from it,
    # if the room is within `turn_room_step` (picnic_01: turning with the gripper against a
    # table's end, the base turned at 0.05 rad/s for 40 s).
    turn_clearance: float = 0.75
    turn_room_step: float = 0.3
    # On rough ground the walks keep `step_margin` [m] from step edges (height jumps over
    # `step_jump` [m] between 5 cm elevation samples) and cross one only where no path avoids
    # it: the policy shipped in the eleventh session (trained on flat ground only) fell in 14 of
    # 20 walks over rings of 5 cm steps and 4 of 20 over 2 cm ones (`binwalker eval locomotion
    # --terrain steps`); hard_09 fell at a 4.5 cm step.
    # 0 disables.
    step_jump: float = 0.02
    step_margin: float = 0.4
    reserve_s: float = 60.0  # keep this much time for walking to the station and unloading
    station_speed: float = 0.25  # [m/s] used to estimate the walk time to the station
    station_approach_m: float = 1.4  # final straight walk onto the unloading pose
    # that straight walk runs this far to the left of the unloading pose (its feet 0.13 m
    # clear of the box wall), then the robot side-steps onto the pose (`approach_beside`)
    station_side_step: float = 0.12
    station_line_speed: float = 0.25  # [m/s] along that line
    # leaving the station (after unloading, or passing it): closer than this to the box, the
    # robot first steps straight away from it (turning in place beside it swept the rear legs
    # into the wall)
    station_leave_m: float = 0.4
    turn_cost_m: float = 1.0  # choosing the unloading side: a radian of turning costs this much
    no_straight_cost_m: float = 3.0  # and a side with no straight approach this much more
    station_patience_s: float = 8.0  # fine positioning without progress: accept within 0.2 m
    look_s: float = 3.0  # standing still (no walking possible): look this long, then give up
    state_timeout_s: float = 25.0  # an arm state lasting this long is stuck
    # still down this long after falling: give up (a stand-up sequence takes 5.8 s)
    stand_up_timeout_s: float = 20.0
    # down this long before the legs are asked to stand up: a stumble past the fall tilt
    # that the policy catches by itself must not start the sequence (it folds the legs: in
    # hard_09 that turned each stumble into a fall)
    stand_up_delay_s: float = 1.0
    spill_radius_m: float = 1.5  # ground searched again around a fall
    fall_tilt: float = 0.9  # base tilt from vertical that counts as fallen
    fall_height: float = 0.17  # base height above ground that counts as fallen
    limits: VelocityLimits = field(default_factory=VelocityLimits)
    accel: AccelLimits = field(default_factory=AccelLimits)  # rate limits of base commands
    # share of the policy's trained command ranges the mission uses (the policy falls more
    # near the edges of its ranges: sharp arcs started from standstill)
    limit_fraction: float = 0.7
    # turning in place: the whole trained yaw range (the policy turns at a fraction of it)
    turn_limit_fraction: float = 1.0


@dataclass(frozen=True)
class MapInfo:
    """The robot's prior map: footprints of obstacles (and station), station pose, bounds."""

    footprints: tuple[Footprint, ...]
    station: Pose2D | None
    bounds: tuple[float, float, float, float]  # xmin, xmax, ymin, ymax [m]
    start: Pose2D = field(default_factory=Pose2D)  # where the robot starts
    # the site's elevation map (rough ground), as a robot that surveyed the site has it; the
    # planner keeps clear of its step edges (`MissionConfig.step_margin`); None: flat
    elevation: Heightfield | None = None


@dataclass(frozen=True)
class TransitionRecord:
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
        self.manip = manipulator
        self.time_limit_s = time_limit_s
        self.can_walk, self.walk_reason = can_walk, walk_reason or "leg controller cannot walk"
        self.manipulation_reason = manipulation_reason or "no manipulation module"
        self.can_stand_up = can_stand_up
        self.operator = operator
        self.state = S.SEARCH
        self.t_state = 0.0
        self.tracks: list[Track] = []
        self.target: Track | None = None
        self.history: list[TransitionRecord] = []
        self.notes: list[str] = []
        self.abort_reason: str | None = None
        self.goal = ArmGoal(C.ARM_REST_Q.copy())  # last commanded arm goal
        self.gripper = C.GRIPPER_Q_CLOSED
        self.motion: ArmMotion | None = None
        self._t_act: float | None = None
        self._station_retries = 0
        self._goal_unsticks = 0  # unstick manoeuvres since the walk goal was set
        # walk to the station: (t, metres, side ranked best, t of that ranking)
        self._walk_est: tuple[float, float, Pose2D | None, float] | None = None
        self._t_look = -math.inf  # when the current approach started looking for its target
        self.smoother = CommandSmoother(self.cfg.accel)
        self._motion_error: str | None = None
        self.motion_t0 = 0.0
        self.session: GraspSession | None = None
        self._session_fail = ""  # failure of a session for a target without manipulation
        self.carrying: list[Track] = []
        self.unloaded_tracks: list[Track] = []
        self.unload_count = 0
        self._standoff = self.cfg.grasp_x
        self._path: list[tuple[float, float]] | None = None
        self._path_goal: tuple[float, float, float | None] | None = None
        self._best_dist = math.inf
        self._t_best = 0.0
        self._yaw_best = 0.0  # heading at the last progress mark
        self._backup_until = -math.inf
        self._t_unstick = -math.inf
        self.unstick_count = 0
        self._blocked: str | None = None
        self._prev: Proprio | None = None
        self._speed = 0.0
        self._t_slow = 0.0
        self._fallen = False
        self._t_upright = 0.0  # last time the base counted as fallen
        self._t_fell = 0.0  # when the base last went from upright to fallen
        self.fall_count = 0
        self._dropped = False
        prints = list(world.footprints)
        self.grid: OccupancyGrid = build_grid(prints, world.bounds, inflation=self.cfg.inflation)
        station_prints = [p for p in prints if not self._is_station(p)]
        self._obstacle_prints = station_prints  # benches and tables: what turning must clear
        # the station box's footprint (None without a station), looked up once
        self._station_fp = next((p for p in prints if self._is_station(p)), None)
        grid = build_grid(station_prints, world.bounds, inflation=self.cfg.inflation)
        approach = build_grid(station_prints, world.bounds, inflation=self.cfg.inflation)
        if world.station is not None:
            st = self._station_fp
            assert st is not None
            near = build_grid([st], world.bounds, inflation=self.cfg.station_inflation)
            grid.occupied |= near.occupied
            clear = build_grid([st], world.bounds, inflation=self.cfg.station_clearance)
            approach.occupied |= clear.occupied
        self.station_grid = grid  # where the robot may stand: beside the box
        self.servo_grid = build_grid(prints, world.bounds, inflation=self.cfg.servo_clearance)
        self.approach_grid = approach  # how it walks there: clear of the box
        self.step_cells = 0  # walking-grid cells kept clear of step edges
        if world.elevation is not None:
            # not the servo's grid: its short walks onto an item must reach items near edges
            # the grids share bounds and resolution: one mask for all three
            near = near_steps(world.elevation, self.cfg.step_jump, self.cfg.step_margin, self.grid)
            self.step_cells = add_soft(self.grid, near)
            add_soft(self.station_grid, near)
            add_soft(self.approach_grid, near)
        self._station_pose: Pose2D | None = None
        start = (world.start.x, world.start.y)
        self.coverage = Coverage(
            search_area(world.footprints, world.bounds, start, self.cfg.search_margin),
            world.footprints,
        )
        lim = self.cfg.limits
        self.views = ViewPlanner(
            self.coverage,
            self.grid,
            spacing=self.cfg.view_spacing,
            headings=self.cfg.view_headings,
            speed=0.8 * lim.vx,
        )
        self._view: View | None = None  # the viewpoint being walked to
        self._view_gain0 = 0  # its unseen cells when it was chosen
        self.views_visited = 0
        self._search_done = False  # no view left worth walking to
        if not can_walk:
            self.notes.append(self.walk_reason)
        if manipulator is None:
            self.notes.append(self.manipulation_reason)

    # --- Brain protocol -------------------------------------------------------------------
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
        self.coverage.mark_view(float(proprio.p_world[0]), float(proprio.p_world[1]), proprio.yaw)
        obs = []
        for d in detections:
            if d.score < self.cfg.min_score:
                continue
            p = proprio.base_to_world(d.p_base)
            if self._in_station(p):
                continue  # litter already unloaded into the station
            axis = None if d.axis_base is None else proprio.R_world_base @ d.axis_base
            obs.append((d.kind, p, axis))
        update_tracks(self.tracks, proprio.t, obs, gate_m=self.cfg.track_gate_m)

    def _in_station(self, p_world: np.ndarray) -> bool:
        fp = self._station_fp
        return fp is not None and float(fp.signed_distance(p_world[0], p_world[1])) < 0.05

    def tick(self, proprio: Proprio) -> Actuation:
        self._update_body(proprio)
        for _ in range(4):  # allow a few immediate transitions in one tick
            tr = next_state(self.state, self._facts(proprio))
            if tr is None:
                break
            self._enter(tr.target, proprio, tr.guard, tr.note)
            if self.finished:
                break
        return self._act(proprio)

    # --- facts ----------------------------------------------------------------------------
    def _facts(self, pr: Proprio) -> Facts:
        cfg, st = self.cfg, self.state
        # A target chosen from memory (seen up to 4 x detection_lost_s ago) gets a fresh
        # detection_lost_s to be seen again from the moment the approach starts; it used to be
        # declared lost in the tick it was chosen, three times over, and then given up.
        if st in (S.APPROACH, S.REPOSITION) and not self._expects_to_see(pr):
            # not seeing a target outside the camera's view is no sign that it is gone (hard_02:
            # walking round a bench to the item's far side, it was "lost" three times over)
            self._t_look = pr.t
        target_visible = self.target is not None and (
            pr.t - max(self.target.last_seen, self._t_look) <= cfg.detection_lost_s
        )
        motion_done = self.motion is not None and pr.t - self.motion_t0 >= self.motion.duration
        time_up = pr.t >= self.time_limit_s
        self._relook_stale_tracks(pr)
        exhausted = self._search_exhausted(pr)
        unload_wanted = exhausted or self._time_to_unload(pr)
        if self.operator is not None and self.operator.unload_requested(pr.t):
            unload_wanted = True
        return Facts(
            has_target=self._pick_target(pr) is not None
            if st == S.SEARCH
            else (self.target is not None),
            target_visible=target_visible,
            in_workspace=st in (S.APPROACH, S.REPOSITION) and self._in_workspace(pr),
            ik_ok=st == S.IK and self._phase_past("ik"),
            ik_failed=st == S.IK and self._session_failed("ik"),
            reposition_left=(
                cfg.max_repositions - self.target.repositions if self.target is not None else 0
            ),
            motion_done=motion_done or self._session_done(st),
            holding=self.session is not None and self.session.phase != "failed",
            attempts_left=(
                cfg.max_attempts - self.target.attempts if self.target is not None else 0
            ),
            at_station=st == S.WALK_TO_STATION and self._at_station(pr),
            unload_wanted=unload_wanted,
            carrying=bool(self.carrying),
            search_exhausted=exhausted,
            has_station=self.world.station is not None,
            fallen=self._fallen,
            can_stand_up=self.can_stand_up,
            stood_up=st == S.STAND_UP and not self._fallen and pr.t - self._t_upright > 1.0,
            stand_up_failed=st == S.STAND_UP and pr.t - self.t_state > cfg.stand_up_timeout_s,
            time_up=time_up,
            walk_blocked=self._blocked is not None,
            motion_failed=self._motion_error is not None,
            state_timeout=st in ARM_STATES and pr.t - self.t_state > cfg.state_timeout_s,
        )

    def _update_body(self, pr: Proprio) -> None:
        if self._prev is not None and pr.t > self._prev.t:
            v = np.linalg.norm(pr.p_world[:2] - self._prev.p_world[:2]) / (pr.t - self._prev.t)
            self._speed = 0.7 * self._speed + 0.3 * float(v)
        if self._speed > self.cfg.settle_speed:
            self._t_slow = pr.t
        self._prev = pr
        height = pr.p_world[2] - pr.ground_z
        fallen = pr.tilt > self.cfg.fall_tilt or height < self.cfg.fall_height
        if fallen and not self._fallen:
            self.fall_count += 1
            self._t_fell = pr.t
        if fallen:
            self._t_upright = pr.t
        self._fallen = fallen
        if (
            self.operator is not None
            and self.state in (S.WALK_TO_STATION, S.APPROACH, S.REPOSITION)
            and self.operator.finished(pr.t)
            and self._blocked is None
        ):
            self._block("the operator ended the run before getting there")
        # walking progress (stall detection)
        if self.state in WALK_STATES and self._path_goal is not None and self.operator is None:
            gx, gy, _ = self._path_goal
            here = (float(pr.p_world[0]), float(pr.p_world[1]))
            # progress along the planned path (a path around the station first moves away)
            d = (
                math.dist(here, (gx, gy))
                if self._path is None
                else remaining_length(self._path, here)
            )
            if d < self._best_dist - 0.05:
                self._best_dist, self._t_best, self._yaw_best = d, pr.t, pr.yaw
            elif abs(wrap(pr.yaw - self._yaw_best)) > 0.2:
                # turning in place toward the path is progress too (the policy turns in place
                # at ~0.1 rad/s: a half turn took longer than unstick_s, and waypoints were
                # skipped while the robot was only turning)
                self._t_best, self._yaw_best = pr.t, pr.yaw
            elif pr.t - self._t_best > self.cfg.stall_s:
                if self.state == S.WALK_TO_STATION and self._station_retries < 2:
                    # the only way to unload: try the next side of the station (or the same
                    # one on a fresh plan) before giving the mission up
                    self._station_retries += 1
                    self._retry_station(pr)
                else:
                    self._block(f"no progress toward the goal for {self.cfg.stall_s:.0f} s")

    def _phase_index(self) -> int:
        if self.session is None or self.session.phase == "failed":
            return -1
        return GRASP_PHASES.index(self.session.phase)

    def _phase_past(self, phase: str) -> bool:
        """The grasp session has moved beyond `phase`."""
        return self._phase_index() > GRASP_PHASES.index(phase)

    def _session_failed(self, kind: str) -> bool:
        if self.session is None:
            return kind == "ik" and self.state == S.IK and bool(self._session_fail)
        return self.session.phase == "failed" and self.session.failure_kind == kind

    def _session_done(self, st: State) -> bool:
        """The session finished the phase that mission state `st` stands for (or failed in it:
        the failure guards then pick the way out)."""
        if self.session is None or st.value not in GRASP_PHASES or st == S.IK:
            return False
        return self._phase_past(st.value) or self.session.phase == "failed"

    def _relook_stale_tracks(self, pr: Proprio) -> None:
        """A pending item not seen for longer than a target may be remembered (lost behind a
        bench on the way to it) is neither chosen nor looked for: the search has marked its
        ground seen. Mark that ground unseen again (`max_relooks` times per track) so the
        search walks to a view of it."""
        cfg = self.cfg
        for tr in self.tracks:
            if (
                tr.status != TrackStatus.PENDING
                or tr.hits < cfg.min_hits
                or tr.relooks >= cfg.max_relooks
                or pr.t - tr.last_seen <= cfg.detection_lost_s * 4
            ):
                continue
            self.coverage.forget(float(tr.p_world[0]), float(tr.p_world[1]), cfg.relook_radius)
            tr.relooks += 1
            tr.events.append("not seen for a while: look again")
            self._search_done = False

    def _search_exhausted(self, pr: Proprio) -> bool:
        wanted = self.cfg.collect_count
        if wanted is not None and len(self.carrying) + len(self.unloaded_tracks) >= wanted:
            return True
        if self.operator is not None:
            return self.operator.finished(pr.t)
        if not self.can_walk:  # it can only look from where it stands, each time it searches
            return self.state == S.SEARCH and pr.t - self.t_state >= self.cfg.look_s
        return self._search_done

    def _time_to_unload(self, pr: Proprio) -> bool:
        if self.world.station is None or not self.carrying:
            return False
        need = self._station_walk_m(pr) / self.cfg.station_speed + self.cfg.reserve_s
        return pr.t + need >= self.time_limit_s

    def _station_walk_m(self, pr: Proprio) -> float:
        """Length [m] of the planned walk to the unloading pose, re-planned every 2 s (the
        straight line times 1.5 when no path is found). The straight line alone underestimated
        walks around tables, and missions ran out of time before unloading. Ranking every side
        of the station costs up to 12 A* searches, so it is redone every 10 s; in between only
        the walk to the side ranked best is re-planned."""
        est = self._walk_est
        if est is not None and pr.t - est[0] < 2.0:
            return est[1]
        st, here = self.world.station, (float(pr.p_world[0]), float(pr.p_world[1]))
        assert st is not None
        robot = Pose2D(*here, pr.yaw)
        if est is not None and est[2] is not None and pr.t - est[3] < 10.0:
            path, _ = self._station_path(robot, est[2])
            if path is not None:
                d = remaining_length(path, here)
                self._walk_est = (pr.t, d, est[2], est[3])
                return d
        d, best = 1.5 * math.hypot(st.x - here[0], st.y - here[1]), None
        ranked = self._ranked_station_poses(robot)
        if ranked:
            d, best = remaining_length(ranked[0][2], here), ranked[0][1]
        self._walk_est = (pr.t, d, best, pr.t)
        return d

    def _ranked_station_poses(
        self, robot: Pose2D
    ) -> list[tuple[float, Pose2D, list[tuple[float, float]]]]:
        """The free unloading poses with their planned paths, cheapest first: path length plus
        `turn_cost_m` per radian of heading change along it (from the robot's heading onto the
        unloading heading), plus `no_straight_cost_m` without a straight final approach. The
        nearest pose was often the one behind the box: reaching it meant a U-turn beside the
        box, at the policy's slow in-place turn rate."""
        assert self.world.station is not None
        here = (robot.x, robot.y)
        out = []
        for pose in unloading_poses(
            self.world.station, self.station_grid, self.cfg.station_offset, here
        ):
            path, kind = self._station_path(robot, pose)
            if path is None:
                continue
            turn, yaw = 0.0, robot.yaw
            walked = path if kind == "plain" else path[:-1]  # the side step is not a turn
            for a, b in itertools.pairwise(walked):
                if math.dist(a, b) > 1e-6:
                    heading = math.atan2(b[1] - a[1], b[0] - a[0])
                    turn += abs(wrap(heading - yaw))
                    yaw = heading
            turn += abs(wrap(pose.yaw - yaw))
            cost = remaining_length(path, here) + self.cfg.turn_cost_m * turn
            if kind == "plain":  # it would turn on the spot beside the box, where it got stuck
                cost += self.cfg.no_straight_cost_m
            out.append((cost, pose, path))
        return sorted(out, key=lambda c: c[0])

    def _pick_target(self, pr: Proprio) -> Track | None:
        best, best_d = None, math.inf
        for tr in self.tracks:
            if tr.status != TrackStatus.PENDING or tr.hits < self.cfg.min_hits:
                continue
            if pr.t - tr.last_seen > self.cfg.detection_lost_s * 4:
                continue
            d = float(np.linalg.norm(tr.p_world[:2] - pr.p_world[:2]))
            if d < best_d:
                best, best_d = tr, d
        return best

    def _target_base(self, pr: Proprio) -> np.ndarray:
        assert self.target is not None
        return pr.world_to_base(self.target.p_world)

    def _in_workspace(self, pr: Proprio) -> bool:
        if self.target is None:
            return False
        p = self._target_base(pr)
        lo, hi = self.cfg.workspace_x
        settled = pr.t - self._t_slow >= self.cfg.settle_s
        return lo <= p[0] <= hi and abs(p[1]) <= self.cfg.workspace_y and settled

    def station_pose(self, near: Pose2D | None = None) -> Pose2D | None:
        """The unloading pose beside the station (chosen once per walk to the station, from
        the robot's pose `near`: the cheapest walk, see `_ranked_station_poses`)."""
        if self.world.station is None:
            return None
        if near is not None or self._station_pose is None:
            robot = near or self.world.start
            ranked = self._ranked_station_poses(robot)
            if ranked:
                self._station_pose = ranked[0][1]
            else:  # no path: the nearest free pose (the walk then reports it is blocked)
                self._station_pose = unloading_pose(
                    self.world.station,
                    self.station_grid,
                    self.cfg.station_offset,
                    (robot.x, robot.y),
                )
        return self._station_pose

    def _at_station(self, pr: Proprio) -> bool:
        pose = self.station_pose()
        if pose is None:
            return False
        along, cross = in_frame(pose, float(pr.p_world[0]), float(pr.p_world[1]))
        along, cross = abs(along), abs(cross)  # in the unloading frame
        e_yaw = abs(wrap(pose.yaw - pr.yaw))
        settled = pr.t - self._t_slow >= self.cfg.settle_s
        cfg = self.cfg
        # The litter drops out of the right door just past the box wall: an error along the
        # box side (the robot's heading) matters less than one across it.
        if cross > cfg.station_cross_tol:
            return False
        if along <= cfg.station_tol and e_yaw <= cfg.station_yaw_tol and settled:
            return True
        # close but the fine positioning along the box makes no progress (a policy that does
        # not track tiny corrections): good enough within 0.2 m along and 0.15 rad
        stuck = pr.t - self._t_best > cfg.station_patience_s
        return along <= 0.2 and e_yaw <= 0.15 and stuck

    # --- state entry -----------------------------------------------------------------------
    def _record(self, pr: Proprio, new: State, guard: str, note: str) -> None:
        self.history.append(
            TransitionRecord(
                pr.t,
                self.state.value,
                new.value,
                guard,
                note,
                None if self.target is None else self.target.id,
            )
        )

    def _fail_target(self, reason: str) -> None:
        if self.target is not None:
            self.target.status = TrackStatus.FAILED
            self.target.failure = reason
            self.target.events.append(reason)
        self.target = None

    def _release_target(self, reason: str) -> None:
        """Give the target back to the search (it may be chosen again)."""
        if self.target is not None:
            self.target.status = TrackStatus.PENDING
            self.target.events.append(reason)
        self.target = None

    def _enter(self, new: State, pr: Proprio, guard: str, note: str) -> None:
        old = self.state
        self._record(pr, new, guard, note)
        self.state, self.t_state = new, pr.t
        self.motion = None
        self._blocked = None
        # leaving a state: bookkeeping on the target
        if old == S.APPROACH and new == S.SEARCH and self.target is not None:
            if guard == "detection_lost":
                self.target.losses += 1
                if self.target.losses >= self.cfg.max_losses:
                    self._fail_target("detection lost")
                else:
                    self._release_target("detection lost")
            else:
                self._fail_target(self._last_block or "walk blocked")
        if old == S.REPOSITION and new == S.SEARCH and self.target is not None:
            self._fail_target(
                "detection lost" if guard == "detection_lost" else "cannot reposition the base"
            )
        if old == S.IK and new == S.SEARCH:
            why = self.session.failure if self.session is not None else self._session_fail
            self._fail_target(f"IK infeasible: {why}")
        if old == S.RETREAT and new == S.SEARCH:
            self._fail_target(f"grasp failed {self.cfg.max_attempts} times (timeouts)")
        if old == S.VERIFY and new == S.REST_POSE:
            self._fail_target(f"missed grasp {self.cfg.max_attempts} times")
        if old == S.LITTER_LOADING and new == S.REST_POSE and self.target is not None:
            # The item fell near the robot, mostly back onto its spot: the track (within the
            # association gate) would take the new sightings, so it must stay open for another
            # attempt; failed, it swallowed them and the item was never tried again.
            if self.target.attempts < self.cfg.max_attempts:
                self._release_target("item dropped")
            else:
                self._fail_target("item dropped")
        if old == S.OPEN_GRIPPER and self.target is not None:
            self.target.status = TrackStatus.LOADED
            self.target.failure = None
            self.carrying.append(self.target)
            self.target = None
        if new in TERMINAL:
            if new == S.ABORTED:
                self.abort_reason = note
                if guard == "walk_blocked":
                    self.abort_reason = f"{note}: {self._last_block}"
                elif guard == "motion_failed":
                    self.abort_reason = f"{note}: {self._motion_error}"
            self._fail_open_tracks(self.abort_reason or "mission ended")
            return
        getattr(self, f"_enter_{new.name.lower()}")(pr)

    _last_block: str | None = None

    def _fail_open_tracks(self, reason: str) -> None:
        if self.target is not None:
            self._fail_target(reason)
        for tr in self.tracks:
            if tr.status == TrackStatus.PENDING:
                tr.status = TrackStatus.FAILED
                tr.failure = tr.failure or f"not handled: {reason}"

    def _start_motion(self, motion: ArmMotion, pr: Proprio) -> None:
        self.motion, self.motion_t0 = motion, pr.t

    def _start_primitive(self, name: str, gripper: float, pr: Proprio) -> None:
        """Start primitive `name` from the current goal; a primitive the manipulation layer
        cannot produce sets `motion_failed` with its reason."""
        assert self.manip is not None
        try:
            motion = self.manip.primitive(name, self.goal, gripper)
        except (RuntimeError, ValueError) as exc:
            self._motion_error = f"{name}: {exc}"
            return
        self._start_motion(motion, pr)

    def _block(self, reason: str) -> None:
        self._blocked = reason
        self._last_block = reason

    def _enter_search(self, pr: Proprio) -> None:
        self.target = None
        self.session = None
        self._set_goal(None)

    def _enter_approach(self, pr: Proprio) -> None:
        if self.target is None:
            self.target = self._pick_target(pr)
        assert self.target is not None
        self.target.status = TrackStatus.ACTIVE
        self._t_look = pr.t
        self._servo_refused = self._servo_final = False
        if self.target.t_targeted is None:
            self.target.t_targeted = pr.t
        self._standoff = self.cfg.grasp_x
        self._plan_approach(pr)

    def _plan_approach(self, pr: Proprio) -> None:
        assert self.target is not None
        if self._in_workspace_geometry(pr):
            self._set_goal(None)
            return
        if not self.can_walk:
            self._block(self.walk_reason)
            return
        if self.operator is not None:
            return
        goal = self._approach_goal(pr)
        if goal is None:
            self._block("no free pose to grasp the item from (map)")
            return
        self._set_goal(goal)

    def _in_workspace_geometry(self, pr: Proprio) -> bool:
        p = self._target_base(pr)
        lo, hi = self.cfg.workspace_x
        return lo <= p[0] <= hi and abs(p[1]) <= self.cfg.workspace_y

    def _approach_goal(self, pr: Proprio) -> tuple[float, float, float] | None:
        """The approach pose (`approach_pose`), moved back along its heading by
        `approach_lookback_m` where that point and the stretch to the pose are free: from
        there the item is well inside the image, and the servo walks the rest on fresh
        detections."""
        assert self.target is not None
        item = (float(self.target.p_world[0]), float(self.target.p_world[1]))
        here = (float(pr.p_world[0]), float(pr.p_world[1]))

        def pose_on(grid: OccupancyGrid) -> tuple[float, float, float] | None:
            return approach_pose(
                item,
                here,
                self._standoff,
                grid,
                sweep=self.cfg.approach_sweep_m,
                sweep_clearance=self.cfg.approach_sweep_clearance,
            )

        goal = pose_on(self.grid)
        if goal is None and self.grid.soft is not None:
            # an item near a step edge: from a pose beside the edge after all (hard_09's
            # crushed bottle lies on a raised patch, 0.25 m from its edge); the relaxed copy
            # is built only here
            goal = pose_on(self.grid.relaxed())
        self._approach_end = goal
        back = self.cfg.approach_lookback_m
        if goal is None or back <= 0.0:
            return goal
        x, y, yaw = goal
        bx, by = x - back * math.cos(yaw), y - back * math.sin(yaw)
        if self.grid.is_free(bx, by) and line_free(self.grid, (bx, by), (x, y)):
            return bx, by, yaw
        return goal

    # the approach pose itself, when the walk goes to a point `approach_lookback_m` before it
    _approach_end: tuple[float, float, float] | None = None
    _on_line = False  # walking the straight stretch beside the station (`approach_beside`)
    _stepping = False  # and level with the pose: side-stepping onto it

    def _set_goal(self, goal: tuple[float, float, float | None] | None) -> None:
        self._path_goal = goal
        self._path = None
        self._arrived = False
        self._on_line = self._stepping = False
        self._goal_unsticks = 0
        self._best_dist, self._t_best = math.inf, self._prev.t if self._prev else 0.0
        self._yaw_best = self._prev.yaw if self._prev else 0.0

    def _enter_ik(self, pr: Proprio) -> None:
        self.session, self._session_fail = None, ""
        if self.manip is None:
            self._session_fail = self.manipulation_reason
            return
        assert self.target is not None
        self.session = self.manip.start_grasp(
            self.target.kind,
            self.target.p_world.copy(),
            None if self.target.axis_world is None else self.target.axis_world.copy(),
        )
        self._step_session(pr, 0.0)  # plans (IK) right away

    def _enter_reposition(self, pr: Proprio) -> None:
        assert self.target is not None
        self.target.repositions += 1
        # alternate closer / farther around the nominal stand-off
        k = self.target.repositions
        self._standoff = self.cfg.grasp_x + (-0.06 if k % 2 else 0.06)
        lo, hi = self.cfg.workspace_x
        self._standoff = float(np.clip(self._standoff, lo + 0.01, hi - 0.01))
        if not self.can_walk:
            self._block(self.walk_reason)
            return
        goal = self._approach_goal(pr)
        if goal is None:
            self._block("no free pose to reposition to")
            return
        self._set_goal(goal)

    def _enter_pre_grasp(self, pr: Proprio) -> None:
        assert self.target is not None
        self.target.attempts += 1

    def _enter_grasp(self, pr: Proprio) -> None:
        pass

    def _enter_verify(self, pr: Proprio) -> None:
        pass

    def _enter_retreat(self, pr: Proprio) -> None:
        assert self.manip is not None
        self.session = None
        self._start_primitive("rest-pose", C.GRIPPER_Q_OPEN, pr)

    def _enter_litter_loading(self, pr: Proprio) -> None:
        pass

    def _enter_open_gripper(self, pr: Proprio) -> None:
        pass

    def _enter_rest_pose(self, pr: Proprio) -> None:
        if self.session is not None and self.session.phase == "rest-pose":
            return  # the session takes the arm to rest after loading
        assert self.manip is not None
        self.session = None
        self._start_primitive("rest-pose", self.gripper, pr)

    def _step_session(self, pr: Proprio, dt: float) -> None:
        assert self.session is not None
        try:
            goal = self.session.update(dt, pr)
        except (RuntimeError, ValueError) as exc:
            self._motion_error = f"grasp {self.session.phase}: {exc}"
            return
        self.goal, self.gripper = goal, float(self.session.gripper)

    def _retry_station(self, pr: Proprio) -> None:
        robot = Pose2D(float(pr.p_world[0]), float(pr.p_world[1]), pr.yaw)
        cands = [pose for _, pose, _ in self._ranked_station_poses(robot)]
        if not cands:
            self._block("no free unloading pose beside the station (map)")
            return
        cur = self._station_pose
        others = [c for c in cands if cur is None or math.hypot(c.x - cur.x, c.y - cur.y) > 0.1]
        self._station_pose = (others or cands)[0]
        self.notes.append(
            f"t={pr.t:.1f} s: no progress toward the station for {self.cfg.stall_s:.0f} s, "
            f"retrying from ({self._station_pose.x:.2f}, {self._station_pose.y:.2f})"
        )
        p = self._station_pose
        self._set_goal((p.x, p.y, p.yaw))

    def _enter_walk_to_station(self, pr: Proprio) -> None:
        self._station_retries = 0
        pose = self.station_pose(near=Pose2D(float(pr.p_world[0]), float(pr.p_world[1]), pr.yaw))
        if pose is None:
            self._block("no free unloading pose beside the station (map)")
            return
        if self.operator is not None:
            return
        near = math.hypot(pose.x - pr.p_world[0], pose.y - pr.p_world[1]) <= self.cfg.station_tol
        if not self.can_walk and not (near and abs(wrap(pose.yaw - pr.yaw)) <= 0.08):
            self._block(self.walk_reason)
            return
        self._set_goal((pose.x, pose.y, pose.yaw))

    def _enter_box_reaching(self, pr: Proprio) -> None:
        assert self.manip is not None
        self._start_primitive("box-reaching", self.gripper, pr)

    def _enter_close_gripper(self, pr: Proprio) -> None:
        assert self.manip is not None
        self._start_primitive("close-gripper", self.gripper, pr)

    def _enter_box_opening(self, pr: Proprio) -> None:
        assert self.manip is not None
        self._start_primitive("box-opening", self.gripper, pr)

    def _enter_release(self, pr: Proprio) -> None:
        assert self.manip is not None
        self._start_primitive("release", self.gripper, pr)

    def _enter_unload_rest_pose(self, pr: Proprio) -> None:
        assert self.manip is not None
        for tr in self.carrying:
            tr.status = TrackStatus.UNLOADED
        self.unloaded_tracks.extend(self.carrying)
        self.carrying = []
        self.unload_count += 1
        self._start_primitive("rest-pose", self.gripper, pr)

    def _enter_stand_up(self, pr: Proprio) -> None:
        """Only with a leg controller that can recover (`can_stand_up`): stop, arm to rest
        (the legs' stand-up sequence takes the arm over once the base has lain still for
        `stand_up_delay_s`), and wait until the base has been upright for 1 s; the search then
        starts again, with the ground around the fall to be looked at again."""
        self._release_target("robot fell")
        self.session = None
        if self.manip is not None:
            self._start_primitive("rest-pose", self.gripper, pr)
        # lying on its side, the cabinet may spill: the search looks at the ground around again
        x, y = float(pr.p_world[0]), float(pr.p_world[1])
        self.coverage.forget(x, y, self.cfg.spill_radius_m)
        self._search_done = False

    # --- actuation -------------------------------------------------------------------------
    def _act(self, pr: Proprio) -> Actuation:
        twist = Twist()
        dt = 0.0 if self._t_act is None else max(0.0, pr.t - self._t_act)
        self._t_act = pr.t
        if (
            self.session is not None
            and self.motion is None
            and self.state.value in GRASP_PHASES
            and self.state != S.IK
            and self.session.phase not in ("failed", "done")
        ):
            self._step_session(pr, dt)
        if self.motion is not None:
            q, g, h, p = self.motion.sample(min(pr.t - self.motion_t0, self.motion.duration))
            self.goal, self.gripper = ArmGoal(np.asarray(q, float), float(h), float(p)), float(g)
        if self.state in WALK_STATES:
            twist = self._walk(pr)
        twist = self.smoother.step(twist, dt)  # operator commands too: keys jump by 0.1
        cmd = BaseCommand(
            vx=twist.vx,
            vy=twist.vy,
            wz=twist.wz,
            height=self.goal.height,
            pitch=self.goal.pitch,
            stand_up=self.state == S.STAND_UP
            and self._fallen
            and self._prev is not None
            and self._prev.t - self._t_fell >= self.cfg.stand_up_delay_s,
        )
        return Actuation(cmd, self.goal.q_arm.copy(), self.gripper)

    def _walk(self, pr: Proprio) -> Twist:
        if self.operator is not None:
            return self.operator.command(pr.t)
        if not self.can_walk:
            return Twist()
        pose = Pose2D(float(pr.p_world[0]), float(pr.p_world[1]), pr.yaw)
        if self.state != S.WALK_TO_STATION:
            away = self._leave_station(pose)
            if away is not None:
                return away
        if self.state == S.SEARCH:  # a blocked search viewpoint is given up, not a dead end
            return self._walk_search(pr, pose)
        if self._blocked is not None:
            return Twist()
        if self.state in (S.APPROACH, S.REPOSITION):
            return self._walk_approach(pr, pose)
        if self._path_goal is None or self._prev is None:
            return Twist()
        if not self._on_line:
            goal = self._path_goal[:2]
            staged = self._path is not None and math.dist(self._path[-1], goal) > 0.05
            tol = 0.1 if staged else self.cfg.station_goal_tol
            twist = self._follow(pose, self.station_grid, final_tol=tol, yaw_tol=0.1)
            if staged and self._arrived:  # at p0, aligned: walk the straight stretch
                goal_pose = self._goal_pose()
                side = side_pose(goal_pose, self.cfg.station_side_step)
                self._path = [(pose.x, pose.y), (side.x, side.y), (goal_pose.x, goal_pose.y)]
                self._arrived, self._on_line, self._stepping = False, True, False
                self._best_dist, self._t_best = math.inf, self._prev.t
            if not self._on_line:
                return twist
        twist, self._stepping, _ = approach_beside(
            pose,
            self._goal_pose(),
            self.cfg.station_side_step,
            self._stepping,
            self.cfg.limits,
            speed=self.cfg.station_line_speed,
            cross_tol=self.cfg.station_goal_tol,
        )
        return twist

    def _goal_pose(self) -> Pose2D:
        assert self._path_goal is not None and self._path_goal[2] is not None
        return Pose2D(*self._path_goal)  # type: ignore[arg-type]

    _leaving = False  # stepping away from the station box

    def _leave_station(self, pose: Pose2D) -> Twist | None:
        """Within `station_leave_m` of the station box: a step straight away from it (no
        turn), else None."""
        fp = self._station_fp
        if fp is None:
            return None
        sd = distance_to([fp], pose.x, pose.y)
        # hysteresis: starts 5 cm inside the limit (a turn nudges the base back and forth)
        self._leaving = sd < self.cfg.station_leave_m - (0.0 if self._leaving else 0.05)
        if not self._leaving:
            return None
        u = away_from([fp], pose.x, pose.y)  # None where there is no single nearest wall
        return None if u is None else self._step_along(pose, u)

    def _step_along(self, pose: Pose2D, u: tuple[float, float]) -> Twist:
        """A step along the world-frame unit direction `u`, no turn."""
        bx, by = in_frame(Pose2D(0.0, 0.0, pose.yaw), *u)
        lim = self.cfg.limits
        speed = min(lim.vx, lim.vy, 0.2)
        return Twist(speed * bx, speed * by, 0.0)

    _making_room = False  # stepping away from an obstacle before turning in place

    def _room_to_turn(self, pose: Pose2D) -> Twist | None:
        """About to turn in place mid-walk closer than `turn_clearance` to an obstacle (the
        gripper at rest sweeps a circle round the base): a step straight away from it first.
        None when clear, or where the room is not within `turn_room_step` (between two
        obstacles: turn there as before)."""
        prints, cfg = self._obstacle_prints, self.cfg
        need = cfg.turn_clearance + (0.03 if self._making_room else 0.0)  # hysteresis
        d = distance_to(prints, pose.x, pose.y)
        u = away_from(prints, pose.x, pose.y) if d < need else None
        self._making_room = False
        if u is None or need - d > cfg.turn_room_step:
            return None
        to = (pose.x + (need - d + 0.05) * u[0], pose.y + (need - d + 0.05) * u[1])
        if distance_to(prints, *to) < need or not self.grid.is_free(*to):
            return None
        self._making_room = True
        return self._step_along(pose, u)

    def _walk_search(self, pr: Proprio, pose: Pose2D) -> Twist:
        """Walk to the next best view (`ViewPlanner`: most unseen ground per second of walking
        and turning), look, choose again; a view the walk has already shown is dropped on the
        way, and one that cannot be reached (no path, stalled, `skip_after_unsticks` back-offs)
        is given up with its cells. No view left: the search is done."""
        cfg = self.cfg
        for _ in range(8):
            v = self._view
            if v is None:
                v = self.views.next_view(pose.x, pose.y, pose.yaw, cfg.view_min_cells)
                if v is None:
                    self._search_done = True
                    return Twist()
                self._view, self._view_gain0 = v, v.gain
                self._set_goal((v.x, v.y, v.yaw))
            elif self._path_goal is None:  # the search was left (to grasp, to unload) and
                self._set_goal((v.x, v.y, v.yaw))  # re-entered: walk on to the same view
            gain = self.views.gain(v)
            if gain < max(cfg.view_min_cells, cfg.view_keep_fraction * self._view_gain0):
                self._drop_view(seen=False)  # the walk there has shown it
                continue
            twist = self._follow(pose, self.grid, final_tol=0.25, yaw_tol=0.2)
            if self._arrived:
                self.views_visited += 1
                self._drop_view(seen=True)
                continue
            if self._blocked is None and self._goal_unsticks < cfg.skip_after_unsticks:
                return twist
            self._blocked = None  # unreachable or stalled: give the view's cells up
            self._drop_view(seen=True)
        return Twist()

    def _drop_view(self, seen: bool) -> None:
        """Forget the current view; `seen`: count its cells as looked at (arrived there, or
        cannot get there), so that it is not chosen again."""
        v = self._view
        if v is not None and seen:
            self.coverage.seen |= self.coverage.view(v.x, v.y, v.yaw)
        self._view = None
        self._set_goal(None)

    def _walk_approach(self, pr: Proprio, pose: Pose2D) -> Twist:
        assert self.target is not None
        p = self._target_base(pr)
        dist = math.hypot(p[0], p[1])
        lim = self.cfg.limits
        if dist < self._standoff + 0.45:
            # Refused once for this target, the servo waits until the walk round the obstacle
            # has arrived at its approach pose (it flapped between servo and path each tick
            # otherwise) and then only fine-tunes from there, the pose having been chosen for
            # the loading sweep (`approach_pose`).
            arrived = self._servo_refused and self._arrived and self._path_goal is not None
            if self._servo_final or arrived:
                ok = self._servo_final = self._servo_free(pose, sweep=False)
            else:
                ok = not self._servo_refused and self._servo_free(pose, sweep=True)
            if ok:
                return servo_to_item(p, self._standoff, lim, 0.6 * self.cfg.workspace_y)
            self._servo_refused = True
            end = self._approach_end
            if arrived and end is not None and self._path_goal != end:
                self._set_goal(end)  # no servo from the look-back pose: walk on to the pose
        if self._path_goal is None:
            goal = self._approach_goal(pr)
            if goal is None:
                self._block("no free pose to grasp the item from (map)")
                return Twist()
            self._set_goal(goal)
        return self._follow(pose, self.grid)

    def _expects_to_see(self, pr: Proprio) -> bool:
        """Whether the target lies inside the camera's ground footprint (the coverage model's,
        from 0.15 m nearer: the final servo sees the item at the grasp distance)."""
        if self.target is None:
            return False
        p = pr.world_to_base(self.target.p_world)
        cov = self.coverage
        r = math.hypot(p[0], p[1])
        return cov.r_min - 0.15 <= r <= cov.r_max and abs(math.atan2(p[1], p[0])) <= cov.half_fov

    def _servo_free(self, pose: Pose2D, sweep: bool) -> bool:
        """Whether the straight walk to the point `standoff` short of the target keeps clear
        of the map (`servo_clearance`), with the nose (0.4 m ahead there) off the footprints
        and, with `sweep`, the ground `approach_sweep_m` beyond the item clear (see
        `approach_pose`)."""
        assert self.target is not None
        tx, ty = float(self.target.p_world[0]), float(self.target.p_world[1])
        d = math.hypot(tx - pose.x, ty - pose.y)
        if d < 1e-6:
            return False
        ux, uy = (tx - pose.x) / d, (ty - pose.y) / d
        end = (tx - self._standoff * ux, ty - self._standoff * uy)
        nose = (end[0] + 0.4 * ux, end[1] + 0.4 * uy)
        grid = self.servo_grid
        if not (line_free(grid, (pose.x, pose.y), end) and grid.clearance_at(*nose) > 0.05):
            return False
        if not sweep:
            return True
        cfg = self.cfg  # and the ground beyond the item, where loading swings the gripper
        room = room_beyond(grid, (tx, ty), math.atan2(uy, ux), cfg.approach_sweep_m)
        return room >= cfg.approach_sweep_clearance

    _arrived = False
    _servo_refused = False  # the final servo was refused for the current target (obstacle)
    _servo_final = False  # servoing from the approach pose reached after such a refusal

    def _follow(
        self, pose: Pose2D, grid: OccupancyGrid, final_tol: float = 0.07, yaw_tol: float = 0.08
    ) -> Twist:
        if self._path_goal is None:
            return Twist()
        gx, gy, gyaw = self._path_goal
        # Unsticking: pressed against something the map does not show (or a corner cut too
        # close), walk backwards for a moment and plan again from there.
        assert self._prev is not None  # tick() records this tick's proprio before walking
        now, cfg = self._prev.t, self.cfg
        if now < self._backup_until:
            return Twist(vx=-cfg.unstick_speed)
        far = math.hypot(gx - pose.x, gy - pose.y) > 0.6
        if far and now - self._t_best > cfg.unstick_s and now - self._t_unstick > cfg.unstick_s:
            self._t_unstick, self._backup_until = now, now + cfg.unstick_backup_s
            self.unstick_count += 1
            self._goal_unsticks += 1
            self._path = None
            return Twist(vx=-cfg.unstick_speed)
        if self._path is None:
            path = self._plan(pose, grid, (gx, gy, gyaw))
            if path is None:
                self._block("no path on the map")
                return Twist()
            self._path = path
        # the approach's tight final turn drifted in and out of its tolerance (hard_02)
        drift = TURN_DRIFT if self.state in (S.APPROACH, S.REPOSITION) else 0.0
        twist, self._arrived = follow_path(
            pose,
            self._path,
            gyaw,
            self.cfg.limits,
            goal_tol=final_tol,
            yaw_tol=yaw_tol,
            turn_drift=drift,
        )
        turning_in_place = twist.vx == 0.0 and twist.vy == 0.0 and twist.wz != 0.0
        if turning_in_place and remaining_length(self._path, (pose.x, pose.y)) >= 0.4:
            room = self._room_to_turn(pose)  # mid-path, not the final turn onto the goal
            if room is not None:
                return room
        else:
            self._making_room = False
        return twist

    def _plan(
        self, pose: Pose2D, grid: OccupancyGrid, goal: tuple[float, float, float | None]
    ) -> list[tuple[float, float]] | None:
        """A* to the goal; to the station, `_station_path`: first to p0, `station_approach_m`
        before the unloading pose, then (re-planned there) straight along the box side, so the
        robot arrives aligned (it used to arrive nose-first against the station box and could
        not turn there)."""
        gx, gy, gyaw = goal
        if self.state != S.WALK_TO_STATION or gyaw is None:
            return astar(grid, (pose.x, pose.y), (gx, gy))
        path, kind = self._station_path(pose, Pose2D(gx, gy, gyaw))
        # staged: walk to p0 and turn onto the unloading heading there first (following the
        # whole path at once cut the corner at p0 and swept the robot onto the box's wall)
        if kind == "line":
            self._on_line, self._stepping = True, False
        return path[:-2] if kind == "staged" and path is not None else path

    def _station_path(
        self, robot: Pose2D, goal: Pose2D
    ) -> tuple[list[tuple[float, float]] | None, str]:
        """Path to the unloading pose `goal` and its kind: "staged" (clear of the box, on
        `approach_grid`, to p0 `station_approach_m` before the pose, or 70 % or 40 % of it
        where that point is blocked; then straight along the box side to `station_side_step`
        left of the pose, then a side step onto it: the last two points), "line" (the robot
        is already on that straight stretch: [robot, beside the pose, pose]) or "plain" (A*
        on `station_grid`: no free stretch)."""
        d_max = self.cfg.station_approach_m
        grid, start = self.station_grid, (robot.x, robot.y)
        side = side_pose(goal, self.cfg.station_side_step)
        end = [(side.x, side.y), (goal.x, goal.y)]
        along, cross = in_frame(side, robot.x, robot.y)
        # already on the stretch (near the line, heading along it): walk it
        on_line = -d_max - 0.2 <= along <= 0.05 and abs(cross) < 0.15
        if d_max > 0 and on_line and abs(wrap(robot.yaw - goal.yaw)) < 0.5:
            return [start, *end], "line"
        for d in (d_max, 0.7 * d_max, 0.4 * d_max) if d_max > 0 else ():
            p0 = (side.x - d * math.cos(goal.yaw), side.y - d * math.sin(goal.yaw))
            if self.approach_grid.is_free(*p0) and line_free(grid, p0, end[0]):
                # a start inside the clearance first steps out to the nearest free cell
                path = astar(self.approach_grid, start, p0)
                if path is not None:
                    return [*path, *end], "staged"
        return astar(grid, start, (goal.x, goal.y)), "plain"

    def _is_station(self, fp: Footprint) -> bool:
        st = self.world.station
        return st is not None and abs(fp.x - st.x) < 1e-9 and abs(fp.y - st.y) < 1e-9


def map_from_scene(
    obstacles,
    station: Pose2D | None,
    robot: Pose2D,
    margin: float = 1.5,
    elevation: Heightfield | None = None,
) -> MapInfo:
    """The prior map of a scenario: obstacles, station and ground elevation (never litter)."""
    from binwalker.mission.planner import footprints

    prints = footprints(obstacles, station)
    xs = [robot.x] + [p.x for p in prints]
    ys = [robot.y] + [p.y for p in prints]
    bounds = (min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin)
    return MapInfo(tuple(prints), station, bounds, robot, elevation)
