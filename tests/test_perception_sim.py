"""Simulated D435, randomised world, ground-truth segmenter, tracker and dataset labels."""

from __future__ import annotations

import numpy as np
import pytest

import binwalker  # noqa: F401 - sets MUJOCO_GL before mujoco is imported
from binwalker.perception.d435 import D435Config, simulate_depth
from binwalker.perception.dataset import label_lines, mask_to_polygon
from binwalker.perception.textures import GROUND_KINDS, make_ground_texture
from binwalker.perception.tracking import ItemTracker, align_sign, canonical_axis, smooth


def test_depth_noise_grows_with_z_squared():
    cfg = D435Config(edge_invalid_prob=0.0)
    rng = np.random.default_rng(0)
    stds = {}
    for z in (0.5, 1.0, 1.5):
        d = simulate_depth(np.full((240, 320), z, np.float32), rng, cfg)
        stds[z] = float(d.std())
    assert stds[0.5] < 2e-3  # ~0.9 mm (plus 1 mm quantisation)
    assert stds[1.0] == pytest.approx(cfg.sigma_z(1.0), rel=0.25)  # ~3.8 mm
    assert stds[1.5] == pytest.approx(cfg.sigma_z(1.5), rel=0.25)  # ~8.5 mm
    assert cfg.sigma_z(1.0) == pytest.approx(3.8e-3, rel=0.05)


def test_depth_quantised_ranged_and_edges_invalid():
    cfg = D435Config()
    rng = np.random.default_rng(1)
    z = np.full((100, 100), 1.0, np.float32)
    z[:, 50:] = 2.0  # a depth step
    z[:10] = 0.05  # closer than the minimum range
    z[-10:] = 20.0  # beyond the maximum
    z[50, 20] = np.nan
    d = simulate_depth(z, rng, cfg)
    assert np.all(d[:10] == 0) and np.all(d[-10:] == 0) and d[50, 20] == 0
    ok = d[d > 0]
    np.testing.assert_allclose(ok, np.round(ok / 1e-3) * 1e-3, atol=1e-6)
    edge = d[20:80, 49:51]
    assert (edge == 0).mean() > 0.4  # invalid band at the step
    assert (d[20:80, 10:40] == 0).mean() < 0.01
    clear = np.zeros_like(z, bool)
    clear[20:80, 10:40] = True
    holes = simulate_depth(z, rng, D435Config(clear_holes=True), clear)
    assert (holes[20:80, 10:40] == 0).mean() > 0.3
    assert np.median(holes[20:80, 10:40][holes[20:80, 10:40] > 0]) > 1.005  # biased far


def test_depth_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        simulate_depth(np.zeros((4, 4, 3)), np.random.default_rng(0))
    with pytest.raises(ValueError, match="depth range"):
        D435Config(depth_min=2.0, depth_max=1.0)


@pytest.mark.parametrize("kind", GROUND_KINDS)
def test_ground_textures_are_reproducible_images(kind):
    a = make_ground_texture(kind, np.random.default_rng(3), 64)
    b = make_ground_texture(kind, np.random.default_rng(3), 64)
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert a.std() > 2.0  # not a flat colour
    with pytest.raises(ValueError, match="expected one of"):
        make_ground_texture("lava", np.random.default_rng(0))


def test_sign_alignment_and_smoothing():
    a = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(align_sign(-a, a), a)
    np.testing.assert_allclose(canonical_axis(np.array([-0.5, 0.2, 0.0])), [0.5, -0.2, 0.0])
    out = smooth(a, np.array([1.0, 0.0, 0.0]), 0.5, unit=True)
    assert np.linalg.norm(out) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="alpha"):
        smooth(a, a, 0.0)


def test_tracker_keeps_ids_flips_signs_and_smooths():
    tr = ItemTracker(gate=0.1, alpha=0.5, timeout=1.0)
    p = np.array([1.0, 0.0, 0.0])
    ax = np.array([1.0, 0.0, 0.0])
    t1 = tr.update([("bottle", 0.9, p, ax), ("cup", 0.8, p + np.array([0, 0.5, 0]), None)], 0.0)
    t2 = tr.update(
        [("bottle", 0.9, p + np.array([0.02, 0, 0]), -ax)], 0.1
    )  # flipped axis, moved 2 cm
    assert t2[0].track_id == t1[0].track_id
    np.testing.assert_allclose(t2[0].axis, ax)  # sign kept
    np.testing.assert_allclose(t2[0].p, p + np.array([0.01, 0, 0]))  # smoothed
    far = tr.update([("bottle", 0.9, p + np.array([0.5, 0, 0]), ax)], 0.2)
    assert far[0].track_id not in (t1[0].track_id, t1[1].track_id)
    later = tr.update([("bottle", 0.9, p, ax)], 5.0)  # all previous tracks timed out
    assert later[0].n_obs == 1


def test_polygon_labels_from_masks():
    m = np.zeros((48, 64), bool)
    m[10:30, 20:50] = True
    poly = mask_to_polygon(m)
    assert poly is not None and poly.shape[1] == 2
    assert poly[:, 0].min() >= 19 and poly[:, 0].max() <= 50
    lines = label_lines([("can", m), ("cup", np.zeros_like(m))], 64, 48, 10)
    assert len(lines) == 1 and lines[0].startswith("2 ")
    vals = np.array(lines[0].split()[1:], float)
    assert vals.min() >= 0 and vals.max() <= 1


@pytest.fixture(scope="module")
def world_and_camera():
    from binwalker.perception.d435 import SimulatedD435
    from binwalker.perception.world import PerceptionWorld, WorldConfig

    world = PerceptionWorld(seed=7, cfg=WorldConfig(n_textures=2, texture_size=64))
    cam = SimulatedD435(world.model, D435Config(width=320, height=240), seed=0)
    yield world, cam
    cam.close()


def test_world_randomise_puts_items_in_view(world_and_camera):
    world, cam = world_and_camera
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(3):
        items = world.randomise(rng, cam.K, 320, 240)
        assert 1 <= len(items) <= world.cfg.max_items
        masks = world.instance_masks(cam.segmentation(world.data))
        seen += sum(int(masks[k].sum()) > 20 for k in world.placed)
        frame = cam.capture(world.data)
        assert frame.rgb.shape == (240, 320, 3) and frame.depth.shape == (240, 320)
        d = frame.depth[frame.depth > 0]
        assert d.min() >= 0.11 and d.max() <= 10.0
    assert seen >= 3


def test_ground_truth_segmenter_and_pipeline_find_items(world_and_camera):
    from binwalker.perception.d435 import invert_transform
    from binwalker.perception.pipeline import Perception
    from binwalker.perception.segment import GroundTruthSegmenter
    from binwalker.world.litter import litter_ground_truth

    world, cam = world_and_camera
    litter = dict(zip(world.item_names, world.item_kinds, strict=True))
    seg = GroundTruthSegmenter(world.model, litter, lambda: cam.segmentation(world.data))
    perception = Perception(seg)
    rng = np.random.default_rng(5)
    errors = []
    for _ in range(4):
        items = world.randomise(rng, cam.K, 320, 240)
        frame = cam.capture(world.data, t=0.0)
        perception.reset()
        ests = perception.update_frame(frame)
        T_bw = invert_transform(frame.T_world_base)
        for it in items:
            gt = litter_ground_truth(world.model, world.data, it.name, it.kind)
            p = T_bw[:3, :3] @ gt.pos_world + T_bw[:3, 3]
            near = [e for e in ests if e.cls == it.cls and np.linalg.norm(e.p_base - p) < 0.1]
            if near:
                errors.append(min(np.linalg.norm(e.p_base - p) for e in near))
        for e in ests:
            assert e.p_world is not None and np.all(np.isfinite(e.p_base))
            if e.axis_base is not None:
                assert np.linalg.norm(e.axis_base) == pytest.approx(1.0)
    assert len(errors) >= 3
    assert np.median(errors) < 0.03
