"""Navigation on the scenario's prior map: occupancy grid, A* path, and a path follower that
turns a path into base velocity commands.

The map holds only what a robot with a prior map knows: the obstacles (benches, picnic tables)
and the unloading station, as rectangular footprints in the world frame. Litter is not on it.
All coordinates are world-frame [m], headings [rad].
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from binwalker.world.scene import STATION_SIZE, Obstacle, Pose2D
from binwalker.world.terrain import Heightfield

# Half extents (x, y) [m] of the footprints in each object's own frame (see world/scene.py:
# a picnic table is 1.8 m long with its benches at y = +-0.65 m, 0.26 m deep; a bench 1.5 x 0.36).
FOOTPRINT_HALF: dict[str, tuple[float, float]] = {
    "picnic_table": (0.93, 0.81),
    "bench": (0.78, 0.21),
    "station": (STATION_SIZE[0] / 2, STATION_SIZE[1] / 2),
}


@dataclass(frozen=True)
class Footprint:
    """A rectangle on the ground: centre (x, y) [m], yaw [rad], half extents [m]."""

    x: float
    y: float
    yaw: float
    hx: float
    hy: float

    def signed_distance(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        """Distance [m] from points to the rectangle (negative inside)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = px - self.x, py - self.y
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        qx, qy = np.abs(lx) - self.hx, np.abs(ly) - self.hy
        outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
        inside = np.minimum(np.maximum(qx, qy), 0.0)
        return outside + inside


def distance_to(prints: Sequence[Footprint], x: float, y: float) -> float:
    """Distance [m] from (x, y) to the nearest of `prints` (negative inside; inf for none)."""
    return min((float(fp.signed_distance(x, y)) for fp in prints), default=math.inf)


def away_from(prints: Sequence[Footprint], x: float, y: float) -> tuple[float, float] | None:
    """World-frame unit direction in which the distance to the nearest of `prints` grows
    fastest at (x, y): straight away from the nearest wall. None where the distance is flat
    (no footprints, or midway between two)."""
    e = 1e-3
    gx = distance_to(prints, x + e, y) - distance_to(prints, x - e, y)
    gy = distance_to(prints, x, y + e) - distance_to(prints, x, y - e)
    n = math.hypot(gx, gy)
    if not n > 1e-6:  # a real gradient has |g| = 2e
        return None
    return gx / n, gy / n


def footprints(obstacles: Iterable[Obstacle], station: Pose2D | None) -> list[Footprint]:
    """Footprints of the scenario's obstacles and station (the robot's prior map)."""
    out = [Footprint(o.x, o.y, o.yaw, *FOOTPRINT_HALF[o.type]) for o in obstacles]
    if station is not None:
        out.append(Footprint(station.x, station.y, station.yaw, *FOOTPRINT_HALF["station"]))
    return out


@dataclass
class OccupancyGrid:
    """Boolean grid, `occupied[i, j]` at world (x0 + j * res, y0 + i * res) [m]."""

    occupied: np.ndarray  # (ny, nx) bool
    x0: float
    y0: float
    resolution: float
    clearance: np.ndarray  # (ny, nx) distance [m] to the nearest footprint
    # (ny, nx) cells occupied only to keep clear of something the robot can cross when there
    # is no other way (step edges, `mark_steps`); None: no such cells
    soft: np.ndarray | None = None

    def relaxed(self) -> OccupancyGrid:
        """The grid with its `soft` cells free again."""
        if self.soft is None:
            return self
        return OccupancyGrid(
            self.occupied & ~self.soft, self.x0, self.y0, self.resolution, self.clearance
        )

    def cell(self, x: float, y: float) -> tuple[int, int]:
        i = int(round((y - self.y0) / self.resolution))
        j = int(round((x - self.x0) / self.resolution))
        return i, j

    def point(self, i: int, j: int) -> tuple[float, float]:
        return self.x0 + j * self.resolution, self.y0 + i * self.resolution

    def inside(self, i: int, j: int) -> bool:
        return 0 <= i < self.occupied.shape[0] and 0 <= j < self.occupied.shape[1]

    def is_free(self, x: float, y: float) -> bool:
        i, j = self.cell(x, y)
        return self.inside(i, j) and not self.occupied[i, j]

    def clearance_at(self, x: float, y: float) -> float:
        i, j = self.cell(x, y)
        if not self.inside(i, j):
            return 0.0
        return float(self.clearance[i, j])


def build_grid(
    prints: Sequence[Footprint],
    bounds: tuple[float, float, float, float],
    resolution: float = 0.05,
    inflation: float = 0.45,
) -> OccupancyGrid:
    """Grid over `bounds` = (xmin, xmax, ymin, ymax) [m]; cells closer than `inflation` [m] to a
    footprint (the robot's radius plus a margin) are occupied, as are the cells on the border."""
    xmin, xmax, ymin, ymax = bounds
    if not (xmax > xmin and ymax > ymin and resolution > 0):
        raise ValueError(f"bounds {bounds} must be (xmin < xmax, ymin < ymax), resolution > 0")
    nx = int(math.ceil((xmax - xmin) / resolution)) + 1
    ny = int(math.ceil((ymax - ymin) / resolution)) + 1
    xs = xmin + resolution * np.arange(nx)
    ys = ymin + resolution * np.arange(ny)
    px, py = np.meshgrid(xs, ys)
    dist = np.full(px.shape, np.inf)
    for fp in prints:
        dist = np.minimum(dist, fp.signed_distance(px, py))
    occ = dist < inflation
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(occ, xmin, ymin, resolution, dist)


def step_edges(elevation: Heightfield, jump: float) -> np.ndarray:
    """Samples of `elevation` whose height differs from a 4-neighbour's by more than `jump` [m]:
    the edges of steps (a 0.3 grade ramp rises 0.015 m per 0.05 m sample)."""
    h = elevation.heights
    edges = np.zeros(h.shape, bool)
    dx = np.abs(np.diff(h, axis=1)) > jump
    dy = np.abs(np.diff(h, axis=0)) > jump
    edges[:, 1:] |= dx
    edges[:, :-1] |= dx
    edges[1:, :] |= dy
    edges[:-1, :] |= dy
    return edges


def near_steps(
    elevation: Heightfield, jump: float, margin: float, like: OccupancyGrid
) -> np.ndarray:
    """(ny, nx) mask on the cells of `like`: closer than `margin` [m] to a step edge of
    `elevation` (`step_edges`); outside the elevation map, flat."""
    from scipy.ndimage import distance_transform_edt

    ny, nx = like.occupied.shape
    edges = step_edges(elevation, jump)
    if margin <= 0 or not edges.any():
        return np.zeros((ny, nx), bool)
    dist = distance_transform_edt(~edges) * elevation.resolution
    n = elevation.heights.shape[0]
    ys = like.y0 + like.resolution * np.arange(ny)
    xs = like.x0 + like.resolution * np.arange(nx)
    i = np.rint((ys + elevation.size / 2) / elevation.resolution).astype(int)
    j = np.rint((xs + elevation.size / 2) / elevation.resolution).astype(int)
    near = dist[np.ix_(np.clip(i, 0, n - 1), np.clip(j, 0, n - 1))] < margin
    near &= ((i >= 0) & (i < n))[:, None] & ((j >= 0) & (j < n))[None, :]
    return near


def add_soft(grid: OccupancyGrid, mask: np.ndarray) -> int:
    """Occupy the free cells of `mask` as `soft` cells of `grid`; returns how many. A* walks
    round them and crosses them only where there is no other way. `grid.soft` stays None
    while no cell is soft."""
    soft = mask & ~grid.occupied
    if not soft.any():
        return 0
    grid.occupied |= soft
    grid.soft = soft if grid.soft is None else grid.soft | soft
    return int(soft.sum())


def mark_steps(grid: OccupancyGrid, elevation: Heightfield, jump: float, margin: float) -> int:
    """Occupy (as `soft` cells) the free cells of `grid` closer than `margin` [m] to a step
    edge of `elevation`; returns how many."""
    return add_soft(grid, near_steps(elevation, jump, margin, grid))


def _nearest_free(grid: OccupancyGrid, i: int, j: int, max_r: int = 30) -> tuple[int, int] | None:
    if grid.inside(i, j) and not grid.occupied[i, j]:
        return i, j
    best = None
    for r in range(1, max_r + 1):
        for di in range(-r, r + 1):
            for dj in (-r, r) if abs(di) != r else range(-r, r + 1):
                a, b = i + di, j + dj
                if grid.inside(a, b) and not grid.occupied[a, b]:
                    d = di * di + dj * dj
                    if best is None or d < best[0]:
                        best = (d, a, b)
        if best is not None:
            return best[1], best[2]
    return None


def astar(
    grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float]
) -> list[tuple[float, float]] | None:
    """Shortest 8-connected path from `start` to `goal` [m] through free cells, as world points
    from start to goal; None if the goal is unreachable. A start or goal inside an inflated
    obstacle is moved to the nearest free cell (the robot may begin close to a bench). Where
    no path avoids the grid's `soft` cells, the search is repeated through them."""
    if grid.soft is None:
        return _astar(grid, start, goal)
    i, j = grid.cell(*goal)
    if grid.inside(i, j) and grid.soft[i, j]:  # a goal beside an edge: reach it, not near it
        return _astar(grid.relaxed(), start, goal)
    path = _astar(grid, start, goal)
    return path if path is not None else _astar(grid.relaxed(), start, goal)


def _astar(
    grid: OccupancyGrid, start: tuple[float, float], goal: tuple[float, float]
) -> list[tuple[float, float]] | None:
    s = _nearest_free(grid, *grid.cell(*start))
    g = _nearest_free(grid, *grid.cell(*goal))
    if s is None or g is None:
        return None
    occ = grid.occupied
    steps = [(di, dj, math.hypot(di, dj)) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]
    came: dict[tuple[int, int], tuple[int, int]] = {}
    cost = {s: 0.0}
    heap = [(math.hypot(g[0] - s[0], g[1] - s[1]), 0.0, s)]
    while heap:
        _, c, cur = heapq.heappop(heap)
        if cur == g:
            break
        if c > cost.get(cur, math.inf):
            continue
        for di, dj, w in steps:
            nxt = (cur[0] + di, cur[1] + dj)
            if not grid.inside(*nxt) or occ[nxt]:
                continue
            if di and dj and (occ[cur[0] + di, cur[1]] or occ[cur[0], cur[1] + dj]):
                continue  # no corner cutting
            nc = c + w
            if nc < cost.get(nxt, math.inf):
                cost[nxt] = nc
                came[nxt] = cur
                h = math.hypot(g[0] - nxt[0], g[1] - nxt[1])
                heapq.heappush(heap, (nc + h, nc, nxt))
    if g not in cost:
        return None
    cells = [g]
    while cells[-1] != s:
        cells.append(came[cells[-1]])
    cells.reverse()
    pts = [grid.point(*c) for c in cells]
    pts[0] = (float(start[0]), float(start[1])) if grid.is_free(*start) else pts[0]
    if grid.is_free(*goal):
        pts[-1] = (float(goal[0]), float(goal[1]))
    return shortcut(grid, pts)


def line_free(grid: OccupancyGrid, a: tuple[float, float], b: tuple[float, float]) -> bool:
    """Whether the straight segment a-b [m] crosses only free cells."""
    n = max(2, int(math.hypot(b[0] - a[0], b[1] - a[1]) / (0.5 * grid.resolution)) + 1)
    for t in np.linspace(0.0, 1.0, n):
        if not grid.is_free(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])):
            return False
    return True


def shortcut(grid: OccupancyGrid, pts: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Drop intermediate points while the straight line stays free (greedy line of sight)."""
    if len(pts) <= 2:
        return pts
    out = [pts[0]]
    k = 0
    while k < len(pts) - 1:
        far = k + 1
        for m in range(len(pts) - 1, k, -1):
            if line_free(grid, pts[k], pts[m]):
                far = m
                break
        out.append(pts[far])
        k = far
    return out


def wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class VelocityLimits:
    """Command limits [m/s, rad/s], inside the locomotion policy's training ranges."""

    vx: float = 0.4
    vy: float = 0.2
    wz: float = 0.3
    # turning in place (no forward speed) [rad/s]: the learned policy's yaw rate there is far
    # below the command and not linear in it (stage 5, the fourth session's policy: 0.09 rad/s
    # for 0.35, 0.19 for 0.5), so in-place turns may use more of the trained range than arcs do
    wz_in_place: float = 0.3


@dataclass(frozen=True)
class Twist:
    """A base velocity command in the heading frame: vx, vy [m/s], wz [rad/s]."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0


MIN_SPEED = Twist(0.1, 0.1, 0.15)  # a learned policy stands still for smaller commands
# Turning in place onto a goal heading: the eighth session's policy turned at about half its
# command below 0.5 rad/s (0.15 -> 0.07, 0.3 -> 0.16 rad/s measured) and its base drifted 6-11
# cm in 4 s of it. At 0.15-0.25 rad/s the final turn drifted out of the goal tolerance before
# it was done, the follower stepped back in, and it never arrived (hard_02: 5 s beside an item).
MIN_TURN_IN_PLACE = 0.3  # [rad/s]
TURN_DRIFT = 0.07  # [m] the approach's final turn goes on while the base is this far past


def in_frame(frame: Pose2D, x: float, y: float) -> tuple[float, float]:
    """The world point (x, y) [m] in the planar frame `frame`: (along its heading, to its
    left)."""
    c, s = math.cos(frame.yaw), math.sin(frame.yaw)
    ex, ey = x - frame.x, y - frame.y
    return c * ex + s * ey, -s * ex + c * ey


def at_least(v: float, v_min: float, v_max: float) -> float:
    """v clipped to [-v_max, v_max] with magnitude at least v_min (sign kept)."""
    return float(math.copysign(min(max(abs(v), v_min), v_max), v))


def follow_path(
    pose: Pose2D,
    path: Sequence[tuple[float, float]],
    goal_yaw: float | None,
    limits: VelocityLimits = VelocityLimits(),
    lookahead: float = 0.5,
    goal_tol: float = 0.08,
    yaw_tol: float = 0.08,
    min_speed: Twist = MIN_SPEED,
    arc_speed: float = 0.0,
    turn_drift: float = 0.0,
) -> tuple[Twist, bool]:
    """Pure-pursuit command toward `path` (world points) from `pose`; returns (twist, arrived).

    Far from the end the base turns toward a look-ahead point and walks forward (slowing when
    the heading error is large, turning in place above 1.2 rad, or on an arc at `arc_speed`).
    Within 0.4 m of the end it moves omnidirectionally onto the end point, then turns to
    `goal_yaw` (if given) in place, at least `MIN_TURN_IN_PLACE`; with `turn_drift` > 0 [m]
    (e.g. `TURN_DRIFT`) a turn goes on while the base stays within that past `goal_tol` (it
    drifts as it turns).
    Other nonzero commands near the end are at least `min_speed` (a learned policy may not
    track tinier ones).
    """
    # how far the end is *along the path*: a path that passes near its own end (round the
    # station box, then back along its side) must not switch to the end-point mode early
    dist_end = remaining_length(path, (pose.x, pose.y))
    e_yaw = 0.0 if goal_yaw is None else wrap(goal_yaw - pose.yaw)
    if dist_end < goal_tol or (dist_end < goal_tol + turn_drift and abs(e_yaw) >= yaw_tol):
        if abs(e_yaw) < yaw_tol:
            return Twist(), True
        wz_min = max(min_speed.wz, MIN_TURN_IN_PLACE)
        return Twist(wz=at_least(1.5 * e_yaw, wz_min, limits.wz_in_place)), False
    if dist_end < 0.4:
        bx, by = in_frame(pose, *path[-1])  # error in the base frame
        vx = at_least(1.2 * bx, min_speed.vx, limits.vx) if abs(bx) > goal_tol / 2 else 0.0
        vy = at_least(1.2 * by, min_speed.vy, limits.vy) if abs(by) > goal_tol / 2 else 0.0
        return Twist(vx, vy, float(np.clip(1.0 * e_yaw, -limits.wz, limits.wz))), False
    target = _lookahead_point(pose, path, lookahead)
    heading = math.atan2(target[1] - pose.y, target[0] - pose.x)
    e = wrap(heading - pose.yaw)
    # Walk an arc while turning; above 1.2 rad turn in place, or on an arc at `arc_speed`
    # (the learned policy turns faster on a 0.1 m/s arc than in place, but arcs near benches
    # and at the station walked the robot into them: 0 by default). The forward speed fades
    # continuously toward the threshold (a step from 0 to 0.14 m/s each time the heading error
    # crossed it made the base rock).
    fade = float(np.clip((1.2 - abs(e)) / 0.5, 0.0, 1.0))
    wz_max = limits.wz + (limits.wz_in_place - limits.wz) * (1.0 - fade)
    wz = float(np.clip(2.0 * e, -wz_max, wz_max))
    # Slower the larger the heading error: the policy's yaw rate lags its command (about half
    # of it on a walk), and at full speed a 0.4 rad correction swept the robot 0.2 m past the
    # path (into the station box's corner).
    vx = limits.vx * max(0.25, 1.0 - abs(e) / 0.8) * fade * min(1.0, dist_end / 0.6)
    return Twist(float(max(vx, min(arc_speed, limits.vx))), 0.0, wz), False


def side_pose(goal: Pose2D, left: float) -> Pose2D:
    """`goal` moved `left` [m] to its left (+y of its frame), same heading."""
    return Pose2D(goal.x - left * math.sin(goal.yaw), goal.y + left * math.cos(goal.yaw), goal.yaw)


def approach_beside(
    pose: Pose2D,
    goal: Pose2D,
    side_step: float,
    stepping: bool,
    limits: VelocityLimits = VelocityLimits(),
    speed: float = 0.25,
    along_tol: float = 0.05,
    cross_tol: float = 0.02,
    yaw_tol: float = 0.08,
    min_speed: Twist = MIN_SPEED,
) -> tuple[Twist, bool, bool]:
    """Final walk onto `goal`, a pose beside a box that is on the robot's right.

    First along the line through `goal` (its heading) `side_step` [m] to its left, clear of
    the box: forward at up to `speed` [m/s], the cross-track error corrected with vy and the
    heading with wz. Level with the goal (within `along_tol`), it side-steps right onto it.
    Pure pursuit alone drifted 0.1 m toward the box over a 1.4 m stretch (the policy's
    sideways drift at 0.3 m/s) and walked the front leg into the box's corner; side-stepping
    last keeps that drift away from the box. `stepping` is the phase from the previous call
    (False to start). Returns (twist, stepping, arrived).
    """
    along, cross = in_frame(goal, pose.x, pose.y)
    e_yaw = wrap(goal.yaw - pose.yaw)
    if not stepping and along >= -along_tol:
        stepping = True
    elif stepping and along < -4 * along_tol:  # fell far behind: back onto the line
        stepping = False
    e_along = -along
    e_cross = (0.0 if stepping else side_step) - cross
    if stepping:
        va = at_least(1.2 * e_along, min_speed.vx, limits.vx) if abs(e_along) > along_tol else 0.0
    else:
        va = float(np.clip(1.0 * e_along, min_speed.vx, min(speed, limits.vx)))
    band = 0.75 * cross_tol if stepping else 1.5 * cross_tol
    vc = at_least(1.5 * e_cross, min_speed.vy, limits.vy) if abs(e_cross) > band else 0.0
    if stepping and abs(e_yaw) > yaw_tol:
        wz = at_least(1.5 * e_yaw, min_speed.wz, limits.wz_in_place)
    else:
        wz = float(np.clip(1.5 * e_yaw, -limits.wz, limits.wz))
    c, s = math.cos(e_yaw), math.sin(e_yaw)  # line frame -> base frame
    twist = Twist(c * va - s * vc, s * va + c * vc, wz)
    arrived = stepping and abs(e_cross) <= cross_tol and abs(e_along) <= 3 * along_tol
    arrived = arrived and abs(e_yaw) <= yaw_tol
    return (Twist() if arrived else twist), stepping, arrived


@dataclass(frozen=True)
class AccelLimits:
    """Rate limits on the base command [m/s^2, m/s^2, rad/s^2]."""

    ax: float = 0.6
    ay: float = 0.6
    az: float = 1.2


class CommandSmoother:
    """Rate-limits base velocity commands, as a robot's command interface does: the learned
    policy was trained on step commands every 5-10 s, but a planner's commands jump every tick
    (a heading error crossing a threshold, a replanned path), and such jumps mid-stride tip it.
    """

    def __init__(self, limits: AccelLimits = AccelLimits()) -> None:
        self.limits = limits
        self.last = Twist()

    def step(self, target: Twist, dt: float) -> Twist:
        """Move the last command toward `target` by at most the rate limits times `dt` [s]."""
        if not dt >= 0:
            raise ValueError(f"dt must be >= 0 s, got {dt}")
        lim, last = self.limits, self.last

        def toward(a: float, b: float, rate: float) -> float:
            return a + float(np.clip(b - a, -rate * dt, rate * dt))

        self.last = Twist(
            toward(last.vx, target.vx, lim.ax),
            toward(last.vy, target.vy, lim.ay),
            toward(last.wz, target.wz, lim.az),
        )
        return self.last


def _nearest_on_path(
    path: Sequence[tuple[float, float]], p: tuple[float, float]
) -> tuple[int, np.ndarray, float]:
    """The path segment closest to `p` (index k: from path[k] to path[k + 1]), the closest
    point on it and its distance [m]; `path` has at least two points."""
    q = np.asarray(p, float)
    best, best_k, best_pt = math.inf, 0, np.asarray(path[0], float)
    for k in range(len(path) - 1):
        a, b = np.asarray(path[k], float), np.asarray(path[k + 1], float)
        ab = b - a
        t = float(np.clip(np.dot(q - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
        pt = a + t * ab
        d = float(np.linalg.norm(q - pt))
        if d < best:
            best, best_k, best_pt = d, k, pt
    return best_k, best_pt, best


def remaining_length(path: Sequence[tuple[float, float]], p: tuple[float, float]) -> float:
    """Distance [m] still to walk along `path` from `p`: to the nearest point on the path,
    then along it to its end."""
    if len(path) == 1:
        return math.dist(p, path[0])
    k0, pt, d = _nearest_on_path(path, p)
    rest = float(np.linalg.norm(np.asarray(path[k0 + 1], float) - pt))
    rest += sum(math.dist(path[k], path[k + 1]) for k in range(k0 + 1, len(path) - 1))
    return d + rest


def _lookahead_point(
    pose: Pose2D, path: Sequence[tuple[float, float]], lookahead: float
) -> tuple[float, float]:
    """The first path point farther than `lookahead` from the pose along the path after the
    path segment closest to the pose (interpolated), or the end point."""
    if len(path) == 1:
        return path[0]
    k, q, _ = _nearest_on_path(path, (pose.x, pose.y))
    remaining = lookahead
    while k < len(path) - 1:
        b = np.array(path[k + 1])
        seg = float(np.linalg.norm(b - q))
        if seg >= remaining:
            r = q + (b - q) * (remaining / max(seg, 1e-12))
            return float(r[0]), float(r[1])
        remaining -= seg
        q = b
        k += 1
    return path[-1]
