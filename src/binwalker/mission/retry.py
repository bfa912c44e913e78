"""Grasp retries that change something: the plan of one attempt (`AttemptPlan`) and the rule
that chooses the next plan after a failure (`next_plan`), from a fresh observation of the item.

A plan is what the robot chooses for an attempt: the grasp mode (`axis`: the jaws close across
the item's axis; `centroid`: about the centre at the arm's natural wrist orientation), a turn
of the wrist from the planned grasp orientation, the stand-off (the item that far ahead of the
base centre) and the side the base approaches from (its heading when facing the item); with
what it was derived from: the item's position and the ground height under it. `next_plan`
only returns a plan whose choices differ from those of every failed plan on the item
(`differs_from_all`): a miss followed by an unchanged attempt cannot happen.

Pure functions and frozen data; angles [rad] in the world frame, lengths [m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import product

MODES = ("axis", "centroid")
# how an attempt ended, in the report's `attempts_detail`
OUTCOMES = ("held", "missed", "dropped", "timeout", "ik_failed", "fell", "aborted")
# below these, two choices count as the same
WRIST_YAW_TOL = math.radians(5.0)
STANDOFF_TOL = 0.01
HEADING_TOL = math.radians(20.0)
WRIST_STEP = math.radians(30.0)  # the wrist's turn either way from the previous plan
STANDOFF_STEP = 0.07  # nearer / farther than nominal [m]
# [m] depth's ground estimate this close to the map's: the map's is used; farther than
# GROUND_MAX_DEV from it: not an item lying on the ground (stood on end, seen in the jaws)
FLAT_TOL = 0.025
GROUND_MAX_DEV = 0.08
SIDE_MIN_TURN = math.radians(60.0)  # another side of the item: the heading turned this much


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True)
class AttemptPlan:
    """One grasp attempt's choices and what they were derived from.

    mode: "axis" or "centroid"; wrist_yaw: turn of the jaws from the planned grasp orientation
    [rad]; standoff: the item this far ahead of the base centre at the grasp [m];
    approach_heading: the base's heading facing the item [rad, world]; item: the observed item
    centre (x, y, z) [m, world]; ground_z: ground height under the item [m, world].
    """

    mode: str
    wrist_yaw: float
    standoff: float
    approach_heading: float
    item: tuple[float, float, float]
    ground_z: float

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        nums = (self.wrist_yaw, self.standoff, self.approach_heading, self.ground_z, *self.item)
        if len(self.item) != 3 or not all(math.isfinite(v) for v in nums):
            raise ValueError(f"an attempt plan needs finite numbers, got {self!r}")
        if self.standoff <= 0.0:
            raise ValueError(f"standoff must be > 0 m, got {self.standoff}")


def same_choices(a: AttemptPlan, b: AttemptPlan) -> bool:
    """Whether `a` and `b` choose the same mode, wrist turn, stand-off and heading (within
    the tolerances); the item and ground they were derived from do not count."""
    return (
        a.mode == b.mode
        and abs(wrap(a.wrist_yaw - b.wrist_yaw)) < WRIST_YAW_TOL
        and abs(a.standoff - b.standoff) < STANDOFF_TOL
        and abs(wrap(a.approach_heading - b.approach_heading)) < HEADING_TOL
    )


def differs_from_all(plan: AttemptPlan, failed: Sequence[AttemptPlan]) -> bool:
    """`plan` differs from every plan in `failed` in at least one choice."""
    return not any(same_choices(plan, f) for f in failed)


@dataclass(frozen=True)
class Observation:
    """What a (fresh) perception update says about the item: seen at `t` [s], centre `item`
    (x, y, z) [m, world], `ground_z` under it [m], whether an axis grasp is possible
    (`has_axis`: the type has an axis and perception reported one) and the bearing from the
    robot to the item [rad]."""

    t: float
    item: tuple[float, float, float]
    ground_z: float
    has_axis: bool
    bearing: float


def ground_under_item(item_z: float, rest_height: float, map_ground_z: float) -> float:
    """The ground height under an item [m] from depth: its estimated centre height less its
    resting half-height; the prior map's ground `map_ground_z` where the two agree within
    `FLAT_TOL` (depth's centre estimate is noisier than a known flat floor) or differ by more
    than `GROUND_MAX_DEV` (the estimate is not of an item lying on the ground)."""
    depth = item_z - rest_height
    dev = abs(depth - map_ground_z)
    return depth if FLAT_TOL < dev <= GROUND_MAX_DEV else map_ground_z


@dataclass(frozen=True)
class Limits:
    """Where the choices may go: the nominal stand-off and its range [m]; the headings from
    which the item can be approached clear of the map [rad] (nearest-first is not assumed)."""

    standoff: float
    standoff_range: tuple[float, float]
    free_headings: tuple[float, ...] = ()


def first_plan(obs: Observation, limits: Limits) -> AttemptPlan:
    """The plan of a first attempt: an axis grasp where possible, the planned wrist
    orientation, the nominal stand-off, approaching from where the robot is."""
    mode = "axis" if obs.has_axis else "centroid"
    return AttemptPlan(mode, 0.0, limits.standoff, wrap(obs.bearing), obs.item, obs.ground_z)


def _wrist_options(last: AttemptPlan) -> list[float]:
    """The opposite jaw orientation, a turn either way, the planned orientation; not the
    last's."""
    turns = (wrap(math.pi), WRIST_STEP, -WRIST_STEP, 0.0)
    return [w for w in turns if abs(wrap(w - last.wrist_yaw)) >= WRIST_YAW_TOL]


def _standoff_options(last: AttemptPlan, limits: Limits) -> list[float]:
    lo, hi = limits.standoff_range
    out = []
    for s in (limits.standoff - STANDOFF_STEP, limits.standoff + STANDOFF_STEP, limits.standoff):
        s = min(max(s, lo), hi)
        if abs(s - last.standoff) >= STANDOFF_TOL and all(abs(s - o) >= 1e-9 for o in out):
            out.append(s)
    return out


def _heading_options(last: AttemptPlan, limits: Limits) -> list[float]:
    """Free headings on other sides of the item (turned at least `SIDE_MIN_TURN` from the
    last), a quarter turn either way first, then the far side."""
    turns = [(h, abs(wrap(h - last.approach_heading))) for h in limits.free_headings]
    other = [(h, d) for h, d in turns if d >= SIDE_MIN_TURN]
    return [h for h, d in sorted(other, key=lambda hd: abs(hd[1] - math.pi / 2))]


def _mode_options(last: AttemptPlan, obs: Observation) -> list[str]:
    modes = list(MODES) if obs.has_axis else ["centroid"]
    return [m for m in modes if m != last.mode]


# which choice to change, by how the last attempt ended: a miss or a drop is the jaws'
# placement on the item (the wrist first); an unreachable grasp or a stuck arm is where the
# base is. The k-th retry starts at the k-th entry (cyclically): the choices alternate
RULE_ORDER = {
    "missed": ("wrist", "standoff", "heading", "mode"),
    "dropped": ("wrist", "mode", "standoff", "heading"),
    "ik_failed": ("standoff", "heading", "wrist", "mode"),
    "timeout": ("standoff", "heading", "wrist", "mode"),
}


def candidates(
    last: AttemptPlan, outcome: str, obs: Observation, limits: Limits, k: int = 1
) -> list[AttemptPlan]:
    """Plans changing one choice of `last`, in the order the rule tries them for `outcome`
    (`RULE_ORDER`, turned by `k`: the k-th retry changes the k-th choice first), then plans
    changing several; all derived from `obs`."""
    base = replace(last, item=obs.item, ground_z=obs.ground_z)
    if not obs.has_axis and base.mode == "axis":
        base = replace(base, mode="centroid")  # no axis seen this time: a centroid grasp
    options = {
        "wrist": [replace(base, wrist_yaw=w) for w in _wrist_options(last)],
        "standoff": [replace(base, standoff=s) for s in _standoff_options(last, limits)],
        "heading": [replace(base, approach_heading=h) for h in _heading_options(last, limits)],
        "mode": [replace(base, mode=m) for m in _mode_options(last, obs)],
    }
    order = RULE_ORDER.get(outcome, RULE_ORDER["missed"])
    turn = (k - 1) % len(order)
    order = order[turn:] + order[:turn]
    if outcome == "ik_failed" and abs(last.wrist_yaw) >= WRIST_YAW_TOL:
        order = ("wrist", *(o for o in order if o != "wrist"))  # a turned wrist out of reach
    out = [base] + [p for key in order for p in options[key]]
    wrists = [last.wrist_yaw, *_wrist_options(last)]
    standoffs = [last.standoff, *_standoff_options(last, limits)]
    headings = [last.approach_heading, *_heading_options(last, limits)]
    modes = [base.mode, *_mode_options(last, obs)]
    for h, s, w, m in product(headings, standoffs, wrists, modes):
        out.append(replace(base, mode=m, wrist_yaw=w, standoff=s, approach_heading=h))
    return out


def next_plan(
    failed: Sequence[AttemptPlan], outcome: str, obs: Observation, limits: Limits
) -> AttemptPlan | None:
    """The next attempt's plan, derived from `obs`: the first plan with no failures, else the
    first candidate (`candidates` of the last failed plan for its `outcome`, the k-th retry
    with k = len(failed)) that differs from every failed plan; None when no choice is left
    untried."""
    if outcome not in OUTCOMES:
        raise ValueError(f"outcome must be one of {OUTCOMES}, got {outcome!r}")
    if not failed:
        return first_plan(obs, limits)
    for plan in candidates(failed[-1], outcome, obs, limits, len(failed)):
        if differs_from_all(plan, failed):
            return plan
    return None
