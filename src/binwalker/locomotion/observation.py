"""Policy observations (eq. 1-2 of the paper plus what makes them work), batched over N robots.

One frame: base linear velocity (3, base frame), base angular velocity (3, base frame),
projected gravity (3), velocity command vx, vy, wz (3), pose command height offset, pitch (2),
leg joint positions minus default (12), leg joint velocities (12), previous action (12), gait
clock sin/cos (8) = 58 values. The actor sees `history` stacked frames (oldest first) and the six
arm joint positions once. The same functions serve the training env and the deployed policy.
"""

from __future__ import annotations

import numpy as np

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


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) from unit quaternions (N, 4) in w, x, y, z order."""
    w, x, y, z = (quat[:, i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=1,
    )


def roll_pitch_yaw(R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ZYX Euler angles of (N, 3, 3) rotations [rad]; pitch positive nose down."""
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return roll, pitch, yaw


def base_frame_quantities(
    quat: np.ndarray, lin_vel_w: np.ndarray, ang_vel_b: np.ndarray, R: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From the free joint: linear velocity in the base frame, angular velocity (already in the
    base frame in MuJoCo's free-joint qvel) and gravity direction in the base frame, (N, 3).
    `R`, when given, is `quat_to_mat(quat)` already computed."""
    if R is None:
        R = quat_to_mat(quat)
    lin_vel_b = np.einsum("nji,nj->ni", R, lin_vel_w)
    gravity_b = -R[:, 2, :]  # R^T (0, 0, -1)
    return lin_vel_b, ang_vel_b, gravity_b


def proprio_frame(
    lin_vel_b: np.ndarray,
    ang_vel_b: np.ndarray,
    gravity_b: np.ndarray,
    cmd: np.ndarray,
    q_leg_rel: np.ndarray,
    qd_leg: np.ndarray,
    prev_action: np.ndarray,
    clock: np.ndarray,
) -> np.ndarray:
    """One observation frame (N, 58), float32."""
    frame = np.concatenate(
        [lin_vel_b, ang_vel_b, gravity_b, cmd, q_leg_rel, qd_leg, prev_action, clock],
        axis=1,
        dtype=np.float32,
    )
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
