"""AprilTag detection: the printed image, the pose from corners and depth, the rejections."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from binwalker.perception.tags import (
    TAG_CELLS,
    TagDetectorConfig,
    detect_tags,
    find_tag_corners,
    fit_plane,
    quad_centre,
    tag_image,
    view_angle_deg,
)

K = np.array([[615.0, 0.0, 319.5], [0.0, 615.0, 239.5], [0.0, 0.0, 1.0]])
SIZE = 0.16


def tag_pose(range_m: float, angle_deg: float, u_off: float = 0.0) -> np.ndarray:
    """T_cam_tag: the tag `range_m` ahead, turned `angle_deg` about its vertical axis."""
    a = math.radians(angle_deg)
    # facing the camera: tag z towards -camera z, tag y up (camera -y), tag x = camera x
    R_face = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    c, s = math.cos(a), math.sin(a)
    Ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    T = np.eye(4)
    T[:3, :3] = Ry @ R_face
    T[:3, 3] = [u_off, 0.0, range_m]
    return T


def render(T: np.ndarray, tag_id: int = 7, size: float = SIZE, shape=(480, 640)):
    """A synthetic RGB-D frame of one tag (quiet zone one cell) on a grey plane."""
    img = tag_image(tag_id, 20, 1)
    n = img.shape[0]
    plate = size * (TAG_CELLS + 2) / TAG_CELLS
    # image pixel (j, i) -> tag-plane (x, y)
    A = np.array([[plate / n, 0.0, -plate / 2], [0.0, -plate / n, plate / 2], [0.0, 0.0, 1.0]])
    H = K @ np.column_stack([T[:3, 0], T[:3, 1], T[:3, 3]]) @ A
    h, w = shape
    gray = cv2.warpPerspective(img, H, (w, h), flags=cv2.INTER_LINEAR, borderValue=110)
    rgb = np.repeat(gray[:, :, None], 3, axis=2)
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
    nrm = T[:3, 2]
    depth = (float(nrm @ T[:3, 3]) / (rays @ nrm)).astype(np.float32)
    return rgb, depth


def test_tag_image_has_quiet_zone_and_decodes():
    img = tag_image(42, px_per_cell=10, quiet_cells=2)
    assert img.shape == (120, 120) and img.dtype == np.uint8
    assert (img[:20] == 255).all() and (img[:, -20:] == 255).all()
    assert (img[20:30, 20:100] == 0).all()  # the black border cells
    framed = cv2.copyMakeBorder(img, 20, 20, 20, 20, cv2.BORDER_CONSTANT, value=255)
    found = find_tag_corners(np.repeat(framed[:, :, None], 3, axis=2))
    assert [i for i, _ in found] == [42]
    with pytest.raises(ValueError, match="outside"):
        tag_image(10_000)


def test_quad_centre_and_plane_fit():
    quad = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]])
    assert np.allclose(quad_centre(quad), [2.0, 1.0])
    pts = np.array([[x, y, 2.0 + 0.5 * x] for x in (-1, 0, 1) for y in (-1, 0, 1)], float)
    c, n, rms = fit_plane(pts)
    assert np.allclose(c, [0, 0, 2]) and rms < 1e-9
    assert np.allclose(n, np.array([0.5, 0.0, -1.0]) / math.hypot(0.5, 1.0))  # towards camera


@pytest.mark.parametrize("range_m,angle", [(0.8, 0.0), (1.5, 30.0), (2.0, 50.0)])
def test_pose_from_corners_and_depth(range_m, angle):
    T = tag_pose(range_m, angle, u_off=0.1)
    rgb, depth = render(T)
    (det,) = detect_tags(rgb, depth, K, SIZE)
    assert det.tag_id == 7 and det.usable
    assert np.linalg.norm(det.T_cam_tag[:3, 3] - T[:3, 3]) < 0.01
    c = (np.trace(T[:3, :3].T @ det.T_cam_tag[:3, :3]) - 1) / 2
    assert math.degrees(math.acos(min(1.0, c))) < 2.0
    assert det.range_m == pytest.approx(np.linalg.norm(T[:3, 3]), abs=0.01)
    assert det.view_angle_deg == pytest.approx(view_angle_deg(T), abs=2.0)
    # corners in the printed order: top-left is left of top-right and above bottom-left
    tl, tr, _, bl = det.corners_px
    assert tl[0] < tr[0] and tl[1] < bl[1]


def test_too_small_is_rejected():
    rgb, depth = render(tag_pose(1.0, 0.0), size=0.03)
    (det,) = detect_tags(rgb, depth, K, 0.03, TagDetectorConfig(min_side_px=25))
    assert not det.usable and det.reason.startswith("too small")


def test_edge_on_is_rejected():
    rgb, depth = render(tag_pose(0.7, 62.0))
    (det,) = detect_tags(rgb, depth, K, SIZE, TagDetectorConfig(max_view_angle_deg=55.0))
    assert det.reason.startswith("seen too edge-on")
    (ok,) = detect_tags(rgb, depth, K, SIZE)  # within the default 70 deg
    assert ok.usable


def test_missing_or_inconsistent_depth_is_rejected():
    rgb, depth = render(tag_pose(1.2, 10.0))
    (det,) = detect_tags(rgb, np.zeros_like(depth), K, SIZE)
    assert det.reason == "depth missing on the tag"
    (det,) = detect_tags(rgb, depth - 0.4, K, SIZE)  # something 0.4 m in front of the tag
    assert det.reason.startswith("depth range disagrees")
    bumpy = depth.copy()
    bumpy[::2] -= 0.15
    (det,) = detect_tags(rgb, bumpy, K, SIZE)
    assert not det.usable


def test_no_tag_no_detection():
    rgb = np.full((480, 640, 3), 128, np.uint8)
    assert detect_tags(rgb, np.ones((480, 640), np.float32), K, SIZE) == []
