"""Physics speed: `mj_step` steps per second of the robot standing on flat ground."""

from __future__ import annotations

import time
from typing import Any

import mujoco

from binwalker.robot.assembly import RobotConfig
from binwalker.robot.stand import StandController
from binwalker.world.scene import LitterPlacement, SceneConfig, build_scene


def _steps_per_s(cfg: SceneConfig, seconds: float) -> float:
    scene = build_scene(cfg)
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    stand = StandController(scene.model, scene.index)
    n = int(seconds / scene.model.opt.timestep)
    for _ in range(250):  # settle contacts under the standing controller
        stand.update(data)
        mujoco.mj_step(scene.model, data)
    stepping = 0.0
    for k in range(n):
        if k % 10 == 0:  # standing controller at 50 Hz, not timed
            stand.update(data)
        t0 = time.perf_counter()
        mujoco.mj_step(scene.model, data)
        stepping += time.perf_counter() - t0
    rate = n / stepping
    if data.qpos[scene.index.base_qpos[2]] < 0.25:
        raise RuntimeError("robot fell during the benchmark; figures would not be of standing")
    return rate


def bench_mj_step(seconds: float = 3.0) -> dict[str, Any]:
    """Single-thread `mj_step` rate [steps/s] at dt = 2 ms for three robot configurations.

    The robot stands under `StandController` (updated at 50 Hz, outside the timed calls).
    """
    litter = tuple(
        LitterPlacement(k, 1.0 + 0.3 * i, 0.5, 0.3)
        for i, k in enumerate(
            ("bottle_500ml", "bottle_500ml", "bottle_500ml_crushed", "can_330ml", "cup")
        )
    )
    cases = {
        "aliengo_z1": SceneConfig(station=None, robot_cfg=RobotConfig(with_cabinet=False)),
        "aliengo_z1_cabinet": SceneConfig(station=None),
        "aliengo_z1_cabinet_litter": SceneConfig(station=None, litter=litter),
    }
    rates = {name: _steps_per_s(cfg, seconds) for name, cfg in cases.items()}
    base = rates["aliengo_z1"]
    return {
        "steps_per_s": {k: round(v) for k, v in rates.items()},
        "ratio_to_aliengo_z1": {k: round(v / base, 3) for k, v in rates.items()},
        "timestep_s": 0.002,
        "simulated_s_per_case": seconds,
    }
