"""The mission's state machine as data: states, guarded transitions, and a tiny interpreter.

The table `TRANSITIONS` is the whole behaviour's skeleton (paper Sec. III-B): collection
(search -> approach -> IK -> pre-grasp -> grasp -> verify -> litter-loading -> open-gripper ->
rest-pose) and unloading (walk-to-station -> box-reaching -> close-gripper -> box-opening ->
release -> rest-pose), plus the failure paths. Each transition names a guard; guards are pure
predicates over a `Facts` snapshot that the mission controller fills in every tick from what the
robot knows (its detections, its own state, the motion it is executing), never from the
simulator's ground truth. Transitions of a state are tried in table order; the first whose guard
holds fires. `GLOBAL_TRANSITIONS` are tried first from every non-terminal state.

What the mission does on a transition is data too, named actions that the mission controller
binds to its methods: the source state's exit actions (`STATE_ACTIONS`), then the transition's
own (`Transition.actions`), then the target state's entry actions (`actions_on`).

`print(describe())` prints the table with its actions; `to_dot()` gives Graphviz text.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import StrEnum


class State(StrEnum):
    SEARCH = "search"
    APPROACH = "approach"
    IK = "ik"
    REPOSITION = "reposition"
    PRE_GRASP = "pre-grasp"
    GRASP = "grasp"
    VERIFY = "verify"
    RETREAT = "retreat"  # missed grasp: arm back up before retrying
    LITTER_LOADING = "litter-loading"
    OPEN_GRIPPER = "open-gripper"
    REST_POSE = "rest-pose"
    WALK_TO_STATION = "walk-to-station"
    LOCATE_STATION = "locate-station"  # look at a station tag: unload only with a fresh fix
    BOX_REACHING = "box-reaching"
    CLOSE_GRIPPER = "close-gripper"
    BOX_OPENING = "box-opening"
    RELEASE = "release"
    UNLOAD_REST_POSE = "unload-rest-pose"
    STAND_UP = "stand-up"
    DONE = "done"
    ABORTED = "aborted"


TERMINAL: frozenset[State] = frozenset({State.DONE, State.ABORTED})
# the states in which the base walks (the others stand), perception runs, the arm moves
WALK_STATES: frozenset[State] = frozenset(
    {
        State.SEARCH,
        State.APPROACH,
        State.REPOSITION,
        State.WALK_TO_STATION,
        State.LOCATE_STATION,
    }
)
# picking one item, from choosing it as the target to releasing it in the cabinet, in order
PICKING_STATES: tuple[State, ...] = (
    State.APPROACH,
    State.REPOSITION,
    State.IK,
    State.PRE_GRASP,
    State.GRASP,
    State.VERIFY,
    State.RETREAT,
    State.LITTER_LOADING,
    State.OPEN_GRIPPER,
)
PERCEPTION_STATES: frozenset[State] = frozenset(
    {State.SEARCH, State.APPROACH, State.REPOSITION, State.IK, State.RETREAT}
)
ARM_STATES: frozenset[State] = frozenset(
    {
        State.PRE_GRASP,
        State.GRASP,
        State.VERIFY,
        State.RETREAT,
        State.LITTER_LOADING,
        State.OPEN_GRIPPER,
        State.REST_POSE,
        State.BOX_REACHING,
        State.CLOSE_GRIPPER,
        State.BOX_OPENING,
        State.RELEASE,
        State.UNLOAD_REST_POSE,
    }
)


@dataclass(frozen=True)
class Facts:
    """What the mission knows at one tick (all booleans and counts; times in [s] of sim time).

    has_target: a litter item chosen as the current target is known (detected, not yet handled).
    target_visible: the target was seen by perception within the detection-lost timeout.
    in_workspace: the target's estimate lies inside the grasp workspace in the base frame and
    the base has settled.
    ik_ok / ik_failed: the IK for the current target converged / failed (None of both: not run).
    reposition_left: IK repositioning attempts left for this target.
    motion_done: the arm motion (primitive or IK trajectory) of this state is finished.
    holding: the gripper closed on something (gripper joint stopped short of closed).
    attempts_left: grasp attempts left for the current target.
    at_station: the base reached the unloading pose next to the station.
    station_localised: the pose rests on a tag fix taken within `StationConfig.fix_walk_m` of
    walking (always, on the simulator's truth).
    needs_station_fix: walking to the station, within `StationConfig.locate_within_m` of the
    unloading pose, not `station_localised`.
    tag_search_failed: locating the station, every view of its tags tried without a fix.
    unload_wanted: all known items are handled and the search is over, or the operator asked.
    carrying: at least one item was loaded into the cabinet since the last unloading.
    search_exhausted: the search pattern is finished with no further target.
    has_station: the scenario has an unloading station.
    fallen: the base is tilted or low enough to count as fallen.
    can_stand_up: a stand-up controller exists.
    stood_up: the stand-up controller reports the robot upright again.
    stand_up_failed: standing up has taken far longer than its sequences (the robot stays down).
    time_up: the scenario's time limit is reached.
    walk_blocked: no path exists / the walk made no progress for too long.
    motion_failed: the manipulation layer could not produce this state's arm motion (e.g. a
    primitive that does not fit the robot's geometry).
    state_timeout: an arm state has lasted far longer than its motion should (e.g. the base
    never settles for the grasp).
    """

    has_target: bool = False
    target_visible: bool = False
    in_workspace: bool = False
    ik_ok: bool = False
    ik_failed: bool = False
    reposition_left: int = 0
    motion_done: bool = False
    holding: bool = False
    attempts_left: int = 0
    at_station: bool = False
    station_localised: bool = True
    needs_station_fix: bool = False
    tag_search_failed: bool = False
    unload_wanted: bool = False
    carrying: bool = False
    search_exhausted: bool = False
    has_station: bool = False
    fallen: bool = False
    can_stand_up: bool = False
    stood_up: bool = False
    stand_up_failed: bool = False
    time_up: bool = False
    walk_blocked: bool = False
    motion_failed: bool = False
    state_timeout: bool = False


Guard = Callable[[Facts], bool]

# Named guards: the table refers to them by name so that it prints and compares as data.
GUARDS: dict[str, Guard] = {
    "fallen_and_can_stand": lambda f: f.fallen and f.can_stand_up,
    "fallen_and_cannot_stand": lambda f: f.fallen and not f.can_stand_up,
    "time_up": lambda f: f.time_up,
    "motion_failed": lambda f: f.motion_failed,
    "state_timeout": lambda f: f.state_timeout,
    "stood_up": lambda f: f.stood_up,
    "stand_up_failed": lambda f: f.stand_up_failed,
    "has_target": lambda f: f.has_target,
    "go_unload": lambda f: f.unload_wanted and f.carrying and f.has_station,
    "nothing_left": lambda f: f.search_exhausted and not f.has_target,
    "detection_lost": lambda f: not f.target_visible,
    "in_workspace": lambda f: f.in_workspace,
    "walk_blocked": lambda f: f.walk_blocked,
    "ik_ok": lambda f: f.ik_ok,
    "ik_failed_retry": lambda f: f.ik_failed and f.reposition_left > 0,
    "ik_failed_give_up": lambda f: f.ik_failed and f.reposition_left <= 0,
    "motion_done": lambda f: f.motion_done,
    "done_no_attempts_left": lambda f: f.motion_done and f.attempts_left <= 0,
    "holding": lambda f: f.motion_done and f.holding,
    "missed_retry": lambda f: f.motion_done and not f.holding and f.attempts_left > 0,
    "missed_give_up": lambda f: f.motion_done and not f.holding and f.attempts_left <= 0,
    "dropped": lambda f: not f.holding,
    "at_station": lambda f: f.at_station,
    "needs_station_fix": lambda f: f.needs_station_fix,
    "station_localised": lambda f: f.station_localised,
    "tag_search_failed": lambda f: f.tag_search_failed,
    "always": lambda f: True,
}


@dataclass(frozen=True)
class Transition:
    source: State | None  # None: from any non-terminal state
    guard: str  # a key of GUARDS
    target: State
    note: str = ""
    # names of what to do on taking it (after the source's exit actions, before the
    # target's entry actions); the mission controller binds each name to a method
    actions: tuple[str, ...] = ()


@dataclass(frozen=True)
class StateActions:
    """Named actions run on entering and on leaving a state (see `actions_on`)."""

    entry: tuple[str, ...] = ()
    exit: tuple[str, ...] = ()


S = State
ABORT = ("abort",)  # the abort reason is the transition's note
# Tried first, from every non-terminal state (in this order).
GLOBAL_TRANSITIONS: tuple[Transition, ...] = (
    Transition(None, "fallen_and_cannot_stand", S.ABORTED, "robot fallen, no stand-up", ABORT),
    Transition(None, "fallen_and_can_stand", S.STAND_UP, "robot fallen: stand up"),
    Transition(None, "time_up", S.ABORTED, "scenario time limit reached", ABORT),
    Transition(
        None, "motion_failed", S.ABORTED, "an arm motion cannot run", ("abort_motion_failed",)
    ),
    Transition(None, "state_timeout", S.ABORTED, "an arm state took far too long", ABORT),
)

TRANSITIONS: tuple[Transition, ...] = (
    # --- collection --------------------------------------------------------------------------
    Transition(S.SEARCH, "go_unload", S.WALK_TO_STATION, "search done, time short or asked"),
    Transition(S.SEARCH, "has_target", S.APPROACH, "perception reported an item"),
    Transition(S.SEARCH, "nothing_left", S.DONE, "search finished, nothing to unload"),
    Transition(S.APPROACH, "detection_lost", S.SEARCH, "detection lost", ("lose_target",)),
    Transition(
        S.APPROACH,
        "walk_blocked",
        S.SEARCH,
        "cannot walk to the item: skip it",
        ("fail_target_unreachable",),
    ),
    Transition(S.APPROACH, "in_workspace", S.IK, "item inside the grasp workspace"),
    Transition(S.IK, "ik_ok", S.PRE_GRASP, "IK converged: arm + base height/pitch"),
    Transition(S.IK, "ik_failed_retry", S.REPOSITION, "IK infeasible: move the base"),
    Transition(
        S.IK,
        "ik_failed_give_up",
        S.SEARCH,
        "IK infeasible after repositioning",
        ("fail_target_ik",),
    ),
    Transition(S.REPOSITION, "detection_lost", S.SEARCH, "detection lost", ("fail_target_lost",)),
    Transition(S.REPOSITION, "in_workspace", S.IK, "repositioned: retry IK"),
    Transition(
        S.REPOSITION,
        "walk_blocked",
        S.SEARCH,
        "cannot reposition: skip it",
        ("fail_target_no_reposition",),
    ),
    Transition(S.PRE_GRASP, "state_timeout", S.RETREAT, "stuck before the grasp: retry"),
    Transition(S.PRE_GRASP, "motion_done", S.GRASP, "above the item"),
    Transition(S.GRASP, "state_timeout", S.RETREAT, "stuck in the grasp: retry"),
    Transition(S.GRASP, "motion_done", S.VERIFY, "descended and closed"),
    Transition(S.VERIFY, "state_timeout", S.RETREAT, "stuck in the lift: retry"),
    Transition(S.VERIFY, "holding", S.LITTER_LOADING, "gripper closed on the item"),
    Transition(S.VERIFY, "missed_retry", S.RETREAT, "missed grasp: retry"),
    Transition(
        S.VERIFY,
        "missed_give_up",
        S.REST_POSE,
        "missed grasp too often: give up",
        ("fail_target_missed",),
    ),
    Transition(
        S.RETREAT,
        "done_no_attempts_left",
        S.SEARCH,
        "no grasp attempts left",
        ("fail_target_timeouts",),
    ),
    Transition(S.RETREAT, "motion_done", S.APPROACH, "arm up: look again and retry"),
    Transition(
        S.LITTER_LOADING, "dropped", S.REST_POSE, "item dropped on the way", ("drop_target",)
    ),
    Transition(S.LITTER_LOADING, "motion_done", S.OPEN_GRIPPER, "item above the cabinet"),
    Transition(S.OPEN_GRIPPER, "motion_done", S.REST_POSE, "item released into the cabinet"),
    Transition(S.REST_POSE, "motion_done", S.SEARCH, "arm in walking pose"),
    # --- unloading ---------------------------------------------------------------------------
    Transition(
        S.WALK_TO_STATION, "walk_blocked", S.ABORTED, "no path to the station", ("abort_blocked",)
    ),
    Transition(
        S.WALK_TO_STATION, "needs_station_fix", S.LOCATE_STATION, "no fresh tag fix: look at one"
    ),
    Transition(S.WALK_TO_STATION, "at_station", S.BOX_REACHING, "beside the station"),
    Transition(
        S.LOCATE_STATION,
        "walk_blocked",
        S.ABORTED,
        "no path to a view of the station's tags",
        ("abort_blocked",),
    ),
    Transition(
        S.LOCATE_STATION, "station_localised", S.WALK_TO_STATION, "tag fix: walk on to unload"
    ),
    Transition(
        S.LOCATE_STATION,
        "tag_search_failed",
        S.ABORTED,
        "station tags not seen: not unloading blind",
        ABORT,
    ),
    Transition(S.BOX_REACHING, "motion_done", S.CLOSE_GRIPPER, "jaws around the handle"),
    Transition(S.CLOSE_GRIPPER, "motion_done", S.BOX_OPENING, "handle gripped"),
    Transition(S.BOX_OPENING, "motion_done", S.RELEASE, "handle lifted: door open"),
    Transition(S.RELEASE, "motion_done", S.UNLOAD_REST_POSE, "litter out, handle back down"),
    Transition(S.UNLOAD_REST_POSE, "motion_done", S.SEARCH, "arm in walking pose"),
    # --- recovery ----------------------------------------------------------------------------
    Transition(S.STAND_UP, "stood_up", S.SEARCH, "upright again"),
    Transition(S.STAND_UP, "stand_up_failed", S.ABORTED, "robot fallen, could not stand up", ABORT),
)

# What entering and leaving each state does (states not listed: nothing).
STATE_ACTIONS: dict[State, StateActions] = {
    S.SEARCH: StateActions(entry=("forget_target", "end_grasp_session", "clear_walk_goal")),
    S.APPROACH: StateActions(entry=("activate_target", "plan_approach")),
    S.IK: StateActions(entry=("start_grasp_session",)),
    S.REPOSITION: StateActions(entry=("count_reposition", "plan_reposition")),
    S.PRE_GRASP: StateActions(entry=("count_attempt",)),
    S.RETREAT: StateActions(entry=("end_grasp_session", "open_and_rest_arm")),
    S.OPEN_GRIPPER: StateActions(exit=("load_target",)),
    S.REST_POSE: StateActions(entry=("rest_arm_after_loading",)),
    S.WALK_TO_STATION: StateActions(entry=("plan_station_walk",)),
    S.LOCATE_STATION: StateActions(entry=("plan_tag_view",)),
    S.BOX_REACHING: StateActions(entry=("start_box_reaching",)),
    S.CLOSE_GRIPPER: StateActions(entry=("start_close_gripper",)),
    S.BOX_OPENING: StateActions(entry=("start_box_opening",)),
    S.RELEASE: StateActions(entry=("start_release",)),
    S.UNLOAD_REST_POSE: StateActions(entry=("mark_unloaded", "rest_arm")),
    S.STAND_UP: StateActions(
        entry=("release_target_fell", "end_grasp_session", "rest_arm", "search_around_fall")
    ),
    S.DONE: StateActions(entry=("fail_open_tracks",)),
    S.ABORTED: StateActions(entry=("fail_open_tracks",)),
}


def state_actions(state: State) -> StateActions:
    """The entry and exit actions of `state` (none for a state not in `STATE_ACTIONS`)."""
    return STATE_ACTIONS.get(state, StateActions())


def actions_on(t: Transition) -> tuple[str, ...]:
    """What taking `t` does, in order: the exit actions of its source, its own actions, the
    entry actions of its target."""
    exit_ = state_actions(t.source).exit if t.source is not None else ()
    return (*exit_, *t.actions, *state_actions(t.target).entry)


def action_names() -> frozenset[str]:
    """Every action named in the table (transitions and states)."""
    names = {a for t in (*GLOBAL_TRANSITIONS, *TRANSITIONS) for a in t.actions}
    for acts in STATE_ACTIONS.values():
        names.update(acts.entry)
        names.update(acts.exit)
    return frozenset(names)


def transitions_from(state: State) -> list[Transition]:
    """Transitions tried from `state`, in order: the global ones first, then the state's own.

    Global rows are returned with `source` set to `state`; STAND_UP does not re-enter itself.
    """
    if state in TERMINAL:
        return []
    own = [t for t in TRANSITIONS if t.source == state]
    own_guards = {t.guard for t in own}
    out = [
        replace(t, source=state)
        for t in GLOBAL_TRANSITIONS
        if not (state == S.STAND_UP and t.target == S.STAND_UP) and t.guard not in own_guards
    ]
    out.extend(own)
    return out


def next_state(state: State, facts: Facts) -> Transition | None:
    """The transition that fires from `state` given `facts`, or None (stay)."""
    if state in TERMINAL:
        return None
    for t in transitions_from(state):
        if GUARDS[t.guard](facts):
            return t
    return None


def validate_table() -> list[str]:
    """Problems with the table (unknown guards, unreachable or dead-end states); [] if none."""
    problems = []
    for t in (*GLOBAL_TRANSITIONS, *TRANSITIONS):
        if t.guard not in GUARDS:
            src = t.source.value if t.source is not None else "*"
            problems.append(f"{src}->{t.target.value}: unknown guard {t.guard!r}")
    reachable = {S.SEARCH}
    frontier = [S.SEARCH]
    while frontier:
        s = frontier.pop()
        for t in transitions_from(s):
            if t.target not in reachable:
                reachable.add(t.target)
                frontier.append(t.target)
    for s in State:
        if s not in reachable:
            problems.append(f"state {s.value} unreachable from search")
        if s not in TERMINAL and not any(t.source == s for t in TRANSITIONS):
            problems.append(f"state {s.value} has no own way out")
    return problems


def _do(actions: tuple[str, ...]) -> str:
    return f"  do: {', '.join(actions)}" if actions else ""


def describe() -> str:
    """The table as aligned text, one transition per line with the actions it runs, then
    each state's entry and exit actions."""
    lines = ["from any state (checked first):"]
    for t in GLOBAL_TRANSITIONS:
        lines.append(f"  * --[{t.guard}]--> {t.target.value}   # {t.note}{_do(t.actions)}")
    lines.append("transitions (first matching guard fires):")
    width = max(len(s.value) for s in State)
    for t in TRANSITIONS:
        src = t.source.value if t.source is not None else "*"
        lines.append(
            f"  {src:<{width}} --[{t.guard}]--> {t.target.value}   # {t.note}{_do(t.actions)}"
        )
    lines.append("state actions (on a transition: exit, the transition's own, then entry):")
    for s in State:
        acts = state_actions(s)
        if acts.entry:
            lines.append(f"  {s.value:<{width}} entry: {', '.join(acts.entry)}")
        if acts.exit:
            lines.append(f"  {s.value:<{width}} exit:  {', '.join(acts.exit)}")
    return "\n".join(lines)


def _edge_label(t: Transition) -> str:
    return t.guard + (f" / {', '.join(t.actions)}" if t.actions else "")


def to_dot() -> str:
    """Graphviz text of the state machine: states labelled with their entry and exit
    actions, transitions with their guard and actions."""
    rows = ["digraph mission {", "  rankdir=LR;"]
    for s in State:
        acts = state_actions(s)
        label = s.value
        if acts.entry:
            label += "\\nentry: " + ", ".join(acts.entry)
        if acts.exit:
            label += "\\nexit: " + ", ".join(acts.exit)
        rows.append(f'  "{s.value}" [label="{label}"];')
    for t in TRANSITIONS:
        src = t.source.value if t.source is not None else "*"
        rows.append(f'  "{src}" -> "{t.target.value}" [label="{_edge_label(t)}"];')
    for t in GLOBAL_TRANSITIONS:
        rows.append(f'  "*" -> "{t.target.value}" [label="{_edge_label(t)}", style=dashed];')
    rows.append("}")
    return "\n".join(rows)
