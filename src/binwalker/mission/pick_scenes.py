"""Single-item scenes for measuring picking in the mission loop (`binwalker eval pick`).

`pick_scenario(seed, terrain, litter_type)` is a pure function: the same arguments give the
same `Scenario`, which passes the site checks with no warning. World frame throughout: x, y
[m], yaw [rad]; the robot starts at the origin facing +x.

- The item lies `DISTANCE_M` (0.6-3 m, uniform) from the robot at a uniform bearing in
  [-pi, pi) and a uniform yaw in [-pi, pi).
- The condition follows the seed (`condition_of`), so that its share is fixed: seed % 4 == 1
  puts a bench (seed // 4 even) or a picnic table (odd) beside the item, its centre 0-0.5 m
  (`NEAR_LEG_M`) from one of the obstacle's legs and at least `FOOTPRINT_GAP_M` outside the
  obstacle's footprint (the prior map marks the footprint as an obstacle: an item under it is
  never tried); on rough ground seed % 4 == 3 puts the item on a ramp (a spot drawn
  uniformly from the ramps' area 0.6-3 m away, the ground's grade at least `SLOPE_MIN` round
  it: `ramp_mask`), its axis along the fall line within `FALL_LINE_YAW_RAD` (across it, a
  round item rolls away); every other trial lies on open ground.
- The station stands 1.6-2.6 m beyond the item (2.4-3.4 m on a slope trial, where its level
  pad would flatten the ramp), within 1 rad of the item's bearing, so the default area
  (`mission.area.default_area`: the start, obstacle and station grown by 0.8 m) holds the item
  and the mission's loading and deadline logic run as deployed. The scenario states that
  rectangle as its `area`.
- The layout depends on the seed and the terrain only: trials of different litter types
  with the same seed share it (paired comparisons across types).

The scene seed (ground, appearance, sensor noise) is the trial seed, except on a slope trial
whose ground has no ramp in reach: then the first of seed + k * `SLOPE_SEED_STRIDE` (k = 1,
2, ...) whose ground has one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from binwalker.mission.area import Area, default_area
from binwalker.mission.planning.grid import FOOTPRINT_HALF, Footprint
from binwalker.mission.scenario import Scenario
from binwalker.mission.site_checks import GROUND_PART_Z, check_site
from binwalker.world.litter import LITTER_TYPES
from binwalker.world.scene import (
    OBSTACLE_PARTS,
    LitterPlacement,
    Obstacle,
    Pose2D,
    SceneConfig,
    ground_heightfield,
)
from binwalker.world.terrain import TERRAINS, Heightfield

PICK_TIME_LIMIT_S = 120.0  # simulated seconds per trial (the pick, retries, then unloading)
DISTANCE_M = (0.6, 3.0)  # robot to item [m]
NEAR_LEG_M = 0.5  # an item near an obstacle: its centre at most this far from a leg [m]
FOOTPRINT_GAP_M = 0.05  # and at least this far outside the obstacle's footprint [m]
START_CLEARANCE_M = 0.75  # the robot's start at least this far from an obstacle's footprint
STATION_BEYOND_M = (1.6, 2.6)  # item to station [m]
# on a slope trial farther: the station's level pad (1.7 m) must leave the item's ramp standing
SLOPE_STATION_BEYOND_M = (2.4, 3.4)
STATION_BEARING_RAD = 1.0  # station direction from the item: the item's bearing +- this
SLOPE_MIN = 0.2  # ground grade (rise over run) of a slope trial; ramps are 0.3, bumps < 0.15
# an item lying across a ramp rolls down it (a 0.5 L bottle at more than ~12 deg from the
# fall line of a 0.3 grade, a 1.5 L one at ~8 deg): on a slope trial its axis runs down the
# fall line, within this [rad]
FALL_LINE_YAW_RAD = 0.08
SLOPE_PROBE_M = 0.1  # half the baseline of the grade's central differences [m]
RAMP_PATCH_M = 0.2  # a slope trial's ramp is planar this far round the item [m] (`on_ramp`)
RAMP_TURN_RAD = 0.15  # and its fall line turns at most this much there [rad]
RAMP_STATION_TRIES = 3  # stations whose pad flattened the item's ramp before another spot
RAMP_GRID_M = 0.05  # a slope trial's spot is drawn from this grid of ramp spots, jittered [m]
SLOPE_SEED_STRIDE = 100_000
CONDITIONS: tuple[str, ...] = ("open", "near_bench", "near_table", "slope")
_TRIES = 400


@dataclass(frozen=True)
class PickLayout:
    """A generated layout before the litter type is chosen: the item's pose, the obstacle
    beside it (or None), the station, the scene seed and the condition."""

    item: Pose2D
    obstacle: Obstacle | None
    station: Pose2D
    scene_seed: int
    condition: str


def condition_of(seed: int, terrain: str) -> str:
    """The trial's condition: one of `CONDITIONS` (see the module docstring)."""
    k = seed % 4
    if k == 1:
        return "near_bench" if (seed // 4) % 2 == 0 else "near_table"
    if k == 3 and terrain == "rough":
        return "slope"
    return "open"


def scenario_name(seed: int, terrain: str, litter_type: str) -> str:
    return f"pick_{terrain}_{litter_type}_{seed:05d}"


def pick_scenario(
    seed: int, terrain: str, litter_type: str, time_limit_s: float = PICK_TIME_LIMIT_S
) -> Scenario:
    """The single-item scene of trial `seed` on `terrain` with one `litter_type` item."""
    if terrain not in TERRAINS:
        raise ValueError(f"terrain {terrain!r} unknown; expected one of {list(TERRAINS)}")
    if litter_type not in LITTER_TYPES:
        raise ValueError(f"litter type {litter_type!r} unknown; expected {list(LITTER_TYPES)}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    lay = pick_layout(seed, terrain)
    cfg = _scene(lay, terrain, litter_type)
    rect = default_area(cfg.obstacles, cfg.station, cfg.robot)
    area = Area(rect.vertices, "scenario")
    return Scenario(scenario_name(seed, terrain, litter_type), float(time_limit_s), cfg, area=area)


@lru_cache(maxsize=1024)
def pick_layout(seed: int, terrain: str) -> PickLayout:
    """The layout of trial `seed` on `terrain` (independent of the litter type)."""
    condition = condition_of(seed, terrain)
    rng = np.random.default_rng([seed, TERRAINS.index(terrain)])
    if condition == "slope":
        for k in range(50):
            lay = _slope_layout(rng, seed + k * SLOPE_SEED_STRIDE)
            if lay is not None:
                return lay
        raise RuntimeError(f"no ramp within reach for slope trial {seed}")
    for _ in range(_TRIES):
        item = _item_pose(rng)
        obstacle = None
        if condition != "open":
            kind = "bench" if condition == "near_bench" else "picnic_table"
            obstacle = _obstacle_beside(rng, item, kind)
            if obstacle is None:
                continue
        station = _station_beyond(rng, item, obstacle, terrain, seed)
        if station is not None:
            return PickLayout(item, obstacle, station, seed, condition)
    raise RuntimeError(f"no layout found for trial {seed} ({condition})")


def _item_pose(rng: np.random.Generator) -> Pose2D:
    r = float(rng.uniform(*DISTANCE_M))
    bearing = float(rng.uniform(-math.pi, math.pi))
    yaw = float(rng.uniform(-math.pi, math.pi))
    x, y = round(r * math.cos(bearing), 3), round(r * math.sin(bearing), 3)
    if not DISTANCE_M[0] <= math.hypot(x, y) <= DISTANCE_M[1]:  # rounding at the range's ends
        return _item_pose(rng)
    return Pose2D(x, y, round(yaw, 3))


def leg_rects(kind: str) -> list[tuple[float, float, float, float]]:
    """An obstacle's legs (solid parts reaching the ground) as (x, y, hx, hy) rectangles in
    its own frame [m]."""
    return [
        (px, py, hx, hy)
        for (hx, hy, hz), (px, py, pz) in OBSTACLE_PARTS[kind]
        if pz - hz <= GROUND_PART_Z
    ]


def leg_distance(obstacle: Obstacle, x: float, y: float) -> float:
    """Distance [m] from the world point (x, y) to the nearest leg of `obstacle` (0 inside)."""
    c, s = math.cos(obstacle.yaw), math.sin(obstacle.yaw)
    dx, dy = x - obstacle.x, y - obstacle.y
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return min(
        math.hypot(max(abs(lx - px) - hx, 0.0), max(abs(ly - py) - hy, 0.0))
        for px, py, hx, hy in leg_rects(obstacle.type)
    )


def footprint_of(obstacle: Obstacle) -> Footprint:
    return Footprint(obstacle.x, obstacle.y, obstacle.yaw, *FOOTPRINT_HALF[obstacle.type])


def _obstacle_beside(rng: np.random.Generator, item: Pose2D, kind: str) -> Obstacle | None:
    """An obstacle of `kind` at a random yaw, placed so that `item` lies near one of its legs
    and outside its footprint, clear of the robot's start; None if no try fits."""
    legs = leg_rects(kind)
    hx_fp, hy_fp = FOOTPRINT_HALF[kind]
    for _ in range(50):
        px, py, hx, hy = legs[int(rng.integers(len(legs)))]
        lx = float(rng.uniform(px - hx - NEAR_LEG_M, px + hx + NEAR_LEG_M))
        ly = float(rng.uniform(py - hy - NEAR_LEG_M, py + hy + NEAR_LEG_M))
        gap = math.hypot(max(abs(lx) - hx_fp, 0.0), max(abs(ly) - hy_fp, 0.0))
        if gap < FOOTPRINT_GAP_M:
            continue
        yaw = float(rng.uniform(-math.pi, math.pi))
        c, s = math.cos(yaw), math.sin(yaw)
        ob = Obstacle(
            kind,
            round(item.x - (c * lx - s * ly), 3),
            round(item.y - (s * lx + c * ly), 3),
            round(yaw, 3),
        )
        fp = footprint_of(ob)
        if leg_distance(ob, item.x, item.y) > NEAR_LEG_M:
            continue
        if float(fp.signed_distance(item.x, item.y)) < FOOTPRINT_GAP_M:
            continue
        if float(fp.signed_distance(0.0, 0.0)) < START_CLEARANCE_M:
            continue
        return ob
    return None


def _station_beyond(
    rng: np.random.Generator,
    item: Pose2D,
    obstacle: Obstacle | None,
    terrain: str,
    scene_seed: int,
    keep_ramp: bool = False,
    beyond: tuple[float, float] = STATION_BEYOND_M,
) -> Pose2D | None:
    """A station beyond the item whose scene passes the site checks with no warning (and,
    with `keep_ramp`, leaves the item on a ramp: `on_ramp`); None if no try fits."""
    bearing = math.atan2(item.y, item.x)
    ramp_checks = 0
    for _ in range(20):
        d = float(rng.uniform(*beyond))
        a = bearing + float(rng.uniform(-STATION_BEARING_RAD, STATION_BEARING_RAD))
        yaw = float(rng.uniform(-math.pi, math.pi))
        st = Pose2D(
            round(item.x + d * math.cos(a), 3), round(item.y + d * math.sin(a), 3), round(yaw, 3)
        )
        lay = PickLayout(item, obstacle, st, scene_seed, "open")
        site = check_site(_scene(lay, terrain, LITTER_TYPES[0]))
        if site.errors or site.warnings:
            continue
        if keep_ramp:
            hf = ground_heightfield(_scene(lay, terrain, LITTER_TYPES[0]))
            if hf is None or not on_ramp(hf, item.x, item.y):
                ramp_checks += 1
                if ramp_checks >= RAMP_STATION_TRIES:
                    return None
                continue
        return st
    return None


def ground_gradient(hf: Heightfield, x: Any, y: Any) -> tuple[Any, Any]:
    """The ground's gradient (dz/dx, dz/dy) at (x, y) (floats or arrays): central
    differences over +-`SLOPE_PROBE_M`."""
    e = SLOPE_PROBE_M
    gx = (hf.height_at(x + e, y) - hf.height_at(x - e, y)) / (2 * e)
    gy = (hf.height_at(x, y + e) - hf.height_at(x, y - e)) / (2 * e)
    return gx, gy


def ground_grade(hf: Heightfield, x: float, y: float) -> float:
    """The ground's grade (rise over run) at (x, y)."""
    return float(np.hypot(*ground_gradient(hf, x, y)))


def ramp_mask(hf: Heightfield, x: Any, y: Any) -> np.ndarray:
    """Where (arrays x, y) lie on a planar stretch of ramp: the grade at least `SLOPE_MIN`
    there and `RAMP_PATCH_M` away in x and y, the fall line within `RAMP_TURN_RAD` of the
    centre's (ramps are narrow pyramids: at an edge or a ridge a long item tips or slides
    off)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    gx, gy = ground_gradient(hf, x, y)
    ok = np.hypot(gx, gy) >= SLOPE_MIN
    fall = np.arctan2(gy, gx)
    e = RAMP_PATCH_M
    for dx, dy in ((e, 0.0), (-e, 0.0), (0.0, e), (0.0, -e)):
        hx, hy = ground_gradient(hf, x + dx, y + dy)
        turn = np.abs(np.remainder(np.arctan2(hy, hx) - fall + np.pi, 2 * np.pi) - np.pi)
        ok &= (np.hypot(hx, hy) >= SLOPE_MIN) & (turn <= RAMP_TURN_RAD)
    return ok


def on_ramp(hf: Heightfield, x: float, y: float) -> bool:
    """Whether (x, y) lies on a planar stretch of ramp (`ramp_mask`)."""
    return bool(ramp_mask(hf, np.array([x]), np.array([y]))[0])


def _fall_line_yaw(rng: np.random.Generator, hf: Heightfield, x: float, y: float) -> float:
    """A yaw along the fall line at (x, y), either end down, +- `FALL_LINE_YAW_RAD`."""
    gx, gy = ground_gradient(hf, x, y)
    yaw = math.atan2(gy, gx) + float(rng.uniform(-FALL_LINE_YAW_RAD, FALL_LINE_YAW_RAD))
    yaw += math.pi * int(rng.integers(2))
    return round(math.remainder(yaw, 2 * math.pi), 3)


def _ramp_spots(hf: Heightfield) -> np.ndarray:
    """The spots (n, 2) of a `RAMP_GRID_M` grid within `DISTANCE_M` of the robot that lie on a
    ramp (`ramp_mask`) [m]."""
    r = DISTANCE_M[1]
    ax = np.arange(-r, r + 1e-9, RAMP_GRID_M)
    X, Y = np.meshgrid(ax, ax)
    d = np.hypot(X, Y)
    ring = (d >= DISTANCE_M[0] + RAMP_GRID_M) & (d <= r - RAMP_GRID_M)
    X, Y = X[ring], Y[ring]
    keep = ramp_mask(hf, X, Y)
    return np.stack([X[keep], Y[keep]], axis=1)


def _slope_layout(rng: np.random.Generator, scene_seed: int) -> PickLayout | None:
    """An open-ground layout on rough ground `scene_seed` with the item on a ramp, at a spot
    drawn uniformly from the ramps' area in reach; None if that ground has no ramp in reach
    (or no station leaves it)."""
    bare = ground_heightfield(SceneConfig(seed=scene_seed, terrain="rough", station=None))
    assert bare is not None
    spots = _ramp_spots(bare)
    for _ in range(min(len(spots), 40)):
        cx, cy = spots[int(rng.integers(len(spots)))]
        jx, jy = rng.uniform(-RAMP_GRID_M / 2, RAMP_GRID_M / 2, 2)
        x, y = round(float(cx + jx), 3), round(float(cy + jy), 3)
        if not on_ramp(bare, x, y):
            continue
        item = Pose2D(x, y, _fall_line_yaw(rng, bare, x, y))
        st = _station_beyond(rng, item, None, "rough", scene_seed, True, SLOPE_STATION_BEYOND_M)
        if st is not None:
            return PickLayout(item, None, st, scene_seed, "slope")
    return None


def _scene(lay: PickLayout, terrain: str, litter_type: str) -> SceneConfig:
    it = lay.item
    return SceneConfig(
        seed=lay.scene_seed,
        terrain=terrain,
        robot=Pose2D(0.0, 0.0, 0.0),
        station=lay.station,
        obstacles=() if lay.obstacle is None else (lay.obstacle,),
        litter=(LitterPlacement(litter_type, it.x, it.y, it.yaw),),
    )
