"""Offscreen rendering: third-person views and the onboard camera's RGB, depth and segmentation."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from binwalker.robot import constants as C


class Views:
    """Renders a scene from the onboard D435 and from a camera following the robot.

    Images are numpy arrays: rgb (H, W, 3) uint8, depth (H, W) float32 [m] along the optical
    axis, segmentation (H, W) int32 geom ids (-1 for background).
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480) -> None:
        self.model = model
        self.width, self.height = width, height
        self._rgb = mujoco.Renderer(model, height, width)
        self._depth = mujoco.Renderer(model, height, width)
        self._depth.enable_depth_rendering()
        self._seg = mujoco.Renderer(model, height, width)
        self._seg.enable_segmentation_rendering()
        self.follow = mujoco.MjvCamera()
        self.follow.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.follow.distance, self.follow.azimuth, self.follow.elevation = 2.6, 135.0, -25.0

    def close(self) -> None:
        for r in (self._rgb, self._depth, self._seg):
            r.close()

    def onboard_rgb(self, data: mujoco.MjData) -> np.ndarray:
        self._rgb.update_scene(data, camera=C.CAMERA_NAME)
        return self._rgb.render()

    def onboard_depth(self, data: mujoco.MjData) -> np.ndarray:
        self._depth.update_scene(data, camera=C.CAMERA_NAME)
        return self._depth.render().astype(np.float32)

    def onboard_segmentation(self, data: mujoco.MjData) -> np.ndarray:
        """Geom id per pixel, -1 where nothing is hit."""
        self._seg.update_scene(data, camera=C.CAMERA_NAME)
        seg = self._seg.render()
        ids = seg[..., 0].astype(np.int32)
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def third_person(
        self,
        data: mujoco.MjData,
        distance: float | None = None,
        azimuth: float | None = None,
        elevation: float | None = None,
    ) -> np.ndarray:
        base = data.xpos[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, C.BASE_BODY)]
        self.follow.lookat[:] = base + np.array([0.3, 0.0, 0.0])
        if distance is not None:
            self.follow.distance = distance
        if azimuth is not None:
            self.follow.azimuth = azimuth
        if elevation is not None:
            self.follow.elevation = elevation
        self._rgb.update_scene(data, camera=self.follow)
        return self._rgb.render()


def colorize_depth(depth: np.ndarray, near: float = 0.1, far: float = 3.0) -> np.ndarray:
    """Depth [m] to an RGB image (turbo map); zeros (invalid) shown black."""
    d = np.clip((depth - near) / (far - near), 0.0, 1.0)
    img = cv2.applyColorMap((255 * (1.0 - d)).astype(np.uint8), cv2.COLORMAP_TURBO)
    img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    img[depth <= 0] = 0
    return img


def side_by_side(*images: np.ndarray, height: int = 480) -> np.ndarray:
    """Scale each RGB image to `height` and concatenate horizontally."""
    out = []
    for img in images:
        h, w = img.shape[:2]
        out.append(
            cv2.resize(img, (int(round(w * height / h)), height), interpolation=cv2.INTER_AREA)
        )
    return np.concatenate(out, axis=1)


def save_png(path: str, rgb: np.ndarray) -> None:
    if not cv2.imwrite(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write image to {path!r}")
