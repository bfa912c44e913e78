"""Physics speed: `mj_step` steps per second of the robot standing on flat ground."""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from binwalker.robot.assembly import RobotConfig
from binwalker.robot.stand import StandController
from binwalker.world.scene import LitterPlacement, SceneConfig, build_scene


class _Case:
    """One standing robot; `run(seconds)` returns the time spent inside `mj_step` [s]."""

    def __init__(self, cfg: SceneConfig) -> None:
        self.scene = build_scene(cfg)
        self.data = mujoco.MjData(self.scene.model)
        self.scene.reset(self.data)
        self.stand = StandController(self.scene.model, self.scene.index)
        for _ in range(250):  # settle contacts under the standing controller
            self.stand.update(self.data)
            mujoco.mj_step(self.scene.model, self.data)

    def run(self, n: int) -> float:
        model, data = self.scene.model, self.data
        stepping = 0.0
        for k in range(n):
            if k % 10 == 0:  # standing controller at 50 Hz, not timed
                self.stand.update(data)
            t0 = time.perf_counter()
            mujoco.mj_step(model, data)
            stepping += time.perf_counter() - t0
        if data.qpos[self.scene.index.base_qpos[2]] < 0.25:
            raise RuntimeError("robot fell during the benchmark; figures would not be of standing")
        return stepping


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
    built = {name: _Case(cfg) for name, cfg in cases.items()}
    # Interleave the cases in rounds so machine noise hits all of them alike; median per case.
    rounds, n = 5, int(seconds / 0.002 / 5)
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(rounds):
        for name, case in built.items():
            times[name].append(case.run(n))
    rates = {name: n / float(np.median(t)) for name, t in times.items()}
    base = rates["aliengo_z1"]
    return {
        "steps_per_s": {k: round(v) for k, v in rates.items()},
        "ratio_to_aliengo_z1": {k: round(v / base, 3) for k, v in rates.items()},
        "timestep_s": 0.002,
        "simulated_s_per_case": seconds,
        "rounds": rounds,
    }
