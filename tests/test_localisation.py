"""Tag localisation: corrections applied, gated, agreed on, rate-limited."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from binwalker.estimation.localisation import Localiser, LocaliserConfig, rot_z, yaw_of
from binwalker.perception.tags import TagDetection

TAG_ID = 3
T_MAP_TAG = np.eye(4)
T_MAP_TAG[:3, :3] = np.column_stack([[0, -1, 0], [0, 0, 1], [-1, 0, 0]])  # facing map -x
T_MAP_TAG[:3, 3] = [3.0, 0.0, 0.3]
T_BASE_CAM = np.eye(4)
T_BASE_CAM[:3, :3] = np.column_stack([[0, -1, 0], [0, 0, -1], [1, 0, 0]])  # optical, level
T_BASE_CAM[:3, 3] = [0.3, 0.0, 0.0]


class FakeOdometry:
    """Odometry reporting a pose set by the test."""

    def __init__(self) -> None:
        self.p, self.R = np.array([0.0, 0.0, 0.35]), np.eye(3)

    def step(self, data):
        return None

    def pose(self):
        return self.p.copy(), self.R.copy()


def pose(x: float, y: float, yaw_deg: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rot_z(math.radians(yaw_deg))
    T[:3, 3] = [x, y, 0.35]
    return T


def seen_from(T_map_base: np.ndarray) -> np.ndarray:
    """T_cam_tag as measured by a robot truly at T_map_base."""
    return np.linalg.inv(T_BASE_CAM) @ np.linalg.inv(T_map_base) @ T_MAP_TAG


def setup(true: np.ndarray, odom: np.ndarray, cfg: LocaliserConfig | None = None):
    od = FakeOdometry()
    od.p, od.R = odom[:3, 3].copy(), odom[:3, :3].copy()
    return od, Localiser(od, {TAG_ID: T_MAP_TAG}, cfg)


def error(loc: Localiser, true: np.ndarray) -> tuple[float, float]:
    p, R = loc.pose()
    return float(np.linalg.norm(p[:2] - true[:2, 3])), abs(
        math.degrees(yaw_of(R) - yaw_of(true[:3, :3]))
    )


def test_consistent_offset_is_corrected():
    true, odom = pose(1.0, 0.2, 5.0), pose(1.12, 0.15, 2.0)
    _, loc = setup(true, odom)
    assert error(loc, true)[0] > 0.1
    for k in range(40):
        assert loc.fix(seen_from(true), TAG_ID, T_BASE_CAM, 0.1 * k)
    d, a = error(loc, true)
    assert d < 0.005 and a < 0.2
    assert loc.tag_fixes == 40 and loc.tag_rejected == 0


def test_single_outlier_is_rejected():
    true = pose(1.0, 0.2, 5.0)
    _, loc = setup(true, true)
    for k in range(5):
        loc.fix(seen_from(true), TAG_ID, T_BASE_CAM, 0.1 * k)
    before = loc.pose()
    assert not loc.fix(seen_from(pose(0.2, -0.6, 30.0)), TAG_ID, T_BASE_CAM, 0.6)
    loc.advance(5.0)
    assert loc.tag_rejected == 1 and "from the belief" in loc.last_reason
    assert np.allclose(loc.pose()[0], before[0]) and np.allclose(loc.pose()[1], before[1])
    assert loc.fix(seen_from(true), TAG_ID, T_BASE_CAM, 5.1)  # and the next good one is taken


def test_persistent_offset_is_accepted_after_agreement_and_slewed():
    true, odom = pose(1.0, 0.0, 0.0), pose(1.0, 0.6, 0.0)  # the odometry 0.6 m off
    cfg = LocaliserConfig()
    _, loc = setup(true, odom, cfg)
    results = [loc.fix(seen_from(true), TAG_ID, T_BASE_CAM, 0.1 * k) for k in range(cfg.agree_n)]
    assert results == [False] * (cfg.agree_n - 1) + [True]
    # applied smoothly: at most rate_m_s per second of time
    t0 = 0.1 * (cfg.agree_n - 1)
    loc.advance(t0 + 1.0)
    assert error(loc, true)[0] == pytest.approx(0.6 - cfg.rate_m_s, abs=0.01)
    loc.advance(t0 + 10.0)
    assert error(loc, true)[0] < 1e-6


def test_disagreeing_wild_fixes_never_move_the_pose():
    true = pose(1.0, 0.0, 0.0)
    _, loc = setup(true, true)
    rng = np.random.default_rng(0)
    for k in range(12):
        wild = pose(1.0 + rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-40, 40))
        assert not loc.fix(seen_from(wild), TAG_ID, T_BASE_CAM, 0.1 * k)
    loc.advance(10.0)
    assert error(loc, true)[0] < 1e-9 and loc.tag_fixes == 0


def test_gate_grows_with_distance_walked():
    true = pose(1.0, 0.0, 0.0)
    od, loc = setup(true, true)
    assert loc.fix(seen_from(true), TAG_ID, T_BASE_CAM, 0.0)
    od.p = od.p + np.array([20.0, 0.0, 0.0])  # 20 m walked since: the gate is 0.25 + 0.4 m
    true_now = pose(21.0, 0.5, 0.0)  # and 0.5 m drift
    assert loc.fix(seen_from(true_now), TAG_ID, T_BASE_CAM, 100.0)


def test_unknown_tag_and_rejected_detection_are_not_used():
    true = pose(1.0, 0.0, 0.0)
    _, loc = setup(true, true)
    assert not loc.fix(seen_from(true), 99, T_BASE_CAM, 0.0)
    edge_on = "seen too edge-on"
    det = TagDetection(TAG_ID, np.zeros((4, 2)), seen_from(true), 2.0, 75.0, 30.0, edge_on)
    assert not loc.fix(det, TAG_ID, T_BASE_CAM, 0.1)
    assert loc.tag_rejected == 2 and loc.tag_fixes == 0 and loc.last_reason == "seen too edge-on"


def test_step_drives_odometry_and_slew():
    true, odom = pose(1.0, 0.0, 0.0), pose(1.1, 0.0, 0.0)
    _, loc = setup(true, odom, LocaliserConfig(gain=1.0))
    assert loc.fix(seen_from(true), TAG_ID, T_BASE_CAM, 0.0)
    loc.step(SimpleNamespace(time=0.25))
    assert error(loc, true)[0] == pytest.approx(0.05, abs=1e-6)  # 0.2 m/s x 0.25 s
