"""Procedural ground textures (grass, gravel, asphalt, sand, soil, paving) for domain randomisation.

Each generator returns an (S, S, 3) uint8 RGB image; all randomness comes from the given
`numpy.random.Generator`, so a seed reproduces a texture exactly.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

GROUND_KINDS: tuple[str, ...] = ("grass", "gravel", "asphalt", "sand", "soil", "paving")


def value_noise(rng: np.random.Generator, size: int, octaves: tuple[int, ...]) -> np.ndarray:
    """Sum of bicubically upsampled random grids, normalised to [0, 1], shape (size, size)."""
    acc = np.zeros((size, size), np.float32)
    total = 0.0
    for k, cells in enumerate(octaves):
        grid = rng.random((cells, cells)).astype(np.float32)
        # Tile-able: wrap the grid before upsampling and crop the wrapped margin.
        grid = np.pad(grid, 1, mode="wrap")
        up = cv2.resize(grid, (size + 2 * size // cells,) * 2, interpolation=cv2.INTER_CUBIC)
        m = size // cells
        amp = 0.5**k
        acc += amp * up[m : m + size, m : m + size]
        total += amp
    acc /= total
    lo, hi = float(acc.min()), float(acc.max())
    return (acc - lo) / max(hi - lo, 1e-6)


def _tint(base: np.ndarray, rng: np.random.Generator, spread: float) -> np.ndarray:
    return np.clip(base * (1.0 + rng.uniform(-spread, spread, 3)), 0.0, 1.0)


def _compose(shade: np.ndarray, dark: np.ndarray, light: np.ndarray) -> np.ndarray:
    img = dark[None, None, :] * (1.0 - shade[..., None]) + light[None, None, :] * shade[..., None]
    return np.clip(img * 255.0, 0, 255).astype(np.uint8)


def grass(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    dark = _tint(np.array([0.16, 0.30, 0.08]), rng, 0.3)
    light = _tint(np.array([0.42, 0.60, 0.22]), rng, 0.3)
    shade = 0.6 * value_noise(rng, size, (4, 16, 64)) + 0.4 * rng.random((size, size))
    img = _compose(shade.astype(np.float32), dark, light)
    n = size * size // 40
    xs, ys = rng.integers(0, size, n), rng.integers(0, size, n)
    ang = rng.normal(np.pi / 2, 0.5, n)
    ln = rng.uniform(3, 9, n)
    for x, y, a, L in zip(xs, ys, ang, ln, strict=True):
        c = _tint(light if rng.random() < 0.5 else dark, rng, 0.25) * 255
        x2, y2 = int(x + L * np.cos(a)), int(y - L * np.sin(a))
        cv2.line(img, (int(x), int(y)), (x2, y2), c.tolist(), 1)
    if rng.random() < 0.5:  # dry patches
        dry = value_noise(rng, size, (3, 8)) > rng.uniform(0.6, 0.8)
        img[dry] = (0.6 * img[dry] + 0.4 * np.array([150, 130, 80])).astype(np.uint8)
    return img


def gravel(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    base = _tint(np.array([0.35, 0.33, 0.30]), rng, 0.25)
    img = _compose(value_noise(rng, size, (8, 32)) * 0.3, base * 0.7, base)
    n = size * size // 30
    for _ in range(n):
        x, y = rng.integers(0, size, 2)
        r = rng.uniform(1.5, 5.5)
        g = rng.uniform(0.3, 0.8)
        c = np.clip(np.array([g, g * rng.uniform(0.9, 1.0), g * rng.uniform(0.8, 1.0)]), 0, 1)
        axes = (int(r), max(1, int(r * rng.uniform(0.5, 1.0))))
        cv2.ellipse(
            img, (int(x), int(y)), axes, rng.uniform(0, 180), 0, 360, (c * 255).tolist(), -1
        )
    return img


def asphalt(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    g = rng.uniform(0.12, 0.3)
    dark = _tint(np.array([g, g, g * 1.03]), rng, 0.08)
    light = dark * rng.uniform(1.4, 1.9)
    shade = 0.3 * value_noise(rng, size, (4, 16)) + 0.7 * rng.random((size, size))
    img = _compose(shade.astype(np.float32), dark, light)
    specks = rng.random((size, size)) < 0.01
    img[specks] = np.clip(img[specks].astype(int) + 70, 0, 255).astype(np.uint8)
    if rng.random() < 0.4:  # a painted line
        y0 = int(rng.integers(0, size - 20))
        img[y0 : y0 + int(rng.integers(8, 20))] = rng.choice([[230, 230, 220], [230, 200, 40]])
    return img


def sand(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    dark = _tint(np.array([0.62, 0.52, 0.36]), rng, 0.15)
    light = _tint(np.array([0.86, 0.78, 0.60]), rng, 0.1)
    ripples = 0.5 + 0.5 * np.sin(
        np.linspace(0, rng.uniform(10, 40), size)[None, :] + 3 * value_noise(rng, size, (4,))
    )
    shade = 0.3 * ripples + 0.2 * value_noise(rng, size, (8, 32)) + 0.5 * rng.random((size, size))
    return _compose(shade.astype(np.float32), dark, light)


def soil(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    dark = _tint(np.array([0.22, 0.15, 0.09]), rng, 0.25)
    light = _tint(np.array([0.48, 0.36, 0.24]), rng, 0.2)
    shade = 0.6 * value_noise(rng, size, (4, 16, 64)) + 0.4 * rng.random((size, size))
    return _compose(shade.astype(np.float32), dark, light)


def paving(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    base = _tint(np.array([0.6, 0.58, 0.55]), rng, 0.25)
    shade = 0.5 * value_noise(rng, size, (8, 32)) + 0.5 * rng.random((size, size))
    img = _compose(shade.astype(np.float32) * 0.35, base * 0.8, base)
    tiles = int(rng.choice([4, 8]))
    step = size // tiles
    grout = (np.array(base) * 0.5 * 255).tolist()
    for k in range(tiles + 1):
        cv2.line(img, (0, k * step), (size, k * step), grout, 2)
        cv2.line(img, (k * step, 0), (k * step, size), grout, 2)
    return img


GENERATORS: dict[str, Callable[[np.random.Generator, int], np.ndarray]] = {
    "grass": grass,
    "gravel": gravel,
    "asphalt": asphalt,
    "sand": sand,
    "soil": soil,
    "paving": paving,
}


def make_ground_texture(kind: str, rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """An (size, size, 3) uint8 ground texture of `kind` (one of GROUND_KINDS)."""
    if kind not in GENERATORS:
        raise ValueError(f"ground texture {kind!r} unknown; expected one of {GROUND_KINDS}")
    return GENERATORS[kind](rng, size)
