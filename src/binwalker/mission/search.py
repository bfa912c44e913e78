"""The search for litter: what the camera has seen (`Coverage`), where to look next
(`ViewPlanner`, next-best view), and looking again where an item went stale or the robot fell.

World frame: x, y [m], yaw [rad]; times are simulated time [s].
"""

from __future__ import annotations

from binwalker.mission.behaviours import Coverage, View, ViewPlanner
from binwalker.mission.config import SearchConfig, TrackingConfig
from binwalker.mission.interfaces import Proprio
from binwalker.mission.navigation import Navigator
from binwalker.mission.planning import Twist, VelocityLimits
from binwalker.mission.prior_map import MapInfo
from binwalker.mission.tracks import Track, TrackStatus
from binwalker.world.scene import Pose2D


class Search:
    """Walks from view to view until no view is worth walking to (`done`).

    `view` is the viewpoint being walked to (None: choose one at the next walk), `views_visited`
    counts the views reached. The search covers the map's area to clean (`MapInfo.search_area`):
    its ground cells and viewpoints lie inside it.
    """

    def __init__(
        self,
        world: MapInfo,
        navigator: Navigator,
        cfg: SearchConfig,
        tracking: TrackingConfig,
        velocity: VelocityLimits,
    ) -> None:
        self._nav, self._cfg, self._tracking = navigator, cfg, tracking
        self.coverage = Coverage(world.search_area, world.footprints)
        self.views = ViewPlanner(
            self.coverage,
            navigator.grids.walk,
            spacing=cfg.view_spacing,
            headings=cfg.view_headings,
            speed=0.8 * velocity.vx,
        )
        self.view: View | None = None
        self._view_gain0 = 0  # the view's unseen cells when it was chosen
        self.views_visited = 0
        self.done = False  # no view left worth walking to

    def mark_seen(self, pr: Proprio) -> None:
        """The camera looked from the base pose at `pr` (a frame went to perception)."""
        self.coverage.mark_view(float(pr.p_world[0]), float(pr.p_world[1]), pr.yaw)

    def visit(self, view: View) -> None:
        """Walk to `view` next (instead of the planner's choice)."""
        self.view, self._view_gain0 = view, view.gain

    def walk(self, pose: Pose2D) -> Twist:
        """Walk to the next best view (most unseen ground per second of walking and turning),
        look, choose again; a view the walk has already shown is dropped on the way, and one
        that cannot be reached (no path, stalled, `skip_after_unsticks` back-offs) is given up
        with its cells. No view left: the search is done."""
        cfg, nav = self._cfg, self._nav
        for _ in range(8):
            v = self.view
            if v is None:
                v = self.views.next_view(pose.x, pose.y, pose.yaw, cfg.view_min_cells)
                if v is None:
                    self.done = True
                    return Twist()
                self.visit(v)
                nav.set_goal((v.x, v.y, v.yaw))
            elif nav.goal is None:  # the search was left (to grasp, to unload) and
                nav.set_goal((v.x, v.y, v.yaw))  # re-entered: walk on to the same view
            gain = self.views.gain(v)
            if gain < max(cfg.view_min_cells, cfg.view_keep_fraction * self._view_gain0):
                self._drop_view(seen=False)  # the walk there has shown it
                continue
            twist = nav.follow(pose, nav.grids.walk, final_tol=0.25, yaw_tol=0.2)
            if nav.arrived:
                self.views_visited += 1
                self._drop_view(seen=True)
                continue
            if nav.blocked is None and nav.goal_unsticks < cfg.skip_after_unsticks:
                return twist
            nav.unblock()  # unreachable or stalled: give the view's cells up
            self._drop_view(seen=True)
        return Twist()

    def _drop_view(self, seen: bool) -> None:
        """Forget the current view; `seen`: count its cells as looked at (arrived there, or
        cannot get there), so that it is not chosen again."""
        v = self.view
        if v is not None and seen:
            self.coverage.seen |= self.coverage.view(v.x, v.y, v.yaw)
        self.view = None
        self._nav.set_goal(None)

    def relook_stale_tracks(self, tracks: list[Track], t: float) -> None:
        """A pending item not seen for longer than a target may be remembered (lost behind a
        bench on the way to it) is neither chosen nor looked for: the search has marked its
        ground seen. Mark that ground unseen again (`max_relooks` times per track) so the
        search walks to a view of it."""
        cfg, tracking = self._cfg, self._tracking
        area = self.coverage.area
        for tr in tracks:
            if (
                tr.status != TrackStatus.PENDING
                or not area.contains(tr.p_world[0], tr.p_world[1], tracking.area_tolerance_m)
                or tr.hits < tracking.min_hits
                or tr.relooks >= cfg.max_relooks
                or t - tr.last_seen <= tracking.detection_lost_s * 4
            ):
                continue
            self.coverage.forget(float(tr.p_world[0]), float(tr.p_world[1]), cfg.relook_radius)
            tr.relooks += 1
            tr.events.append("not seen for a while: look again")
            self.done = False

    def look_again_around(self, x: float, y: float) -> None:
        """After a fall at (x, y): the ground within `spill_radius_m` is searched again (the
        cabinet may have spilled)."""
        self.coverage.forget(x, y, self._cfg.spill_radius_m)
        self.done = False
