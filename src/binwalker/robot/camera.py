"""The frontal Intel RealSense D435: intrinsics and its mount under the arm base."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from binwalker.robot import constants as C


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the colour-aligned depth stream [px]."""

    width: int = 640
    height: int = 480
    fy: float = 615.0

    @property
    def fx(self) -> float:
        return self.fy  # square pixels

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2.0

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2.0

    @property
    def fovy_deg(self) -> float:
        return float(np.rad2deg(2.0 * np.arctan(self.height / 2.0 / self.fy)))

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the usual symbol
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, width: int, height: int) -> CameraIntrinsics:
        """The same field of view at another resolution."""
        return CameraIntrinsics(width=width, height=height, fy=self.fy * height / self.height)


# Mount on the trunk front under the arm base, pitched down so that the ground from ~0.3 m to
# ~2 m ahead of the camera is in view when the robot stands at its nominal height.
CAMERA_POS_BASE = np.array([0.30, 0.0, -0.005])  # [m]
CAMERA_PITCH = np.deg2rad(30.0)  # down from horizontal [rad]

# MuJoCo cameras look along their -z axis with +y up; the optical frame has z forward, y down.
R_MJCAM_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


def camera_xyaxes(pitch: float) -> list[float]:
    """MuJoCo `xyaxes` of a camera looking along base +x, pitched down by `pitch` [rad]."""
    x_axis = [0.0, -1.0, 0.0]  # image right = base -y
    y_axis = [float(np.sin(pitch)), 0.0, float(np.cos(pitch))]  # image up
    return x_axis + y_axis


def add_d435(trunk: mujoco.MjsBody, intr: CameraIntrinsics) -> None:
    """Add the D435 housing (visual only) and its colour camera to `trunk`."""
    body = trunk.add_body(name=C.CAMERA_BODY, pos=CAMERA_POS_BASE.tolist())
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.0125, 0.045, 0.0125],
        rgba=[0.6, 0.6, 0.62, 1.0],
        contype=0,
        conaffinity=0,
        mass=0.072,
        group=1,
    )
    cam = body.add_camera(name=C.CAMERA_NAME, pos=[0.0135, 0.0, 0.0])
    cam.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    cam.alt.xyaxes = camera_xyaxes(CAMERA_PITCH)
    cam.fovy = intr.fovy_deg
    cam.resolution = [intr.width, intr.height]
