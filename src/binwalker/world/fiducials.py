"""Fiducial tags in the scene: the station's tag and landmark tags on posts, as textures.

One place for the tags' ids and sizes. Each tag is drawn as a visual-only textured plane
(AprilTag 36h11 with a one-cell white quiet zone, `perception.tags.tag_image`) whose own frame
is the tag frame of `perception.tags`: origin at the black square's centre, x right and y up
as one reads it, z out of the printed face. Poses are in the world frame (the robot's map
frame): x, y, z [m], yaw [rad].

The station carries a tag on the outside of each of its four walls (`STATION_TAG_FACES`): a
robot walking to any of its unloading poses (`mission.behaviours.unloading_poses`, one per
side, the box on the robot's right) faces the wall whose normal points against its heading,
e.g. the end wall at local -x (tag 0) on the walk along the +y side heading +x. The walls are
0.20 m high, so a tag with its quiet zone fills one: 0.16 m black square, 0.20 m plate,
centre 0.10 m above the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from binwalker.perception.tags import TAG_CELLS, tag_image

STATION_TAG_ID = 0  # the tag on the end wall at local -x
# tag id -> the wall's outward normal in the station frame [rad]: -x, +x, -y, +y
STATION_TAG_FACES = {0: math.pi, 1: 0.0, 2: -math.pi / 2, 3: math.pi / 2}
STATION_TAG_IDS = tuple(STATION_TAG_FACES)
STATION_TAG_SIZE_M = 0.16  # black square edge [m]
LANDMARK_TAG_SIZE_M = 0.16
QUIET_CELLS = 1  # white cells round the black square
TEXTURE_PX_PER_CELL = 24
LANDMARK_POST_HALF = 0.02  # [m] half-width of a landmark's square post
LANDMARK_BOARD_THICKNESS = 0.01  # [m]
TAG_STANDOFF = 0.001  # the tag plane this far in front of the face it is printed on [m]


def tag_size_m(tag_id: int) -> float:
    """The black square's edge [m] of tag `tag_id`: a station tag's or a landmark's."""
    return STATION_TAG_SIZE_M if tag_id in STATION_TAG_IDS else LANDMARK_TAG_SIZE_M


@dataclass(frozen=True)
class Landmark:
    """A tag on a post at a known map pose: the tag centre at (x, y, z) [m] (z above the
    ground), facing yaw [rad] (the direction of its normal in the ground plane)."""

    id: int
    x: float
    y: float
    z: float
    yaw: float = 0.0


def plate_half(tag_size_m: float) -> float:
    """Half the side of a tag's plate with its quiet zone [m]."""
    return 0.5 * tag_size_m * (TAG_CELLS + 2 * QUIET_CELLS) / TAG_CELLS


def landmark_z_range() -> tuple[float, float]:
    """Allowed height [m] of a landmark tag's centre above the ground: its plate clear of the
    ground, at most 2 m up."""
    return plate_half(LANDMARK_TAG_SIZE_M), 2.0


def tag_rotation(yaw: float) -> np.ndarray:
    """R_world_tag (3, 3) of an upright tag whose normal points along `yaw` in the ground
    plane: z = (cos yaw, sin yaw, 0), y = world up, x = y cross z."""
    z = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    y = np.array([0.0, 0.0, 1.0])
    return np.column_stack([np.cross(y, z), y, z])


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def station_tag_pose(
    station_x: float, station_y: float, station_yaw: float, z0: float, tag_id: int = STATION_TAG_ID
):
    """T_world_tag (4, 4) of the station's tag `tag_id` (one of `STATION_TAG_IDS`); z0 the
    ground height at the station [m]."""
    from binwalker.world.scene import STATION_SIZE

    normal = STATION_TAG_FACES[tag_id]
    half = STATION_SIZE[0] / 2 if abs(math.cos(normal)) > 0.5 else STATION_SIZE[1] / 2
    d = half + TAG_STANDOFF  # centre to the wall's outer face
    yaw = station_yaw + normal
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.array([station_x + d * c, station_y + d * s, z0 + STATION_SIZE[2] / 2])
    return _pose(tag_rotation(yaw), p)


def station_tag_poses(
    station_x: float, station_y: float, station_yaw: float, z0: float
) -> dict[int, np.ndarray]:
    """T_world_tag (4, 4) of each of the station's tags, by id."""
    return {i: station_tag_pose(station_x, station_y, station_yaw, z0, i) for i in STATION_TAG_IDS}


def landmark_pose(lm: Landmark, z0: float = 0.0) -> np.ndarray:
    """T_world_tag (4, 4) of a landmark's tag; z0 the ground height under it [m]."""
    return _pose(tag_rotation(lm.yaw), np.array([lm.x, lm.y, z0 + lm.z]))


def _quat(R: np.ndarray) -> list[float]:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    return q.tolist()


def add_tag_geom(spec: mujoco.MjSpec, tag_id: int, tag_size_m: float, T_world_tag: np.ndarray):
    """The tag as a visual-only textured plane at T_world_tag, in the world body."""
    name = f"tag36h11_{tag_id}"
    img = tag_image(tag_id, TEXTURE_PX_PER_CELL, QUIET_CELLS)
    tex = spec.add_texture(
        name=name,
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=img.shape[1],
        height=img.shape[0],
        nchannel=3,
    )
    tex.data = np.repeat(img[:, :, None], 3, axis=2).tobytes()
    mat = spec.add_material(name=name, specular=0.0, shininess=0.0)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
    h = plate_half(tag_size_m)
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[h, h, h / 4],
        pos=T_world_tag[:3, 3].tolist(),
        quat=_quat(T_world_tag[:3, :3]),
        material=name,
        contype=0,
        conaffinity=0,
        group=1,
    )


def add_landmark(spec: mujoco.MjSpec, lm: Landmark, z0: float) -> None:
    """A landmark: a board carrying the tag on a square post standing on the ground at z0."""
    T = landmark_pose(lm, z0)
    h = plate_half(LANDMARK_TAG_SIZE_M)
    R = T[:3, :3]
    back = T[:3, 3] - R[:, 2] * (TAG_STANDOFF + LANDMARK_BOARD_THICKNESS / 2)
    grey = [0.45, 0.45, 0.47, 1.0]
    body = spec.worldbody.add_body(name=f"landmark_{lm.id}", pos=[lm.x, lm.y, z0])
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[h, h, LANDMARK_BOARD_THICKNESS / 2],
        pos=(back - [lm.x, lm.y, z0]).tolist(),
        quat=_quat(R),
        rgba=grey,
    )
    bottom = lm.z - h
    if bottom > 0:
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[LANDMARK_POST_HALF, LANDMARK_POST_HALF, bottom / 2],
            pos=(back - [lm.x, lm.y, z0] - [0.0, 0.0, lm.z - bottom / 2]).tolist(),
            rgba=grey,
        )
    add_tag_geom(spec, lm.id, LANDMARK_TAG_SIZE_M, T)
