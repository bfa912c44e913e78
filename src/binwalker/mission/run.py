"""Run one scenario end to end and build its report.

`run_scenario(scenario, RunOptions(...))` builds the scene, connects the subsystems (legs,
manipulation, perception; see `adapters`), drives the mission in the runtime loop on simulated
time until it finishes or the time limit, and scores the outcome against ground truth.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from binwalker.mission.adapters import Subsystems, make_all
from binwalker.mission.controller import MissionConfig, MissionController, map_from_scene
from binwalker.mission.onboard_state import EstimationWatch, make_state
from binwalker.mission.scenario import Scenario
from binwalker.mission.scoring import Scorer, as_dicts, cycle_phases, item_reports
from binwalker.mission.teleop import Operator
from binwalker.runtime.loop import Observer, RuntimeLoop
from binwalker.world.scene import Scene, build_scene

if TYPE_CHECKING:
    from binwalker.mission.observers import Recorders
    from binwalker.viz.trace import RunTrace


@dataclass
class RunOptions:
    """How to run: operator (None = autonomous), outputs, rates and sizes."""

    operator: Operator | None = None
    video: Path | None = None
    video_fps: float = 25.0  # frames per second of simulated time (played at this rate)
    video_size: tuple[int, int] = (1280, 720)  # the whole frame (w, h) [px]
    video_render_every: int = 1  # the third-person view rendered every N frames (faded between)
    rerun_file: Path | None = None  # write a Rerun recording (FILE.rrd)
    rerun_live: str | None = None  # stream to a Rerun viewer: "spawn" or its gRPC URL
    trace: RunTrace | None = None  # filled with the robot's path etc. for the plots
    viewer: bool = False
    key_callback: Callable[[int], None] | None = None
    camera_period_s: float = 0.08  # 12.5 Hz
    perception_size: tuple[int, int] = (320, 240)
    segmenter: str = "auto"
    progress: bool = False
    progress_bar: bool = False  # a bar over simulated time (a terminal on stderr)
    progress_total_s: float | None = None  # the bar's end [s] (None: unknown)
    policy_dir: str | None = None  # locomotion policy folder (default: the shipped one)
    # what the robot knows of its own state: "estimator" (its sensors and state estimator:
    # the policy's velocities and the mission's pose) or "truth" (the simulator's)
    state: str = "estimator"
    mission: MissionConfig = field(default_factory=MissionConfig)
    # injected subsystems or a factory scene -> Subsystems (tests); default: adapters.make_all
    subsystems: Subsystems | Callable[[Scene], Subsystems] | None = None


def mission_config(collect: int | None = None) -> MissionConfig:
    """The mission settings of a run whose search ends once `collect` items are collected
    (0 or None: it searches the whole area)."""
    if collect is not None and collect < 0:
        raise ValueError(f"--collect must be >= 0 (0: search the whole area), got {collect}")
    return MissionConfig.collecting(collect)


def run_scenario(scenario: Scenario, opts: RunOptions | None = None) -> dict[str, Any]:
    """Run `scenario`; returns the report (fields: Mission section of `docs/benchmarks.md`)."""
    opts = opts or RunOptions()
    wall0 = time.perf_counter()
    scene = build_scene(scenario.scene)
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    subs = _subsystems(scene, scenario, opts)
    subs.legs.reset(data)
    mission = _mission(scenario, scene, subs, opts)
    state = make_state(
        scene, data, subs.legs, opts.state, scenario.seed, mission.world.tags, subs.camera
    )
    scorer = Scorer(scene, data)
    observers, recorder = _observers(scene, mission, scorer, opts, subs.perceiver)
    watch = None if state is None else EstimationWatch(state, scene.index.base_qpos)
    if watch is not None:
        observers.append(watch.observer())
    loop = RuntimeLoop(
        scene.model,
        data,
        scene.index,
        subs.legs,
        mission,
        camera=subs.camera,
        perceiver=subs.perceiver,
        camera_period_s=opts.camera_period_s,
        observers=tuple(observers),
        ground_z=scene.ground_height,
        arm_servo=_arm_servo(),
        state=state,
    )
    mission.notes.extend(scenario.warnings)  # what the layout check found questionable
    signal_name = _drive(loop, mission, scenario.time_limit_s, opts, recorder)
    scorer.observe(loop.t, data)
    wall = time.perf_counter() - wall0
    report = build_report(scenario, mission, scorer, loop, wall, opts.video)
    _mark_incomplete(report, loop, signal_name)
    report["segmenter"] = subs.segmenter or None
    report["locomotion"] = type(getattr(subs.legs, "inner", subs.legs)).__name__
    report["stand_ups"] = int(getattr(subs.legs, "stand_ups", 0))
    report["state"] = opts.state
    report["estimation"] = None if watch is None else watch.report(data)
    return report


def _mark_incomplete(report: dict[str, Any], loop: RuntimeLoop, signal_name: str | None) -> None:
    """A run the physics or a signal cut short says so: `final_state` "unstable" or
    "interrupted", and why in `abort_reason` (the items are scored as they stand)."""
    if loop.unstable is not None:
        report["final_state"], report["abort_reason"] = "unstable", loop.unstable
    elif signal_name is not None:
        report["final_state"] = "interrupted"
        report["abort_reason"] = f"interrupted by {signal_name} at t = {loop.t:.2f} s"


def _subsystems(scene: Scene, scenario: Scenario, opts: RunOptions) -> Subsystems:
    """The injected subsystems of `opts`, or the real ones (`adapters.make_all`)."""
    if callable(opts.subsystems):
        return opts.subsystems(scene)
    return opts.subsystems or make_all(
        scene, opts.perception_size, opts.segmenter, scenario.seed, opts.policy_dir
    )


def _mission(
    scenario: Scenario, scene: Scene, subs: Subsystems, opts: RunOptions
) -> MissionController:
    """The run's mission controller, its notes saying what the subsystems cannot do."""
    world = map_from_scene(
        scenario.scene.obstacles,
        scenario.scene.station,
        scenario.scene.robot,
        elevation=scene.heightfield,
        landmarks=scenario.scene.landmarks,
        area=scenario.area,
    )
    perc_note = subs.perception_reason if subs.perceiver is None else ""
    mission = MissionController(
        world,
        subs.manipulator,
        time_limit_s=scenario.time_limit_s,
        can_walk=subs.can_walk,
        walk_reason=subs.walk_reason,
        manipulation_reason=subs.manipulation_reason,
        can_stand_up=subs.can_stand_up,
        operator=opts.operator,
        cfg=_limits_from_policy(opts.mission, subs.legs),
    )
    if perc_note:
        mission.notes.append(f"{perc_note}: search finds nothing")
    if subs.segmenter == "gt":
        mission.notes.append(
            "perception ran with the ground-truth segmenter (simulator masks; positions and axes "
            "from the noisy depth pipeline), not YOLO"
        )
    return mission


def _observers(
    scene: Scene, mission: MissionController, scorer: Scorer, opts: RunOptions, perceiver=None
) -> tuple[list[Observer], Recorders]:
    """The loop's observers (scoring, then the video, the Rerun log, the plots' trace and the
    progress if asked for) and the recorders to close after the run (`observers`)."""
    from binwalker.mission.observers import build_observers

    return build_observers(scene, mission, scorer, opts, perceiver)


def _drive(
    loop: RuntimeLoop,
    mission: MissionController,
    time_limit_s: float,
    opts: RunOptions,
    recorder: Recorders | None,
) -> str | None:
    """Tick the loop until the mission finishes, the time limit, the physics goes unstable or
    a signal arrives, in the viewer if asked for; closes the viewer and the video recorder.
    Returns the name of the signal that ended the run (None: none did)."""
    viewer = None
    if opts.viewer:
        from mujoco import viewer as mj_viewer

        viewer = mj_viewer.launch_passive(loop.model, loop.data, key_callback=opts.key_callback)
    signals = _Interrupts()
    try:
        t_end = time_limit_s + 0.02
        while loop.t < t_end and not mission.finished and not _halted(loop, signals):
            if viewer is None:
                loop.control_tick()
                continue
            if not viewer.is_running():
                mission.notes.append("viewer closed by the operator")
                break
            with viewer.lock():  # the viewer's render thread reads model/data under this lock
                loop.control_tick()
            viewer.sync()
        if not mission.finished and not _halted(loop, signals):  # time limit between ticks
            loop.control_tick()
    finally:
        signals.restore()
        if viewer is not None:
            viewer.close()
        if recorder is not None:
            recorder.close()
    return signals.received


def _halted(loop: RuntimeLoop, signals: _Interrupts) -> bool:
    """The run must end now: the physics went unstable, or SIGINT / SIGTERM arrived."""
    return loop.unstable is not None or signals.received is not None


class _Interrupts:
    """While a run drives the loop, SIGINT (Ctrl-C) and SIGTERM end it at the next control
    tick instead of killing the process, so its report and video are still written. The
    previous handlers come back with `restore()`; outside the main thread nothing is set."""

    def __init__(self) -> None:
        self.received: str | None = None
        self._previous: dict[int, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum: int, frame: Any) -> None:
        self.received = signal.Signals(signum).name

    def restore(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}


def _limits_from_policy(cfg: MissionConfig, legs) -> MissionConfig:
    """Velocity limits at `cfg.commands.limit_fraction` of the command ranges the policy was
    trained on (`cfg.commands.turn_limit_fraction` for turning in place)."""
    from binwalker.mission.planning import VelocityLimits

    ranges = getattr(getattr(legs, "cfg", None), "commands", None)
    if ranges is None:
        return cfg
    c = cfg.commands
    lim = VelocityLimits(
        vx=c.limit_fraction * min(abs(ranges.vx[0]), abs(ranges.vx[1])),
        vy=c.limit_fraction * min(abs(ranges.vy[0]), abs(ranges.vy[1])),
        wz=c.limit_fraction * min(abs(ranges.wz[0]), abs(ranges.wz[1])),
        wz_in_place=c.turn_limit_fraction * min(abs(ranges.wz[0]), abs(ranges.wz[1])),
    )
    return cfg.with_velocity_limits(lim)


def _arm_servo():
    """The manipulation layer's gravity-compensated arm targets, if it has them."""
    try:
        from binwalker.manipulation.sim import apply_arm_targets
    except ImportError:
        return None
    return apply_arm_targets


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)


def build_report(
    scenario: Scenario,
    mission: MissionController,
    scorer: Scorer,
    loop: RuntimeLoop,
    wall_s: float,
    video: Path | None,
) -> dict[str, Any]:
    """The run's report: the items (`scoring.item_reports`) and their counts over all items
    (`items_outside_area` of them placed outside the area to clean), the area (`area`: its
    source and vertices; `area_m2`) and the share of its free ground the camera saw
    (`coverage`), times, falls, the final state and the transitions."""
    has_station = scenario.scene.station is not None
    coverage = mission.search.coverage
    items = item_reports(scorer, mission.tracks, has_station, area=coverage.area)
    collected = sum(i.collected for i in items)
    unloaded = sum(i.unloaded for i in items)
    success = sum(i.collected and (i.unloaded or not has_station) for i in items)
    cycles = [i.cycle_time_s for i in items if i.cycle_time_s is not None]
    stats = loop.stats
    sim_t = loop.t
    transitions = [
        {"t": round(r.t, 2), "from": r.source, "to": r.target, "why": r.note}
        for r in mission.history
    ]
    return {
        "scenario": scenario.name,
        "items": as_dicts(items),
        "unloaded": unloaded,
        "collected": collected,
        "total": len(items),
        "success": success,
        "items_outside_area": sum(not i.in_area for i in items),
        "area": {"source": coverage.area.source, "vertices": coverage.area.as_lists()},
        "area_m2": round(coverage.area.m2, 2),
        "coverage": _rounded(coverage.coverage(), 4),
        "cycle_time_s_mean": float(np.mean(cycles)) if cycles else None,
        "cycle_phases_s": cycle_phases(transitions, sim_t, collected),
        "sim_time_s": round(sim_t, 3),
        "wall_time_s": round(wall_s, 2),
        "falls": scorer.falls,
        "final_state": mission.state.value,
        "abort_reason": mission.abort_reason,
        "notes": mission.notes,
        "transitions": transitions,
        "rates_hz": {
            "physics": round(1.0 / loop.physics_dt, 1),
            "control": round(loop.control_hz, 1),
            "camera": round(loop.camera_hz, 1),
            "camera_frames": stats.camera_frames,
        },
        "wall_breakdown_s": {k: round(v, 2) for k, v in stats.wall_s.items()},
        "video": None if video is None else str(video),
    }
