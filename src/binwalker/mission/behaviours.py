"""Walking behaviours on the prior map: the pose to grasp an item from, the unloading pose
beside the station, the final servo onto an item, and the search (what the camera has seen,
`Coverage`, and where to look next, `ViewPlanner`).

World frame: x, y [m], yaw [rad]; base frame: x forward, y left.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from binwalker.mission.area import Area
from binwalker.mission.planning import (
    Footprint,
    OccupancyGrid,
    Twist,
    VelocityLimits,
    at_least,
    line_free,
    wrap,
)
from binwalker.world.scene import STATION_SIZE, Pose2D


def room_beyond(
    grid: OccupancyGrid, target_xy: tuple[float, float], heading: float, length: float
) -> float:
    """Least distance [m] to a footprint of the ground beyond the item, sampled every 0.05 m
    up to `length` [m] further along `heading` (where the loading motion swings the gripper)."""
    c, s = math.cos(heading), math.sin(heading)
    d = np.arange(0.05, length + 1e-9, 0.05)
    return min(grid.clearance_at(target_xy[0] + r * c, target_xy[1] + r * s) for r in d)


def approach_pose(
    target_xy: tuple[float, float],
    robot_xy: tuple[float, float],
    standoff: float,
    grid: OccupancyGrid,
    directions: int = 16,
    sweep: float = 0.0,
    sweep_clearance: float = 0.08,
) -> tuple[float, float, float] | None:
    """A free base pose (x, y, yaw) facing the item with it `standoff` [m] ahead; directions
    closest to the robot's current bearing to the item are tried first; None if all collide.

    With `sweep` > 0, directions whose ground beyond the item (up to `sweep` [m] further along
    the heading) comes within `sweep_clearance` [m] of a footprint are used only when no other
    is free, and then the one with the most room there: the litter-loading motion swings the
    gripper out beyond the item, and with a bench there it hits the bench (a can 0.16 m in
    front of a bench)."""
    tx, ty = target_xy
    bearing = math.atan2(ty - robot_xy[1], tx - robot_xy[0])
    step = 2 * math.pi / directions
    order = sorted(range(directions), key=lambda k: abs(wrap(k * step - bearing)))
    free = []
    for k in order:
        h = k * step
        x, y = tx - standoff * math.cos(h), ty - standoff * math.sin(h)
        if grid.is_free(x, y):
            free.append((x, y, wrap(h)))
    if not free:
        return None
    if sweep <= 0.0:
        return free[0]
    margins = [room_beyond(grid, target_xy, h, sweep) for _, _, h in free]
    ok = [p for p, m in zip(free, margins, strict=True) if m >= sweep_clearance]
    # none clear: the one with the most room beyond the item (the first of equals)
    return ok[0] if ok else free[int(np.argmax(margins))]


def unloading_pose(
    station: Pose2D, grid: OccupancyGrid, offset: float, near: tuple[float, float]
) -> Pose2D | None:
    """Where to stand to unload: the station's centre `offset` [m] to the robot's right (-y),
    where the cabinet's door drops the litter, on one of the station's four sides; the free
    candidate nearest `near`; None if none is free."""
    cands = unloading_poses(station, grid, offset, near)
    return cands[0] if cands else None


def unloading_poses(
    station: Pose2D, grid: OccupancyGrid, offset: float, near: tuple[float, float]
) -> list[Pose2D]:
    """The free unloading poses on the station's sides (see `unloading_pose`), nearest `near`
    first."""
    cands = []
    for yaw in (
        station.yaw,
        station.yaw + math.pi,
        station.yaw + math.pi / 2,
        station.yaw - math.pi / 2,
    ):
        rel = wrap(yaw - station.yaw)
        half = STATION_SIZE[0] / 2 if abs(math.cos(rel)) < 0.5 else STATION_SIZE[1] / 2
        d = half + (offset - STATION_SIZE[1] / 2)  # same wall clearance on every side
        x, y = station.x - d * math.sin(yaw), station.y + d * math.cos(yaw)
        if grid.is_free(x, y):
            cands.append(Pose2D(x, y, wrap(yaw)))
    return sorted(cands, key=lambda p: math.hypot(p.x - near[0], p.y - near[1]))


def servo_to_item(
    p_base: np.ndarray,
    standoff: float,
    limits: VelocityLimits,
    stop_y: float,
    stop_x: float = 0.05,
) -> Twist:
    """Final approach: drive the item's base-frame estimate to (standoff, 0) [m]; zero inside
    |x - standoff| < stop_x and |y| < stop_y; otherwise commands no smaller than the policy
    reliably tracks (0.1 m/s forward and sideways)."""
    ex, ey = float(p_base[0]) - standoff, float(p_base[1])
    if abs(ex) < stop_x and abs(ey) < stop_y:
        return Twist()
    e_yaw = math.atan2(ey, max(float(p_base[0]), 0.2))
    vx = at_least(0.8 * ex, 0.1, limits.vx) if abs(ex) >= stop_x else 0.0
    vy = at_least(0.8 * ey, 0.1, limits.vy) if abs(ey) >= 0.03 else 0.0
    wz = float(np.clip(1.2 * e_yaw, -limits.wz, limits.wz))
    return Twist(vx, vy, wz)


class Coverage:
    """Which ground cells of the area to clean the camera has looked at.

    Cells of `res` [m] over the bounding box of `area` (an `Area`, or a rectangle xmin, xmax,
    ymin, ymax [m]); `candidate` marks cells where litter could lie: centre inside the area
    and outside every footprint by `clearance` [m] (the area's free ground). `mark_view` marks
    the cells inside the camera's ground footprint seen from a base pose (ranges
    `r_min`..`r_max` [m] from the base, within `half_fov` [rad] of the heading: the D435's
    usable ground at the nominal height) in `seen` (what the search counts as looked at; it
    also gives up unreachable views and forgets ground to look again) and in `looked` (the
    camera's frames only: `coverage()`)."""

    def __init__(
        self,
        area: Area | tuple[float, float, float, float],
        prints: Sequence[Footprint],
        res: float = 0.25,
        clearance: float = 0.05,
        r_min: float = 0.7,
        r_max: float = 2.2,
        half_fov: float = 0.42,
    ) -> None:
        self.area = area if isinstance(area, Area) else Area.rectangle(area, "scenario")
        xmin, xmax, ymin, ymax = self.area.bounds
        self.res = res
        self.xs = xmin + res * (np.arange(int(np.ceil((xmax - xmin) / res)) + 1))
        self.ys = ymin + res * (np.arange(int(np.ceil((ymax - ymin) / res)) + 1))
        self.px, self.py = np.meshgrid(self.xs, self.ys)
        dist = np.full(self.px.shape, np.inf)
        for fp in prints:
            dist = np.minimum(dist, fp.signed_distance(self.px, self.py))
        self.candidate = (dist > clearance) & self.area.contains(self.px, self.py)
        self.seen = np.zeros(self.px.shape, bool)
        self.looked = np.zeros(self.px.shape, bool)
        self.r_min, self.r_max, self.half_fov = r_min, r_max, half_fov

    def view(self, x: float, y: float, yaw: float) -> np.ndarray:
        """The cells inside the camera's ground footprint from base pose (x, y, yaw)."""
        dx, dy = self.px - x, self.py - y
        r = np.hypot(dx, dy)
        bearing = np.arctan2(dy, dx) - yaw
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        return (r >= self.r_min) & (r <= self.r_max) & (np.abs(bearing) <= self.half_fov)

    def mark_view(self, x: float, y: float, yaw: float) -> None:
        """The camera looked from base pose (x, y, yaw) (a frame went to perception)."""
        cells = self.view(x, y, yaw)
        self.seen |= cells
        self.looked |= cells

    def forget(self, x: float, y: float, radius: float) -> None:
        """Count the cells within `radius` [m] of (x, y) as not looked at."""
        self.seen &= np.hypot(self.px - x, self.py - y) > radius

    @property
    def unseen(self) -> np.ndarray:
        return self.candidate & ~self.seen

    def fraction_seen(self) -> float:
        """Share of the candidate cells the search counts as looked at (1: none left)."""
        n = int(self.candidate.sum())
        return 1.0 if n == 0 else float((self.candidate & self.seen).sum()) / n

    def coverage(self) -> float | None:
        """Share of the area's free ground (candidate cells) inside the camera's ground
        footprint at some perception frame (0: no frame; None: the area has no free ground)."""
        n = int(self.candidate.sum())
        return None if n == 0 else float((self.candidate & self.looked).sum()) / n


@dataclass(frozen=True)
class View:
    """A viewpoint: base pose (x, y, yaw) [m, rad], the unseen cells it shows (`gain`) and
    the estimated time to walk and turn there [s]."""

    x: float
    y: float
    yaw: float
    gain: int
    cost_s: float


# The view planner keeps one float32 mask of ground cells per view: at most this many bytes
# (a 20 m x 20 m site, the largest the scenario checks allow, needs about 0.5 GB).
MAX_VIEW_MASK_BYTES = 1.5e9


class ViewPlanner:
    """Next-best-view search over a `Coverage` map.

    Viewpoints are the free nodes of a lattice (`spacing` [m], robot centres on the inflated
    `grid`) inside the coverage's area, times `headings` directions; each view covers the cells
    of the camera's ground footprint from there. The next view maximises the unseen candidate
    cells it shows per second of getting there: the lattice path length (all pairs, on the
    8-connected lattice whose edges are free straight lines) at `speed`, the turn toward the
    first leg while walking at `turn_rate`, the turn onto the view's heading in place at
    `turn_in_place_rate`, and `overhead_s`. A fixed sweep walked its rows end to end, turned at
    each row's end and walked back past tables it had already seen; this picks whatever is still
    unseen and cheap to look at, and says when nothing is left (`next_view` returns None)."""

    def __init__(
        self,
        coverage: Coverage,
        grid: OccupancyGrid,
        spacing: float = 0.5,
        headings: int = 12,
        speed: float = 0.3,
        turn_rate: float = 0.25,
        turn_in_place_rate: float = 0.2,
        overhead_s: float = 2.0,
    ) -> None:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import shortest_path

        self.coverage, self.grid = coverage, grid
        self.speed, self.turn_rate = speed, turn_rate
        self.turn_in_place_rate, self.overhead_s = turn_in_place_rate, overhead_s
        self.spacing = spacing
        x0, x1 = float(coverage.xs[0]), float(coverage.xs[-1])
        y0, y1 = float(coverage.ys[0]), float(coverage.ys[-1])
        pts = [
            (float(x), float(y))
            for y in np.arange(y0, y1 + 1e-9, spacing)
            for x in np.arange(x0, x1 + 1e-9, spacing)
            if grid.is_free(float(x), float(y)) and coverage.area.contains(float(x), float(y))
        ]
        self.nodes = np.array(pts, float).reshape(-1, 2)
        n = len(self.nodes)
        size = 4 * n * headings * int(coverage.candidate.sum())  # float32 view masks [bytes]
        if size > MAX_VIEW_MASK_BYTES:  # checked before the all-pairs lattice and the masks
            raise ValueError(
                f"the search area needs {size / 1e9:.1f} GB of view masks ({n} viewpoints x "
                f"{headings} headings); at most {MAX_VIEW_MASK_BYTES / 1e9:.1f} GB are allowed "
                "(the site is too large)"
            )
        rows, cols, w = [], [], []
        for i in range(n):
            for j in range(i + 1, n):
                d = float(np.hypot(*(self.nodes[j] - self.nodes[i])))
                if d <= 1.5 * spacing and line_free(grid, pts[i], pts[j]):
                    rows.append(i)
                    cols.append(j)
                    w.append(d)
        graph = coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
        self.dist = shortest_path(graph, directed=False) if n else np.zeros((0, 0))
        self.yaws = np.array([wrap(2 * math.pi * k / headings) for k in range(headings)])
        cand = coverage.candidate.ravel()
        self._cand = cand
        masks = np.zeros((n * headings, int(cand.sum())), np.float32)
        for i, (x, y) in enumerate(pts):
            for k, yaw in enumerate(self.yaws):
                masks[i * headings + k] = coverage.view(x, y, float(yaw)).ravel()[cand]
        self.masks = masks

    def _distances(self, x: float, y: float) -> np.ndarray:
        """Walking distance [m] from (x, y) to every node: through a nearby node in free
        straight line (1.5 x the straight line where none is)."""
        d0 = np.hypot(self.nodes[:, 0] - x, self.nodes[:, 1] - y)
        best = 1.5 * d0
        for k in np.argsort(d0)[:6]:
            if d0[k] > 2 * self.spacing:
                break
            if line_free(self.grid, (x, y), (float(self.nodes[k, 0]), float(self.nodes[k, 1]))):
                best = np.minimum(best, d0[k] + self.dist[k])
        return best

    def gain(self, view: View) -> int:
        """Unseen candidate cells the view still shows."""
        return int((self.coverage.view(view.x, view.y, view.yaw) & self.coverage.unseen).sum())

    def next_view(self, x: float, y: float, yaw: float, min_cells: int = 6) -> View | None:
        """The best view from the robot at (x, y, yaw); None if no view shows `min_cells`
        unseen cells (the search is done)."""
        if len(self.nodes) == 0:
            return None
        unseen = self.coverage.unseen.ravel()[self._cand].astype(np.float32)
        gains = (self.masks @ unseen).reshape(len(self.nodes), len(self.yaws))
        if gains.max() < min_cells:
            return None
        dist = self._distances(x, y)
        dx, dy = self.nodes[:, 0] - x, self.nodes[:, 1] - y
        bearing = np.where(np.hypot(dx, dy) > 0.3, np.arctan2(dy, dx), yaw)
        first = np.abs((bearing - yaw + np.pi) % (2 * np.pi) - np.pi)
        last = np.abs((self.yaws[None, :] - bearing[:, None] + np.pi) % (2 * np.pi) - np.pi)
        cost = (
            (dist / self.speed + first / self.turn_rate)[:, None]
            + last / self.turn_in_place_rate
            + self.overhead_s
        )
        score = np.where(gains >= min_cells, gains / cost, -1.0)
        i, k = np.unravel_index(int(np.argmax(score)), score.shape)
        if not np.isfinite(cost[i, k]):
            return None
        return View(
            float(self.nodes[i, 0]),
            float(self.nodes[i, 1]),
            float(self.yaws[k]),
            int(gains[i, k]),
            float(cost[i, k]),
        )
