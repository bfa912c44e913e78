"""Training terrain for the rough-ground curriculum: a grid of tiles.

Rows are difficulty levels (row 0 almost flat), columns cycle through types: smooth bumps,
pyramid slopes, small steps, and mixed. Robots spawn at tile centres of their level and move up
a level when they walk far enough without falling, down when they fall.
"""

from __future__ import annotations

import numpy as np

from binwalker.locomotion.config import TerrainCurriculum
from binwalker.world.terrain import Heightfield, _smooth_noise

TILE_TYPES: tuple[str, ...] = ("bumps", "slope", "steps", "mixed")
RESOLUTION = 0.05  # [m]


def _tile(
    kind: str, difficulty: float, cfg: TerrainCurriculum, n: int, rng: np.random.Generator
) -> np.ndarray:
    c = np.linspace(-cfg.tile_size / 2, cfg.tile_size / 2, n)
    X, Y = np.meshgrid(c, c)
    bumps = 0.5 * difficulty * cfg.max_bump * _smooth_noise(rng, n, 0.4 / RESOLUTION)
    if kind == "bumps":
        return bumps
    d = np.maximum(np.abs(X), np.abs(Y))
    if kind == "slope":
        slope = difficulty * cfg.max_slope
        sign = 1.0 if rng.random() < 0.5 else -1.0  # hill or pit
        return sign * np.clip(slope * (cfg.tile_size / 2 - 0.6 - d), 0.0, None) + 0.3 * bumps
    if kind == "steps":
        step = difficulty * cfg.max_step
        rings = np.floor(np.clip(cfg.tile_size / 2 - d, 0, None) / 0.6)
        return step * rings * (1.0 if rng.random() < 0.5 else -1.0)
    return (
        0.5 * bumps
        + _tile("slope", 0.6 * difficulty, cfg, n, rng) * 0.5
        + _tile("steps", 0.5 * difficulty, cfg, n, rng) * 0.5
    )


class TerrainGrid:
    def __init__(self, cfg: TerrainCurriculum, seed: int = 0) -> None:
        self.cfg = cfg
        kinds = tuple(cfg.tile_types)
        unknown = [k for k in kinds if k not in TILE_TYPES]
        if not kinds or unknown:
            raise ValueError(f"terrain.tile_types {list(kinds)}: expected names from {TILE_TYPES}")
        rng = np.random.default_rng(seed + 1000)
        n_tile = int(round(cfg.tile_size / RESOLUTION))
        size = cfg.tile_size * max(cfg.rows, cfg.cols)
        n = int(round(size / RESOLUTION)) + 1
        heights = np.zeros((n, n))
        for r in range(cfg.rows):
            difficulty = r / max(cfg.rows - 1, 1)
            for col in range(cfg.cols):
                kind = kinds[col % len(kinds)]
                tile = _tile(kind, difficulty, cfg, n_tile, rng)
                i0, j0 = r * n_tile, col * n_tile
                heights[i0 : i0 + n_tile, j0 : j0 + n_tile] = tile
        heights -= heights.min()
        self.heightfield = Heightfield(heights, size, RESOLUTION)
        self.size = size

    def tile_centre(self, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        """World (x, y) of tile centres, shape (k, 2)."""
        ts = self.cfg.tile_size
        x = -self.size / 2 + (np.asarray(col) + 0.5) * ts
        y = -self.size / 2 + (np.asarray(row) + 0.5) * ts
        return np.stack([x, y], axis=1)

    def spawn_points(self, level: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        cols = rng.integers(0, self.cfg.cols, len(level))
        return self.tile_centre(level, cols)
