"""`binwalker.perception` (simulated D435 + segmenter + pose pipeline + temporal filter) as the
mission's `Camera` and `Perceiver`.

Segmenters: "yolo" (the trained ONNX detector, the paper's pipeline), "gt" (masks from the
simulator's segmentation render: an ablation that removes detector errors; positions and axes
still come from the noisy depth through the pose pipeline), "auto" (yolo when a detector is
shipped, else gt). The run report names the segmenter used.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import mujoco
import numpy as np

from binwalker.estimation.localisation import shift_axis, shift_point
from binwalker.mission.interfaces import ItemEstimate
from binwalker.mission.litter_kinds import CLASS_TO_KIND
from binwalker.perception import (
    D435Config,
    GroundTruthSegmenter,
    Perception,
    RgbdFrame,
    SimulatedD435,
    YoloSegmenter,
)
from binwalker.perception.tags import TAG_FRAME_SIZE
from binwalker.world.scene import Scene


class D435Camera:
    """The simulated D435 at the mission's resolution; keeps the last MjData for the ground-truth
    segmenter's segmentation render. `capture_tags` renders the frames the fiducial tags are
    read from at `tag_size` (width, height), from a sensor of their own made on first use."""

    def __init__(
        self,
        scene: Scene,
        width: int,
        height: int,
        seed: int,
        shadows: bool,
        tag_size: tuple[int, int] = TAG_FRAME_SIZE,
    ) -> None:
        self.scene, self.seed, self.shadows, self.tag_size = scene, seed, shadows, tag_size
        self.sensor = self._sensor(width, height, seed)
        self._tag_sensor: SimulatedD435 | None = None
        self.data: mujoco.MjData | None = None
        # the robot's belief of its base pose (position (3,), rotation (3, 3)) for the frames'
        # poses; None: the simulator's (`run` sets it on the estimator)
        self.pose_source: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None

    def _sensor(self, width: int, height: int, seed: int) -> SimulatedD435:
        sensor = SimulatedD435(self.scene.model, D435Config(width=width, height=height), seed=seed)
        if not self.shadows:  # shadows cost ~5x on software GL and do not help the depth pipeline
            renderer = getattr(sensor.views, "_rgb", None)
            if renderer is not None:
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        return sensor

    def capture(self, data: mujoco.MjData, t: float) -> RgbdFrame:
        """A frame whose base pose is the robot's belief when `pose_source` is set (the
        camera's mount, `T_base_cam`, is the calibrated one either way)."""
        self.data = data
        return self._believed(self.sensor.capture(data, t))

    def capture_tags(self, data: mujoco.MjData, t: float) -> RgbdFrame:
        """A frame at `tag_size` for the tag detector, posed like `capture`'s."""
        if self._tag_sensor is None:
            self._tag_sensor = self._sensor(*self.tag_size, self.seed + 1)
        return self._believed(self._tag_sensor.capture(data, t))

    def _believed(self, frame: RgbdFrame) -> RgbdFrame:
        if self.pose_source is None:
            return frame
        p, R = self.pose_source()
        T_wb = np.eye(4)
        T_wb[:3, :3], T_wb[:3, 3] = R, p
        return replace(frame, T_world_base=T_wb, T_world_cam=T_wb @ frame.T_base_cam)

    def segmentation(self):
        assert self.data is not None, "capture() first"
        return self.sensor.segmentation(self.data)


class PerceptionPerceiver:
    """Runs the perception pipeline on each frame and returns the mission's ItemEstimates."""

    def __init__(self, perception: Perception, segmenter_name: str) -> None:
        self.perception = perception
        self.segmenter_name = segmenter_name

    def reset(self) -> None:
        self.perception.reset()

    def shift_map(self, D: np.ndarray) -> None:
        """Move the tracker's tracks (held in the believed map frame) by the planar transform
        D (3, 3) a tag fix applied to the map frame: they stay put in the odometry frame."""
        for tr in self.perception.tracker.tracks:
            tr.p = shift_point(D, tr.p)
            tr.axis = shift_axis(D, tr.axis)

    def process(self, frame: RgbdFrame) -> list[ItemEstimate]:
        out = []
        for est in self.perception.update_frame(frame):
            kind = CLASS_TO_KIND.get(est.cls, est.cls)
            out.append(ItemEstimate(kind, est.p_base, est.axis_base, float(est.score)))
        return out


def make(
    scene: Scene,
    width: int,
    height: int,
    segmenter: str = "auto",
    seed: int = 0,
    shadows: bool = False,
) -> tuple[D435Camera, PerceptionPerceiver]:
    if segmenter not in ("auto", "yolo", "gt"):
        raise ValueError(f"segmenter {segmenter!r} unknown; expected auto, yolo or gt")
    camera = D435Camera(scene, width, height, seed, shadows)
    seg = None
    name = segmenter
    if segmenter in ("auto", "yolo"):
        try:
            seg = YoloSegmenter()
            name = "yolo"
        except FileNotFoundError:
            if segmenter == "yolo":
                raise
    if seg is None:
        litter = {n: p.type for n, p in zip(scene.litter_names, scene.cfg.litter, strict=True)}
        seg = GroundTruthSegmenter(scene.model, litter, camera.segmentation)
        name = "gt"
    return camera, PerceptionPerceiver(Perception(seg), name)
