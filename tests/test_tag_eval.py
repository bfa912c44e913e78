"""`eval tag`: its figures come from the rendered detections."""

from __future__ import annotations

import json

import mujoco
import numpy as np

from binwalker.cli import main
from binwalker.estimation.localisation import Localiser
from binwalker.perception.d435 import D435Config, SimulatedD435
from binwalker.perception.tag_eval import TagEvalConfig, _set_camera, _tag_scene, look_at
from binwalker.perception.tags import TAG_FRAME_SIZE, detect_tags
from binwalker.world.fiducials import STATION_TAG_ID, STATION_TAG_SIZE_M


def _eval(capsys, *flags: str) -> dict:
    assert main(["eval", "tag", "--per-cell", "1", "--no-mounted", "--json", *flags]) == 0
    return json.loads(capsys.readouterr().out)


def test_eval_tag_figures_come_from_the_detections(capsys) -> None:
    seen = _eval(capsys)
    assert seen["frames"] == 28 and seen["resolution"] == list(TAG_FRAME_SIZE)
    near = [seen["detection_rate_by_range"][k] for k in ("0.5-1 m", "1-1.5 m", "1.5-2 m")]
    assert near == [1.0, 1.0, 1.0] and seen["max_detection_range_m"] >= 2.0
    assert 0 < seen["position_error_mm_median_within_2m"] < 20
    assert 0 < seen["angle_error_deg_median_within_2m"] < 2
    hidden = _eval(capsys, "--hide-tag")
    assert set(hidden["detection_rate_by_range"].values()) == {0.0}
    assert hidden["max_detection_range_m"] == 0.0
    assert hidden["position_error_mm_median_within_2m"] is None


class _StillOdometry:
    """Odometry that knows the pose exactly (the base is the camera here)."""

    def __init__(self, T: np.ndarray) -> None:
        self.T = T

    def step(self, data):
        return None

    def pose(self):
        return self.T[:3, 3].copy(), self.T[:3, :3].copy()


def test_hidden_tag_gives_no_fixes() -> None:
    for hidden in (True, False):
        model, T_tag = _tag_scene(TagEvalConfig(occluder=hidden))
        data = mujoco.MjData(model)
        cam = SimulatedD435(model, D435Config(width=320, height=240))
        p = T_tag[:3, 3] + 1.2 * T_tag[:3, 2] + [0.3, 0.0, 0.2]
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = look_at(p, T_tag[:3, 3]), p
        loc = Localiser(_StillOdometry(T), {STATION_TAG_ID: T_tag})
        _set_camera(data, T)
        mujoco.mj_forward(model, data)
        frame = cam.capture(data)
        cam.close()
        dets = detect_tags(frame.rgb, frame.depth, frame.K, STATION_TAG_SIZE_M)
        dets = [d for d in dets if d.tag_id == STATION_TAG_ID]  # the wall's other tags edge-on
        assert bool(dets) is not hidden
        for d in dets:
            loc.fix(d, d.tag_id, np.eye(4), 0.0)
        assert loc.tag_fixes == (0 if hidden else 1)
        assert np.linalg.norm(loc.pose()[0] - p) < 0.02
