"""The perception API the mission layer calls: RGB-D frame in, litter item estimates out.

    from binwalker.perception import Perception, YoloSegmenter
    perception = Perception(YoloSegmenter())          # or GroundTruthSegmenter(...)
    items = perception.update(rgb, depth, K, T_base_cam, t, T_world_base)   # list[ItemEstimate]
    # or, with the simulated camera: items = perception.update_frame(camera.capture(data))

Each `ItemEstimate` carries p_base [m] and the unit axis_base (None for items without a clear
axis: grasp at the centroid) in the robot base frame, and p_world / axis_world when
T_world_base was given (then smoothing happens in the world frame, so walking does not smear
the estimates). Detections that give no estimate are listed in `perception.last_rejections`
with their reason; `perception.last_timing` has segment_ms and pose_ms of the last frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from binwalker.perception.d435 import RgbdFrame, invert_transform
from binwalker.perception.pose import PoseConfig, estimate_item
from binwalker.perception.segment import Segmenter
from binwalker.perception.tracking import ItemTracker
from binwalker.perception.types import CameraEstimate, ItemEstimate, Rejection


@dataclass(frozen=True)
class PerceptionConfig:
    """min_score: detections below are ignored; max_range: farther estimates are dropped [m];
    alpha / gate / timeout: temporal filter (see `ItemTracker`)."""

    pose: PoseConfig = field(default_factory=PoseConfig)
    min_score: float = 0.4
    max_range: float = 2.5
    alpha: float = 0.5
    gate: float = 0.15
    timeout: float = 1.0


def transform_point(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return T[:3, :3] @ p + T[:3, 3]


class Perception:
    """Segmenter + pose pipeline + temporal filter; see the module docstring."""

    def __init__(self, segmenter: Segmenter, cfg: PerceptionConfig | None = None) -> None:
        self.segmenter = segmenter
        self.cfg = cfg or PerceptionConfig()
        self.tracker = ItemTracker(self.cfg.gate, self.cfg.alpha, self.cfg.timeout)
        self.last_rejections: list[Rejection] = []
        self.last_camera_estimates: list[CameraEstimate] = []
        self.last_timing: dict[str, float] = {}

    def reset(self) -> None:
        self.tracker.reset()

    def update_frame(self, frame: RgbdFrame) -> list[ItemEstimate]:
        return self.update(
            frame.rgb, frame.depth, frame.K, frame.T_base_cam, frame.t, frame.T_world_base
        )

    def estimate(self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray) -> list[CameraEstimate]:
        """Single-frame estimates in the camera frame (no tracking); fills last_rejections."""
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"rgb must be (H, W, 3), got shape {rgb.shape}")
        if depth.shape != rgb.shape[:2]:
            raise ValueError(
                f"depth shape {depth.shape} must match the rgb image {rgb.shape[:2]} (aligned)"
            )
        t0 = time.perf_counter()
        dets = self.segmenter.segment(rgb)
        t1 = time.perf_counter()
        ests, rej = [], []
        for det in dets:
            if det.score < self.cfg.min_score:
                continue
            out = estimate_item(det, depth, K, self.cfg.pose)
            if isinstance(out, Rejection):
                rej.append(out)
            elif float(np.linalg.norm(out.p_cam)) > self.cfg.max_range:
                rej.append(Rejection(out.cls, out.score, "beyond max_range"))
            else:
                ests.append(out)
        t2 = time.perf_counter()
        self.last_rejections = rej
        self.last_camera_estimates = ests
        self.last_timing = {"segment_ms": 1e3 * (t1 - t0), "pose_ms": 1e3 * (t2 - t1)}
        return ests

    def update(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray,
        T_base_cam: np.ndarray,
        t: float,
        T_world_base: np.ndarray | None = None,
    ) -> list[ItemEstimate]:
        """Estimates of the items seen in this frame, stabilised over time.

        rgb (H, W, 3) uint8; depth (H, W) [m], 0 / NaN invalid, aligned with rgb; K (3, 3);
        T_base_cam (4, 4) optical frame in the base frame; t [s]; T_world_base (4, 4) or None.
        """
        ests = self.estimate(rgb, depth, K)
        T_track = T_base_cam if T_world_base is None else T_world_base @ T_base_cam
        obs = []
        for e in ests:
            p = transform_point(T_track, e.p_cam)
            a = None if e.axis_cam is None else T_track[:3, :3] @ e.axis_cam
            obs.append((e.cls, e.score, p, a))
        tracks = self.tracker.update(obs, t)
        T_base_track = np.eye(4) if T_world_base is None else invert_transform(T_world_base)
        out = []
        for e, tr in zip(ests, tracks, strict=True):
            p_base = transform_point(T_base_track, tr.p)
            a_base = None if tr.axis is None else T_base_track[:3, :3] @ tr.axis
            out.append(
                ItemEstimate(
                    cls=tr.cls,
                    score=float(tr.score),
                    p_base=p_base,
                    axis_base=a_base,
                    p_world=None if T_world_base is None else tr.p.copy(),
                    axis_world=None
                    if (T_world_base is None or tr.axis is None)
                    else tr.axis.copy(),
                    track_id=tr.track_id,
                    n_obs=tr.n_obs,
                    t=float(t),
                    range_m=float(np.linalg.norm(e.p_cam)),
                )
            )
        return out
