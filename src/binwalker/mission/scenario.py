"""Scenario files (YAML): strict parsing and validation, mapped onto `SceneConfig`.

Schema (all poses in the world frame, x/y [m], yaw [rad]):

    name: picnic_00            # optional, default: the file's stem
    seed: 0                    # int, drives terrain and appearance
    terrain: flat              # flat | rough
    time_limit_s: 240          # (0, 3600], simulated seconds
    robot: {x: 0.0, y: 0.0, yaw: 0.0}
    station: {x: 6.0, y: -2.2, yaw: 0.0}   # or null: no unloading
    litter:                    # list, may be empty
      - {type: bottle_500ml, x: 1.2, y: 0.1, yaw: 0.5}
    obstacles:                 # list, may be empty
      - {type: bench, x: 0.8, y: 2.6, yaw: 0.0}
    landmarks:                 # optional list of tags on posts (`world.fiducials.Landmark`)
      - {id: 1, x: 3.0, y: 2.0, z: 0.2, yaw: 3.14}   # tag centre z above ground, facing yaw
    area: [[-1, -3], [7, -3], [7, 3.5], [-1, 3.5]]   # optional: the polygon to clean

`area` is a simple polygon of at least 3 `[x, y]` vertices [m] (either orientation, non-zero
area, inside the site bounds). Without it the area is `mission.area.default_area`: the
bounding box of the start, the obstacles and the station grown by 0.8 m.

Every error names the field (`litter[2].type`) and what is expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from binwalker import strict_yaml
from binwalker.errors import UserError
from binwalker.mission.area import Area, default_area, polygon_problem
from binwalker.mission.site_checks import check_site
from binwalker.perception.tags import N_TAG_IDS
from binwalker.world.fiducials import STATION_TAG_IDS, Landmark, landmark_z_range
from binwalker.world.litter import LITTER_TYPES
from binwalker.world.scene import (
    OBSTACLE_TYPES,
    LitterPlacement,
    Obstacle,
    Pose2D,
    SceneConfig,
)
from binwalker.world.terrain import TERRAINS

_TOP_KEYS = (
    "name",
    "seed",
    "terrain",
    "time_limit_s",
    "robot",
    "station",
    "litter",
    "obstacles",
    "landmarks",
)
_TOP_KEYS += ("area",)  # optional: the polygon to clean (`mission.area`)
_REQUIRED = ("seed", "terrain", "time_limit_s", "robot", "station", "litter", "obstacles")
_POSE_KEYS = ("x", "y", "yaw")
_LANDMARK_KEYS = ("id", "x", "y", "z", "yaw")
MAX_LANDMARK_M = 100.0  # landmarks within this distance of the origin, as every site pose
LANDMARK_CLEARANCE_M = 0.6  # from the robot's start and the station's centre
MAX_TIME_LIMIT_S = 3600.0  # one hour of simulated time


class ScenarioError(UserError):
    """A malformed scenario: the message names the file, the field and what is expected."""


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: its name, time limit [s] and the scene it builds."""

    name: str
    time_limit_s: float
    scene: SceneConfig
    # what the layout check found questionable but runnable (`site_checks.check_site`)
    warnings: tuple[str, ...] = ()
    area: Area | None = None  # the scenario's `area`; None: `default_area` of the scene

    @property
    def seed(self) -> int:
        return self.scene.seed

    @property
    def search_area(self) -> Area:
        """The area the mission cleans: `area`, or the default of the scene's layout."""
        s = self.scene
        return self.area or default_area(s.obstacles, s.station, s.robot)

    def to_dict(self) -> dict[str, Any]:
        """The scenario as plain data in the file schema (round-trips through `parse`)."""
        s = self.scene

        def pose(p: Pose2D) -> dict[str, float]:
            return {"x": float(p.x), "y": float(p.y), "yaw": float(p.yaw)}

        out = {
            "name": self.name,
            "seed": s.seed,
            "terrain": s.terrain,
            "time_limit_s": self.time_limit_s,
            "robot": pose(s.robot),
            "station": None if s.station is None else pose(s.station),
            "litter": [{"type": it.type, **pose(Pose2D(it.x, it.y, it.yaw))} for it in s.litter],
            "obstacles": [
                {"type": ob.type, **pose(Pose2D(ob.x, ob.y, ob.yaw))} for ob in s.obstacles
            ],
        }
        if s.landmarks:
            out["landmarks"] = [
                {"id": lm.id, "x": lm.x, "y": lm.y, "z": lm.z, "yaw": lm.yaw} for lm in s.landmarks
            ]
        if self.area is not None:
            out["area"] = self.area.as_lists()
        return out


def _shown(value: Any, limit: int = 60) -> str:
    """`repr(value)`, cut to `limit` characters (a whole file read as one string is not
    repeated back)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 5]}...{text[-2:]}"


def _fail(source: str, field: str, expected: str, got: Any) -> ScenarioError:
    return ScenarioError(
        f"scenario {source}: field `{field}`: expected {expected}, got {_shown(got)}"
    )


def _number(source: str, field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(source, field, "a number", value)
    if not math.isfinite(value):
        raise _fail(source, field, "a finite number", value)
    return float(value)


def _mapping(source: str, field: str, value: Any, keys: tuple[str, ...], required: tuple[str, ...]):
    if not isinstance(value, dict):
        raise _fail(source, field, f"a mapping with keys {list(keys)}", value)

    def sub(key: str) -> str:
        return key if field == "<top>" else f"{field}.{key}"

    unknown = [k for k in value if k not in keys]
    if unknown:
        raise _fail(source, sub(unknown[0]), f"one of the keys {list(keys)}", unknown[0])
    missing = [k for k in required if k not in value]
    if missing:
        raise ScenarioError(
            f"scenario {source}: field `{sub(missing[0])}` is missing; "
            f"required keys are {list(required)}"
        )
    return value


def _pose(source: str, field: str, value: Any) -> Pose2D:
    m = _mapping(source, field, value, _POSE_KEYS, ("x", "y"))
    return Pose2D(
        _number(source, f"{field}.x", m["x"]),
        _number(source, f"{field}.y", m["y"]),
        _number(source, f"{field}.yaw", m.get("yaw", 0.0)),
    )


def _typed_list(
    source: str, field: str, value: Any, types: tuple[str, ...]
) -> list[tuple[str, Pose2D]]:
    if not isinstance(value, list):
        raise _fail(source, field, "a list (possibly empty)", value)
    out = []
    for k, entry in enumerate(value):
        f = f"{field}[{k}]"
        m = _mapping(source, f, entry, ("type", *_POSE_KEYS), ("type", "x", "y"))
        if m["type"] not in types:
            raise _fail(source, f"{f}.type", f"one of {list(types)}", m["type"])
        pose = _pose(source, f, {k2: v for k2, v in m.items() if k2 != "type"})
        out.append((m["type"], pose))
    return out


def _landmarks(
    source: str, value: Any, robot: Pose2D, station: Pose2D | None
) -> tuple[Landmark, ...]:
    """The `landmarks` list: unique tag ids other than the station's, finite numbers within
    MAX_LANDMARK_M of the origin, the tag's centre height within `landmark_z_range`, posts
    clear of the robot's start and the station."""
    if not isinstance(value, list):
        raise _fail(source, "landmarks", "a list (possibly empty)", value)
    out: list[Landmark] = []
    z_lo, z_hi = landmark_z_range()
    for k, entry in enumerate(value):
        f = f"landmarks[{k}]"
        m = _mapping(source, f, entry, _LANDMARK_KEYS, ("id", "x", "y", "z"))
        tag_id = m["id"]
        if isinstance(tag_id, bool) or not isinstance(tag_id, int) or not 0 <= tag_id < N_TAG_IDS:
            raise _fail(source, f"{f}.id", f"an integer tag id in 0..{N_TAG_IDS - 1}", tag_id)
        if tag_id in STATION_TAG_IDS:
            ids = ", ".join(map(str, STATION_TAG_IDS))
            raise _fail(source, f"{f}.id", f"an id other than the station's ({ids})", tag_id)
        if any(lm.id == tag_id for lm in out):
            raise _fail(source, f"{f}.id", "an id no other landmark has", tag_id)
        x, y, z = (_number(source, f"{f}.{key}", m[key]) for key in ("x", "y", "z"))
        yaw = _number(source, f"{f}.yaw", m.get("yaw", 0.0))
        if math.hypot(x, y) > MAX_LANDMARK_M:
            raise _fail(source, f, f"x, y within {MAX_LANDMARK_M:.0f} m of the origin", (x, y))
        if not z_lo <= z <= z_hi:
            raise _fail(source, f"{f}.z", f"a tag centre height in [{z_lo:.2f}, {z_hi}] m", z)
        for what, p in (("the robot's start", robot), ("the station", station)):
            if p is not None and math.hypot(x - p.x, y - p.y) < LANDMARK_CLEARANCE_M:
                raise _fail(
                    source, f, f"a post at least {LANDMARK_CLEARANCE_M} m from {what}", (x, y)
                )
        out.append(Landmark(tag_id, x, y, z, yaw))
    return tuple(out)


def _area(source: str, value: Any) -> Area:
    """The `area` key: a simple polygon of `[x, y]` vertices [m] with non-zero area."""
    if not isinstance(value, list):
        raise _fail(source, "area", "a list of at least 3 [x, y] vertices [m]", value)
    pts = []
    for k, v in enumerate(value):
        if not isinstance(v, list) or len(v) != 2:
            raise _fail(source, f"area[{k}]", "an [x, y] pair of numbers [m]", v)
        pts.append((_number(source, f"area[{k}][0]", v[0]), _number(source, f"area[{k}][1]", v[1])))
    problem = polygon_problem(pts)
    if problem is not None:
        raise ScenarioError(
            f"scenario {source}: field `area`: expected {problem}, got {_shown(value)}"
        )
    return Area(tuple(pts), "scenario")


def parse(data: Any, source: str = "<memory>", default_name: str = "scenario") -> Scenario:
    """Validate plain data (as loaded by `yaml.safe_load`) and build a `Scenario`."""
    top = _mapping(source, "<top>", data, _TOP_KEYS, _REQUIRED)
    name = top.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise _fail(source, "name", "a non-empty string", name)
    seed = top["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _fail(source, "seed", "a non-negative integer", seed)
    if top["terrain"] not in TERRAINS:
        raise _fail(source, "terrain", f"one of {list(TERRAINS)}", top["terrain"])
    time_limit = _number(source, "time_limit_s", top["time_limit_s"])
    if not 0 < time_limit <= MAX_TIME_LIMIT_S:
        raise _fail(
            source,
            "time_limit_s",
            f"a number of seconds in (0, {MAX_TIME_LIMIT_S:.0f}]",
            top["time_limit_s"],
        )
    robot = _pose(source, "robot", top["robot"])
    station = None if top["station"] is None else _pose(source, "station", top["station"])
    litter = _typed_list(source, "litter", top["litter"], LITTER_TYPES)
    obstacles = _typed_list(source, "obstacles", top["obstacles"], OBSTACLE_TYPES)
    landmarks = _landmarks(source, top.get("landmarks", []), robot, station)
    area = _area(source, top["area"]) if "area" in top else None
    scene = SceneConfig(
        seed=seed,
        terrain=top["terrain"],
        robot=robot,
        station=station,
        obstacles=tuple(Obstacle(t, p.x, p.y, p.yaw) for t, p in obstacles),
        litter=tuple(LitterPlacement(t, p.x, p.y, p.yaw) for t, p in litter),
        landmarks=landmarks,
    )
    site = check_site(scene, area)
    if site.errors:
        more = f" (and {len(site.errors) - 1} more)" if len(site.errors) > 1 else ""
        raise ScenarioError(f"scenario {source}: {site.errors[0]}{more}")
    return Scenario(
        name=name, time_limit_s=time_limit, scene=scene, warnings=site.warnings, area=area
    )


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    path = Path(path)
    try:
        data = strict_yaml.load_file(path, what="scenario")
    except strict_yaml.YamlError as exc:
        raise ScenarioError(str(exc)) from None
    return parse(data, source=str(path), default_name=path.stem)


def dump(scenario: Scenario) -> str:
    """YAML text of a scenario in the file schema."""
    return yaml.safe_dump(scenario.to_dict(), sort_keys=False, default_flow_style=None)


# --- scenarios shipped in the package ---------------------------------------------------------
SUITES: tuple[str, ...] = ("picnic", "hard", "reach")


def _package_dir() -> Path:
    return Path(str(resources.files("binwalker") / "scenarios"))


def builtin(name: str) -> Scenario:
    """A shipped scenario by name (e.g. `demo_picnic`, `picnic/picnic_03`)."""
    path = _package_dir() / f"{name}.yaml"
    if not path.is_file():
        known = sorted(
            str(p.relative_to(_package_dir()).with_suffix(""))
            for p in _package_dir().rglob("*.yaml")
        )
        raise ScenarioError(f"no built-in scenario {name!r}; expected one of {known}")
    return load(path)


def suite(name: str) -> list[Scenario]:
    """All scenarios of a shipped suite, sorted by name."""
    if name not in SUITES:
        raise ScenarioError(f"unknown suite {name!r}; expected one of {list(SUITES)}")
    return [load(p) for p in sorted((_package_dir() / name).glob("*.yaml"))]
