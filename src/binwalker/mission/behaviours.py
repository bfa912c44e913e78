"""Walking behaviours as pure functions on the prior map: the search route, the pose to grasp
an item from, the unloading pose beside the station, and the final servo onto an item.

World frame: x, y [m], yaw [rad]; base frame: x forward, y left.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from binwalker.mission.planner import (
    Footprint,
    OccupancyGrid,
    Twist,
    VelocityLimits,
    at_least,
    wrap,
)
from binwalker.world.scene import STATION_SIZE, Pose2D


def search_route(
    prints: Sequence[Footprint],
    bounds: tuple[float, float, float, float],
    start: tuple[float, float],
    grid: OccupancyGrid,
    spacing: float = 1.6,
    margin: float = 0.8,
    step: float = 1.2,
) -> list[tuple[float, float]]:
    """Waypoints [m] of a boustrophedon sweep over the search area: the bounding box of the
    map's objects and the start grown by `margin` (inside `bounds` less 0.6 m), rows `spacing`
    apart, points `step` apart, free cells only, starting at the corner nearest `start`.

    Walking along a row, the forward camera (ground from ~0.6 to ~2.5 m ahead, +-27 deg) covers
    a band about as wide as the row spacing."""
    xmin, xmax, ymin, ymax = search_area(prints, bounds, start, margin)
    xs = np.arange(xmin, xmax + 1e-9, step)
    ys = np.arange(ymin, ymax + 1e-9, spacing)
    if len(xs) == 0 or len(ys) == 0:
        return []
    if abs(ys[-1] - start[1]) < abs(ys[0] - start[1]):
        ys = ys[::-1]
    if abs(xs[-1] - start[0]) < abs(xs[0] - start[0]):
        xs = xs[::-1]
    route = []
    for r, y in enumerate(ys):
        for x in xs if r % 2 == 0 else xs[::-1]:
            if grid.is_free(float(x), float(y)):
                route.append((float(x), float(y)))
    return route


def approach_pose(
    target_xy: tuple[float, float],
    robot_xy: tuple[float, float],
    standoff: float,
    grid: OccupancyGrid,
    directions: int = 16,
) -> tuple[float, float, float] | None:
    """A free base pose (x, y, yaw) facing the item with it `standoff` [m] ahead; directions
    closest to the robot's current bearing to the item are tried first; None if all collide."""
    tx, ty = target_xy
    bearing = math.atan2(ty - robot_xy[1], tx - robot_xy[0])
    step = 2 * math.pi / directions
    for k in sorted(range(directions), key=lambda k: abs(wrap(k * step - bearing))):
        h = k * step
        x, y = tx - standoff * math.cos(h), ty - standoff * math.sin(h)
        if grid.is_free(x, y):
            return (x, y, wrap(h))
    return None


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
    p_base: np.ndarray, standoff: float, limits: VelocityLimits, stop_y: float
) -> Twist:
    """Final approach: drive the item's base-frame estimate to (standoff, 0) [m]; zero inside
    |x - standoff| < 0.05 m and |y| < stop_y; otherwise commands no smaller than the policy
    reliably tracks (0.1 m/s forward and sideways)."""
    ex, ey = float(p_base[0]) - standoff, float(p_base[1])
    if abs(ex) < 0.05 and abs(ey) < stop_y:
        return Twist()
    e_yaw = math.atan2(ey, max(float(p_base[0]), 0.2))
    vx = at_least(0.8 * ex, 0.1, limits.vx) if abs(ex) >= 0.05 else 0.0
    vy = at_least(0.8 * ey, 0.1, limits.vy) if abs(ey) >= 0.03 else 0.0
    wz = float(np.clip(1.2 * e_yaw, -limits.wz, limits.wz))
    return Twist(vx, vy, wz)


def search_area(
    prints: Sequence[Footprint],
    bounds: tuple[float, float, float, float],
    start: tuple[float, float],
    margin: float = 0.8,
) -> tuple[float, float, float, float]:
    """The area to search (xmin, xmax, ymin, ymax) [m]: the bounding box of the map's objects
    and the start grown by `margin`, inside `bounds` less 0.6 m."""
    px = [start[0]] + [p.x for p in prints]
    py = [start[1]] + [p.y for p in prints]
    bx0, bx1, by0, by1 = bounds
    return (
        max(bx0 + 0.6, min(px) - margin),
        min(bx1 - 0.6, max(px) + margin),
        max(by0 + 0.6, min(py) - margin),
        min(by1 - 0.6, max(py) + margin),
    )


class Coverage:
    """Which ground cells of the search area the camera has looked at.

    Cells of `res` [m] over `area`; `candidate` marks cells where litter could lie (outside
    every footprint by `clearance` [m]); `mark_view` marks the cells inside the camera's ground
    footprint seen from a base pose (ranges `r_min`..`r_max` [m] from the base, within
    `half_fov` [rad] of the heading: the D435's usable ground at the nominal height)."""

    def __init__(
        self,
        area: tuple[float, float, float, float],
        prints: Sequence[Footprint],
        res: float = 0.25,
        clearance: float = 0.05,
        r_min: float = 0.7,
        r_max: float = 2.2,
        half_fov: float = 0.42,
    ) -> None:
        xmin, xmax, ymin, ymax = area
        self.res = res
        self.xs = xmin + res * (np.arange(int(np.ceil((xmax - xmin) / res)) + 1))
        self.ys = ymin + res * (np.arange(int(np.ceil((ymax - ymin) / res)) + 1))
        self.px, self.py = np.meshgrid(self.xs, self.ys)
        dist = np.full(self.px.shape, np.inf)
        for fp in prints:
            dist = np.minimum(dist, fp.signed_distance(self.px, self.py))
        self.candidate = dist > clearance
        self.seen = np.zeros(self.px.shape, bool)
        self.r_min, self.r_max, self.half_fov = r_min, r_max, half_fov

    def mark_view(self, x: float, y: float, yaw: float) -> None:
        dx, dy = self.px - x, self.py - y
        r = np.hypot(dx, dy)
        bearing = np.arctan2(dy, dx) - yaw
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        self.seen |= (r >= self.r_min) & (r <= self.r_max) & (np.abs(bearing) <= self.half_fov)

    @property
    def unseen(self) -> np.ndarray:
        return self.candidate & ~self.seen

    def fraction_seen(self) -> float:
        n = int(self.candidate.sum())
        return 1.0 if n == 0 else float((self.candidate & self.seen).sum()) / n

    def gaps(self, min_cells: int = 6) -> list[tuple[float, float, np.ndarray]]:
        """Unseen candidate regions of at least `min_cells` cells: (x, y) centroid [m] and the
        region's boolean mask, largest first."""
        from scipy import ndimage

        labels, n = ndimage.label(self.unseen)
        out = []
        for k in range(1, n + 1):
            m = labels == k
            if int(m.sum()) >= min_cells:
                out.append((float(self.px[m].mean()), float(self.py[m].mean()), m))
        out.sort(key=lambda g: -int(g[2].sum()))
        return out
