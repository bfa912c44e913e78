"""Looking at the station's tags before unloading: where to stand to see one, and for how long.

On the estimator the robot's pose drifts with the distance walked (about 0.6 % of it), and
litter lands in the box only within a few centimetres of the unloading pose. The mission
therefore unloads only with a fresh tag fix (`Proprio.fix_walk_m` at most
`StationConfig.fix_walk_m`). A walk to the station that comes within
`StationConfig.locate_within_m` of its unloading pose without one turns into locating the
station (`locate-station`): the robot walks to a view pose `StationConfig.tag_view_m` in front
of one of the station's tags, facing it, and waits there up to `StationConfig.tag_look_s`;
then the next tag's view; with every view tried and no fix it gives up unloading rather than
unload blind. The tag on the wall that faces the chosen unloading side's approach is viewed
first: from there the walk on to the unloading pose is short.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from binwalker.mission.planning import OccupancyGrid
from binwalker.world.fiducials import STATION_TAG_IDS
from binwalker.world.scene import Pose2D


@dataclass(frozen=True)
class TagView:
    """Where to stand to see the station tag `tag_id`: `pose` (facing the tag)."""

    tag_id: int
    pose: Pose2D


def tag_views(
    tags: Mapping[int, np.ndarray],
    grid: OccupancyGrid,
    distance: float,
    unloading: Pose2D | None = None,
) -> list[TagView]:
    """A free view pose in front of each station tag on the map (T_map_tag by id):
    `distance` [m] out along the tag's normal, facing it. Ordered by how squarely the tag
    faces the approach to `unloading` (the robot walks onto it along its heading), else by id."""
    views = []
    for tag_id in STATION_TAG_IDS:
        T = tags.get(tag_id)
        if T is None:
            continue
        n = T[:2, 2] / max(float(np.linalg.norm(T[:2, 2])), 1e-9)
        x, y = T[:2, 3] + distance * n
        if grid.is_free(float(x), float(y)):
            views.append(TagView(tag_id, Pose2D(float(x), float(y), math.atan2(-n[1], -n[0]))))
    if unloading is None:
        return views
    heading = np.array([math.cos(unloading.yaw), math.sin(unloading.yaw)])

    def facing(v: TagView) -> float:  # 1: the tag looks straight back along the approach
        return float(-np.dot(tags[v.tag_id][:2, 2], heading))

    return sorted(views, key=lambda v: -facing(v))


class StationLocator:
    """The views of one `locate-station` visit, tried in order (`look_s` at each)."""

    def __init__(self, look_s: float) -> None:
        self.look_s = look_s
        self.views: list[TagView] = []
        self.index = 0
        self.t_arrived: float | None = None

    def start(self, views: list[TagView]) -> TagView | None:
        self.views, self.index, self.t_arrived = list(views), 0, None
        return self.current

    @property
    def current(self) -> TagView | None:
        return self.views[self.index] if self.index < len(self.views) else None

    @property
    def exhausted(self) -> bool:
        """Every view was tried without a fix (or there was none)."""
        return self.index >= len(self.views)

    def at_view(self, t: float) -> TagView | None:
        """Standing at the current view at time t [s]: the next view once `look_s` has
        passed there without a fix (None: no more views), else the current one."""
        if self.t_arrived is None:
            self.t_arrived = t
        if t - self.t_arrived < self.look_s:
            return self.current
        self.index += 1
        self.t_arrived = None
        return self.current
