"""The robot's prior map of a site: obstacle footprints, the station, bounds, elevation and
the known fiducial tags and the area to clean (`mission.area`).

The mission plans on this map only; it never holds the litter's true poses. World frame (the
map frame): x, y [m], yaw [rad].
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from binwalker.mission.area import Area, default_area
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

# The map reaches this far [m] beyond the area to clean: the planner's grid marks its border
# cells occupied, and the walk grid inflates them by 0.55 m (`NavigationConfig.inflation`).
AREA_BORDER_M = 0.7


@dataclass(frozen=True)
class MapInfo:
    """The robot's prior map: footprints of obstacles (and station), station pose, bounds,
    and the area the mission cleans (`area`; None: `area.default_area` of the map)."""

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
    area: Area | None = None

    @property
    def search_area(self) -> Area:
        """The area to clean: `area`, or the default of the map's objects and start."""
        if self.area is not None:
            return self.area
        return default_area(self.footprints, None, self.start)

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
    area: Area | None = None,
) -> MapInfo:
    """The prior map of a scenario: obstacles, station, landmark posts, ground elevation, the
    tags' poses and the area to clean (`area`; None: `area.default_area`), never litter. The
    bounds enclose every footprint and the robot's start grown by `margin` [m], and the area
    grown by `AREA_BORDER_M`."""
    landmarks = tuple(landmarks)
    prints = footprints(obstacles, station) + [landmark_footprint(lm) for lm in landmarks]
    area = area or default_area(obstacles, station, robot)
    xs = [robot.x] + [p.x for p in prints]
    ys = [robot.y] + [p.y for p in prints]
    bounds = [min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin]
    for k, (edge, sign) in enumerate(zip(area.bounds, (-1, 1, -1, 1), strict=True)):
        grown = edge + sign * AREA_BORDER_M
        if sign * (grown - bounds[k]) > 1e-6:  # the area reaches beyond: grow the map
            bounds[k] = grown
    tags = tag_poses(station, landmarks, elevation)
    return MapInfo(tuple(prints), station, tuple(bounds), robot, elevation, tags=tags, area=area)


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
