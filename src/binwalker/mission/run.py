"""Run one scenario end to end and build its report.

`run_scenario(scenario, RunOptions(...))` builds the scene, connects the subsystems (legs,
manipulation, perception; see `adapters`), drives the mission in the runtime loop on simulated
time until it finishes or the time limit, and scores the outcome against ground truth.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from binwalker.mission.adapters import Subsystems, make_all
from binwalker.mission.controller import MissionConfig, MissionController, map_from_scene
from binwalker.mission.scenario import Scenario
from binwalker.mission.scoring import Scorer, as_dicts, item_reports
from binwalker.mission.teleop import Operator
from binwalker.runtime.loop import Observer, RuntimeLoop
from binwalker.world.scene import Scene, build_scene


@dataclass
class RunOptions:
    """How to run: operator (None = autonomous), outputs, rates and sizes."""

    operator: Operator | None = None
    video: Path | None = None
    video_fps: float = 8.0
    video_size: tuple[int, int] = (320, 240)  # per panel
    viewer: bool = False
    key_callback: Callable[[int], None] | None = None
    camera_period_s: float = 0.08  # 12.5 Hz
    perception_size: tuple[int, int] = (320, 240)
    segmenter: str = "auto"
    progress: bool = False
    policy_dir: str | None = None  # locomotion policy folder (default: the shipped one)
    mission: MissionConfig = field(default_factory=MissionConfig)
    # injected subsystems or a factory scene -> Subsystems (tests); default: adapters.make_all
    subsystems: Subsystems | Callable[[Scene], Subsystems] | None = None


def _log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run_scenario(scenario: Scenario, opts: RunOptions | None = None) -> dict[str, Any]:
    """Run `scenario`; returns the report (fields: Mission section of `docs/benchmarks.md`)."""
    opts = opts or RunOptions()
    wall0 = time.perf_counter()
    scene = build_scene(scenario.scene)
    model = scene.model
    data = mujoco.MjData(model)
    scene.reset(data)
    if callable(opts.subsystems):
        subs = opts.subsystems(scene)
    else:
        subs = opts.subsystems or make_all(
            scene, opts.perception_size, opts.segmenter, scenario.seed, opts.policy_dir
        )
    subs.legs.reset(data)
    world = map_from_scene(
        scenario.scene.obstacles,
        scenario.scene.station,
        scenario.scene.robot,
        elevation=scene.heightfield,
    )
    if subs.perceiver is None:
        perc_note = subs.perception_reason
    else:
        perc_note = ""
    mission_cfg = _limits_from_policy(opts.mission, subs.legs)
    mission = MissionController(
        world,
        subs.manipulator,
        time_limit_s=scenario.time_limit_s,
        can_walk=subs.can_walk,
        walk_reason=subs.walk_reason,
        manipulation_reason=subs.manipulation_reason,
        can_stand_up=subs.can_stand_up,
        operator=opts.operator,
        cfg=mission_cfg,
    )
    if perc_note:
        mission.notes.append(f"{perc_note}: search finds nothing")
    if subs.segmenter == "gt":
        mission.notes.append(
            "perception ran with the ground-truth segmenter (simulator masks; positions and axes "
            "from the noisy depth pipeline), not YOLO"
        )
    scorer = Scorer(scene, data)
    observers = [Observer(0.1, lambda t, d, loop: scorer.observe(t, d))]
    recorder = None
    if opts.video is not None:
        from binwalker.mission.video import VideoRecorder

        recorder = VideoRecorder(scene, mission, opts.video, opts.video_fps, opts.video_size)
        observers.append(Observer(1.0 / opts.video_fps, lambda t, d, loop: recorder.frame(d, loop)))
    if opts.progress:
        last = {"n": 0}

        def progress(t: float, d: mujoco.MjData, loop: RuntimeLoop) -> None:
            for rec in mission.history[last["n"] :]:
                _log(f"[t={rec.t:6.1f} s] {rec.source} -> {rec.target} ({rec.note})")
            last["n"] = len(mission.history)

        observers.append(Observer(0.1, progress))
    loop = RuntimeLoop(
        model,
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
    )
    viewer = None
    if opts.viewer:
        from mujoco import viewer as mj_viewer

        viewer = mj_viewer.launch_passive(model, data, key_callback=opts.key_callback)
    try:
        t_end = scenario.time_limit_s + 0.02
        while loop.t < t_end and not mission.finished:
            if viewer is None:
                loop.control_tick()
                continue
            if not viewer.is_running():
                mission.notes.append("viewer closed by the operator")
                break
            with viewer.lock():  # the viewer's render thread reads model/data under this lock
                loop.control_tick()
            viewer.sync()
        if not mission.finished:  # time limit hit exactly between ticks
            loop.control_tick()
    finally:
        if viewer is not None:
            viewer.close()
        if recorder is not None:
            recorder.close()
    scorer.observe(loop.t, data)
    wall = time.perf_counter() - wall0
    report = build_report(scenario, mission, scorer, loop, wall, opts.video)
    report["segmenter"] = subs.segmenter or None
    report["locomotion"] = type(getattr(subs.legs, "inner", subs.legs)).__name__
    report["stand_ups"] = int(getattr(subs.legs, "stand_ups", 0))
    return report


def _limits_from_policy(cfg: MissionConfig, legs) -> MissionConfig:
    """Velocity limits at `cfg.limit_fraction` of the command ranges the policy was trained on
    (`cfg.turn_limit_fraction` for turning in place)."""
    from dataclasses import replace

    from binwalker.mission.planner import VelocityLimits

    ranges = getattr(getattr(legs, "cfg", None), "commands", None)
    if ranges is None:
        return cfg
    lim = VelocityLimits(
        vx=cfg.limit_fraction * min(abs(ranges.vx[0]), abs(ranges.vx[1])),
        vy=cfg.limit_fraction * min(abs(ranges.vy[0]), abs(ranges.vy[1])),
        wz=cfg.limit_fraction * min(abs(ranges.wz[0]), abs(ranges.wz[1])),
        wz_in_place=cfg.turn_limit_fraction * min(abs(ranges.wz[0]), abs(ranges.wz[1])),
    )
    return replace(cfg, limits=lim)


def _arm_servo():
    """The manipulation layer's gravity-compensated arm targets, if it has them."""
    try:
        from binwalker.manipulation.sim import apply_arm_targets
    except ImportError:
        return None
    return apply_arm_targets


def build_report(
    scenario: Scenario,
    mission: MissionController,
    scorer: Scorer,
    loop: RuntimeLoop,
    wall_s: float,
    video: Path | None,
) -> dict[str, Any]:
    has_station = scenario.scene.station is not None
    items = item_reports(scorer, mission.tracks, has_station)
    collected = sum(i.collected for i in items)
    unloaded = sum(i.unloaded for i in items)
    success = sum(i.collected and (i.unloaded or not has_station) for i in items)
    cycles = [i.cycle_time_s for i in items if i.cycle_time_s is not None]
    stats = loop.stats
    sim_t = loop.t
    return {
        "scenario": scenario.name,
        "items": as_dicts(items),
        "unloaded": unloaded,
        "collected": collected,
        "total": len(items),
        "success": success,
        "cycle_time_s_mean": float(np.mean(cycles)) if cycles else None,
        "sim_time_s": round(sim_t, 3),
        "wall_time_s": round(wall_s, 2),
        "falls": scorer.falls,
        "final_state": mission.state.value,
        "abort_reason": mission.abort_reason,
        "notes": mission.notes,
        "transitions": [
            {"t": round(r.t, 2), "from": r.source, "to": r.target, "why": r.note}
            for r in mission.history
        ],
        "rates_hz": {
            "physics": round(1.0 / loop.physics_dt, 1),
            "control": round(loop.control_hz, 1),
            "camera": round(loop.camera_hz, 1),
            "camera_frames": stats.camera_frames,
        },
        "wall_breakdown_s": {k: round(v, 2) for k, v in stats.wall_s.items()},
        "video": None if video is None else str(video),
    }
