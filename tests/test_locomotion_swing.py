"""Swing-foot clearance and scuff counting on hand-placed robot states."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binwalker.locomotion.swing import SWING_BANDS, SwingMonitor, pool_swing, swing_band
from binwalker.robot.assembly import RobotConfig
from binwalker.world.scene import SceneConfig, build_scene


@pytest.fixture(scope="module")
def standing() -> tuple[mujoco.MjModel, mujoco.MjData]:
    scene = build_scene(SceneConfig(station=None, robot_cfg=RobotConfig(visual_meshes=False)))
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    mujoco.mj_forward(scene.model, data)
    return scene.model, data


def _flat(x: float, y: float) -> float:
    return 0.0


def test_a_swing_apex_is_the_highest_foot_height_of_the_swing(
    standing: tuple[mujoco.MjModel, mujoco.MjData],
) -> None:
    model, data0 = standing
    data = mujoco.MjData(model)
    mon = SwingMonitor(model)
    swing_fl = np.array([True, False, False, False])
    for lift in (0.01, 0.04, 0.02):  # the whole robot raised: every foot that far up
        data.qpos[:] = data0.qpos
        data.qpos[2] += lift
        mujoco.mj_forward(model, data)
        mon.update(data, swing_fl, 0.4, _flat)
    data.qpos[:] = data0.qpos
    mujoco.mj_forward(model, data)
    mon.update(data, np.zeros(4, bool), 0.4, _flat)  # FL lands: the swing is complete
    s = mon.summary()
    assert s["forward"]["swings"] == 1 and s["forward"]["swing_steps"] == 3
    assert s["forward"]["apex_mean_m"] == pytest.approx(0.04, abs=0.002)
    assert s["forward"]["low_swing_fraction"] == 0.0
    assert s["forward"]["scuff_fraction"] == 0.0  # the foot was in the air
    assert s["backward"]["swings"] == 0 and s["backward"]["apex_mean_m"] is None


def test_a_swinging_foot_sliding_on_the_ground_is_a_scuff(
    standing: tuple[mujoco.MjModel, mujoco.MjData],
) -> None:
    model, data0 = standing
    data = mujoco.MjData(model)
    data.qpos[:] = data0.qpos
    data.qpos[2] -= 0.002  # the reset pose stands its feet 0.2 mm clear of the ground
    data.qvel[:] = 0.0
    mon = SwingMonitor(model)
    mujoco.mj_forward(model, data)
    mon.update(data, np.ones(4, bool), -0.4, _flat)  # feet on the ground, at rest: no scuff
    data.qvel[0] = 0.5  # the robot sliding at 0.5 m/s, feet on the ground
    mujoco.mj_forward(model, data)
    mon.update(data, np.ones(4, bool), -0.4, _flat)
    mon.update(data, np.zeros(4, bool), -0.4, _flat)
    s = mon.summary()["backward"]
    assert s["swing_steps"] == 8 and s["scuff_fraction"] == pytest.approx(0.5)
    assert s["swings"] == 4 and s["low_swing_fraction"] == 1.0  # shuffles: apex under 1 cm


def test_swing_figures_pool_by_their_counts() -> None:
    a = {
        b: {
            "swings": 0,
            "swing_steps": 0,
            "apex_mean_m": None,
            "low_swing_fraction": None,
            "scuff_fraction": None,
        }
        for b in SWING_BANDS
    }
    b = {k: dict(v) for k, v in a.items()}
    a["forward"] = {
        "swings": 1,
        "swing_steps": 10,
        "apex_mean_m": 0.05,
        "low_swing_fraction": 0.0,
        "scuff_fraction": 0.1,
    }
    b["forward"] = {
        "swings": 3,
        "swing_steps": 30,
        "apex_mean_m": 0.01,
        "low_swing_fraction": 1.0,
        "scuff_fraction": 0.5,
    }
    p = pool_swing([a, b])
    assert p["forward"]["swings"] == 4 and p["forward"]["swing_steps"] == 40
    assert p["forward"]["apex_mean_m"] == pytest.approx(0.02)
    assert p["forward"]["low_swing_fraction"] == pytest.approx(0.75)
    assert p["forward"]["scuff_fraction"] == pytest.approx(0.4)
    assert p["backward"]["apex_mean_m"] is None
    assert [swing_band(v) for v in (0.3, -0.3, 0.1)] == list(SWING_BANDS)
