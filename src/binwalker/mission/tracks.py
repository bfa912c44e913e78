"""Litter tracks in the world frame, built only from perception's detections."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from binwalker.mission.retry import AttemptPlan


class TrackStatus(StrEnum):
    PENDING = "pending"  # seen, not yet handled
    ACTIVE = "active"  # current target
    LOADED = "loaded"  # put into the cabinet (the mission's belief)
    UNLOADED = "unloaded"  # released at the station (the mission's belief)
    FAILED = "failed"  # given up, see `failure`


@dataclass
class Track:
    """One litter item as the robot believes it is: position p_world (3,) [m], unit axis (3,) or
    None, sim times [s] of its first and last sighting and of becoming the target."""

    id: int
    kind: str
    p_world: np.ndarray
    axis_world: np.ndarray | None
    first_seen: float
    last_seen: float
    first_p_world: np.ndarray
    hits: int = 1
    status: TrackStatus = TrackStatus.PENDING
    attempts: int = 0
    repositions: int = 0
    losses: int = 0
    relooks: int = 0  # times the search was sent back to look for it
    failure: str | None = None
    t_targeted: float | None = None
    events: list[str] = field(default_factory=list)
    # retries (`mission.retry`): the plan of the attempt under way, the failed ones, how the
    # last failed, when (a new plan waits for a sighting after that), one record per attempt
    plan: AttemptPlan | None = None
    failed_plans: list[AttemptPlan] = field(default_factory=list)
    last_outcome: str = ""
    t_failed: float | None = None
    attempts_detail: list[dict] = field(default_factory=list)
    # given up for a reason worth one more visit before unloading (`Targets.revisit`)
    revisitable: bool = False
    revisits: int = 0
    attempts_spent: int = 0  # attempts before the revisit (the counters restart for it)

    @property
    def fresh(self) -> bool:
        """Seen since the last failed attempt (or none failed)."""
        return self.t_failed is None or self.last_seen > self.t_failed


def update_tracks(
    tracks: list[Track],
    t: float,
    observations: list[tuple[str, np.ndarray, np.ndarray | None]],
    gate_m: float = 0.3,
    smoothing: float = 0.5,
    duplicate_m: float = 0.12,
) -> list[Track]:
    """Associate world-frame observations (kind, p_world (3,), axis_world (3,) | None) with the
    nearest open track within `gate_m` [m] (ignoring height) and smooth it (exponential, weight
    `smoothing` on the new observation); start a new track otherwise. Returns the tracks that
    were updated or created. Loaded/unloaded tracks are not updated (the item is in the bin).

    One track takes one observation per frame; a second observation within `duplicate_m` of a
    track already updated in this frame is the same item seen twice (two instance masks on one
    bottle) and is dropped: a second track 3 cm from the first would outlive the item, and
    the robot would try to grasp it after the item is already in the cabinet."""
    touched: list[Track] = []
    for kind, p, axis in observations:
        if any(float(np.linalg.norm(tr.p_world[:2] - p[:2])) < duplicate_m for tr in touched):
            continue
        best, best_d = None, gate_m
        for tr in tracks:
            if tr.status in (TrackStatus.LOADED, TrackStatus.UNLOADED) or tr in touched:
                continue
            d = float(np.linalg.norm(tr.p_world[:2] - p[:2]))
            if d < best_d:
                best, best_d = tr, d
        if best is None:
            tr = Track(
                len(tracks), kind, p.copy(), None if axis is None else axis.copy(), t, t, p.copy()
            )
            tracks.append(tr)
            touched.append(tr)
            continue
        best.p_world = (1 - smoothing) * best.p_world + smoothing * p
        if axis is not None:
            a = axis if best.axis_world is None or np.dot(axis, best.axis_world) >= 0 else -axis
            best.axis_world = (
                a
                if best.axis_world is None
                else _unit((1 - smoothing) * best.axis_world + smoothing * a)
            )
        best.last_seen = t
        best.hits += 1
        best.kind = kind
        touched.append(best)
    return touched


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else v
