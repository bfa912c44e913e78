"""`eval tag`: how far and how well the simulated D435 measures the station's tag.

The station (box and tag, as the scene builds it) stands on a ground plane; a free camera
with the onboard D435's intrinsics and noise model (`SimulatedD435`, colour effects on) is
placed on a seeded grid of range (camera to tag centre) x off-axis angle (tag normal to the
line of sight) cells, a few draws per cell: camera height from the tag's centre (0.10 m) to
1.0 m, the tag anywhere in the central 60 % of the image with its plate inside the frame,
roll within +-3 deg. Each frame runs `detect_tags`; a draw counts as detected when the
station's tag is decoded and usable. Errors compare the measured T_cam_tag with the true one:
position error [mm] (distance between the centres) and angle error [deg] (the angle of
R_true^T R_est).

`mounted` puts the whole robot standing in front of the tag, head-on, at increasing distances:
the camera's fixed 30 deg pitch decides where the tag is in the frame at all.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from binwalker.perception.d435 import D435Config, SimulatedD435, invert_transform
from binwalker.perception.tags import TAG_FRAME_SIZE, detect_tags
from binwalker.robot import constants as C
from binwalker.robot.camera import R_MJCAM_TO_OPTICAL, CameraIntrinsics
from binwalker.world.fiducials import (
    STATION_TAG_ID,
    STATION_TAG_SIZE_M,
    plate_half,
    station_tag_pose,
)
from binwalker.world.scene import Pose2D, add_station

RANGE_EDGES = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)  # [m]
ANGLE_EDGES = (0.0, 15.0, 30.0, 45.0, 60.0)  # [deg]
RATE_BAR = 0.9  # detection rate that counts for max_detection_range_m


@dataclass(frozen=True)
class TagEvalConfig:
    """What `eval tag` renders: `per_cell` draws per range x angle cell at width x height
    (by default the mission's tag frames, `perception.tags.TAG_FRAME_SIZE`). occluder: a box
    hiding the tag from the camera (a check that the figures come from the images)."""

    per_cell: int = 8
    seed: int = 0
    width: int = TAG_FRAME_SIZE[0]
    height: int = TAG_FRAME_SIZE[1]
    rgb_effects: float = 1.0
    occluder: bool = False
    mounted_step_m: float = 0.1


@dataclass(frozen=True)
class Draw:
    range_m: float
    angle_deg: float
    T_world_cam: np.ndarray


def _tag_scene(cfg: TagEvalConfig) -> tuple[mujoco.MjModel, np.ndarray]:
    """Ground, station (at the origin, yaw 0) and a mocap camera named as the onboard D435."""
    spec = mujoco.MjSpec()
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    spec.worldbody.add_light(
        pos=[0, 0, 6], dir=[0.3, 0.2, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], rgba=[0.3, 0.45, 0.2, 1.0]
    )
    add_station(spec, Pose2D(0.0, 0.0, 0.0), 0.0)
    T_tag = station_tag_pose(0.0, 0.0, 0.0, 0.0)
    if cfg.occluder:  # a box just in front of the tag, wider than its plate
        p = T_tag[:3, 3] + 0.15 * T_tag[:3, 2]
        spec.worldbody.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.3, 0.25], pos=p.tolist()
        )
    body = spec.worldbody.add_body(name=C.CAMERA_BODY, mocap=True)
    cam = body.add_camera(name=C.CAMERA_NAME)
    cam.fovy = CameraIntrinsics().scaled(cfg.width, cfg.height).fovy_deg
    return spec.compile(), T_tag


def look_at(p_cam: np.ndarray, target: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """R_world_cam (3, 3) of an optical frame at p_cam whose z axis points at target, image
    x level with the ground (then rolled by `roll` [rad] about z)."""
    z = target - p_cam
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z])
    c, s = math.cos(roll), math.sin(roll)
    return R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _turn_z_onto(v: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking the z axis onto the direction of v."""
    v = v / np.linalg.norm(v)
    axis = np.cross([0.0, 0.0, 1.0], v)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3)
    w = axis / s * math.atan2(s, float(v[2]))
    return cv2.Rodrigues(w)[0]


def draw_poses(cfg: TagEvalConfig, T_world_tag: np.ndarray, K: np.ndarray) -> list[Draw]:
    """The seeded camera poses of the grid (see the module docstring)."""
    rng = np.random.default_rng(cfg.seed)
    p_tag, R_tag = T_world_tag[:3, 3], T_world_tag[:3, :3]
    out = []
    for r0, r1 in itertools.pairwise(RANGE_EDGES):
        for a0, a1 in itertools.pairwise(ANGLE_EDGES):
            for _ in range(cfg.per_cell):
                r = float(rng.uniform(r0, r1))
                th = math.radians(float(rng.uniform(a0, a1)))
                hi = math.asin(np.clip((1.0 - p_tag[2]) / r, -1, 1))
                el = float(rng.uniform(0.0, min(th, hi)))  # camera at or above the tag
                az = math.acos(np.clip(math.cos(th) / math.cos(el), -1.0, 1.0))
                az *= float(rng.choice([-1.0, 1.0]))
                d_tag = np.array(
                    [math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)]
                )
                p_cam = p_tag + r * (R_tag @ d_tag)
                R = look_at(p_cam, p_tag, math.radians(float(rng.uniform(-3, 3))))
                # turn the camera so the tag lands at a random pixel in the central 60 %
                # (with the whole plate and a margin in the frame)
                half_px = 0.6 * plate_half(STATION_TAG_SIZE_M) * 2 * K[0, 0] / r
                su = max(0.0, min(0.3 * cfg.width, cfg.width / 2 - half_px))
                sv = max(0.0, min(0.3 * cfg.height, cfg.height / 2 - half_px))
                du = rng.uniform(-su, su) / K[0, 0]
                dv = rng.uniform(-sv, sv) / K[1, 1]
                R = R @ _turn_z_onto(np.array([du, dv, 1.0])).T
                T = np.eye(4)
                T[:3, :3], T[:3, 3] = R, p_cam
                out.append(Draw(r, math.degrees(th), T))
    return out


def pose_errors(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """Position error [mm] and rotation angle error [deg] between two poses."""
    dp = 1000.0 * float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]))
    c = (np.trace(T_true[:3, :3].T @ T_est[:3, :3]) - 1.0) / 2.0
    return dp, math.degrees(math.acos(float(np.clip(c, -1.0, 1.0))))


def _set_camera(data: mujoco.MjData, T_world_cam: np.ndarray) -> None:
    R_mj = T_world_cam[:3, :3] @ R_MJCAM_TO_OPTICAL.T
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R_mj.reshape(9))
    data.mocap_pos[0], data.mocap_quat[0] = T_world_cam[:3, 3], q


def _bin_label(edges: tuple[float, ...], k: int, unit: str) -> str:
    return f"{edges[k]:g}-{edges[k + 1]:g}{unit}"


def _bin(edges: tuple[float, ...], x: float) -> int:
    return min(int(np.searchsorted(edges, x, side="right")) - 1, len(edges) - 2)


def _median(xs: list[float]) -> float | None:
    return float(np.median(xs)) if xs else None


def _p90(xs: list[float]) -> float | None:
    return float(np.percentile(xs, 90)) if xs else None


def run_draws(cfg: TagEvalConfig) -> list[dict]:
    """One record per draw: range, angle, whether detected, errors, the rejection reason,
    the time `detect_tags` took [ms]."""
    model, T_tag = _tag_scene(cfg)
    data = mujoco.MjData(model)
    cam = SimulatedD435(
        model, D435Config(width=cfg.width, height=cfg.height), cfg.seed, cfg.rgb_effects
    )
    records = []
    try:
        for draw in draw_poses(cfg, T_tag, cam.K):
            _set_camera(data, draw.T_world_cam)
            mujoco.mj_forward(model, data)
            frame = cam.capture(data)
            T_true = invert_transform(frame.T_world_cam) @ T_tag
            t0 = time.perf_counter()
            dets = detect_tags(frame.rgb, frame.depth, frame.K, STATION_TAG_SIZE_M)
            ms = 1000.0 * (time.perf_counter() - t0)
            mine = [d for d in dets if d.tag_id == STATION_TAG_ID]
            rec = {
                "range_m": draw.range_m,
                "angle_deg": draw.angle_deg,
                "detected": False,
                "detect_ms": ms,
            }
            if mine and mine[0].usable:
                dp, da = pose_errors(mine[0].T_cam_tag, T_true)
                rec.update(detected=True, position_error_mm=dp, angle_error_deg=da)
            elif mine:
                rec["reason"] = mine[0].reason
            records.append(rec)
    finally:
        cam.close()
    return records


def _max_range(rates: np.ndarray) -> float:
    """The upper edge of the farthest range bin such that it and every nearer one have a
    detection rate of at least RATE_BAR [m] (0 when the nearest bin has not)."""
    out = 0.0
    for i, rate in enumerate(rates):
        if rate < RATE_BAR:
            break
        out = RANGE_EDGES[i + 1]
    return out


def summarise(records: list[dict]) -> dict:
    """The report's figures from the per-draw records."""
    nr, na = len(RANGE_EDGES) - 1, len(ANGLE_EDGES) - 1
    hit = np.zeros((nr, na))
    tot = np.zeros((nr, na))
    pos_by_angle: list[list[float]] = [[] for _ in range(na)]
    ang_by_angle: list[list[float]] = [[] for _ in range(na)]
    rejected: dict[str, int] = {}
    for rec in records:
        i, j = _bin(RANGE_EDGES, rec["range_m"]), _bin(ANGLE_EDGES, rec["angle_deg"])
        tot[i, j] += 1
        hit[i, j] += rec["detected"]
        if rec["detected"] and rec["range_m"] <= 2.0:
            pos_by_angle[j].append(rec["position_error_mm"])
            ang_by_angle[j].append(rec["angle_error_deg"])
        if "reason" in rec:
            key = rec["reason"].split(":")[0]
            rejected[key] = rejected.get(key, 0) + 1
    rate_r = hit.sum(axis=1) / np.maximum(tot.sum(axis=1), 1)
    rate_a = hit.sum(axis=0) / np.maximum(tot.sum(axis=0), 1)
    max_range = _max_range(rate_r)
    pos = [x for xs in pos_by_angle for x in xs]
    ang = [x for xs in ang_by_angle for x in xs]
    return {
        "frames": len(records),
        "detection_rate_by_range": {
            _bin_label(RANGE_EDGES, i, " m"): float(rate_r[i]) for i in range(nr)
        },
        "detection_rate_by_angle": {
            _bin_label(ANGLE_EDGES, j, " deg"): float(rate_a[j]) for j in range(na)
        },
        "detection_rate_by_range_and_angle": {
            _bin_label(RANGE_EDGES, i, " m"): {
                _bin_label(ANGLE_EDGES, j, " deg"): float(hit[i, j] / max(tot[i, j], 1))
                for j in range(na)
            }
            for i in range(nr)
        },
        "max_detection_range_m": max_range,
        "max_detection_range_m_by_angle": {
            _bin_label(ANGLE_EDGES, j, " deg"): _max_range(hit[:, j] / np.maximum(tot[:, j], 1))
            for j in range(na)
        },
        "max_detection_range_definition": (
            f"upper edge of the farthest range bin such that it and every nearer bin have a "
            f"detection rate >= {RATE_BAR} over all off-axis angles 0-60 deg (by_angle: "
            "the same within each angle bin)"
        ),
        "position_error_mm_median_within_2m": _median(pos),
        "position_error_mm_p90_within_2m": _p90(pos),
        "angle_error_deg_median_within_2m": _median(ang),
        "angle_error_deg_p90_within_2m": _p90(ang),
        "position_error_mm_median_within_2m_by_angle": {
            _bin_label(ANGLE_EDGES, j, " deg"): _median(pos_by_angle[j]) for j in range(na)
        },
        "angle_error_deg_median_within_2m_by_angle": {
            _bin_label(ANGLE_EDGES, j, " deg"): _median(ang_by_angle[j]) for j in range(na)
        },
        "rejected": rejected,
        "detect_ms_median": _median([r["detect_ms"] for r in records]),
        "detect_ms_p90": _p90([r["detect_ms"] for r in records]),
    }


def mounted_sweep(cfg: TagEvalConfig) -> dict:
    """The robot standing head-on in front of the station's tag (scene built as a mission
    builds it), the onboard D435 at cfg's resolution: for each horizontal distance from the
    camera to the tag (0.3-3.0 m, `mounted_step_m` apart) whether the tag is decoded and
    usable; the nearest and farthest distance it is."""
    from binwalker.perception.d435 import camera_pose_world
    from binwalker.world.scene import SceneConfig, build_scene

    scene = build_scene(SceneConfig(robot=Pose2D(-3.0, 0.0, 0.0), station=Pose2D(0.0, 0.0, 0.0)))
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    mujoco.mj_forward(scene.model, data)
    T_tag = station_tag_pose(0.0, 0.0, 0.0, 0.0)
    base = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, C.BASE_BODY)
    cam_ahead = float(camera_pose_world(scene.model, data)[0, 3] - data.xpos[base][0])
    free = int(scene.index.base_qpos[0])
    cam = SimulatedD435(
        scene.model, D435Config(width=cfg.width, height=cfg.height), cfg.seed, cfg.rgb_effects
    )
    seen = []
    try:
        n = int(round((3.0 - 0.3) / cfg.mounted_step_m)) + 1
        for d in np.linspace(0.3, 3.0, n):
            data.qpos[free] = T_tag[0, 3] - d - cam_ahead
            mujoco.mj_forward(scene.model, data)
            frame = cam.capture(data)
            ok = any(
                x.tag_id == STATION_TAG_ID and x.usable
                for x in detect_tags(frame.rgb, frame.depth, frame.K, STATION_TAG_SIZE_M)
            )
            if ok:
                seen.append(float(d))
    finally:
        cam.close()
    return {
        "mounted_detected_distances_m": [round(d, 3) for d in seen],
        "mounted_nearest_m": min(seen) if seen else None,
        "mounted_farthest_m": max(seen) if seen else None,
    }


def evaluate_tags(cfg: TagEvalConfig, mounted: bool = True) -> dict:
    """`eval tag`: the grid's figures (`summarise`), the mounted sweep, and what was run."""
    report = {
        "resolution": [cfg.width, cfg.height],
        "tag_size_m": STATION_TAG_SIZE_M,
        "tag_id": STATION_TAG_ID,
        "per_cell": cfg.per_cell,
        "seed": cfg.seed,
        "tag_hidden": cfg.occluder,
    }
    report |= summarise(run_draws(cfg))
    if mounted:
        report |= mounted_sweep(cfg)
    return report
