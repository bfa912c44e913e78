"""Scene builder: ground, robot, obstacles (picnic tables, benches), unloading station, litter.

`build_scene(SceneConfig(...))` returns a `Scene` with the compiled model and the names needed to
find everything again. All poses are world-frame (x [m], y [m], yaw [rad]).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from binwalker.robot.assembly import RobotConfig, build_robot_spec
from binwalker.robot.index import RobotIndex
from binwalker.world.fiducials import (
    STATION_TAG_SIZE_M,
    Landmark,
    add_landmark,
    add_tag_geom,
    station_tag_poses,
)
from binwalker.world.litter import LITTER_TYPES, add_litter
from binwalker.world.terrain import (
    TERRAINS,
    Heightfield,
    RoughTerrainConfig,
    add_heightfield_geom,
    make_rough,
)

OBSTACLE_TYPES: tuple[str, ...] = ("picnic_table", "bench")
STATION_BODY = "station"
STATION_INSIDE_SITE = "station_inside"
# x, y, wall height of the external litter box [m]. The cabinet drops litter only ~0.25 m
# out from the robot's centre line, just past its right feet (0.19 m): the box's near wall
# must stand in that gap. Walls of 0.30 m caught the right hip (0.30 m high) when the robot
# walked along the box at the unloading offset (0.50 m); at 0.20 m the hips clear it.
STATION_SIZE = (0.70, 0.60, 0.20)


@dataclass(frozen=True)
class Pose2D:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class Obstacle:
    type: str
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class LitterPlacement:
    type: str
    x: float
    y: float
    yaw: float = 0.0


@dataclass(frozen=True)
class SceneConfig:
    """Everything a scene is built from. The seed drives terrain and appearance randomness."""

    seed: int = 0
    terrain: str = "flat"
    robot: Pose2D = field(default_factory=Pose2D)
    station: Pose2D | None = field(default_factory=lambda: Pose2D(4.0, -2.0, 0.0))
    obstacles: tuple[Obstacle, ...] = ()
    litter: tuple[LitterPlacement, ...] = ()
    landmarks: tuple[Landmark, ...] = ()  # tags on posts at known map poses
    robot_cfg: RobotConfig = field(default_factory=RobotConfig)
    rough: RoughTerrainConfig = field(default_factory=RoughTerrainConfig)

    def __post_init__(self) -> None:
        if self.terrain not in TERRAINS:
            raise ValueError(f"terrain {self.terrain!r} unknown; expected one of {TERRAINS}")
        for ob in self.obstacles:
            if ob.type not in OBSTACLE_TYPES:
                raise ValueError(f"obstacle type {ob.type!r} unknown; expected {OBSTACLE_TYPES}")
        for item in self.litter:
            if item.type not in LITTER_TYPES:
                raise ValueError(f"litter type {item.type!r} unknown; expected {LITTER_TYPES}")


@dataclass
class Scene:
    cfg: SceneConfig
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    litter_names: list[str]
    heightfield: Heightfield | None
    index: RobotIndex

    def ground_height(self, x: float, y: float) -> float:
        return 0.0 if self.heightfield is None else float(self.heightfield.height_at(x, y))

    def reset(self, data: mujoco.MjData) -> None:
        """Robot standing at its start pose, litter at rest where placed."""
        mujoco.mj_resetData(self.model, data)
        r = self.cfg.robot
        self.index.set_standing(
            self.model, data, x=r.x, y=r.y, yaw=r.yaw, z=self.ground_height(r.x, r.y) + 0.3375
        )


def ground_heightfield(cfg: SceneConfig) -> Heightfield | None:
    """The scene's rough ground (None on flat ground), levelled around the station."""
    if cfg.terrain == "flat":
        return None
    pads = () if cfg.station is None else ((cfg.station.x, cfg.station.y),)
    return make_rough(cfg.seed, cfg.rough, pads=pads)


def _add_ground(spec: mujoco.MjSpec, cfg: SceneConfig) -> Heightfield | None:
    spec.add_texture(
        name="ground_tex",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=512,
        height=512,
        rgb1=[0.30, 0.45, 0.20],
        rgb2=[0.27, 0.41, 0.18],
        mark=mujoco.mjtMark.mjMARK_RANDOM,
        random=0.05,
        markrgb=[0.35, 0.5, 0.25],
    )
    mat = spec.add_material(name="ground_mat", texrepeat=[20, 20], texuniform=True)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "ground_tex"
    hf = ground_heightfield(cfg)
    if hf is None:  # flat ground
        spec.worldbody.add_geom(
            name="ground",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0, 0, 0.05],
            material="ground_mat",
            friction=[1.0, 0.01, 0.001],
        )
        return None
    add_heightfield_geom(
        spec, hf, "rough", "ground", material="ground_mat", friction=[1.0, 0.01, 0.001]
    )
    return hf


def _wood(body: mujoco.MjsBody, half: list[float], pos: list[float]) -> None:
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=pos, rgba=[0.55, 0.38, 0.22, 1.0], mass=5.0
    )


def _table_parts() -> tuple[Part, ...]:
    """A 1.8 m picnic table, top at 0.75 m, with a bench on each side (seat 0.45 m)."""
    parts: list[Part] = [((0.9, 0.35, 0.02), (0, 0, 0.75))]
    parts += [((0.03, 0.3, 0.365), (sx, 0, 0.365)) for sx in (-0.7, 0.7)]
    for sy in (-0.65, 0.65):
        parts.append(((0.9, 0.13, 0.02), (0, sy, 0.45)))
        parts += [((0.03, 0.03, 0.215), (sx, sy, 0.215)) for sx in (-0.7, 0.7)]
    return tuple(parts)


def _bench_parts() -> tuple[Part, ...]:
    """A 1.5 m bench, seat at 0.45 m on four legs."""
    legs = [((0.03, 0.03, 0.215), (sx, sy, 0.215)) for sx in (-0.65, 0.65) for sy in (-0.13, 0.13)]
    return (((0.75, 0.18, 0.02), (0, 0, 0.45)), *legs)


# A box part: (half extents, centre) [m] in the obstacle's frame (z up from the ground).
Part = tuple[tuple[float, float, float], tuple[float, float, float]]
# The solid parts of each obstacle type, as built (scene checks test litter against them).
OBSTACLE_PARTS: dict[str, tuple[Part, ...]] = {
    "picnic_table": _table_parts(),
    "bench": _bench_parts(),
}


def _add_obstacle(spec: mujoco.MjSpec, ob: Obstacle, k: int, z0: float) -> None:
    quat = [np.cos(ob.yaw / 2), 0, 0, np.sin(ob.yaw / 2)]
    body = spec.worldbody.add_body(name=f"{ob.type}_{k}", pos=[ob.x, ob.y, z0], quat=quat)
    for half, pos in OBSTACLE_PARTS[ob.type]:
        _wood(body, list(half), list(pos))


def add_station(spec: mujoco.MjSpec, pose: Pose2D, z0: float) -> None:
    """External litter box: an open-top box of STATION_SIZE at `pose`, a tag on each of its
    walls (`world.fiducials.STATION_TAG_FACES`)."""
    lx, ly, hz = STATION_SIZE
    quat = [np.cos(pose.yaw / 2), 0, 0, np.sin(pose.yaw / 2)]
    body = spec.worldbody.add_body(name=STATION_BODY, pos=[pose.x, pose.y, z0], quat=quat)
    t = 0.01
    rgba = [0.2, 0.3, 0.75, 1.0]
    walls = (
        ([lx / 2, t, hz / 2], [0, ly / 2 - t, hz / 2]),
        ([lx / 2, t, hz / 2], [0, -ly / 2 + t, hz / 2]),
        ([t, ly / 2, hz / 2], [lx / 2 - t, 0, hz / 2]),
        ([t, ly / 2, hz / 2], [-lx / 2 + t, 0, hz / 2]),
        ([lx / 2, ly / 2, t], [0, 0, t]),
    )
    for half, pos in walls:
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=pos, rgba=rgba, mass=2.0)
    body.add_site(
        name=STATION_INSIDE_SITE,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[lx / 2 - t, ly / 2 - t, hz / 2],
        pos=[0, 0, hz / 2],
        rgba=[0, 0, 0, 0],
    )
    for tag_id, T_tag in station_tag_poses(pose.x, pose.y, pose.yaw, z0).items():
        add_tag_geom(spec, tag_id, STATION_TAG_SIZE_M, T_tag)


def build_scene(cfg: SceneConfig) -> Scene:
    """Assemble and compile a scene."""
    spec = build_robot_spec(cfg.robot_cfg)  # the robot's spec is the scene's root
    spec.modelname = "binwalker_scene"
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        width=256,
        height=1536,
        rgb1=[0.55, 0.7, 0.9],
        rgb2=[0.95, 0.97, 1.0],
    )
    spec.worldbody.add_light(
        name="sun",
        pos=[0, 0, 6],
        dir=[0.3, 0.2, -1],
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        castshadow=True,
        diffuse=[0.7, 0.7, 0.65],
    )
    hf = _add_ground(spec, cfg)

    def ground(x: float, y: float) -> float:
        return 0.0 if hf is None else float(hf.height_at(x, y))

    for k, ob in enumerate(cfg.obstacles):
        _add_obstacle(spec, ob, k, ground(ob.x, ob.y))
    if cfg.station is not None:
        add_station(spec, cfg.station, ground(cfg.station.x, cfg.station.y))
    for lm in cfg.landmarks:
        add_landmark(spec, lm, ground(lm.x, lm.y))
    names = []
    for k, item in enumerate(cfg.litter):
        name = f"litter{k}_{item.type}"
        add_litter(spec, item.type, name, item.x, item.y, item.yaw, ground(item.x, item.y))
        names.append(name)
    model = spec.compile()
    return Scene(cfg, spec, model, names, hf, RobotIndex.from_model(model))


def picnic_config(seed: int = 0, n_bottles: int = 3) -> SceneConfig:
    """The built-in picnic area: three picnic tables, a bench, a station and some bottles."""
    rng = np.random.default_rng(seed)
    obstacles = (
        Obstacle("picnic_table", 2.5, 1.8, 0.0),
        Obstacle("picnic_table", 2.8, -1.6, 0.15),
        Obstacle("picnic_table", 5.8, 0.4, np.pi / 2),
        Obstacle("bench", 0.8, 2.6, 0.0),
    )
    spots = [(1.2, 0.15), (3.2, 0.2), (4.4, -0.5), (1.6, -0.9), (4.0, 1.4)]
    litter = tuple(
        LitterPlacement("bottle_500ml", x, y, float(rng.uniform(-np.pi, np.pi)))
        for x, y in spots[:n_bottles]
    )
    return SceneConfig(
        seed=seed,
        terrain="flat",
        robot=Pose2D(0.0, 0.0, 0.0),
        station=Pose2D(6.0, -2.2, 0.0),
        obstacles=obstacles,
        litter=litter,
    )
