"""The mission's tunable parameters, one frozen dataclass per concern.

Units throughout: lengths [m], times [s] of simulated time, angles [rad], speeds [m/s] or
[rad/s]. Positions named `*_x` / `*_y` are in the base frame (x forward, y left); everything
else on the map is in the world frame.

`MissionConfig()` holds the defaults; change one concern with `dataclasses.replace` or by
passing a section, e.g. `MissionConfig(search=SearchConfig(collect_count=3))`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from binwalker.mission.planning import AccelLimits, VelocityLimits


@dataclass(frozen=True)
class GraspConfig:
    """Where the item must lie for the arm, and how often a grasp is tried."""

    grasp_x: float = 0.65  # where the approach puts the item, base frame x [m]
    workspace_x: tuple[float, float] = (0.57, 0.75)  # grasp workspace on the ground, base x [m]
    workspace_y: float = 0.08  # |base y| of the item [m]
    max_attempts: int = 3  # grasp attempts per item
    max_repositions: int = 2  # IK failures answered by moving the base


@dataclass(frozen=True)
class ApproachConfig:
    """Walking up to a target: the approach pose and the final straight servo onto it."""

    # the final servo walks straight at the item only where that stretch keeps the base centre
    # this far from every footprint (half-width 0.19 m + margin) and the nose off them; else
    # the robot walks the grid to a free approach pose (an item just behind a bench: the
    # straight servo pushed the robot into the bench's near side)
    servo_clearance: float = 0.3
    # the approach prefers headings with the ground this far beyond the item clear of the map
    # by `sweep_clearance` (the loading motion's gripper swings out there)
    sweep_m: float = 0.35
    sweep_clearance: float = 0.08
    # the walk to an approach pose stops this much farther back than the stand-off, where
    # free: at the stand-off the item lies on the image's bottom edge, and after a walk round
    # an obstacle on an old estimate it would be cut off there and never seen again
    lookback_m: float = 0.25


@dataclass(frozen=True)
class TrackingConfig:
    """Turning detections into tracks, and when a target counts as lost."""

    min_score: float = 0.5  # detections scoring less are ignored
    gate_m: float = 0.3  # a detection this close to a track (ignoring height) updates it
    min_hits: int = 2  # sightings before a track becomes a target
    # a target that should be in the camera's view but was not seen for this long is lost
    detection_lost_s: float = 6.0
    max_losses: int = 3  # losses of one target before the item is given up
    # a track whose estimate lies farther than this [m] outside the area to clean is never
    # picked (nor looked for again): litter outside the area is left where it lies
    area_tolerance_m: float = 0.1


@dataclass(frozen=True)
class SearchConfig:
    """Looking for litter: the next-best-view planner, when the search ends (the area it
    covers is the map's, `MapInfo.search_area`)."""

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
    skip_after_unsticks: int = 2  # a search viewpoint needing this many unsticks is skipped
    look_s: float = 3.0  # standing still (no walking possible): look this long, then give up
    spill_radius_m: float = 1.5  # ground searched again around a fall


@dataclass(frozen=True)
class NavigationConfig:
    """Walking on the map: inflation, progress and stalls, room to turn, step edges."""

    inflation: float = 0.55  # robot half-length (0.45 m) + 0.1 m for path-following error
    settle_speed: float = 0.05  # base speed [m/s] below which the base counts as settled
    settle_s: float = 0.5  # settled for this long: the walk has come to rest
    stall_s: float = 25.0  # no progress toward a walk goal for this long: blocked
    unstick_s: float = 6.0  # no progress for this long, far from the goal: back off and replan
    unstick_backup_s: float = 1.5  # how long to walk backwards when unsticking
    unstick_speed: float = 0.25  # [m/s]
    # Turning in place mid-walk, the gripper at its rest pose (0.73 m ahead of the base
    # centre, 0.7 m up) sweeps a circle into a table top that `inflation` keeps clear only of
    # the legs: closer than this to an obstacle the base first steps straight away from it,
    # if the room is within `turn_room_step` (turning with the gripper against a table's end,
    # the base could only creep round at 0.05 rad/s).
    turn_clearance: float = 0.75
    turn_room_step: float = 0.3
    # On rough ground the walks keep `step_margin` [m] from step edges (height jumps over
    # `step_jump` [m] between 5 cm elevation samples) and cross one only where no path avoids
    # it: a policy trained on flat ground only falls in 14 of 20 walks over rings of 5 cm steps
    # and 4 of 20 over 2 cm ones (`binwalker eval locomotion --terrain steps`). 0 disables.
    step_jump: float = 0.02
    step_margin: float = 0.4


@dataclass(frozen=True)
class CommandConfig:
    """Limits of the base velocity commands sent to the leg controller."""

    velocity: VelocityLimits = field(default_factory=VelocityLimits)
    accel: AccelLimits = field(default_factory=AccelLimits)  # rate limits of base commands
    # share of the policy's trained command ranges the mission uses (the policy falls more
    # near the edges of its ranges: sharp arcs started from standstill)
    limit_fraction: float = 0.7
    # turning in place: the whole trained yaw range (the policy turns at a fraction of it)
    turn_limit_fraction: float = 1.0


@dataclass(frozen=True)
class StationConfig:
    """Unloading at the station: the unloading pose, the walk there, and when to go."""

    # Station centre to base centre along base -y, for the 0.60 m side. The litter slides out
    # of the right door and drops just past the box's near wall. Measured with the robot
    # standing beside the box and the box moved, the bottle landed in the box for offsets
    # 0.45-0.52 m and along-offsets -0.1..+0.15 m, and was thrown out from 0.53 m (wedged
    # between the opening door and the wall). Closer than 0.49 m the right feet (0.17 m from
    # the centre line) touch the 0.20 m wall clearance.
    offset: float = 0.50
    along_tol: float = 0.15  # [m] along the box side (the box is 0.6-0.7 m long)
    cross_tol: float = 0.02  # [m] across it: 0.48-0.52 m from the box centre
    goal_tol: float = 0.02  # [m] the walk's end tolerance (inside the cross window)
    yaw_tol: float = 0.12
    inflation: float = 0.1  # around the station (the robot must stand next to it)
    # the walk to the station keeps the robot's centre this far from the box (half-length
    # 0.33 m + 0.12 m) until the final straight approach: with only `inflation` the path
    # cuts past the box's corner and the robot's nose pushes against its wall
    clearance: float = 0.45
    reserve_s: float = 60.0  # keep this much time for walking to the station and unloading
    walk_speed: float = 0.25  # [m/s] used to estimate the walk time to the station
    approach_m: float = 1.4  # final straight walk onto the unloading pose
    # that straight walk runs this far to the left of the unloading pose (its feet 0.13 m
    # clear of the box wall), then the robot side-steps onto the pose (`approach_beside`)
    side_step: float = 0.12
    line_speed: float = 0.25  # [m/s] along that line
    # leaving the station (after unloading, or passing it): closer than this to the box, the
    # robot first steps straight away from it (turning in place beside it sweeps the rear
    # legs into the wall)
    leave_m: float = 0.4
    # unloading on the estimator needs a tag fix within this much walking [m]
    # (`mission.station_tags`); short of it, within `locate_within_m` of the unloading pose
    # the robot looks at a station tag from `tag_view_m` in front of it, `tag_look_s` per view
    fix_walk_m: float = 3.0
    locate_within_m: float = 3.0
    tag_view_m: float = 1.0
    tag_look_s: float = 4.0
    turn_cost_m: float = 1.0  # choosing the unloading side: a radian of turning costs this much
    no_straight_cost_m: float = 3.0  # and a side with no straight approach this much more
    patience_s: float = 8.0  # fine positioning without progress: accept within 0.2 m


@dataclass(frozen=True)
class SafetyConfig:
    """Falls, standing up again, and arm states that take far too long."""

    fall_tilt: float = 0.9  # base tilt from vertical [rad] that counts as fallen
    fall_height: float = 0.17  # base height above ground [m] that counts as fallen
    # down this long before the legs are asked to stand up: a stumble past the fall tilt
    # that the policy catches by itself must not start the sequence (it folds the legs,
    # turning the stumble into a fall)
    stand_up_delay_s: float = 1.0
    # still down this long after falling: give up (a stand-up sequence takes 5.8 s)
    stand_up_timeout_s: float = 20.0
    state_timeout_s: float = 25.0  # an arm state lasting this long is stuck


@dataclass(frozen=True)
class MissionConfig:
    """All of the mission's parameters, by concern (see each section's fields)."""

    grasp: GraspConfig = field(default_factory=GraspConfig)
    approach: ApproachConfig = field(default_factory=ApproachConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    search: SearchConfig = field(default_factory=SearchConfig)
    navigation: NavigationConfig = field(default_factory=NavigationConfig)
    commands: CommandConfig = field(default_factory=CommandConfig)
    station: StationConfig = field(default_factory=StationConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)

    @classmethod
    def collecting(cls, count: int | None) -> MissionConfig:
        """The defaults with the search ending once `count` items are collected (None or 0:
        search the whole area)."""
        return cls(search=SearchConfig(collect_count=count or None))

    def with_velocity_limits(self, velocity: VelocityLimits) -> MissionConfig:
        """This configuration with the base velocity limits replaced."""
        return replace(self, commands=replace(self.commands, velocity=velocity))
