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
from dataclasses import dataclass, field, replace

import numpy as np

from binwalker.perception.d435 import RgbdFrame, invert_transform
from binwalker.perception.pose import PoseConfig, estimate_item, height_above_ground
from binwalker.perception.segment import Segmenter, mask_box
from binwalker.perception.tracking import ItemTracker
from binwalker.perception.types import CameraEstimate, Detection, ItemEstimate, Rejection


@dataclass(frozen=True)
class PerceptionConfig:
    """min_score: detections below are ignored; max_range: farther estimates are dropped [m];
    can_max_length: a "can" longer than this in 3D is a bottle [m]; crushed_max_height: a
    "crushed bottle" rising higher above the ground around it is not crushed [m]
    (`size_checked_class`);
    duplicate_iou: estimates whose masks overlap more are one item (`suppress_duplicates`);
    alpha / gate / timeout: temporal filter (see `ItemTracker`)."""

    pose: PoseConfig = field(default_factory=PoseConfig)
    min_score: float = 0.4
    max_range: float = 2.5
    can_max_length: float = 0.15
    crushed_max_height: float = 0.05
    duplicate_iou: float = 1.0  # 1: off (see the perception figures in docs/benchmarks.md)
    alpha: float = 0.5
    gate: float = 0.15
    timeout: float = 1.0


def size_checked_class(
    cls: str,
    length: float,
    height: float | None,
    can_max_length: float = 0.15,
    crushed_max_height: float = 0.05,
) -> str:
    """The class of an estimate after a size check on its measured 3D length along the axis
    [m] and its height above the ground around it [m] (None or length 0: not measured).

    The network confuses a bottle seen end-on or in poor light with a can, and a lying bottle
    with a crushed one. A 330 ml can is 0.115 m long, so a "can" longer than can_max_length is
    a bottle; a crushed 0.5 L bottle is 0.03 m thick, so a "crushed bottle" higher than
    crushed_max_height is a bottle, or a can when it is not longer than a can."""
    if cls == "can" and length > can_max_length:
        return "bottle"
    if cls == "crushed_bottle" and height is not None and height > crushed_max_height:
        return "bottle" if length > can_max_length else "can"
    return cls


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (H, W); 0 if both are empty."""
    inter = int(np.count_nonzero(a & b))
    union = int(np.count_nonzero(a | b))
    return inter / union if union else 0.0


def suppress_duplicates(masks: list[np.ndarray], scores: list[float], iou: float) -> list[int]:
    """Indices (ascending) of the masks to keep: going from the highest score down, a mask
    whose IoU with a kept one exceeds `iou` is the same item seen twice (the detector's NMS is
    class-wise, so one item can come out as a bottle and as a can) and is dropped."""
    kept: list[int] = []
    # (u0, v0, u1, v1) per mask, None when empty
    boxes = [mask_box(m).astype(int) if m.any() else None for m in masks]
    for i in sorted(range(len(masks)), key=lambda k: -scores[k]):
        dup = False
        for j in kept:
            bi, bj = boxes[i], boxes[j]
            if bi is None or bj is None:
                continue
            u0, v0 = min(bi[0], bj[0]), min(bi[1], bj[1])
            u1, v1 = max(bi[2], bj[2]), max(bi[3], bj[3])
            if min(bi[3], bj[3]) <= max(bi[1], bj[1]) or min(bi[2], bj[2]) <= max(bi[0], bj[0]):
                continue  # boxes do not overlap
            if mask_iou(masks[i][v0:v1, u0:u1], masks[j][v0:v1, u0:u1]) > iou:
                dup = True
                break
        if not dup:
            kept.append(i)
    return sorted(kept)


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
        ests, rej, masks = [], [], []
        for det in dets:
            if det.score < self.cfg.min_score:
                continue
            out = estimate_item(det, depth, K, self.cfg.pose)
            if isinstance(out, Rejection):
                rej.append(out)
            elif float(np.linalg.norm(out.p_cam)) > self.cfg.max_range:
                rej.append(Rejection(out.cls, out.score, "beyond max_range"))
            else:
                out = self._size_check(out, det, depth, K)
                ests.append(out)
                masks.append(det.mask)
        if self.cfg.duplicate_iou < 1.0 and len(ests) > 1:
            keep = set(suppress_duplicates(masks, [e.score for e in ests], self.cfg.duplicate_iou))
            for i, e in enumerate(ests):
                if i not in keep:
                    rej.append(Rejection(e.cls, e.score, "duplicate of a higher-scoring detection"))
            ests = [e for i, e in enumerate(ests) if i in keep]
        t2 = time.perf_counter()
        self.last_rejections = rej
        self.last_camera_estimates = ests
        self.last_timing = {"segment_ms": 1e3 * (t1 - t0), "pose_ms": 1e3 * (t2 - t1)}
        return ests

    def _size_check(
        self, est: CameraEstimate, det: Detection, depth: np.ndarray, K: np.ndarray
    ) -> CameraEstimate:
        """`est` with its class after `size_checked_class`; re-estimated as the new class when
        that changes how the pose is found (a crushed bottle has no cylinder fit)."""
        height = None
        if est.cls == "crushed_bottle":
            height = height_above_ground(det.mask, depth, K)
        cls = size_checked_class(
            est.cls, est.length, height, self.cfg.can_max_length, self.cfg.crushed_max_height
        )
        if cls == est.cls:
            return est
        if est.cls == "crushed_bottle":
            out = estimate_item(replace(det, cls=cls), depth, K, self.cfg.pose)
            if isinstance(out, CameraEstimate):
                return out
        return replace(est, cls=cls)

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
