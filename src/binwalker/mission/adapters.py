"""Connect the real subsystems to the mission's Protocols, or say why one is missing.

Each `make_*` returns the component (or None) and a reason string that the run report carries
when a phase cannot run (e.g. "no locomotion policy: cannot walk").
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from binwalker.locomotion.interface import LegController, StandingLegs
from binwalker.world.scene import Scene


@dataclass
class Subsystems:
    legs: LegController
    can_walk: bool
    walk_reason: str
    manipulator: Any | None
    manipulation_reason: str
    camera: Any | None
    perceiver: Any | None
    perception_reason: str
    can_stand_up: bool = False
    segmenter: str = ""


def _module(name: str) -> Any | None:
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name == name:
            return None
        raise


def make_legs(
    scene: Scene, prefer_policy: bool = True, policy_dir: str | None = None
) -> tuple[LegController, bool, str]:
    """The RL locomotion policy (shipped, or from `policy_dir` holding policy.onnx and
    config.yaml) with the stand-up sequence after falls (`RecoveringLegs`), else
    `StandingLegs` (cannot walk)."""
    if prefer_policy:
        mod = _module("binwalker.locomotion.policy")
        if mod is not None:
            from pathlib import Path

            from binwalker.locomotion.recovery import RecoveringLegs

            if policy_dir is None and not mod.shipped_policy_available():
                reason = (
                    f"no locomotion policy (none shipped in {mod.DEFAULT_POLICY_DIR}): cannot walk"
                )
                return StandingLegs(scene.model, scene.index), False, reason
            where = mod.DEFAULT_POLICY_DIR if policy_dir is None else Path(policy_dir)
            policy = mod.LocomotionPolicy(scene.model, scene.index, where)
            return RecoveringLegs(policy, scene.model, scene.index), True, ""
    reason = "no locomotion policy (binwalker.locomotion.policy not available): cannot walk"
    return StandingLegs(scene.model, scene.index), False, reason


def make_manipulator(scene: Scene, base_offset_bias: float = 0.0) -> tuple[Any | None, str]:
    """The manipulation layer wrapped as a `Manipulator`, or None and why."""
    try:
        from binwalker.mission.manipulation_adapter import ManipulationAdapter
    except ImportError as exc:
        return None, f"no manipulation layer ({exc}): cannot grasp or unload"
    try:
        return ManipulationAdapter(scene, base_offset_bias), ""
    except (ImportError, AttributeError) as exc:
        return None, f"manipulation layer incomplete ({exc}): cannot grasp or unload"


def make_perception(
    scene: Scene, width: int = 320, height: int = 240, segmenter: str = "auto", seed: int = 0
) -> tuple[Any | None, Any | None, str]:
    """(camera, perceiver, reason): the simulated D435 and the perception pipeline."""
    try:
        from binwalker.mission.perception_adapter import make as make_perception_pair
    except ImportError as exc:
        return None, None, f"no perception pipeline ({exc}): cannot detect litter"
    try:
        camera, perceiver = make_perception_pair(scene, width, height, segmenter, seed)
    except (ImportError, AttributeError, FileNotFoundError) as exc:
        return None, None, f"perception incomplete ({exc}): cannot detect litter"
    return camera, perceiver, ""


def make_all(
    scene: Scene,
    perception_size: tuple[int, int] = (320, 240),
    segmenter: str = "auto",
    seed: int = 0,
    policy_dir: str | None = None,
) -> Subsystems:
    legs, can_walk, walk_reason = make_legs(scene, policy_dir=policy_dir)
    # StandingLegs stands 12.5 mm below the commanded height; the policy tracks it
    bias = -0.0125 if isinstance(legs, StandingLegs) else 0.0
    manip, manip_reason = make_manipulator(scene, bias)
    cam, perc, perc_reason = make_perception(scene, *perception_size, segmenter, seed)
    return Subsystems(
        legs,
        can_walk,
        walk_reason,
        manip,
        manip_reason,
        cam,
        perc,
        perc_reason,
        can_stand_up=bool(getattr(legs, "can_stand_up", False)),
        segmenter=getattr(perc, "segmenter_name", ""),
    )


def unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v
