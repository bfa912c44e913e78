"""The observation functions are one code for NumPy arrays and torch tensors."""

from __future__ import annotations

import numpy as np
import pytest

from binwalker.locomotion.observation import (
    FRAME_DIM,
    base_frame_quantities,
    proprio_frame,
    quat_to_mat,
    roll_pitch_yaw,
)

torch = pytest.importorskip("torch")


def test_frame_quantities_and_frame_agree_between_numpy_and_torch() -> None:
    rng = np.random.default_rng(2)
    n = 32
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    v, w = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    R = quat_to_mat(quat)
    assert np.allclose(R @ np.transpose(R, (0, 2, 1)), np.eye(3), atol=1e-12)  # rotations
    R_t = quat_to_mat(torch.from_numpy(quat))
    assert isinstance(R_t, torch.Tensor) and np.allclose(R_t.numpy(), R, atol=1e-14)
    for a, b in zip(roll_pitch_yaw(R), roll_pitch_yaw(R_t), strict=True):
        assert np.allclose(b.numpy(), a, atol=1e-12)
    got_np = base_frame_quantities(quat, v, w)
    got_t = base_frame_quantities(torch.from_numpy(quat), torch.from_numpy(v), torch.from_numpy(w))
    assert np.allclose(got_np[0], np.einsum("nji,nj->ni", R, v), atol=1e-14)  # R^T v
    for a, b in zip(got_np, got_t, strict=True):
        assert np.allclose(b.numpy(), a, atol=1e-12)
    rest = [rng.normal(size=(n, k)) for k in (5, 12, 12, 12, 8)]
    frame = proprio_frame(*got_np, *rest)
    frame_t = proprio_frame(*got_t, *(torch.from_numpy(r) for r in rest))
    assert frame.dtype == np.float32 and frame_t.dtype == torch.float32
    assert frame.shape == (n, FRAME_DIM) and np.array_equal(frame_t.numpy(), frame)
