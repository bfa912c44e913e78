"""Checks of a scenario's layout before anything is built: the site is bounded, the robot
starts clear of everything, and every litter item lies where it can physically be.

`check_site(scene, area)` returns the layout's errors (a scene that cannot work: the robot
would start inside a bench, a bottle inside a table leg, an area vertex beyond the site's
bounds) and warnings (a scene that runs but where something will surely go unmeasured: an
item under a table top, which the map marks as an obstacle, or outside the area the robot
cleans, `mission.area`). Errors are raised by the scenario
parser; warnings go into the run report's `notes`.

Geometry is planar, world frame [m]; footprints are the prior map's rectangles
(`planning.grid.FOOTPRINT_HALF`), solid parts the boxes the scene builder adds
(`world.scene.OBSTACLE_PARTS`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from binwalker.mission.area import Area, default_area
from binwalker.mission.planning.grid import FOOTPRINT_HALF, Footprint
from binwalker.world.scene import OBSTACLE_PARTS, Pose2D, SceneConfig

# Every pose lies within this distance [m] of the world origin.
SITE_RADIUS_M = 100.0
# The site's extent (the bounding box of the robot, station, obstacles, litter and the area's
# vertices) is at most
# this long on each side [m]. The planner's next-best-view search keeps the camera footprint
# of every lattice view (0.5 m x 12 headings) over every 0.25 m ground cell, which grows with
# the square of the site's area: 20 m x 20 m needs about 0.5 GB for it.
SITE_EXTENT_M = 20.0
# Robot's planar half extents [m] (legs and trunk, x along the heading).
ROBOT_HALF = (0.45, 0.19)
# Solid parts reaching down to within this height [m] of the ground can hold litter inside.
GROUND_PART_Z = 0.1
LITTER_PART_MARGIN = 0.03  # [m] grown round a solid part: a litter centre inside is an error
MIN_LITTER_SPACING = 0.06  # [m] two litter centres closer than this interpenetrate


@dataclass(frozen=True)
class SiteCheck:
    """The layout's errors (the scene cannot work) and warnings (it runs, questionably)."""

    errors: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


def _rect_corners(cx: float, cy: float, yaw: float, hx: float, hy: float) -> list[tuple]:
    c, s = math.cos(yaw), math.sin(yaw)
    return [
        (cx + c * ax - s * ay, cy + s * ax + c * ay)
        for ax, ay in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))
    ]


def rectangles_overlap(a: Footprint, b: Footprint) -> bool:
    """Whether two rotated rectangles overlap (separating-axis test)."""
    ca = _rect_corners(a.x, a.y, a.yaw, a.hx, a.hy)
    cb = _rect_corners(b.x, b.y, b.yaw, b.hx, b.hy)
    for yaw in (a.yaw, a.yaw + math.pi / 2, b.yaw, b.yaw + math.pi / 2):
        ux, uy = math.cos(yaw), math.sin(yaw)
        pa = [ux * x + uy * y for x, y in ca]
        pb = [ux * x + uy * y for x, y in cb]
        if max(pa) < min(pb) or max(pb) < min(pa):
            return False
    return True


def _inside(fp: Footprint, x: float, y: float, grow: float = 0.0) -> bool:
    return float(fp.signed_distance(x, y)) < grow


def _ground_parts(kind: str, pose: Pose2D) -> list[Footprint]:
    """The obstacle's solid parts that reach the ground, as world-frame rectangles."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    out = []
    for (hx, hy, hz), (px, py, pz) in OBSTACLE_PARTS[kind]:
        if pz - hz <= GROUND_PART_Z:
            out.append(
                Footprint(pose.x + c * px - s * py, pose.y + s * px + c * py, pose.yaw, hx, hy)
            )
    return out


def _bounds_errors(scene: SceneConfig, area: Area | None) -> list[str]:
    named: list[tuple[str, float, float]] = [("robot", scene.robot.x, scene.robot.y)]
    if scene.station is not None:
        named.append(("station", scene.station.x, scene.station.y))
    named += [(f"obstacles[{k}]", o.x, o.y) for k, o in enumerate(scene.obstacles)]
    named += [(f"litter[{k}]", it.x, it.y) for k, it in enumerate(scene.litter)]
    if area is not None:
        named += [(f"area[{k}]", x, y) for k, (x, y) in enumerate(area.vertices)]
    errors = [
        f"field `{name}`: ({x:g}, {y:g}) lies {math.hypot(x, y):.0f} m from the origin; "
        f"expected within {SITE_RADIUS_M:.0f} m"
        for name, x, y in named
        if math.hypot(x, y) > SITE_RADIUS_M
    ]
    if errors:
        return errors
    for axis, k in (("x", 1), ("y", 2)):
        lo = min(named, key=lambda n: n[k])
        hi = max(named, key=lambda n: n[k])
        if hi[k] - lo[k] > SITE_EXTENT_M:
            errors.append(
                f"the site spans {hi[k] - lo[k]:.1f} m in {axis} (from `{lo[0]}` at {lo[k]:g} "
                f"to `{hi[0]}` at {hi[k]:g}); expected at most {SITE_EXTENT_M:.0f} m"
            )
    return errors


def _map_prints(scene: SceneConfig) -> list[tuple[str, str, Footprint]]:
    """(field, kind, footprint) of every object on the prior map."""
    out = [
        (f"obstacles[{k}]", o.type, Footprint(o.x, o.y, o.yaw, *FOOTPRINT_HALF[o.type]))
        for k, o in enumerate(scene.obstacles)
    ]
    st = scene.station
    if st is not None:
        out.append(
            ("station", "station", Footprint(st.x, st.y, st.yaw, *FOOTPRINT_HALF["station"]))
        )
    return out


def _robot_errors(scene: SceneConfig, prints: list[tuple[str, str, Footprint]]) -> list[str]:
    r = scene.robot
    robot = Footprint(r.x, r.y, r.yaw, *ROBOT_HALF)
    return [
        f"field `robot`: the robot's start pose ({r.x:g}, {r.y:g}) overlaps `{name}` "
        f"(a {kind} at ({fp.x:g}, {fp.y:g})); expected a start clear of every obstacle and "
        "the station"
        for name, kind, fp in prints
        if rectangles_overlap(robot, fp)
    ]


def _litter_findings(
    scene: SceneConfig, prints: list[tuple[str, str, Footprint]]
) -> tuple[list[str], list[str]]:
    errors, warnings = [], []
    r = scene.robot
    robot = Footprint(r.x, r.y, r.yaw, *ROBOT_HALF)
    parts = [
        (f"obstacles[{k}]", o.type, _ground_parts(o.type, Pose2D(o.x, o.y, o.yaw)))
        for k, o in enumerate(scene.obstacles)
    ]
    for k, it in enumerate(scene.litter):
        where = f"field `litter[{k}]`: the {it.type} at ({it.x:g}, {it.y:g})"
        if _inside(robot, it.x, it.y):
            errors.append(f"{where} lies under the robot's start pose; expected clear of it")
        for name, kind, solids in parts:
            if any(_inside(p, it.x, it.y, LITTER_PART_MARGIN) for p in solids):
                errors.append(f"{where} lies inside a leg or board of `{name}` (a {kind})")
        for name, kind, fp in prints:
            if kind == "station" and _inside(fp, it.x, it.y):
                errors.append(f"{where} lies inside the station box; expected outside it")
            elif kind != "station" and _inside(fp, it.x, it.y):
                warnings.append(
                    f"litter[{k}] ({it.type}) lies under `{name}` (a {kind}): the prior map marks "
                    "that ground as an obstacle, so the robot will not try to pick it up"
                )
        for j in range(k):
            other = scene.litter[j]
            if math.hypot(it.x - other.x, it.y - other.y) < MIN_LITTER_SPACING:
                errors.append(
                    f"{where} lies within {MIN_LITTER_SPACING} m of `litter[{j}]`: the two "
                    "items would start inside each other"
                )
    return errors, warnings


def _outside_area(scene: SceneConfig, area: Area) -> list[str]:
    """Litter outside the area the mission cleans."""
    x0, x1, y0, y1 = area.bounds
    return [
        f"litter[{k}] ({it.type}) at ({it.x:g}, {it.y:g}) lies outside the area "
        f"({area.source}, x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m): it will not be looked for "
        "and is scored apart (items_outside_area)"
        for k, it in enumerate(scene.litter)
        if not area.contains(it.x, it.y)
    ]


def check_site(scene: SceneConfig, area: Area | None = None) -> SiteCheck:
    """The layout's errors and warnings (see the module docstring) with the area to clean
    `area` (None: `area.default_area` of the scene)."""
    errors = _bounds_errors(scene, area)
    if errors:
        return SiteCheck(tuple(errors))
    prints = _map_prints(scene)
    errors += _robot_errors(scene, prints)
    if scene.station is not None:
        st = next(fp for name, _, fp in prints if name == "station")
        errors += [
            f"field `station`: the station box overlaps `{name}` (a {kind}); expected clear "
            "of every obstacle"
            for name, kind, fp in prints
            if name != "station" and rectangles_overlap(st, fp)
        ]
    litter_errors, warnings = _litter_findings(scene, prints)
    errors += litter_errors
    if area is None:
        area = default_area(scene.obstacles, scene.station, scene.robot)
    warnings += _outside_area(scene, area)
    return SiteCheck(tuple(errors), tuple(warnings))
