"""The area to clean: a simple polygon in the world (map) frame, x, y [m].

A scenario names it with its `area` key (a list of `[x, y]` vertices, either orientation).
Without one, the area is `default_area`: the bounding box of the robot's start and of the
obstacles' and the station's positions (the `x, y` the scenario gives them), grown by
`DEFAULT_MARGIN_M` on every side. The mission searches the area's free ground only (ground
cells and viewpoints whose centre lies inside it), does not pick litter detected outside it,
and the report scores items placed outside it apart (`items_outside_area`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from binwalker.world.scene import Pose2D

DEFAULT_MARGIN_M = 0.8  # the default area: the map's positions' bounding box grown by this [m]
MAX_VERTICES = 200
_EPS = 1e-9  # [m] a point this close to the boundary counts as inside

Vertex = tuple[float, float]


class Placed(Protocol):
    """Anything with a position x, y [m] (an `Obstacle`, a map `Footprint`)."""

    @property
    def x(self) -> float: ...

    @property
    def y(self) -> float: ...


@dataclass(frozen=True)
class Area:
    """A simple polygon (`vertices`, x, y [m], either orientation); `source` says where it
    came from: "scenario" (its `area` key) or "default" (`default_area`)."""

    vertices: tuple[Vertex, ...]
    source: str = "scenario"

    @classmethod
    def rectangle(cls, bounds: tuple[float, float, float, float], source: str = "default") -> Area:
        """The rectangle (xmin, xmax, ymin, ymax) [m], counter-clockwise from (xmin, ymin)."""
        x0, x1, y0, y1 = bounds
        return cls(((x0, y0), (x1, y0), (x1, y1), (x0, y1)), source)

    @property
    def m2(self) -> float:
        """The enclosed area [m^2] (shoelace formula)."""
        return abs(signed_area(self.vertices))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """The bounding box (xmin, xmax, ymin, ymax) [m]."""
        xs = [v[0] for v in self.vertices]
        ys = [v[1] for v in self.vertices]
        return min(xs), max(xs), min(ys), max(ys)

    def contains(
        self, x: float | np.ndarray, y: float | np.ndarray, tolerance: float = 0.0
    ) -> bool | np.ndarray:
        """Whether points (x, y) [m] (scalars or arrays of one shape) lie inside the polygon
        or within `tolerance` [m] of its boundary (the boundary itself counts as inside)."""
        px, py = np.asarray(x, float), np.asarray(y, float)
        inside = np.zeros(np.broadcast(px, py).shape, bool)
        near = np.zeros_like(inside)
        n = len(self.vertices)
        for k in range(n):
            ax, ay = self.vertices[k]
            bx, by = self.vertices[(k + 1) % n]
            crosses = (ay > py) != (by > py)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
            inside ^= crosses & (px < x_cross)
            near |= _segment_distance(px, py, (ax, ay), (bx, by)) <= tolerance + _EPS
        out = inside | near
        return bool(out) if out.ndim == 0 else out

    def as_lists(self) -> list[list[float]]:
        """The vertices as `[[x, y], ...]` (the scenario file's `area`)."""
        return [[float(x), float(y)] for x, y in self.vertices]

    def describe(self) -> str:
        """One line: where the area comes from, its vertices, extent and size [m^2]."""
        x0, x1, y0, y1 = self.bounds
        pts = ", ".join(f"({x:g}, {y:g})" for x, y in self.vertices)
        where = (
            "from the scenario"
            if self.source == "scenario"
            else f"default: the start, obstacles and station grown by {DEFAULT_MARGIN_M:g} m"
        )
        return (
            f"area ({where}): {len(self.vertices)} vertices {pts}; "
            f"extent x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m; {self.m2:.1f} m^2"
        )


def _segment_distance(px: np.ndarray, py: np.ndarray, a: Vertex, b: Vertex) -> np.ndarray:
    """Distance [m] from points (px, py) to the segment a-b."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else np.clip(((px - a[0]) * dx + (py - a[1]) * dy) / length2, 0, 1)
    return np.hypot(px - (a[0] + t * dx), py - (a[1] + t * dy))


def signed_area(vertices: Sequence[Vertex]) -> float:
    """Shoelace area [m^2]: positive counter-clockwise, negative clockwise."""
    n = len(vertices)
    return 0.5 * sum(
        vertices[k][0] * vertices[(k + 1) % n][1] - vertices[(k + 1) % n][0] * vertices[k][1]
        for k in range(n)
    )


def _cross(o: Vertex, a: Vertex, b: Vertex) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _on_segment(p: Vertex, a: Vertex, b: Vertex) -> bool:
    """Whether p, collinear with a-b, lies within the segment's box."""
    return (
        min(a[0], b[0]) - _EPS <= p[0] <= max(a[0], b[0]) + _EPS
        and min(a[1], b[1]) - _EPS <= p[1] <= max(a[1], b[1]) + _EPS
    )


def segments_touch(a: Vertex, b: Vertex, c: Vertex, d: Vertex) -> bool:
    """Whether the closed segments a-b and c-d share a point."""
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    if ((d1 > _EPS and d2 < -_EPS) or (d1 < -_EPS and d2 > _EPS)) and (
        (d3 > _EPS and d4 < -_EPS) or (d3 < -_EPS and d4 > _EPS)
    ):
        return True
    return any(
        abs(cr) <= _EPS and _on_segment(p, s0, s1)
        for cr, p, s0, s1 in ((d1, a, c, d), (d2, b, c, d), (d3, c, a, b), (d4, d, a, b))
    )


def polygon_problem(vertices: Sequence[Vertex]) -> str | None:
    """What makes `vertices` no simple polygon with non-zero area (None: nothing): fewer than
    3 vertices, a repeated vertex, two edges that cross or touch (other than neighbours at
    their shared vertex), neighbours folding back onto each other, or zero area."""
    n = len(vertices)
    if n < 3:
        return f"at least 3 vertices (it has {n})"
    if n > MAX_VERTICES:
        return f"at most {MAX_VERTICES} vertices (it has {n})"
    for i in range(n):
        for j in range(i):
            if math.dist(vertices[i], vertices[j]) <= _EPS:
                return f"distinct vertices; vertices {j} and {i} are both {vertices[i]}"
    edges = [(vertices[k], vertices[(k + 1) % n]) for k in range(n)]
    for i in range(n):
        for j in range(i + 1, n):
            a, b = edges[i]
            c, d = edges[j]
            if j == i + 1 or (i == 0 and j == n - 1):  # neighbours share one vertex
                shared, other_i, other_j = (b, a, d) if j == i + 1 else (a, b, c)
                folds = abs(_cross(shared, other_i, other_j)) <= _EPS and (
                    _on_segment(other_j, shared, other_i) or _on_segment(other_i, shared, other_j)
                )
                if folds:
                    return f"a simple polygon; edges {i} and {j} fold back onto each other"
                continue
            if segments_touch(a, b, c, d):
                return f"a simple polygon; edges {i} and {j} cross or touch"
    if abs(signed_area(vertices)) <= 1e-6:
        return "a polygon with non-zero area"
    return None


def default_area(
    obstacles: Iterable[Placed],
    station: Pose2D | None,
    robot: Pose2D,
    margin: float = DEFAULT_MARGIN_M,
) -> Area:
    """The area of a scenario without an `area` key: the bounding box of the robot's start
    and the obstacles' and the station's positions, grown by `margin` [m]."""
    pts = [(robot.x, robot.y)] + [(o.x, o.y) for o in obstacles]
    if station is not None:
        pts.append((station.x, station.y))
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    return Area.rectangle(
        (min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin), "default"
    )
