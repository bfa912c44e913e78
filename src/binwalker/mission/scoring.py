"""Scoring a run against the simulator's ground truth (evaluation only; the mission never sees
this): which items entered the cabinet and when, which ended in the station, falls.

An item counts as `collected` once its centre is inside the cabinet's storage box, and as
`unloaded` when it rests inside the station's box at the end. An item's cycle time is from the
moment the mission chose it as its target (walking to it after detecting it) to the moment it
entered the cabinet [s of sim time]. An item placed outside the area to clean (`in_area`
false) is not looked for: the benchmark's rates leave it out (`items_outside_area`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from binwalker.mission.area import Area
from binwalker.mission.state_machine import PICKING_STATES
from binwalker.robot import constants as C
from binwalker.world.litter import litter_ground_truth
from binwalker.world.scene import STATION_INSIDE_SITE, Scene


def _inside_box_site(model: mujoco.MjModel, data: mujoco.MjData, site: int, p: np.ndarray) -> bool:
    c = data.site_xpos[site]
    R = data.site_xmat[site].reshape(3, 3)
    local = R.T @ (p - c)
    return bool(np.all(np.abs(local) <= model.site_size[site] + 1e-3))


@dataclass
class ItemTruth:
    name: str
    kind: str
    p0_world: np.ndarray
    t_in_cabinet: float | None = None
    in_cabinet_now: bool = False
    in_station: bool = False
    t_left_cabinet: float | None = None  # last time it left the cabinet
    p_now: np.ndarray | None = None


REARM_S = 2.0  # [s] upright this long before a new fall counts


class Scorer:
    """Observer for the runtime loop: call `observe(t, data)` at ~10 Hz."""

    def __init__(self, scene: Scene, data: mujoco.MjData) -> None:
        self.model = scene.model
        self.cabinet_site = mujoco.mj_name2id(
            self.model, mujoco.mjtObj.mjOBJ_SITE, C.CABINET_INSIDE_SITE
        )
        self.station_site = mujoco.mj_name2id(
            self.model, mujoco.mjtObj.mjOBJ_SITE, STATION_INSIDE_SITE
        )
        self.items = []
        for name, placement in zip(scene.litter_names, scene.cfg.litter, strict=True):
            gt = litter_ground_truth(self.model, data, name, placement.type)
            self.items.append(ItemTruth(name, placement.type, gt.pos_world.copy()))
        self.idx = scene.index
        self.falls = 0
        self._fallen = False
        self._t_down = -math.inf  # last time the base counted as fallen
        self.ground = scene.ground_height

    def observe(self, t: float, data: mujoco.MjData) -> None:
        for it in self.items:
            p = litter_ground_truth(self.model, data, it.name, it.kind).pos_world
            inside = self.cabinet_site >= 0 and _inside_box_site(
                self.model, data, self.cabinet_site, p
            )
            if inside and it.t_in_cabinet is None:
                it.t_in_cabinet = t
            if it.in_cabinet_now and not inside:
                it.t_left_cabinet = t
            it.in_cabinet_now = inside
            it.p_now = p.copy()
            it.in_station = self.station_site >= 0 and _inside_box_site(
                self.model, data, self.station_site, p
            )
        base = data.qpos[self.idx.base_qpos[:3]]
        quat = data.qpos[self.idx.base_qpos[3:]]
        z_axis_z = 1.0 - 2.0 * (quat[1] ** 2 + quat[2] ** 2)
        fallen = z_axis_z < math.cos(0.9) or base[2] - self.ground(base[0], base[1]) < 0.17
        # One fall per time down: the base must have stood for `REARM_S` before falling again
        # counts. A stand-up sequence lifts the base across the fall thresholds and back
        # several times (hard_09: 10 counted for 4 falls).
        if fallen and not self._fallen and t - self._t_down >= REARM_S:
            self.falls += 1
        if fallen:
            self._t_down = t
        self._fallen = fallen


@dataclass
class ItemReport:
    """One true item's outcome. attempts: grasp attempts on its track, a revisit's included;
    revisited: it was given up and visited once more before unloading; attempts_detail: one
    record per attempt (IK failures included): start time `t` [s], its plan (`mode`,
    `wrist_yaw_deg` from the planned grasp orientation, `standoff_m`, `approach_heading_deg`,
    `ground_z_m` under the item), `revisit` and `outcome` (see `mission.retry.OUTCOMES`)."""

    type: str
    collected: bool
    unloaded: bool
    attempts: int
    cycle_time_s: float | None
    failure: str | None
    detected: bool
    in_area: bool = True  # placed inside the area to clean
    revisited: bool = False
    attempts_detail: list[dict] = field(default_factory=list)


def item_reports(
    scorer: Scorer, tracks, has_station: bool, match_m: float = 0.35, area: Area | None = None
) -> list[ItemReport]:
    """One report per true item; the mission's track for it is the one whose first estimate lies
    within `match_m` [m] of the item's start position (nearest first). `in_area`: the start
    position lies inside `area` (None: every item does)."""
    used: set[int] = set()
    out = []
    for it in scorer.items:
        best, best_d = None, match_m
        for tr in tracks:
            if tr.id in used:
                continue
            d = float(np.linalg.norm(tr.first_p_world[:2] - it.p0_world[:2]))
            if d < best_d:
                best, best_d = tr, d
        if best is not None:
            used.add(best.id)
        collected = it.t_in_cabinet is not None
        unloaded = it.in_station
        cycle = None
        if collected and best is not None and best.t_targeted is not None:
            cycle = round(it.t_in_cabinet - best.t_targeted, 3)
            if cycle < 0:  # the matched track was targeted after the item was in: not its own
                cycle = None
        failure = None
        if not collected:  # an item collected with no track of its own still succeeded
            failure = "never detected" if best is None else (best.failure or "not collected")
        elif has_station and not unloaded:
            # collected: what matters is where it is now (a track's grasp failure may belong
            # to a later sighting of another item)
            failure = "still in the cabinet" if it.in_cabinet_now else _lost(it)
        inside = area is None or bool(area.contains(it.p0_world[0], it.p0_world[1]))
        if not collected and not inside:
            failure = "outside the area: not looked for"
        out.append(
            ItemReport(
                type=it.kind,
                collected=collected,
                unloaded=unloaded,
                attempts=0 if best is None else best.attempts + best.attempts_spent,
                cycle_time_s=cycle,
                failure=failure,
                detected=best is not None,
                in_area=inside,
                revisited=best is not None and best.revisits > 0,
                attempts_detail=[] if best is None else [dict(a) for a in best.attempts_detail],
            )
        )
    return out


def _lost(it: ItemTruth) -> str:
    """Where a collected item that is neither in the cabinet nor in the station went."""
    where = ""
    if it.p_now is not None:
        where = f", rests at ({it.p_now[0]:.2f}, {it.p_now[1]:.2f}, {it.p_now[2]:.2f}) m"
    when = "" if it.t_left_cabinet is None else f" at t={it.t_left_cabinet:.1f} s"
    return f"lost after collection: left the cabinet{when}{where}"


def as_dicts(items: list[ItemReport]) -> list[dict]:
    return [asdict(i) for i in items]


# the states of picking an item, from choosing it as the target to releasing it in the cabinet
CYCLE_PHASES = tuple(s.value for s in PICKING_STATES)


def cycle_phases(
    transitions: list[dict[str, Any]], t_end: float, collected: int
) -> dict[str, float] | None:
    """Where the picking time goes: the time [s] the run spent in each of `CYCLE_PHASES`
    (attempts on items it never collected included) per item collected, from the report's
    `transitions` (each `t`, `to`) and the run's end `t_end` [s]; None when none was."""
    if collected <= 0:
        return None
    spent = dict.fromkeys(CYCLE_PHASES, 0.0)
    for cur, nxt in zip(transitions, [*transitions[1:], None], strict=True):
        if cur["to"] in spent:
            spent[cur["to"]] += (t_end if nxt is None else nxt["t"]) - cur["t"]
    return {k: round(v / collected, 2) for k, v in spent.items()}
