"""The deployed robot's map pose: odometry corrected by the fiducial tags its camera sees.

`TagLocaliser` is the runtime loop's state source on the estimator (`runtime.loop.StateSource`):
`step(data)` after every physics step (the sensors, the estimator and the correction's slew),
`pose()` the base pose in the map frame. At camera rate the loop asks `wants_frame(t)`:
whether a known tag should be in view (within `MAX_RANGE_M`, its centre inside the colour
image, its printed face turned to the camera, from the believed pose), and if so hands it the
frame (`observe_frame`): `perception.tags.detect_tags` on the colour image with the aligned
depth, then one `Localiser.fix` per usable detection of a tag on the map.

`fix_walk_m()`: the odometry distance since the last accepted fix (the mission unloads only
within `StationConfig.fix_walk_m` of one: a drift of 0.6 % of the distance walked would miss
the box after a few tens of metres).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from binwalker.estimation.localisation import (
    Localiser,
    LocaliserConfig,
    apply,
    planar,
    wrap,
)
from binwalker.estimation.onboard import Onboard
from binwalker.perception.tags import detect_tags

# tags further than this are not looked for [m] (the detector's range with margin)
MAX_RANGE_M = 4.5
MARGIN_PX = 8.0  # a tag centre this far outside the image may still be in view (drift)
MAX_VIEW_ANGLE_DEG = 70.0  # the detector rejects views more edge-on than this
CAUGHT_UP_M = 0.02  # applied correction within this of the target's base pose [m]


class TagLocaliser:
    """Odometry (`Onboard`) plus tag fixes (`Localiser`) as one state source.

    tags: T_map_tag (4, 4) by id; sizes: black-square edge [m] by id; T_base_cam (4, 4) the
    camera's optical frame in the base (the mount's calibration); K (3, 3) [px] and
    image_size (width, height) [px] the colour image's intrinsics."""

    def __init__(
        self,
        onboard: Onboard,
        tags: Mapping[int, np.ndarray],
        sizes: Mapping[int, float],
        T_base_cam: np.ndarray,
        K: np.ndarray,
        image_size: tuple[int, int],
        cfg: LocaliserConfig | None = None,
    ) -> None:
        self.onboard = onboard
        self.localiser = Localiser(onboard, tags, cfg)
        self.sizes = {int(k): float(v) for k, v in sizes.items()}
        self.T_base_cam = np.asarray(T_base_cam, float)
        self.K = np.asarray(K, float)
        self.image_size = image_size
        self._shift_from = self.localiser.applied.copy()  # the correction `take_shift` last saw

    # --- state source ---------------------------------------------------------------------
    def step(self, data: mujoco.MjData) -> Any:
        return self.localiser.step(data)

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.localiser.pose()

    @property
    def tag_fixes(self) -> int:
        return self.localiser.tag_fixes

    @property
    def tag_rejected(self) -> int:
        return self.localiser.tag_rejected

    def take_shift(self) -> np.ndarray | None:
        """The planar move of the map frame since the last call, as a (3, 3) homogeneous
        transform taking points believed in the map frame then to the map frame now (None: no
        move). What the robot holds of the world in its odometry (litter tracks) stays put in
        the odometry frame when a fix moves the map: apply this to it."""
        c0, c1 = self._shift_from, self.localiser.applied
        if np.allclose(c0, c1, atol=1e-9):
            return None
        self._shift_from = c1.copy()
        return planar(c1) @ np.linalg.inv(planar(c0))

    # --- looking at tags ------------------------------------------------------------------
    def tags_in_view(self) -> list[int]:
        """The known tags that should be visible from the believed pose."""
        p, R = self.pose()
        T_map_cam = np.eye(4)
        T_map_cam[:3, :3], T_map_cam[:3, 3] = R, p
        T_map_cam = T_map_cam @ self.T_base_cam
        cam, R_cam = T_map_cam[:3, 3], T_map_cam[:3, :3]
        (w, h), m = self.image_size, MARGIN_PX
        out = []
        for tag_id, T in self.localiser.tags.items():
            ray = T[:3, 3] - cam
            dist = float(np.linalg.norm(ray))
            if not 0.2 < dist <= MAX_RANGE_M:
                continue
            pc = R_cam.T @ ray  # optical frame: z forward, x right, y down
            if pc[2] <= 0.0:
                continue
            u, v = (self.K @ (pc / pc[2]))[:2]
            if not (-m <= u <= w - 1 + m and -m <= v <= h - 1 + m):
                continue
            facing = float(np.dot(T[:3, 2], -ray / dist))  # cos of the view angle
            if facing < math.cos(math.radians(MAX_VIEW_ANGLE_DEG)):
                continue
            out.append(tag_id)
        return out

    def wants_frame(self, t: float) -> bool:
        return bool(self.tags_in_view())

    def observe_frame(self, frame: Any) -> int:
        """Detect tags in an RGB-D frame (`perception.RgbdFrame`: rgb, depth, K, t) and fix
        the pose with each usable one on the map; returns the fixes accepted."""
        accepted = 0
        for size in sorted(set(self.sizes.values())):
            for det in detect_tags(frame.rgb, frame.depth, frame.K, size):
                if self.sizes.get(det.tag_id) != size:
                    continue
                if self.localiser.fix(det, det.tag_id, self.T_base_cam, float(frame.t)):
                    accepted += 1
        return accepted

    # --- what the mission may rely on -----------------------------------------------------
    def fix_walk_m(self) -> float | None:
        """Odometry distance since the last accepted fix [m] (straight line; None: none):
        `Proprio.fix_walk_m`. The applied correction follows a fix within a fraction of a
        second (`LocaliserConfig.rate_m_s`), well before the walk on to the unloading pose
        ends."""
        last = self.localiser.last_fix_odometry
        if last is None:
            return None
        p, _ = self.onboard.pose()
        return float(np.linalg.norm((p - last)[:2]))

    def caught_up(self) -> bool:
        """The applied correction within `CAUGHT_UP_M` and 0.01 rad of the target's."""
        p, R = self.onboard.pose()
        p_now, _ = apply(self.localiser.applied, p, R)
        p_goal, _ = apply(self.localiser.target, p, R)
        yaw_gap = abs(wrap(float(self.localiser.target[2] - self.localiser.applied[2])))
        return float(np.linalg.norm((p_goal - p_now)[:2])) <= CAUGHT_UP_M and yaw_gap < 0.01
