"""Run video: the third-person view beside the onboard camera with the detections drawn
(centre dot, principal axis as a line, class label) and the mission state as a caption."""

from __future__ import annotations

from pathlib import Path

import cv2
import imageio.v2 as imageio
import mujoco
import numpy as np

from binwalker.robot import constants as C
from binwalker.robot.camera import R_MJCAM_TO_OPTICAL
from binwalker.runtime.render import decimated_copy
from binwalker.world.scene import Scene


def project(
    p_world: np.ndarray, cam_pos: np.ndarray, R_world_opt: np.ndarray, K: np.ndarray
) -> tuple[int, int] | None:
    """Pixel (u, v) of a world point for a camera at `cam_pos` [m] with optical-frame rotation
    `R_world_opt` and intrinsics K (3, 3) [px]; None behind the camera."""
    p = R_world_opt.T @ (np.asarray(p_world, float) - cam_pos)
    if p[2] <= 1e-3:
        return None
    uvw = K @ p
    return int(round(uvw[0] / uvw[2])), int(round(uvw[1] / uvw[2]))


class VideoRecorder:
    def __init__(
        self, scene: Scene, mission, path: Path, fps: float, size: tuple[int, int]
    ) -> None:
        self.model = scene.model
        self.mission = mission
        self.w, self.h = size
        # one renderer, shadows off: ~5x cheaper than the default on software GL; the robot's
        # meshes simplified for drawing (`decimated_copy`: 135 -> 54 ms a frame, measured)
        drawn = decimated_copy(scene.model)
        self.renderer = mujoco.Renderer(drawn, self.h, self.w)
        # onboard view when no fresh perception frame exists: half size, upscaled (4x cheaper)
        self.small = mujoco.Renderer(drawn, self.h // 2, self.w // 2)
        self.follow = mujoco.MjvCamera()
        self.follow.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.follow.distance, self.follow.azimuth, self.follow.elevation = 3.0, 135.0, -28.0
        self.base_body = scene.index.base_body
        self.cam = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_CAMERA, C.CAMERA_NAME)
        fovy = float(np.deg2rad(scene.model.cam_fovy[self.cam]))
        f = self.h / 2 / np.tan(fovy / 2)
        self.K = np.array([[f, 0, (self.w - 1) / 2], [0, f, (self.h - 1) / 2], [0, 0, 1]])
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        self.writer = imageio.get_writer(
            str(path), fps=fps, codec="libx264", quality=6, macro_block_size=8
        )
        self.frames = 0

    def frame(self, data: mujoco.MjData, loop) -> None:
        self.follow.lookat[:] = data.xpos[self.base_body] + np.array([0.3, 0.0, 0.0])
        third = self._render(data, self.follow)
        onboard = None
        last = loop.last_frame
        if (
            last is not None
            and abs(last.t - data.time) < 0.2
            and getattr(last, "rgb", None) is not None
        ):
            onboard = cv2.resize(last.rgb, (self.w, self.h), interpolation=cv2.INTER_AREA)
        if onboard is None:
            self.small.update_scene(data, camera=C.CAMERA_NAME)
            self.small.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            onboard = cv2.resize(
                self.small.render(), (self.w, self.h), interpolation=cv2.INTER_LINEAR
            )
        onboard = np.ascontiguousarray(onboard)
        R_opt = data.cam_xmat[self.cam].reshape(3, 3) @ R_MJCAM_TO_OPTICAL
        pos = data.cam_xpos[self.cam]
        for tr in self.mission.tracks:
            if data.time - tr.last_seen > 0.5:
                continue
            c = project(tr.p_world, pos, R_opt, self.K)
            if c is None:
                continue
            color = (255, 60, 60) if tr is self.mission.target else (255, 220, 0)
            cv2.circle(onboard, c, 4, color, -1)
            if tr.axis_world is not None:
                a = project(tr.p_world + 0.12 * tr.axis_world, pos, R_opt, self.K)
                b = project(tr.p_world - 0.12 * tr.axis_world, pos, R_opt, self.K)
                if a is not None and b is not None:
                    cv2.line(onboard, a, b, color, 2)
            cv2.putText(
                onboard,
                tr.kind,
                (c[0] + 6, c[1] - 6),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.35,
                color,
                1,
                cv2.LINE_AA,
            )
        img = np.concatenate([third, onboard], axis=1)
        text = f"t={data.time:5.1f}s  {self.mission.state.value}"
        cv2.putText(
            img, text, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA
        )
        self.writer.append_data(img)
        self.frames += 1

    def _render(self, data: mujoco.MjData, camera) -> np.ndarray:
        self.renderer.update_scene(data, camera=camera)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        return self.renderer.render()

    def close(self) -> None:
        self.writer.close()
        self.renderer.close()
        self.small.close()
