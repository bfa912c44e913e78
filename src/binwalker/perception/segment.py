"""Segmenters: one interface, `segment(rgb) -> list[Detection]` (instance masks, class, score).

- `YoloSegmenter` (binwalker.perception.yolo): the trained YOLO-seg network via onnxruntime.
- `GroundTruthSegmenter`: the simulator's segmentation render (geom ids) of the current state,
  for fast tests and ablations; score 1.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import mujoco
import numpy as np

from binwalker.perception.classes import class_of_litter
from binwalker.perception.types import Detection


class Segmenter(Protocol):
    def segment(self, rgb: np.ndarray) -> list[Detection]:
        """Instances in an (H, W, 3) uint8 frame."""
        ...


def mask_box(mask: np.ndarray) -> np.ndarray:
    """Bounding box (u0, v0, u1, v1) [px] of a non-empty mask (exclusive upper bounds)."""
    v, u = np.nonzero(mask)
    return np.array([u.min(), v.min(), u.max() + 1, v.max() + 1], dtype=np.float64)


class GroundTruthSegmenter:
    """Instance masks from the segmentation render.

    render_segmentation: returns the (H, W) geom-id image (-1 background) of the current
    simulator state, e.g. `SimulatedD435.segmentation` bound to its MjData.
    litter: body name -> litter type (e.g. `zip(scene.litter_names, [p.type for p in
    scene.cfg.litter])`). min_pixels: smaller visible parts are not reported.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        litter: dict[str, str],
        render_segmentation: Callable[[], np.ndarray],
        min_pixels: int = 40,
    ) -> None:
        self.render_segmentation = render_segmentation
        self.min_pixels = min_pixels
        self.classes: list[str] = []
        self.geom_to_instance = np.zeros(model.ngeom + 1, np.int32)  # geom id + 1 -> k + 1
        for k, (name, kind) in enumerate(litter.items()):
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if body < 0:
                raise KeyError(f"no litter body {name!r} in the model")
            self.geom_to_instance[np.flatnonzero(model.geom_bodyid == body) + 1] = k + 1
            self.classes.append(class_of_litter(kind))

    def segment(self, rgb: np.ndarray | None = None) -> list[Detection]:
        """Detections of the current state; `rgb` is ignored (the render is the truth)."""
        inst = self.geom_to_instance[self.render_segmentation() + 1]
        counts = np.bincount(inst.ravel(), minlength=len(self.classes) + 1)
        dets = []
        for k in np.flatnonzero(counts[1:] >= self.min_pixels):
            mask = inst == k + 1
            dets.append(Detection(self.classes[k], 1.0, mask, mask_box(mask)))
        return dets
