"""Fiducial tags (AprilTag 36h11 via OpenCV's ArUco module): the printed image and the
detector that measures a tag's pose from an aligned RGB-D frame.

Frames. `camera` is the D435's optical frame (z forward, x right, y down; see
`perception.d435`). A tag's own frame has its origin at the centre of the black square, x to
the right and y up as one reads the printed tag, z out of the printed face (towards a viewer
who can read it). `tag_size_m` is the edge of the black square (8 x 8 cells: the 6 x 6 data
cells and a one-cell black border); the white quiet zone around it is not part of it.

Pose measurement (`detect_tags`): the four corners are found by the ArUco detector with
AprilTag corner refinement (sub-pixel edges); the orientation is OpenCV's IPPE_SQUARE
solution of the corners, of its two candidates the one whose normal agrees better with a
plane fitted to the depth inside the tag; the position lies on the ray through the tag's
centre pixel (the crossing of its diagonals: precise to a fraction of a pixel) at a range
that blends the range from the corners' size (error grows as range^2 / size) with the range
where that ray meets the depth plane (D435 stereo error, also ~range^2), each weighted by
the inverse of its variance. Detections too small in pixels, seen too edge-on, or with
missing or inconsistent depth carry a `reason` and are not used.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

TAG_FAMILY = "tag36h11"
TAG_CELLS = 8  # cells across the black square: 6 data + 2 border
# The colour stream tags are read from: the D435's 640 x 480 mode, twice the mission's
# perception frames. A 0.16 m tag 3 m away and 60 deg off axis spans 0.8 px per cell at
# 320 x 240 (undecodable) and 1.6 px at 640 x 480 (`binwalker eval tag`).
TAG_FRAME_SIZE = (640, 480)
_DICT = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
N_TAG_IDS = int(_DICT.bytesList.shape[0])  # 587 ids in the family


# why a decoded tag is not used (the part of `TagDetection.reason` before any colon)
REJECTIONS = (
    "too small",
    "seen too edge-on",
    "depth missing on the tag",
    "depth not flat on the tag",
    "depth range disagrees with the tag's size",
)


@dataclass(frozen=True)
class TagDetectorConfig:
    """Thresholds of `detect_tags`. Pixels [px], angles [deg], lengths [m]."""

    min_side_px: float = 12.0  # shortest quad side: below this the corners are unreliable
    # images below this width are enlarged 2x for the detector (tags 2 px per cell decode)
    upscale_below_px: int = 640
    max_view_angle_deg: float = 70.0  # tag normal vs the line of sight
    min_depth_fraction: float = 0.4  # valid depth pixels among those inside the tag
    max_plane_rms_m: float = 0.02  # depth plane residual beyond stereo noise
    # depth range and corner range may differ by this many combined sigmas (+ range_floor_m)
    range_sigmas: float = 4.0
    range_floor_m: float = 0.03
    # corner errors weighting the corners' range and tilt against the depth's (chosen on
    # `eval tag --seed 0`: the range prefers the depth more than the tilt does)
    corner_sigma_px: float = 0.3
    corner_tilt_sigma_px: float = 0.1
    stereo_sigma_at_1m: float = 0.0038  # D435 depth sigma at 1 m [m] (scales with range^2)
    correlated_share: float = 0.5  # of the depth variance, in a smooth field (`D435Config`)
    fuse_normal: bool = True  # blend the depth plane's normal into the orientation


@dataclass(frozen=True)
class TagDetection:
    """One decoded tag. corners_px (4, 2) [px] in the order top-left, top-right,
    bottom-right, bottom-left of the printed tag; T_cam_tag (4, 4) the tag's pose in the
    camera's optical frame; range_m the distance camera to tag centre [m]; view_angle_deg the
    angle between the tag's normal and the line to the camera [deg]; reason None when usable,
    else why the detection is not to be used."""

    tag_id: int
    corners_px: np.ndarray
    T_cam_tag: np.ndarray
    range_m: float
    view_angle_deg: float
    side_px: float
    reason: str | None = None  # "kind" or "kind: details", kind one of REJECTIONS

    @property
    def usable(self) -> bool:
        return self.reason is None


def tag_image(tag_id: int, px_per_cell: int = 16, quiet_cells: int = 1) -> np.ndarray:
    """The printed tag (S, S) uint8 (0 black, 255 white): the 8 x 8 cell tag with a white
    quiet zone of `quiet_cells` cells on every side; S = (8 + 2 quiet_cells) px_per_cell."""
    if not 0 <= int(tag_id) < N_TAG_IDS:
        raise ValueError(f"tag id {tag_id} outside the {TAG_FAMILY} family (0..{N_TAG_IDS - 1})")
    if px_per_cell < 1 or quiet_cells < 0:
        raise ValueError(f"px_per_cell {px_per_cell} must be >= 1, quiet_cells {quiet_cells} >= 0")
    inner = cv2.aruco.generateImageMarker(_DICT, int(tag_id), TAG_CELLS * px_per_cell, 1)
    pad = quiet_cells * px_per_cell
    return cv2.copyMakeBorder(inner, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


def _detector() -> cv2.aruco.ArucoDetector:
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_APRILTAG
    params.minMarkerPerimeterRate = 0.02  # 4 x 12 px at 640 px, below min_side_px anyway
    return cv2.aruco.ArucoDetector(_DICT, params)


_DETECTOR = _detector()


def tag_corners_tag_frame(tag_size_m: float) -> np.ndarray:
    """The black square's corners (4, 3) [m] in the tag frame, in `corners_px` order."""
    h = tag_size_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def quad_centre(corners_px: np.ndarray) -> np.ndarray:
    """The crossing of the quad's diagonals (2,) [px]: the image of the tag's centre."""
    a, c = corners_px[0], corners_px[2]
    b, d = corners_px[1], corners_px[3]
    u, v = c - a, d - b
    den = u[0] * v[1] - u[1] * v[0]
    if abs(den) < 1e-9:
        return corners_px.mean(axis=0)
    s = ((b[0] - a[0]) * v[1] - (b[1] - a[1]) * v[0]) / den
    return a + s * u


def _ippe_candidates(
    corners_px: np.ndarray, K: np.ndarray, tag_size_m: float
) -> list[tuple[np.ndarray, np.ndarray]]:
    """OpenCV's IPPE_SQUARE solutions [(R_cam_tag (3, 3), t (3,))], best reprojection first."""
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
        tag_corners_tag_frame(tag_size_m),
        corners_px.astype(np.float64),
        K.astype(np.float64),
        None,
        flags=cv2.SOLVEPNP_IPPE_SQUARE,
    )
    return [(cv2.Rodrigues(rvecs[i])[0], tvecs[i].reshape(3)) for i in range(n)]


def fit_plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Least-squares plane through points (N, 3): centroid (3,), unit normal (3,) pointing
    towards the origin (the camera), RMS residual [m]."""
    c = points.mean(axis=0)
    _, s, vt = np.linalg.svd(points - c, full_matrices=False)
    n = vt[2]
    if float(n @ c) > 0:
        n = -n
    return c, n, float(s[2] / math.sqrt(len(points)))


def tag_depth_points(
    depth: np.ndarray, K: np.ndarray, corners_px: np.ndarray, shrink: float = 0.8
) -> tuple[np.ndarray, int]:
    """Back-projected depth points (N, 3) [m] inside the tag quad shrunk by `shrink` about
    its centre (away from the depth edge band), and the number of pixels looked at."""
    centre = quad_centre(corners_px)
    quad = centre + shrink * (corners_px - centre)
    h, w = depth.shape
    x0, y0 = np.floor(quad.min(axis=0)).astype(int)
    x1, y1 = np.ceil(quad.max(axis=0)).astype(int)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
    if x1 < x0 or y1 < y0:
        return np.zeros((0, 3)), 0
    mask = np.zeros((y1 - y0 + 1, x1 - x0 + 1), np.uint8)
    cv2.fillConvexPoly(mask, np.round(quad - [x0, y0]).astype(np.int32), 1)
    vs, us = np.nonzero(mask)
    z = depth[y0 + vs, x0 + us].astype(np.float64)
    ok = z > 0
    u, v, z = (x0 + us)[ok], (y0 + vs)[ok], z[ok]
    pts = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)
    return pts, int(len(vs))


def _rotate_onto(R: np.ndarray, n_new: np.ndarray) -> np.ndarray:
    """R with the smallest rotation applied that turns its z axis onto unit n_new."""
    axis = np.cross(R[:, 2], n_new)
    s, c = float(np.linalg.norm(axis)), float(np.clip(R[:, 2] @ n_new, -1.0, 1.0))
    if s < 1e-12:
        return R
    return cv2.Rodrigues(axis / s * math.atan2(s, c))[0] @ R


def _fused_rotation(
    R: np.ndarray,
    fit: _DepthFit,
    side_px: float,
    tag_size_m: float,
    ray: np.ndarray,
    sig_z: float,
    cfg: TagDetectorConfig,
) -> np.ndarray:
    """R with its normal turned onto the inverse-variance blend of the corners' normal and
    the depth plane's. Corner tilt error [rad]: ~ sqrt(2 s / side) face on (the planar
    ambiguity), 2 s / (side sin(view angle)) oblique; depth tilt error: the stereo error
    over the fitted patch's extent (its correlated half does not average out)."""
    s = cfg.corner_tilt_sigma_px
    sin_view = math.sqrt(max(0.0, 1.0 - float(R[:, 2] @ -ray) ** 2))
    sig_p = min(math.sqrt(2.0 * s / side_px), 2.0 * s / (side_px * max(sin_view, 1e-3)))
    extent = 0.8 * tag_size_m  # the fitted patch (`tag_depth_points` shrink)
    sig_n = math.sqrt(2.0) * sig_z * math.sqrt(cfg.correlated_share) / extent
    w_p, w_n = 1.0 / sig_p**2, 1.0 / sig_n**2
    n = w_p * R[:, 2] + w_n * fit.normal
    return _rotate_onto(R, n / np.linalg.norm(n))


@dataclass(frozen=True)
class _DepthFit:
    points: int
    looked: int
    normal: np.ndarray | None = None
    centroid: np.ndarray | None = None
    rms: float = 0.0


def _depth_fit(depth: np.ndarray, K: np.ndarray, corners: np.ndarray) -> _DepthFit:
    pts, looked = tag_depth_points(depth, K, corners)
    if len(pts) < 6:
        return _DepthFit(len(pts), looked)
    c, n, rms = fit_plane(pts)
    return _DepthFit(len(pts), looked, n, c, rms)


def _measure(
    corners: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    tag_size_m: float,
    cfg: TagDetectorConfig,
) -> tuple[np.ndarray, str | None]:
    """T_cam_tag (4, 4) from corners and depth, and the reason to reject it (or None)."""
    cands = _ippe_candidates(corners, K, tag_size_m)
    fit = _depth_fit(depth, K, corners)
    R, t = cands[0]
    if fit.normal is not None and len(cands) > 1:
        R, t = max(cands, key=lambda rt: float(rt[0][:, 2] @ fit.normal))
    centre = quad_centre(corners)
    ray = np.linalg.solve(K, [centre[0], centre[1], 1.0])
    ray /= np.linalg.norm(ray)
    r_corner = float(np.linalg.norm(t))
    side = _min_side(corners)
    reason = None
    r = r_corner
    if fit.looked == 0 or fit.points < cfg.min_depth_fraction * fit.looked or fit.normal is None:
        reason = "depth missing on the tag"
    else:
        sig_z = cfg.stereo_sigma_at_1m * r_corner**2
        denom = float(ray @ fit.normal)
        r_depth = float(fit.centroid @ fit.normal) / denom if abs(denom) > 1e-6 else np.inf
        sig_c = r_corner * cfg.corner_sigma_px * math.sqrt(2.0) / max(side, 1.0)
        sig_d = sig_z / max(abs(denom), 0.1)
        if fit.rms > cfg.max_plane_rms_m + 2.0 * sig_z:
            reason = f"depth not flat on the tag: rms {fit.rms * 1000:.0f} mm"
        elif abs(r_depth - r_corner) > cfg.range_sigmas * math.hypot(sig_c, sig_d) + (
            cfg.range_floor_m
        ):
            reason = (
                f"depth range disagrees with the tag's size: {r_depth:.2f} m against "
                f"{r_corner:.2f} m"
            )
        else:
            w_c, w_d = 1.0 / sig_c**2, 1.0 / sig_d**2
            r = (w_c * r_corner + w_d * r_depth) / (w_c + w_d)
            if cfg.fuse_normal:
                R = _fused_rotation(R, fit, side, tag_size_m, ray, sig_z, cfg)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, r * ray
    return T, reason


def _min_side(corners: np.ndarray) -> float:
    return float(np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1).min())


def view_angle_deg(T_cam_tag: np.ndarray) -> float:
    """Angle [deg] between the tag's normal (its z axis) and the line from the tag to the
    camera: 0 seen face on, 90 edge-on."""
    to_cam = -T_cam_tag[:3, 3]
    n = np.linalg.norm(to_cam)
    c = float(T_cam_tag[:3, 2] @ to_cam / n) if n > 0 else 1.0
    return math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


def find_tag_corners(rgb: np.ndarray, upscale: int = 1) -> list[tuple[int, np.ndarray]]:
    """Decoded tags in an (H, W, 3) uint8 RGB image: [(tag id, corners (4, 2) [px])].
    upscale > 1 runs the detector on the image enlarged that many times (bicubic): the
    contours of tags a few pixels per cell across are then found and decoded."""
    gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
    if upscale > 1:
        gray = cv2.resize(gray, None, fx=upscale, fy=upscale, interpolation=cv2.INTER_CUBIC)
    corners, ids, _ = _DETECTOR.detectMarkers(gray)
    if ids is None:
        return []
    pairs = zip(ids.ravel(), corners, strict=True)
    # pixel centres: x_big = upscale (x + 0.5) - 0.5
    return [(int(i), (c.reshape(4, 2) + 0.5) / upscale - 0.5) for i, c in pairs]


def detect_tags(
    rgb: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    tag_size_m: float,
    cfg: TagDetectorConfig = TagDetectorConfig(),
) -> list[TagDetection]:
    """The tags in an aligned RGB-D frame: rgb (H, W, 3) uint8, depth (H, W) [m] (0 invalid),
    K (3, 3) [px] intrinsics, tag_size_m the black square's edge [m]. Every decoded tag is
    returned; those with a `reason` are not to be used (too small, too edge-on, depth missing
    or inconsistent with the tag's size)."""
    if rgb.ndim != 3 or rgb.shape[:2] != depth.shape:
        raise ValueError(f"rgb {rgb.shape} and depth {depth.shape} must be (H, W, 3) and (H, W)")
    if not tag_size_m > 0:
        raise ValueError(f"tag_size_m {tag_size_m} must be positive")
    upscale = 2 if rgb.shape[1] < cfg.upscale_below_px else 1
    out = []
    for tag_id, corners in find_tag_corners(rgb, upscale):
        side = _min_side(corners)
        T, reason = _measure(corners, depth, K, tag_size_m, cfg)
        angle = view_angle_deg(T)
        if side < cfg.min_side_px:
            reason = f"too small: {side:.1f} px < {cfg.min_side_px:.0f} px"
        elif angle > cfg.max_view_angle_deg:
            reason = f"seen too edge-on: {angle:.0f} deg > {cfg.max_view_angle_deg:.0f} deg"
        out.append(
            TagDetection(tag_id, corners, T, float(np.linalg.norm(T[:3, 3])), angle, side, reason)
        )
    return out
