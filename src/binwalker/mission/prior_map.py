"""The robot's prior map of a site: obstacle footprints, the station, bounds, elevation and
the known fiducial tags.

The mission plans on this map only; it never holds the litter's true poses. World frame (the
map frame): x, y [m], yaw [rad].
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from binwalker.mission.planning import Footprint, footprints
from binwalker.world.fiducials import (
    LANDMARK_POST_HALF,
    LANDMARK_TAG_SIZE_M,
    Landmark,
    landmark_pose,
    plate_half,
    station_tag_poses,
)
from binwalker.world.scene import Obstacle, Pose2D
from binwalker.world.terrain import Heightfield


@dataclass(frozen=True)
class MapInfo:
    """The robot's prior map: footprints of obstacles (and station), station pose, bounds."""

    footprints: tuple[Footprint, ...]
    station: Pose2D | None
    bounds: tuple[float, float, float, float]  # xmin, xmax, ymin, ymax [m]
    start: Pose2D = field(default_factory=Pose2D)  # where the robot starts
    # the site's elevation map (rough ground), as a robot that surveyed the site has it; the
    # planner keeps clear of its step edges (`NavigationConfig.step_margin`); None: flat
    elevation: Heightfield | None = None
    # T_map_tag (4, 4) of each known tag id: the station's and the landmarks' (tag frame of
    # `perception.tags`: x right, y up, z out of the printed face)
    tags: Mapping[int, np.ndarray] = field(default_factory=dict)

    def is_station(self, fp: Footprint) -> bool:
        """Whether footprint `fp` is the station box's (centred on the station pose)."""
        st = self.station
        return st is not None and abs(fp.x - st.x) < 1e-9 and abs(fp.y - st.y) < 1e-9


def map_from_scene(
    obstacles: Iterable[Obstacle],
    station: Pose2D | None,
    robot: Pose2D,
    margin: float = 1.5,
    elevation: Heightfield | None = None,
    landmarks: Iterable[Landmark] = (),
) -> MapInfo:
    """The prior map of a scenario: obstacles, station, landmark posts, ground elevation and
    the tags' poses (never litter); the bounds enclose every footprint and the robot's start,
    grown by `margin` [m]."""
    landmarks = tuple(landmarks)
    prints = footprints(obstacles, station) + [landmark_footprint(lm) for lm in landmarks]
    xs = [robot.x] + [p.x for p in prints]
    ys = [robot.y] + [p.y for p in prints]
    bounds = (min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin)
    tags = tag_poses(station, landmarks, elevation)
    return MapInfo(tuple(prints), station, bounds, robot, elevation, tags)


def tag_poses(
    station: Pose2D | None, landmarks: Iterable[Landmark], elevation: Heightfield | None = None
) -> dict[int, np.ndarray]:
    """T_map_tag (4, 4) of the station's tags and of each landmark's, by tag id."""

    def ground(x: float, y: float) -> float:
        return 0.0 if elevation is None else float(elevation.height_at(x, y))

    out = {}
    if station is not None:
        z0 = ground(station.x, station.y)
        out.update(station_tag_poses(station.x, station.y, station.yaw, z0))
    for lm in landmarks:
        out[lm.id] = landmark_pose(lm, ground(lm.x, lm.y))
    return out


def landmark_footprint(lm: Landmark) -> Footprint:
    """A landmark's board and post seen from above (the board's width, the post's depth)."""
    return Footprint(
        lm.x, lm.y, lm.yaw + np.pi / 2, plate_half(LANDMARK_TAG_SIZE_M), 2 * LANDMARK_POST_HALF
    )
