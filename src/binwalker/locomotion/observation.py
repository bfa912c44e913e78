"""Policy observations (eq. 1-2 of the paper plus what makes them work), batched over N robots.

One frame: base linear velocity (3, base frame), base angular velocity (3, base frame),
projected gravity (3), velocity command vx, vy, wz (3), pose command height offset, pitch (2),
leg joint positions minus default (12), leg joint velocities (12), previous action (12), gait
clock sin/cos (8) = 58 values. The actor sees `history` stacked frames (oldest first) and the six
arm joint positions once. The same functions serve the training env and the deployed policy,
and, written for the Python array API, NumPy arrays and torch tensors alike (the noise and the
history ring are NumPy's).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from array_api_compat import array_namespace

Array = Any  # an array of the Python array API: numpy.ndarray, torch.Tensor, ...

FRAME_DIM = 58
ARM_DIM = 6
# Per-channel noise std of one frame (scaled by Randomization.obs_noise).
_NOISE = np.concatenate(
    [
        np.full(3, 0.05),
        np.full(3, 0.1),
        np.full(3, 0.03),
        np.zeros(5),
        np.full(12, 0.01),
        np.full(12, 0.5),
        np.zeros(12),
        np.zeros(8),
    ]
).astype(np.float32)


def actor_obs_dim(history: int) -> int:
    return history * FRAME_DIM + ARM_DIM


def quat_to_mat(quat: Array) -> Array:
    """Rotation matrices (N, 3, 3) from unit quaternions (N, 4) in w, x, y, z order."""
    xp = array_namespace(quat)
    w, x, y, z = (quat[:, i] for i in range(4))
    return xp.stack(
        [
            xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            xp.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            xp.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


def roll_pitch_yaw(R: Array) -> tuple[Array, Array, Array]:
    """ZYX Euler angles of (N, 3, 3) rotations [rad]; pitch positive nose down."""
    xp = array_namespace(R)
    pitch = -xp.asin(xp.clip(R[:, 2, 0], -1.0, 1.0))
    roll = xp.atan2(R[:, 2, 1], R[:, 2, 2])
    yaw = xp.atan2(R[:, 1, 0], R[:, 0, 0])
    return roll, pitch, yaw


def base_frame_quantities(
    quat: Array, lin_vel_w: Array, ang_vel_b: Array, R: Array | None = None
) -> tuple[Array, Array, Array]:
    """From the free joint: linear velocity in the base frame, angular velocity (already in the
    base frame in MuJoCo's free-joint qvel) and gravity direction in the base frame, (N, 3).
    `R`, when given, is `quat_to_mat(quat)` already computed."""
    if R is None:
        R = quat_to_mat(quat)
    xp = array_namespace(R)
    lin_vel_b = xp.sum(R * lin_vel_w[:, :, None], axis=1)  # R^T v
    gravity_b = -R[:, 2, :]  # R^T (0, 0, -1)
    return lin_vel_b, ang_vel_b, gravity_b


def proprio_frame(
    lin_vel_b: Array,
    ang_vel_b: Array,
    gravity_b: Array,
    cmd: Array,
    q_leg_rel: Array,
    qd_leg: Array,
    prev_action: Array,
    clock: Array,
) -> Array:
    """One observation frame (N, 58), float32."""
    parts = [lin_vel_b, ang_vel_b, gravity_b, cmd, q_leg_rel, qd_leg, prev_action, clock]
    xp = array_namespace(*parts)
    frame = xp.concat([xp.astype(a, xp.float32) for a in parts], axis=1)
    if frame.shape[1] != FRAME_DIM:
        raise ValueError(f"observation frame has {frame.shape[1]} values, expected {FRAME_DIM}")
    return frame


def add_noise(frame: np.ndarray, scale: float, rng: np.random.Generator) -> np.ndarray:
    if scale <= 0.0:
        return frame
    return frame + (rng.standard_normal(frame.shape).astype(np.float32) * (_NOISE * scale))


class FrameHistory:
    """Ring of the last `history` frames per robot; `stacked()` is (N, history * 58)."""

    def __init__(self, num: int, history: int) -> None:
        self.frames = np.zeros((num, history, FRAME_DIM), dtype=np.float32)

    def reset(self, ids: np.ndarray, frame: np.ndarray) -> None:
        """Fill the whole history of robots `ids` with `frame` (len(ids), 58)."""
        self.frames[ids] = frame[:, None, :]

    def push(self, frame: np.ndarray) -> None:
        self.frames[:, :-1] = self.frames[:, 1:]
        self.frames[:, -1] = frame

    def stacked(self) -> np.ndarray:
        return self.frames.reshape(self.frames.shape[0], -1)
