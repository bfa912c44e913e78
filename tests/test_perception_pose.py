"""The pose pipeline's pure functions on synthetic masks and depth (no simulator)."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from binwalker.perception.pose import (
    PoseConfig,
    axis_sample_uv,
    back_project,
    centre_correction,
    estimate_item,
    fit_axis,
    fit_plane,
    height_above_ground,
    hidden_neck_shift,
    largest_component,
    mask_extent,
    mask_pca,
    near_line,
    refine_mask,
    sample_depth,
    touches_border,
)
from binwalker.perception.types import CameraEstimate, Detection, Rejection

K = np.array([[615.0, 0.0, 319.5], [0.0, 615.0, 239.5], [0.0, 0.0, 1.0]])


def _rod_mask(angle_deg: float, length: int = 120, width: int = 30, centre=(320, 240)):
    mask = np.zeros((480, 640), np.uint8)
    box = cv2.boxPoints(((centre[0], centre[1]), (length, width), angle_deg))
    cv2.fillPoly(mask, [box.astype(np.int32)], 1)
    return mask.astype(bool)


def _det(mask, cls="bottle"):
    return Detection(cls, 0.9, mask, np.array([0, 0, 1, 1.0]))


def test_largest_component_keeps_biggest_region():
    m = np.zeros((50, 50), bool)
    m[5:10, 5:10] = True  # 25 px
    m[20:40, 20:40] = True  # 400 px
    out = largest_component(m)
    assert out.sum() == 400 and not out[7, 7]
    assert not largest_component(np.zeros((5, 5), bool)).any()


def test_refine_mask_removes_specks_and_fills_holes():
    m = _rod_mask(0.0)
    m[240, 320] = False  # a hole
    m[10, 10] = True  # a speck
    out = refine_mask(m)
    assert out[240, 320] and not out[10, 10]
    assert abs(int(out.sum()) - int(_rod_mask(0.0).sum())) < 0.05 * out.sum()


@pytest.mark.parametrize("angle", [0.0, 30.0, 75.0, 120.0, 160.0])
def test_mask_pca_axis_matches_rod_angle(angle):
    pca = mask_pca(_rod_mask(angle))
    expected = np.array([np.cos(np.deg2rad(angle)), np.sin(np.deg2rad(angle))])
    assert abs(abs(float(pca.axis @ expected)) - 1.0) < 1e-3
    np.testing.assert_allclose(pca.centroid, [320, 240], atol=1.0)
    assert pca.eigvals[0] > pca.eigvals[1] and pca.elongation > 3.0
    # covariance with 1/(N-1), as in the paper
    v, u = np.nonzero(_rod_mask(angle))
    np.testing.assert_allclose(pca.cov, np.cov(np.stack([u, v]).astype(float)), rtol=1e-9)


def test_mask_pca_too_few_pixels():
    m = np.zeros((10, 10), bool)
    m[1, 1] = m[2, 2] = True
    assert mask_pca(m) is None


def test_axis_samples_lie_on_axis_and_span_mask():
    m = _rod_mask(30.0, length=200)
    pca = mask_pca(m)
    s0, s1, width = mask_extent(m, pca)
    assert 190 < s1 - s0 < 210 and 25 < width < 36
    uv = axis_sample_uv(pca, s0, s1, 2, 1.0)
    assert np.linalg.norm(uv[1] - uv[0]) == pytest.approx(s1 - s0, rel=1e-6)
    with pytest.raises(ValueError, match="at least 2"):
        axis_sample_uv(pca, s0, s1, 1, 1.0)


def test_sample_depth_median_skips_invalid_and_outside_mask():
    depth = np.full((20, 20), 1.0, np.float32)
    mask = np.zeros((20, 20), bool)
    mask[5:15, 5:15] = True
    depth[10, 10] = 0.0
    depth[9, 9] = np.nan
    depth[10, 11] = 5.0  # an outlier: the median ignores it
    depth[:, :5] = 9.0  # outside the mask
    assert sample_depth(depth, mask, 10, 10, r=2) == pytest.approx(1.0)
    assert sample_depth(depth, mask, 5, 10, r=2) == pytest.approx(1.0)
    assert sample_depth(np.zeros((20, 20)), mask, 10, 10) is None


def test_back_project_inverts_projection():
    P = np.array([[0.1, -0.05, 0.8], [-0.3, 0.2, 1.4]])
    uv = (K @ P.T).T
    uv = uv[:, :2] / uv[:, 2:]
    np.testing.assert_allclose(back_project(uv, P[:, 2], K), P, atol=1e-12)


def test_fit_axis_two_points_is_papers_formula_and_lsq_for_more():
    p1, p2 = np.array([0.0, 0.0, 1.0]), np.array([0.1, 0.0, 1.1])
    a, c = fit_axis(np.stack([p1, p2]))
    np.testing.assert_allclose(a, (p2 - p1) / np.linalg.norm(p2 - p1))
    np.testing.assert_allclose(c, (p1 + p2) / 2)
    rng = np.random.default_rng(0)
    t = np.linspace(-0.1, 0.1, 9)
    d = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    pts = np.array([0.2, 0.1, 1.0]) + t[:, None] * d + rng.normal(0, 1e-4, (9, 3))
    a, c = fit_axis(pts)
    assert float(a @ d) > 0.999
    np.testing.assert_allclose(c, [0.2, 0.1, 1.0], atol=1e-3)
    with pytest.raises(ValueError, match="coincide"):
        fit_axis(np.stack([p1, p1]))


def test_centre_correction_moves_along_ray():
    c = np.array([0.0, 0.6, 0.8])  # |c| = 1
    out = centre_correction(c, 0.03, axis=np.array([1.0, 0.0, 0.0]))  # ray perpendicular
    np.testing.assert_allclose(out, c * 1.03)
    out = centre_correction(c, 0.03, axis=None)
    np.testing.assert_allclose(out, c * 1.03)
    # Oblique axis: the shift is r across the axis (in the ray-axis plane), not along the ray.
    a = np.array([0.0, 0.8, -0.6])  # perpendicular to c: same as above
    np.testing.assert_allclose(centre_correction(c, 0.03, axis=a), c * 1.03)
    a = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(centre_correction(c, 0.03, axis=a), c + np.array([0.0, 0.0, 0.03]))


def _render_cylinder_depth(p0, axis, length, radius):
    """Ray-cast depth (480, 640) and mask of a finite cylinder in the camera frame."""
    v, u = np.mgrid[0:480, 0:640]
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    a = axis / np.linalg.norm(axis)
    # Solve |(t r - p0) x a| = radius for the nearest t.
    rxa = np.cross(rays, a)
    pxa = np.cross(-p0, a)
    A = np.sum(rxa * rxa, -1)
    B = 2 * np.sum(rxa * pxa, -1)
    Cc = np.sum(pxa * pxa) - radius**2
    disc = B * B - 4 * A * Cc
    t = np.where(disc >= 0, (-B - np.sqrt(np.maximum(disc, 0))) / (2 * A + 1e-12), np.inf)
    pts = rays * t[..., None]
    s = (pts - p0) @ a
    hit = (disc >= 0) & (np.abs(s) <= length / 2) & (t > 0)
    depth = np.where(hit, pts[..., 2], 0.0).astype(np.float32)
    return depth, hit


@pytest.mark.parametrize("yaw_deg", [0.0, 40.0, 90.0])
def test_estimate_item_recovers_cylinder_centre_and_axis(yaw_deg):
    # A lying 65 mm x 205 mm cylinder, 1 m away, camera pitched 30 deg down (camera frame).
    pitch = np.deg2rad(30.0)
    down = np.array([0.0, np.cos(pitch), np.sin(pitch)])  # world down in the camera frame
    fwd = np.array([0.0, -np.sin(pitch), np.cos(pitch)])  # horizontal forward
    right = np.array([1.0, 0.0, 0.0])
    yaw = np.deg2rad(yaw_deg)
    axis = np.cos(yaw) * fwd + np.sin(yaw) * right  # horizontal in the world
    centre = np.array([0.0, 0.0, 1.0])  # on the optical axis
    depth, mask = _render_cylinder_depth(centre, axis, 0.205, 0.0325)
    assert down @ axis == pytest.approx(0.0, abs=1e-9)
    bare = PoseConfig(neck_fraction=0.0)  # a bare cylinder: no bottle neck to look for
    est = estimate_item(_det(mask), depth, K, bare)
    assert isinstance(est, CameraEstimate)
    err_deg = np.rad2deg(np.arccos(min(1.0, abs(float(est.axis_cam @ axis)))))
    assert err_deg < 2.0
    assert np.linalg.norm(est.p_cam - centre) < 0.006
    assert est.radius == pytest.approx(0.0325, rel=0.2)
    # The paper's two-point line (no cylinder fit) also finds the axis; without the centre
    # correction its centre sits on the near surface, ~r closer to the camera.
    paper = PoseConfig(axis_method="axis_line", n_axis_samples=2, neck_fraction=0.0)
    est2 = estimate_item(_det(mask), depth, K, paper)
    assert np.rad2deg(np.arccos(min(1.0, abs(float(est2.axis_cam @ axis))))) < 3.0
    assert np.linalg.norm(est2.p_cam - centre) < 0.01
    raw = estimate_item(_det(mask), depth, K, replace(paper, centre_correction=False))
    assert np.linalg.norm(raw.p_cam - centre) > 0.02


def test_near_line_selects_points_within_distance():
    pts = np.array([[0.0, 0.0, 5.0], [0.02, 0.0, -3.0], [0.0, 0.05, 0.0], [0.1, 0.1, 1.0]])
    sel = near_line(pts, np.zeros(3), np.array([0.0, 0.0, 2.0]), 0.03)
    assert sel.tolist() == [True, True, False, False]


@pytest.mark.parametrize("yaw_deg", [40.0, 60.0, 75.0])
def test_estimate_item_robust_to_mask_spilling_onto_background(yaw_deg):
    # A detector's mask a few px wider than the item takes in background depth (here a wall
    # 0.6 m behind): the line gate keeps the 3D steps on the item's points.
    pitch = np.deg2rad(30.0)
    fwd = np.array([0.0, -np.sin(pitch), np.cos(pitch)])
    yaw = np.deg2rad(yaw_deg)
    axis = np.cos(yaw) * fwd + np.sin(yaw) * np.array([1.0, 0.0, 0.0])
    centre = np.array([0.0, 0.0, 1.0])
    depth, mask = _render_cylinder_depth(centre, axis, 0.205, 0.0325)
    depth = np.where(mask, depth, 1.6).astype(np.float32)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (11, 11))
    spill = cv2.dilate(mask.astype(np.uint8), k).astype(bool)  # 5 px over the edge

    def errors(cfg):
        est = estimate_item(_det(spill), depth, K, cfg)
        assert isinstance(est, CameraEstimate)
        ang = np.rad2deg(np.arccos(min(1.0, abs(float(est.axis_cam @ axis)))))
        return ang, float(np.linalg.norm(est.p_cam - centre))

    ang, dist = errors(PoseConfig(neck_fraction=0.0))  # a bare cylinder: no neck
    assert ang < 1.0 and dist < 0.005
    ang0, dist0 = errors(PoseConfig(line_gate=0.0, neck_fraction=0.0))
    assert ang0 > 10.0 and dist0 > 0.005


def test_estimate_item_cup_gets_centroid_only():
    depth, mask = _render_cylinder_depth(
        np.array([0.0, 0.1, 0.9]), np.array([0, 1.0, 0]), 0.09, 0.04
    )
    est = estimate_item(_det(mask, "cup"), depth, K)
    assert isinstance(est, CameraEstimate) and est.axis_cam is None


def test_bad_input_gives_rejections_not_exceptions():
    mask = _rod_mask(20.0)
    depth = np.full((480, 640), 1.0, np.float32)
    cases = {
        "empty mask": (np.zeros_like(mask), depth),
        "no valid depth": (mask, np.zeros_like(depth)),
        "no valid depth ": (mask, np.full_like(depth, np.nan)),
        "image border": (_rod_mask(0.0, centre=(40, 240)), depth),
        "shape": (mask[:100], depth),
        "too small": (_rod_mask(0.0, length=6, width=4), depth),
    }
    for reason, (m, d) in cases.items():
        out = estimate_item(_det(m), d, K)
        assert isinstance(out, Rejection), reason
        assert reason.strip() in out.reason
    assert touches_border(_rod_mask(0.0, centre=(40, 240)), 2)
    assert not touches_border(mask, 2)


class _FixedSegmenter:
    def __init__(self, dets):
        self.dets = dets

    def segment(self, rgb):
        return self.dets


def test_perception_update_bad_frames_give_reasons_and_tracks_persist():
    from binwalker.perception.pipeline import Perception, PerceptionConfig

    pitch = np.deg2rad(30.0)
    fwd = np.array([0.0, -np.sin(pitch), np.cos(pitch)])
    depth, mask = _render_cylinder_depth(np.array([0.0, 0.0, 1.0]), fwd, 0.205, 0.0325)
    rgb = np.zeros((480, 640, 3), np.uint8)
    T_base_cam = np.eye(4)
    T_base_cam[:3, 3] = [0.3, 0.0, 0.0]
    bare = PerceptionConfig(pose=PoseConfig(neck_fraction=0.0))  # a bare cylinder: no neck
    per = Perception(_FixedSegmenter([_det(mask)]), bare)
    for bad in (np.full_like(depth, np.nan), np.zeros_like(depth)):
        assert per.update(rgb, bad, K, T_base_cam, 0.0) == []
        assert per.last_rejections[0].reason == "no valid depth inside the mask"
    a = per.update(rgb, depth, K, T_base_cam, 0.1)
    b = per.update(rgb, depth, K, T_base_cam, 0.2)
    assert len(a) == len(b) == 1 and a[0].track_id == b[0].track_id and b[0].n_obs == 2
    np.testing.assert_allclose(b[0].p_base, [0.3, 0.0, 1.0], atol=0.006)
    assert b[0].p_world is None and abs(float(b[0].axis_base @ fwd)) > 0.999
    with pytest.raises(ValueError, match="must match"):
        per.update(rgb, depth[:10], K, T_base_cam, 0.3)


def _ground_scene(radius, length=0.205, yaw_deg=60.0, cam_height=0.6):
    """Depth (480, 640) of flat ground seen by a camera cam_height [m] above it, pitched 30 deg
    down, with a lying cylinder (radius, length [m]) resting on it 1.2 m ahead; also the
    cylinder's visible mask and its centre (3,) in the camera frame."""
    pitch = np.deg2rad(30.0)
    up = -np.array([0.0, np.cos(pitch), np.sin(pitch)])
    fwd = np.array([0.0, -np.sin(pitch), np.cos(pitch)])
    yaw = np.deg2rad(yaw_deg)
    axis = np.cos(yaw) * fwd + np.sin(yaw) * np.array([1.0, 0.0, 0.0])
    v, u = np.mgrid[0:480, 0:640]
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    down_dot = rays @ up
    ground = np.where(down_dot < -1e-6, -cam_height / np.minimum(down_dot, -1e-6), 0.0)
    centre = np.array([0.0, 0.0, cam_height / np.sin(pitch)]) + radius * up
    cyl, hit = _render_cylinder_depth(centre, axis, length, radius)
    hit = hit & (cyl < ground)
    depth = np.where(hit, cyl, ground).astype(np.float32)
    return depth, hit, centre


def test_fit_plane_ignores_points_off_the_plane():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-1, 1, (200, 2))
    pts = np.stack([xy[:, 0], xy[:, 1], 0.5 + 0.1 * xy[:, 0]], 1)
    pts[:30, 2] += 0.2  # a stone on the ground
    c, n = fit_plane(pts)
    n_true = np.array([-0.1, 0.0, 1.0]) / np.linalg.norm([-0.1, 0.0, 1.0])
    assert abs(float(n @ n_true)) > 0.9999
    assert abs(float((c - [0.0, 0.0, 0.5]) @ n_true)) < 1e-6
    with pytest.raises(ValueError, match="at least 3"):
        fit_plane(pts[:2])


def test_height_above_ground_tells_a_lying_bottle_from_a_crushed_one():
    depth, mask, _ = _ground_scene(0.0325)
    assert height_above_ground(mask, depth, K) == pytest.approx(0.065, abs=0.006)
    depth, mask, _ = _ground_scene(0.015)
    assert height_above_ground(mask, depth, K) == pytest.approx(0.03, abs=0.005)
    assert height_above_ground(np.zeros_like(mask), depth, K) is None
    assert height_above_ground(mask, np.zeros_like(depth), K) is None


def test_size_checked_class():
    from binwalker.perception.pipeline import size_checked_class

    assert size_checked_class("can", 0.2, None) == "bottle"
    assert size_checked_class("can", 0.11, None) == "can"
    assert size_checked_class("can", 0.0, None) == "can"  # not measured
    assert size_checked_class("crushed_bottle", 0.19, 0.03) == "crushed_bottle"
    assert size_checked_class("crushed_bottle", 0.19, 0.065) == "bottle"
    assert size_checked_class("crushed_bottle", 0.11, 0.065) == "can"
    assert size_checked_class("crushed_bottle", 0.19, None) == "crushed_bottle"
    assert size_checked_class("bottle", 0.05, 0.01) == "bottle"
    assert size_checked_class("cup", 0.3, 0.2) == "cup"
    assert size_checked_class("can", 0.2, None, can_max_length=0.25) == "can"


def test_suppress_duplicates_keeps_the_best_of_overlapping_masks():
    from binwalker.perception.pipeline import mask_iou, suppress_duplicates

    a = _rod_mask(0.0)
    b = _rod_mask(0.0, length=116)  # nearly the same item
    c = _rod_mask(0.0, centre=(320, 400))  # elsewhere
    assert mask_iou(a, a) == 1.0 and mask_iou(a, c) == 0.0
    assert mask_iou(np.zeros_like(a), np.zeros_like(a)) == 0.0
    assert suppress_duplicates([a, b, c], [0.5, 0.9, 0.3], 0.6) == [1, 2]
    assert suppress_duplicates([a, b, c], [0.5, 0.9, 0.3], 0.99) == [0, 1, 2]


def test_perception_size_check_relabels_a_bottle_taken_for_a_can_or_a_crushed_bottle():
    from binwalker.perception.pipeline import Perception

    depth, mask, centre = _ground_scene(0.0325)
    rgb = np.zeros((480, 640, 3), np.uint8)
    for cls in ("can", "crushed_bottle", "bottle"):
        per = Perception(_FixedSegmenter([_det(mask, cls)]))
        (est,) = per.estimate(rgb, depth, K)
        assert est.cls == "bottle", cls
        assert est.length == pytest.approx(0.205, abs=0.02)
        # and the centre stays on the item's axis
        assert np.linalg.norm(est.p_cam - centre) < 0.008, cls
    # A thin item is a crushed bottle, and a short can stays a can.
    depth, mask, _ = _ground_scene(0.015)
    per = Perception(_FixedSegmenter([_det(mask, "crushed_bottle")]))
    assert per.estimate(rgb, depth, K)[0].cls == "crushed_bottle"
    depth, mask, _ = _ground_scene(0.033, length=0.115)
    per = Perception(_FixedSegmenter([_det(mask, "can")]))
    assert per.estimate(rgb, depth, K)[0].cls == "can"


def _cylinder_points(c, axis, radius, s0, s1, n=2000, seed=0):
    """Points (n, 3) on the camera-facing half of a cylinder surface around c along axis."""
    rng = np.random.default_rng(seed)
    a = axis / np.linalg.norm(axis)
    towards = -c / np.linalg.norm(c)
    e1 = towards - (towards @ a) * a
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    s = rng.uniform(s0, s1, n)
    phi = rng.uniform(-np.pi / 2, np.pi / 2, n)
    return c + s[:, None] * a + radius * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)


def test_hidden_neck_shift_moves_towards_the_far_end_only_without_a_visible_neck():
    c = np.array([0.0, 0.1, 0.8])
    pitch = np.deg2rad(30.0)
    away = np.array([0.0, -np.sin(pitch), np.cos(pitch)])  # horizontal, away from the camera
    r = 0.0325
    body = _cylinder_points(c, away, r, -0.08, 0.08)
    expected = 0.5 * 0.22 / 0.78 * 0.16  # half the neck of a bottle with this 0.16 m body
    for a in (away, -away):  # the axis sign does not change where the centre goes
        shift = hidden_neck_shift(body, a, c, r, 0.22)
        np.testing.assert_allclose(shift * a, expected * away, atol=0.003)
    # A visible neck (thinner, beyond one end of the body): the extent is already right.
    neck = _cylinder_points(c, away, 0.42 * r, 0.08, 0.125, n=300, seed=1)
    assert hidden_neck_shift(np.vstack([body, neck]), away, c, r, 0.22) == 0.0
    assert hidden_neck_shift(np.vstack([body, neck]), -away, c, r, 0.22) == 0.0
    # Seen side-on, the neck cannot hide behind the body; a fit that is not the body's.
    side = np.array([1.0, 0.0, 0.0])
    assert hidden_neck_shift(_cylinder_points(c, side, r, -0.08, 0.08), side, c, r, 0.22) == 0
    assert hidden_neck_shift(body, away, c, 0.5 * r, 0.22) == 0.0
    assert hidden_neck_shift(body, away, c, r, 0.0) == 0.0


def test_estimate_item_applies_the_hidden_neck_shift_to_bottles_only():
    # A bare 0.16 m body pointing away at 40 deg: as a bottle its neck must be hidden.
    depth, mask, centre = _ground_scene(0.0325, length=0.16, yaw_deg=40.0)
    pitch = np.deg2rad(30.0)
    yaw = np.deg2rad(40.0)
    away = np.cos(yaw) * np.array([0.0, -np.sin(pitch), np.cos(pitch)]) + np.sin(yaw) * np.array(
        [1.0, 0.0, 0.0]
    )
    on = estimate_item(_det(mask), depth, K)
    off = estimate_item(_det(mask), depth, K, PoseConfig(neck_fraction=0.0))
    assert np.linalg.norm(off.p_cam - centre) < 0.008
    moved = on.p_cam - off.p_cam
    assert float(moved @ away) == pytest.approx(0.5 * 0.22 / 0.78 * 0.16, abs=0.004)
    can = estimate_item(_det(mask, "can"), depth, K)
    np.testing.assert_allclose(can.p_cam, off.p_cam, atol=1e-9)
