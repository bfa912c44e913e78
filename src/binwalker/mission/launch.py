"""From what a user asks for (`binwalker run SCENARIO ...`) to a scenario and its run options.

`prepare_run(...)` checks the request the way the command line states it and raises
`ScenarioError` (the scenario) or `RunSetupError` (the options) with a message naming the
argument at fault; `run.run_scenario(*prepare_run(...))` then runs it."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from binwalker.errors import UserError
from binwalker.mission.scenario import MAX_TIME_LIMIT_S, Scenario

if TYPE_CHECKING:
    from binwalker.mission.run import RunOptions
    from binwalker.mission.teleop import Operator


class RunSetupError(UserError):
    """A run request that cannot run (the message names the argument)."""


@dataclass
class RunRequest:
    """What `binwalker run` asks for; fields as its flags (None: the default)."""

    scenario: str  # SCENARIO.yaml, or a built-in name such as demo_picnic
    time_limit: float | None = None  # [s] replaces the scenario's time_limit_s
    commands: str | None = None  # scripted operator command list (YAML)
    teleop: bool = False  # drive the base from the keyboard (needs viewer)
    viewer: bool = False  # the interactive MuJoCo viewer
    video: str | None = None  # FILE.mp4
    segmenter: str = "auto"
    progress: bool = True  # transitions on stderr while it runs
    policy: str | None = None  # locomotion policy folder
    collect: int | None = None  # end the search once this many items are collected
    state: str = "estimator"  # what the robot knows of its own state: "estimator" or "truth"


def load_scenario(arg: str) -> Scenario:
    """A scenario file (.yaml/.yml, or any existing path) or a built-in scenario name."""
    from binwalker.mission import scenario as scn

    path = Path(arg)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return scn.load(path)
    return scn.builtin(arg)


def has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def prepare_run(req: RunRequest) -> tuple[Scenario, RunOptions]:
    """The scenario and `RunOptions` of `req`, checked in the order the flags are listed."""
    from binwalker.mission.run import RunOptions, mission_config

    scenario = load_scenario(req.scenario)
    if req.time_limit is not None:
        if not 0 < req.time_limit <= MAX_TIME_LIMIT_S:  # NaN fails too
            raise RunSetupError(
                f"--time-limit must be in (0, {MAX_TIME_LIMIT_S:.0f}] s, got {req.time_limit}"
            )
        scenario = replace(scenario, time_limit_s=float(req.time_limit))
    operator, key_cb = _operator(req)
    if req.viewer and not has_display():
        raise RunSetupError(
            "--viewer opens the interactive MuJoCo viewer and needs a display "
            "(DISPLAY is not set); run headless without it, e.g. with --video FILE.mp4"
        )
    if req.video is not None and not str(req.video).endswith(".mp4"):
        raise RunSetupError(f"--video {req.video} must end in .mp4")
    check_artefacts(req.policy, req.segmenter)
    opts = RunOptions(
        operator=operator,
        video=None if req.video is None else Path(req.video),
        viewer=req.viewer,
        key_callback=key_cb,
        segmenter=req.segmenter,
        progress=req.progress,
        policy_dir=req.policy,
        mission=mission_config(req.collect),
        state=req.state,
    )
    return scenario, opts


def check_artefacts(policy: str | None, segmenter: str) -> None:
    """Verify the policy folder (if one is given) and the detector a run will load (`yolo`,
    or `auto` with a detector installed) before any scene is built: `ArtefactError` names the
    file at fault."""
    from binwalker.artefacts import verify_detector_dir, verify_policy_dir
    from binwalker.perception.yolo import DEFAULT_DETECTOR_DIR

    if policy is not None:
        verify_policy_dir(policy)
    installed = (DEFAULT_DETECTOR_DIR / "detector.yaml").is_file()
    if segmenter == "yolo" or (segmenter == "auto" and installed):
        verify_detector_dir(DEFAULT_DETECTOR_DIR)


def _operator(req: RunRequest) -> tuple[Operator | None, Callable[[int], None] | None]:
    """The operator of `req` and its viewer key callback: scripted, keyboard, or none."""
    from binwalker.mission.teleop import KeyboardOperator, ScriptedOperator, load_segments

    if req.commands:
        try:
            return ScriptedOperator(load_segments(req.commands)), None
        except (OSError, ValueError) as exc:
            raise RunSetupError(str(exc)) from None
    if req.teleop:
        if not req.viewer:
            raise RunSetupError(
                "--teleop drives the base from the keyboard: it needs --viewer "
                "(or use --commands FILE for a scripted command list)"
            )
        kb = KeyboardOperator()
        return kb, kb.key_callback
    return None, None
