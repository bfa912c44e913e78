"""Temporal stabilisation (paper Sec. III-C): axis sign consistency + exponential smoothing.

The principal axis is only defined up to its sign. `align_sign` flips a new axis to agree with
the previous one; `smooth` blends position and axis exponentially. `canonical_axis` picks a
sign for a first observation (pointing forward, +x, in the frame it is expressed in).
`ItemTracker` associates estimates frame to frame (same class, nearest within a gate) and
applies both; it works in whatever fixed frame the caller uses (world while walking, base
while standing still).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def canonical_axis(axis: np.ndarray) -> np.ndarray:
    """The sign of `axis` with x >= 0 (ties: y >= 0, then z >= 0)."""
    for k in range(3):
        if abs(axis[k]) > 1e-9:
            return axis if axis[k] > 0 else -axis
    return axis


def align_sign(axis: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    """`axis` flipped if needed so that axis . previous >= 0."""
    if previous is None:
        return canonical_axis(axis)
    return -axis if float(axis @ previous) < 0 else axis


def smooth(previous: np.ndarray, new: np.ndarray, alpha: float, unit: bool = False) -> np.ndarray:
    """(1 - alpha) previous + alpha new; re-normalised if `unit` (axes)."""
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"smoothing alpha must be in (0, 1], got {alpha}")
    out = (1.0 - alpha) * previous + alpha * new
    if unit:
        n = float(np.linalg.norm(out))
        out = new if n < 1e-9 else out / n
    return out


@dataclass
class Track:
    """One item followed over frames, in the tracker's frame."""

    track_id: int
    cls: str
    score: float
    p: np.ndarray
    axis: np.ndarray | None
    n_obs: int
    t_last: float


@dataclass
class ItemTracker:
    """Frame-to-frame association and smoothing.

    gate: largest position jump still counted as the same item [m]; alpha: smoothing weight of
    a new observation; timeout: a track unseen this long is dropped [s].
    """

    gate: float = 0.15
    alpha: float = 0.5
    timeout: float = 1.0
    tracks: list[Track] = field(default_factory=list)
    _next_id: int = 0

    def reset(self) -> None:
        self.tracks.clear()

    def update(
        self, obs: list[tuple[str, float, np.ndarray, np.ndarray | None]], t: float
    ) -> list[Track]:
        """obs: (class, score, position (3,), axis (3,) or None) in the tracker's frame at time
        t [s]. Returns the tracks updated by this frame, in the order of `obs`."""
        self.tracks = [tr for tr in self.tracks if t - tr.t_last <= self.timeout]
        free = set(range(len(self.tracks)))
        out: list[Track] = []
        # Greedy association, closest pairs first.
        pairs = []
        for i, (cls, _, p, _) in enumerate(obs):
            for j in free:
                tr = self.tracks[j]
                dist = float(np.linalg.norm(tr.p - p))
                if tr.cls == cls and dist <= self.gate:
                    pairs.append((dist, i, j))
        pairs.sort()
        assigned: dict[int, int] = {}
        used: set[int] = set()
        for _, i, j in pairs:
            if i in assigned or j in used:
                continue
            assigned[i] = j
            used.add(j)
        for i, (cls, score, p, axis) in enumerate(obs):
            if i in assigned:
                tr = self.tracks[assigned[i]]
                tr.p = smooth(tr.p, p, self.alpha)
                if axis is not None:
                    a = align_sign(axis, tr.axis)
                    tr.axis = a if tr.axis is None else smooth(tr.axis, a, self.alpha, unit=True)
                tr.score = (1 - self.alpha) * tr.score + self.alpha * score
                tr.n_obs += 1
                tr.t_last = t
            else:
                a = None if axis is None else align_sign(axis, None)
                tr = Track(self._next_id, cls, score, p.copy(), a, 1, t)
                self._next_id += 1
                self.tracks.append(tr)
            out.append(tr)
        return out
