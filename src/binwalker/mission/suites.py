"""Generators of the shipped scenario suites (`src/binwalker/scenarios/`).

`python -m binwalker.mission.suites` rewrites the YAML files; a test checks that the shipped
files equal what these functions produce, so the files and the generator never drift apart.

- `demo_picnic`: the built-in picnic area (`world.scene.picnic_config(0)`), three bottles.
- `picnic/picnic_NN` (20): the picnic area with three intact 0.5 L bottles at seeded free spots.
- `hard/hard_NN` (10): crushed bottles, cans, items close to bench legs, rough ground.
- `reach/reach_NN` (12): one item inside the standing robot's grasp workspace, no station
  (the grasp chain with perception, without walking).

Every scenario names its `area` (`stated_area`): the rectangle `mission.area.default_area`
gives its layout, written out; a test checks that it holds every item.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from binwalker.mission.area import Area, default_area
from binwalker.mission.planning import footprints
from binwalker.mission.scenario import Scenario, dump
from binwalker.world.scene import LitterPlacement, Obstacle, Pose2D, SceneConfig, picnic_config

PICNIC_TIME_LIMIT_S = 300.0
AREA = (0.8, 5.4, -2.6, 2.4)  # where litter is dropped: xmin, xmax, ymin, ymax [m]


def stated_area(cfg: SceneConfig) -> Area:
    """The area a shipped scenario states: the default rectangle of its layout (the start,
    obstacles and station grown by `area.DEFAULT_MARGIN_M`), vertices rounded to 1 mm."""
    rect = default_area(cfg.obstacles, cfg.station, cfg.robot)
    return Area(tuple((round(x, 3), round(y, 3)) for x, y in rect.vertices), "scenario")


def _scenario(name: str, time_limit_s: float, cfg: SceneConfig) -> Scenario:
    return Scenario(name, time_limit_s, cfg, area=stated_area(cfg))


def _picnic_layout() -> SceneConfig:
    return picnic_config(0)


def _free_spot(
    rng: np.random.Generator, cfg: SceneConfig, taken: list[tuple[float, float]], clearance: float
) -> tuple[float, float]:
    prints = footprints(cfg.obstacles, cfg.station)
    for _ in range(2000):
        x, y = rng.uniform(AREA[0], AREA[1]), rng.uniform(AREA[2], AREA[3])
        d = min(float(fp.signed_distance(np.array(x), np.array(y))) for fp in prints)
        far = all(math.hypot(x - a, y - b) > 0.9 for a, b in taken)
        start = math.hypot(x - cfg.robot.x, y - cfg.robot.y) > 0.9
        if d > clearance and far and start:
            return float(x), float(y)
    raise RuntimeError("no free spot found for litter; the area is too crowded")


def demo_scenario() -> Scenario:
    return _scenario("demo_picnic", PICNIC_TIME_LIMIT_S, picnic_config(0, n_bottles=3))


def picnic_scenario(k: int) -> Scenario:
    base = _picnic_layout()
    rng = np.random.default_rng(1000 + k)
    taken: list[tuple[float, float]] = []
    litter = []
    for _ in range(3):
        x, y = _free_spot(rng, base, taken, clearance=0.75)
        taken.append((x, y))
        litter.append(
            LitterPlacement(
                "bottle_500ml",
                round(x, 3),
                round(y, 3),
                round(float(rng.uniform(-math.pi, math.pi)), 3),
            )
        )
    cfg = SceneConfig(
        seed=1000 + k,
        terrain="flat",
        robot=base.robot,
        station=base.station,
        obstacles=base.obstacles,
        litter=tuple(litter),
    )
    return _scenario(f"picnic_{k:02d}", PICNIC_TIME_LIMIT_S, cfg)


def _near_bench_leg(rng: np.random.Generator, bench: Obstacle, side: float) -> tuple[float, float]:
    """A spot 0.12-0.25 m outside a bench's footprint on its `side` (+-1 along the bench's y),
    next to one of its legs."""
    sx = float(rng.choice([-0.65, 0.65]))
    sy = side * (0.21 + float(rng.uniform(0.12, 0.25)))
    c, s = math.cos(bench.yaw), math.sin(bench.yaw)
    return bench.x + c * sx - s * sy, bench.y + s * sx + c * sy


def hard_scenario(k: int) -> Scenario:
    """Ten hard variants: k % 5 picks crushed / cans / bench legs / rough / mixed."""
    base = _picnic_layout()
    rng = np.random.default_rng(2000 + k)
    variant = k % 5
    terrain = "rough" if variant in (3, 4) else "flat"
    kinds = {
        0: ["bottle_500ml_crushed"] * 3,
        1: ["can_330ml"] * 3,
        2: ["bottle_500ml", "bottle_500ml_crushed", "can_330ml"],
        3: ["bottle_500ml"] * 3,
        4: ["bottle_500ml_crushed", "can_330ml", "bottle_500ml"],
    }[variant]
    obstacles = list(base.obstacles)
    # extra benches in open ground; litter goes on their open side (+1: bench +y, -1: -y)
    extra_benches = [
        (Obstacle("bench", 4.0, -3.2, 0.0), -1.0),
        (Obstacle("bench", 4.2, 3.3, 0.0), 1.0),
        (Obstacle("bench", 1.0, -1.9, 0.3), 1.0),
    ]
    taken: list[tuple[float, float]] = []
    litter = []
    for j, kind in enumerate(kinds):
        if variant == 2 or (variant == 4 and j == 0):
            bench, side = extra_benches[j]
            obstacles.append(bench)
            x, y = _near_bench_leg(rng, bench, side)
        else:
            cfg_now = SceneConfig(
                robot=base.robot, station=base.station, obstacles=tuple(obstacles)
            )
            x, y = _free_spot(rng, cfg_now, taken, clearance=0.75)
        taken.append((x, y))
        litter.append(
            LitterPlacement(
                kind, round(x, 3), round(y, 3), round(float(rng.uniform(-math.pi, math.pi)), 3)
            )
        )
    cfg = SceneConfig(
        seed=2000 + k,
        terrain=terrain,
        robot=Pose2D(0.0, 0.0, 0.0),
        station=base.station,
        obstacles=tuple(obstacles),
        litter=tuple(litter),
    )
    return _scenario(f"hard_{k:02d}", PICNIC_TIME_LIMIT_S, cfg)


def reach_scenario(k: int) -> Scenario:
    """One item already inside the grasp workspace of the standing robot, no station: measures
    the mission's grasp chain (perception -> IK/executor -> loading) without walking."""
    rng = np.random.default_rng(3000 + k)
    kind = ("bottle_500ml",) * 6 + ("bottle_500ml_crushed",) * 3 + ("can_330ml",) * 3
    x = round(float(rng.uniform(0.68, 0.74)), 3)
    y = round(float(rng.uniform(-0.04, 0.04)), 3)
    yaw = round(float(rng.uniform(-math.pi, math.pi)), 3)
    cfg = SceneConfig(
        seed=3000 + k,
        terrain="flat",
        robot=Pose2D(0.0, 0.0, 0.0),
        station=None,
        litter=(LitterPlacement(kind[k % len(kind)], x, y, yaw),),
    )
    return _scenario(f"reach_{k:02d}", 30.0, cfg)


def all_scenarios() -> dict[str, Scenario]:
    """Relative path (without .yaml) -> scenario, for every shipped file."""
    out = {"demo_picnic": demo_scenario()}
    out.update({f"picnic/picnic_{k:02d}": picnic_scenario(k) for k in range(20)})
    out.update({f"hard/hard_{k:02d}": hard_scenario(k) for k in range(10)})
    out.update({f"reach/reach_{k:02d}": reach_scenario(k) for k in range(12)})
    return out


def write_all(root: Path) -> list[Path]:
    paths = []
    for rel, sc in all_scenarios().items():
        path = root / f"{rel}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(dump(sc))
        paths.append(path)
    return paths


if __name__ == "__main__":
    root = Path(__file__).resolve().parents[1] / "scenarios"
    for p in write_all(root):
        print(p)
