"""Offscreen rendering: third-person views and the onboard camera's RGB, depth and segmentation."""

from __future__ import annotations

import copy

import cv2
import mujoco
import numpy as np

from binwalker.robot import constants as C


def decimated_copy(model: mujoco.MjModel, cells: int = 28, min_faces: int = 1000) -> mujoco.MjModel:
    """A copy of `model` for drawing only, its large meshes simplified by vertex clustering.

    Each mesh with at least `min_faces` triangles has its vertices merged on a grid of `cells`
    cells along its longest side (each cluster drawn at its mean, with its first vertex's
    normal); triangles that collapse are dropped. The robot's visual meshes (127 k triangles)
    made a third-person frame ~4x dearer than an onboard one on software GL. Render with the
    simulation's own MjData: the copy has the same bodies, geoms and sizes.
    """
    out = copy.deepcopy(model)
    for i in range(out.nmesh):
        fa, fn = int(out.mesh_faceadr[i]), int(out.mesh_facenum[i])
        if fn < min_faces:
            continue
        va, vn = int(out.mesh_vertadr[i]), int(out.mesh_vertnum[i])
        v = out.mesh_vert[va : va + vn]
        lo = v.min(axis=0)
        size = float((v.max(axis=0) - lo).max()) / cells
        if size <= 0.0:
            continue
        keys = np.floor((v - lo) / size).astype(np.int64)
        _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
        mean = np.zeros((len(first), 3))
        np.add.at(mean, inv, v)
        mean /= np.bincount(inv, minlength=len(first))[:, None]
        out.mesh_vert[va + first] = mean
        tri = first[inv][out.mesh_face[fa : fa + fn]]  # corners moved to their cluster's vertex
        keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
        _, unique = np.unique(np.sort(tri[keep], axis=1), axis=0, return_index=True)
        rows = np.flatnonzero(keep)[np.sort(unique)]
        k = len(rows)
        out.mesh_face[fa : fa + k] = tri[rows]
        out.mesh_facenormal[fa : fa + k] = out.mesh_facenormal[fa + rows]
        if out.mesh_texcoordnum[i] > 0:
            out.mesh_facetexcoord[fa : fa + k] = out.mesh_facetexcoord[fa + rows]
        out.mesh_facenum[i] = k
    return out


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
