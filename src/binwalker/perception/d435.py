"""A simulated Intel RealSense D435: aligned RGB + depth from the onboard camera, with noise.

Frames: `camera` is the optical frame (z forward, x right, y down), `world` MuJoCo's world,
`base` the trunk. Depth is Z along the optical axis [m]; 0 marks an invalid pixel, as the
RealSense SDK does.

Depth model (facts.md §3), applied by the pure function `simulate_depth`:
- stereo noise sigma_z = Z^2 * subpixel / (f_depth * baseline): 0.9 mm at 0.5 m, 3.8 mm at 1 m,
  8.5 mm at 1.5 m; half of it spatially correlated (a coarse noise field), half per pixel;
- quantisation to `depth_unit` (1 mm, the SDK's default depth unit);
- invalid (0) pixels in a band at depth discontinuities (stereo occlusion / edge fattening);
- 0 outside [depth_min, depth_max] (0.11 m .. 10 m) and where nothing is hit;
- optional holes and a far bias on clear (transparent) bottles: light passing through the PET.

RGB: `simulate_rgb` adds exposure gain, gamma, Gaussian sensor noise and optional blur.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np

from binwalker.robot import constants as C
from binwalker.robot.camera import R_MJCAM_TO_OPTICAL


@dataclass(frozen=True)
class D435Config:
    """Sensor model parameters. Lengths [m], focal lengths [px]."""

    width: int = 640
    height: int = 480
    depth_min: float = 0.11
    depth_max: float = 10.0
    baseline: float = 0.050
    f_depth: float = 424.0  # depth imager focal length at 848 px width
    subpixel: float = 0.08  # stereo matching error [px]
    correlated_share: float = 0.5  # share of the variance in a spatially correlated field
    depth_unit: float = 0.001
    edge_jump: float = 0.04  # depth step that counts as an edge [m]
    edge_invalid_prob: float = 0.7  # chance that a pixel in the edge band reads 0
    clear_holes: bool = False  # holes and far bias on clear bottles (alpha < 0.9)
    clear_hole_prob: float = 0.35
    clear_bias: float = 0.01  # [m], clear surfaces read this much too far
    noise: bool = True

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size {self.width}x{self.height} must be positive")
        if not 0.0 < self.depth_min < self.depth_max:
            raise ValueError(
                f"depth range [{self.depth_min}, {self.depth_max}] m must satisfy 0 < min < max"
            )

    def sigma_z(self, z: np.ndarray | float) -> np.ndarray | float:
        """Standard deviation of the depth error at depth z [m]."""
        return np.square(z) * self.subpixel / (self.f_depth * self.baseline)


@dataclass(frozen=True)
class RgbdFrame:
    """One aligned RGB-D frame with the camera's intrinsics and pose.

    rgb (H, W, 3) uint8; depth (H, W) float32 [m], 0 = invalid; K (3, 3) [px];
    T_world_cam (4, 4) pose of the optical frame in the world; T_world_base (4, 4) pose of the
    trunk; t: simulation time [s].
    """

    rgb: np.ndarray
    depth: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    T_world_base: np.ndarray
    t: float = 0.0

    @property
    def T_base_cam(self) -> np.ndarray:  # noqa: N802 - the usual symbol
        return invert_transform(self.T_world_base) @ self.T_world_cam


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 rigid transform."""
    R, p = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ p
    return out


def make_transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def intrinsics_from_model(model: mujoco.MjModel, width: int, height: int) -> np.ndarray:
    """K (3, 3) of the onboard camera rendered at width x height (MuJoCo pinhole, square px)."""
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, C.CAMERA_NAME)
    if cam < 0:
        raise KeyError(f"camera {C.CAMERA_NAME!r} not in the model (RobotConfig.with_camera?)")
    f = 0.5 * height / np.tan(np.deg2rad(model.cam_fovy[cam]) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0.0, 0.0, 1.0]])


def camera_pose_world(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """T_world_cam (4, 4): the optical frame (z forward, x right, y down) in the world."""
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, C.CAMERA_NAME)
    R = data.cam_xmat[cam].reshape(3, 3) @ R_MJCAM_TO_OPTICAL
    return make_transform(R, data.cam_xpos[cam].copy())


def base_pose_world(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """T_world_base (4, 4) of the trunk."""
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.BASE_BODY)
    return make_transform(data.xmat[b].reshape(3, 3).copy(), data.xpos[b].copy())


def _edge_band(depth: np.ndarray, jump: float) -> np.ndarray:
    """Pixels next to a depth step larger than `jump` [m] (3x3 max - min)."""
    k = np.ones((3, 3), np.uint8)
    d = depth.astype(np.float32)
    return (cv2.dilate(d, k) - cv2.erode(d, k)) > jump


def simulate_depth(
    depth_true: np.ndarray,
    rng: np.random.Generator,
    cfg: D435Config = D435Config(),
    clear_mask: np.ndarray | None = None,
) -> np.ndarray:
    """D435 depth (H, W) float32 [m], 0 = invalid, from the renderer's ideal depth [m].

    clear_mask (H, W) bool marks clear-bottle pixels; they get holes and a far bias when
    cfg.clear_holes is set.
    """
    z = np.asarray(depth_true, dtype=np.float32)
    if z.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {z.shape}")
    valid = np.isfinite(z) & (z >= cfg.depth_min) & (z <= cfg.depth_max)
    z = np.where(valid, z, 0.0).astype(np.float32)
    out = z.copy()
    if cfg.noise:
        h, w = z.shape
        sigma = cfg.sigma_z(z).astype(np.float32)
        coarse = rng.standard_normal((max(2, h // 16), max(2, w // 16))).astype(np.float32)
        field_ = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR)
        field_ /= max(float(field_.std()), 1e-6)
        fine = rng.standard_normal((h, w)).astype(np.float32)
        a = np.sqrt(cfg.correlated_share)
        b = np.sqrt(1.0 - cfg.correlated_share)
        out = z + sigma * (a * field_ + b * fine)
        if clear_mask is not None and cfg.clear_holes:
            cm = clear_mask & valid
            out[cm] += cfg.clear_bias
            holes = cm & (rng.random(z.shape) < cfg.clear_hole_prob)
            holes = cv2.dilate(holes.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
            valid &= ~(holes & cm)
        band = _edge_band(z, cfg.edge_jump)
        valid &= ~(band & (rng.random(z.shape) < cfg.edge_invalid_prob))
    if cfg.depth_unit > 0:
        out = np.round(out / cfg.depth_unit) * cfg.depth_unit
    out = np.where(valid & (out >= cfg.depth_min) & (out <= cfg.depth_max), out, 0.0)
    return out.astype(np.float32)


def simulate_rgb(rgb: np.ndarray, rng: np.random.Generator, strength: float = 1.0) -> np.ndarray:
    """Colour camera effects on an (H, W, 3) uint8 render: gain, gamma, noise, sometimes blur."""
    img = rgb.astype(np.float32) / 255.0
    gain = 1.0 + strength * rng.uniform(-0.25, 0.25)
    gamma = 1.0 + strength * rng.uniform(-0.2, 0.2)
    img = np.clip(img * gain, 0.0, 1.0) ** gamma
    img += strength * rng.uniform(0.0, 0.03) * rng.standard_normal(img.shape).astype(np.float32)
    out = np.clip(img * 255.0, 0, 255).astype(np.uint8)
    if strength > 0 and rng.random() < 0.25 * strength:
        out = cv2.GaussianBlur(out, (3, 3), rng.uniform(0.5, 1.0))
    return out


@dataclass
class SimulatedD435:
    """Renders aligned RGB + noisy depth from the onboard camera of a compiled scene model.

    Wraps `binwalker.runtime.render.Views` at cfg.width x cfg.height. `capture(data, t)` returns
    an `RgbdFrame`; `segmentation(data)` the geom id per pixel (-1 background), for the
    ground-truth segmenter and dataset labels.
    """

    model: mujoco.MjModel
    cfg: D435Config = field(default_factory=D435Config)
    seed: int = 0
    rgb_effects: float = 0.0  # strength of simulate_rgb (0 = raw render)

    def __post_init__(self) -> None:
        from binwalker.runtime.render import Views

        self.views = Views(self.model, self.cfg.width, self.cfg.height)
        self.rng = np.random.default_rng(self.seed)
        self.K = intrinsics_from_model(self.model, self.cfg.width, self.cfg.height)
        self.clear_geoms = np.zeros(self.model.ngeom + 1, bool)  # index geom id + 1

    def close(self) -> None:
        self.views.close()

    def mark_clear_geoms(self, geom_ids: np.ndarray) -> None:
        """Geoms whose depth gets holes and bias when cfg.clear_holes is on."""
        self.clear_geoms[:] = False
        self.clear_geoms[np.asarray(geom_ids, int) + 1] = True

    def segmentation(self, data: mujoco.MjData) -> np.ndarray:
        return self.views.onboard_segmentation(data)

    def capture(
        self, data: mujoco.MjData, t: float | None = None, seg: np.ndarray | None = None
    ) -> RgbdFrame:
        rgb = self.views.onboard_rgb(data)
        if self.rgb_effects > 0:
            rgb = simulate_rgb(rgb, self.rng, self.rgb_effects)
        depth_true = self.views.onboard_depth(data)
        clear = None
        if self.cfg.clear_holes:
            seg = self.segmentation(data) if seg is None else seg
            clear = self.clear_geoms[seg + 1]
        depth = simulate_depth(depth_true, self.rng, self.cfg, clear)
        return RgbdFrame(
            rgb=rgb,
            depth=depth,
            K=self.K.copy(),
            T_world_cam=camera_pose_world(self.model, data),
            T_world_base=base_pose_world(self.model, data),
            t=float(data.time if t is None else t),
        )
