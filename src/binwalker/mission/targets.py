"""The litter the mission knows of: tracks from detections, the current target, what the
cabinet holds, and how a target ends (loaded, unloaded, failed, or given back to the search).

Tracks live in the world frame; base-frame positions use the base pose at the time given
(`Proprio`). Times are simulated time [s].
"""

from __future__ import annotations

import math

import numpy as np

from binwalker.mission.behaviours import Coverage
from binwalker.mission.config import TrackingConfig
from binwalker.mission.interfaces import ItemEstimate, Proprio
from binwalker.mission.station import Station
from binwalker.mission.tracks import Track, TrackStatus, update_tracks


class Targets:
    """`tracks` (every item seen), `target` (the one being collected, ACTIVE), `carrying` (in
    the cabinet since the last unloading) and `unloaded` (released at the station).

    `coverage` is the search's camera model, used to tell whether the target should be in
    view; `station` keeps detections of litter already in the station box out of the tracks.
    """

    def __init__(self, cfg: TrackingConfig, coverage: Coverage, station: Station) -> None:
        self._cfg, self._coverage, self._station = cfg, coverage, station
        self.tracks: list[Track] = []
        self.target: Track | None = None
        self.carrying: list[Track] = []
        self.unloaded: list[Track] = []
        self.unload_count = 0  # unloadings done
        self._t_look = -math.inf  # since when the current target is being looked for

    # --- perception ----------------------------------------------------------------------------
    def observe(self, pr: Proprio, detections: list[ItemEstimate]) -> None:
        """Detections of a frame captured with the base at `pr`, into the tracks (those
        scoring under `min_score` and those inside the station box are dropped)."""
        obs = []
        for d in detections:
            if d.score < self._cfg.min_score:
                continue
            p = pr.base_to_world(d.p_base)
            if self._station.contains(p):
                continue  # litter already unloaded into the station
            axis = None if d.axis_base is None else pr.R_world_base @ d.axis_base
            obs.append((d.kind, p, axis))
        update_tracks(self.tracks, pr.t, obs, gate_m=self._cfg.gate_m)

    def pick(self, pr: Proprio) -> Track | None:
        """The nearest pending track seen `min_hits` times and within 4 x `detection_lost_s`
        or being revisited, its estimate inside the area to clean (within `area_tolerance_m`;
        None: no candidate)."""
        best, best_d = None, math.inf
        area = self._coverage.area
        for tr in self.tracks:
            if tr.status != TrackStatus.PENDING or tr.hits < self._cfg.min_hits:
                continue
            if not area.contains(tr.p_world[0], tr.p_world[1], self._cfg.area_tolerance_m):
                continue
            if pr.t - tr.last_seen > self._cfg.detection_lost_s * 4 and not tr.revisits:
                continue  # (an item revisited is looked for where it was last seen)
            d = float(np.linalg.norm(tr.p_world[:2] - pr.p_world[:2]))
            if d < best_d:
                best, best_d = tr, d
        return best

    def activate(self, pr: Proprio) -> Track:
        """Make the target (picked now if none) ACTIVE and start looking for it. A target
        chosen from memory (seen up to 4 x detection_lost_s ago) gets a fresh
        `detection_lost_s` to be seen again from now."""
        if self.target is None:
            self.target = self.pick(pr)
        assert self.target is not None
        self.target.status = TrackStatus.ACTIVE
        self._t_look = pr.t
        if self.target.t_targeted is None:
            self.target.t_targeted = pr.t
        return self.target

    def forget(self) -> None:
        """No current target (its track keeps its status)."""
        self.target = None

    def count_attempt(self) -> None:
        """A grasp attempt on the target starts."""
        assert self.target is not None
        self.target.attempts += 1

    def count_reposition(self) -> int:
        """The base moves after an IK failure; returns the target's repositionings so far."""
        assert self.target is not None
        self.target.repositions += 1
        return self.target.repositions

    # --- where the target is -------------------------------------------------------------------
    def in_base(self, pr: Proprio) -> np.ndarray:
        """The target's position (3,) in the base frame at `pr` [m]."""
        assert self.target is not None
        return pr.world_to_base(self.target.p_world)

    def in_workspace(self, pr: Proprio, workspace_x: tuple[float, float], half_y: float) -> bool:
        """The target lies inside the grasp workspace: base x in `workspace_x`, |base y| at
        most `half_y` [m]."""
        if self.target is None:
            return False
        p = self.in_base(pr)
        lo, hi = workspace_x
        return lo <= p[0] <= hi and abs(p[1]) <= half_y

    def expects_to_see(self, pr: Proprio) -> bool:
        """Whether the target lies inside the camera's ground footprint (the coverage model's,
        from 0.15 m nearer: the final servo sees the item at the grasp distance)."""
        if self.target is None:
            return False
        p = pr.world_to_base(self.target.p_world)
        cov = self._coverage
        r = math.hypot(p[0], p[1])
        return cov.r_min - 0.15 <= r <= cov.r_max and abs(math.atan2(p[1], p[0])) <= cov.half_fov

    def keep_looking(self, pr: Proprio) -> None:
        """While the target is outside the camera's view, not seeing it is no sign that it is
        gone (walking round a bench to the item's far side): its look restarts now."""
        if not self.expects_to_see(pr):
            self._t_look = pr.t

    def visible(self, t: float) -> bool:
        """The target was seen, or looked for out of view, within `detection_lost_s` of `t`."""
        tr = self.target
        return tr is not None and t - max(tr.last_seen, self._t_look) <= self._cfg.detection_lost_s

    # --- how a target ends ---------------------------------------------------------------------
    def fail(self, reason: str, revisitable: bool = False) -> None:
        """Give the target up (FAILED, with `reason`); `revisitable`: worth one more visit
        before unloading (`revisit`), unless it had that already."""
        if self.target is not None:
            self.target.status = TrackStatus.FAILED
            self.target.failure = reason
            self.target.events.append(reason)
            self.target.revisitable = revisitable and not self.target.revisits
        self.target = None

    def release(self, reason: str) -> None:
        """Give the target back to the search (it may be chosen again)."""
        if self.target is not None:
            self.target.status = TrackStatus.PENDING
            self.target.events.append(reason)
        self.target = None

    def lose(self, reason: str) -> None:
        """The target was lost from view: back to the search, or failed after `max_losses`."""
        if self.target is None:
            return
        self.target.losses += 1
        if self.target.losses >= self._cfg.max_losses:
            self.fail(reason)
        else:
            self.release(reason)

    def drop(self, max_attempts: int, where: np.ndarray | None = None) -> None:
        """The target fell on the way to the cabinet: its track is moved to `where` (world
        (3,) [m]: the gripper's position when the item was lost, or None: where it was), to
        be looked for there and take the new sightings; it stays open for another attempt
        while fewer than `max_attempts` were made (failed, it would swallow them and the item
        would never be tried again)."""
        if self.target is None:
            return
        if where is not None:
            self.target.p_world = np.asarray(where, float).copy()
        if self.target.attempts < max_attempts:
            self.release("item dropped")
        else:
            self.fail("item dropped", revisitable=True)

    def revisit(self, pr: Proprio) -> Track | None:
        """Reopen the nearest item given up for a reason worth one more visit (`fail`'s
        `revisitable`) and not yet revisited: PENDING again, its attempt, repositioning and
        loss counters restarted, a fresh sighting needed before its next plan. None: none."""
        cands = [t for t in self.tracks if t.status == TrackStatus.FAILED and t.revisitable]
        if not cands:
            return None
        tr = min(cands, key=lambda t: float(np.linalg.norm(t.p_world[:2] - pr.p_world[:2])))
        tr.status, tr.failure, tr.revisitable = TrackStatus.PENDING, None, False
        tr.revisits += 1
        tr.attempts_spent += tr.attempts
        tr.attempts = tr.repositions = tr.losses = 0
        tr.t_failed = pr.t
        tr.events.append("revisit")
        return tr

    def revisit_open(self) -> bool:
        """An item being revisited is still to be handled (pending or the target)."""
        return any(
            t.revisits and t.status in (TrackStatus.PENDING, TrackStatus.ACTIVE)
            for t in self.tracks
        )

    def load(self) -> None:
        """The target is in the cabinet (LOADED)."""
        if self.target is not None:
            self.target.status = TrackStatus.LOADED
            self.target.failure = None
            self.carrying.append(self.target)
            self.target = None

    def unload_all(self) -> None:
        """Everything carried was released at the station (UNLOADED)."""
        for tr in self.carrying:
            tr.status = TrackStatus.UNLOADED
        self.unloaded.extend(self.carrying)
        self.carrying = []
        self.unload_count += 1

    def fail_open(self, reason: str) -> None:
        """The mission ends: the target and every pending track fail with `reason`."""
        if self.target is not None:
            self.fail(reason)
        for tr in self.tracks:
            if tr.status == TrackStatus.PENDING:
                tr.status = TrackStatus.FAILED
                tr.failure = tr.failure or f"not handled: {reason}"
