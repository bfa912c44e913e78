"""Typed results passed between the perception steps and to the mission layer.

Frames: `camera` = optical frame (z forward, x right, y down), `base` = robot trunk, `world`.
Pixels are (u, v) = (column, row). Lengths [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Detection:
    """One instance from a segmenter: class name, confidence in [0, 1], mask (H, W) bool and
    box (4,) [px] as (u0, v0, u1, v1)."""

    cls: str
    score: float
    mask: np.ndarray
    box: np.ndarray


@dataclass(frozen=True)
class MaskPCA:
    """Principal components of mask pixels: centroid (2,) [px], covariance (2, 2) [px^2],
    eigenvalues (2,) descending, axis (2,) unit principal direction, minor (2,) the other one."""

    centroid: np.ndarray
    cov: np.ndarray
    eigvals: np.ndarray
    axis: np.ndarray
    minor: np.ndarray
    n_pixels: int

    @property
    def elongation(self) -> float:
        """sqrt(lambda1 / lambda2): 1 for a disc, ~3 for a 0.5 L bottle seen from the side."""
        return float(np.sqrt(self.eigvals[0] / max(self.eigvals[1], 1e-9)))


@dataclass(frozen=True)
class CameraEstimate:
    """An item in the camera frame: position p_cam (3,) [m], unit axis_cam (3,) or None when
    the item has no clear axis (centroid estimate), and the diagnostics of how it was made."""

    cls: str
    score: float
    p_cam: np.ndarray
    axis_cam: np.ndarray | None
    n_pixels: int
    n_depth_samples: int
    radius: float  # estimated item radius used to move the surface point to the centre [m]
    length: float = 0.0  # extent of the mask's 3D points along the axis [m] (0: not measured)


@dataclass(frozen=True)
class Rejection:
    """A detection that produced no estimate, and why."""

    cls: str
    score: float
    reason: str


@dataclass(frozen=True)
class ItemEstimate:
    """A (temporally stabilised) litter item for the mission layer.

    p_base (3,) [m] and axis_base (3,) unit (or None: no clear axis, grasp at the centroid) in
    the robot base frame at the time of the last frame; p_world / axis_world in the world
    frame when the caller gave the base pose, else None. track_id is stable across frames;
    n_obs counts the frames that updated it; t is the time of the last update [s].
    """

    cls: str
    score: float
    p_base: np.ndarray
    axis_base: np.ndarray | None
    p_world: np.ndarray | None
    axis_world: np.ndarray | None
    track_id: int
    n_obs: int
    t: float
    range_m: float  # distance from the camera [m]
