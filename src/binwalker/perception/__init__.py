"""Perception: simulated D435, segmenters (YOLO-seg via onnxruntime, ground truth), the paper's
pose pipeline (mask -> PCA -> depth along the axis -> 3D axis and centre), temporal filter.

Public API for the mission layer (see `binwalker.perception.pipeline`):
    Perception(segmenter).update(rgb, depth, K, T_base_cam, t, T_world_base) -> [ItemEstimate]
    YoloSegmenter(), GroundTruthSegmenter(model, litter, render_segmentation)
    SimulatedD435(model).capture(data) -> RgbdFrame
"""

from binwalker.perception.d435 import D435Config, RgbdFrame, SimulatedD435
from binwalker.perception.pipeline import Perception, PerceptionConfig
from binwalker.perception.segment import GroundTruthSegmenter, Segmenter
from binwalker.perception.types import CameraEstimate, Detection, ItemEstimate, Rejection
from binwalker.perception.yolo import YoloSegmenter

__all__ = [
    "CameraEstimate",
    "D435Config",
    "Detection",
    "GroundTruthSegmenter",
    "ItemEstimate",
    "Perception",
    "PerceptionConfig",
    "Rejection",
    "RgbdFrame",
    "Segmenter",
    "SimulatedD435",
    "YoloSegmenter",
]
