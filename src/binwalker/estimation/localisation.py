"""Localisation against fiducial tags at known map poses: the map-from-odometry correction.

Frames. `odom`: the odometry source's frame (`Onboard.pose()`; the map frame at the start
pose, then drifting). `map`: the prior map's frame (`mission.prior_map.MapInfo.tags` holds
T_map_tag of every known tag). `base`: the trunk; `camera`: the D435's optical frame. The
correction is planar, C = (x, y, yaw): p_map = Rz(yaw) p_odom + (x, y, 0), R_map = Rz(yaw)
R_odom; height, roll and pitch stay the odometry's (gravity observes roll and pitch).

A tag fix: the measured T_cam_tag, the tag's known T_map_tag and the camera mount T_base_cam
give the base pose in the map, T_map_base = T_map_tag inv(T_cam_tag) inv(T_base_cam), hence a
measured correction C_meas. Rules (`LocaliserConfig`):
- gate: the fix's base pose must lie within `gate_m` + `gate_per_m` x (odometry distance since
  the last accepted fix) and `gate_yaw_deg` of the believed one, else it is rejected;
- a real offset (a slip, a long walk since the last tag) is accepted once `agree_n` consecutive
  gated fixes agree with each other (within `agree_m`, `agree_yaw_deg`) over at most
  `agree_window_s`: the correction then moves to their mean. A single wild fix never moves it;
- smooth: an accepted fix moves the target correction by `gain` of its innovation; the applied
  correction follows the target with the base's displacement limited to `rate_m_s` and its
  heading change to `rate_deg_s` (advanced in `step` by the data's time and at each fix).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from binwalker.errors import UserError


class Odometry(Protocol):
    """An odometry source, as `estimation.onboard.Onboard`."""

    def step(self, data: Any) -> Any: ...

    def pose(self) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class LocaliserConfig:
    """Gates, agreement and smoothing of tag fixes. Lengths [m], angles [deg], times [s]."""

    gate_m: float = 0.25
    gate_per_m: float = 0.02  # grows with the odometry distance since the last accepted fix
    gate_yaw_deg: float = 8.0
    agree_n: int = 3
    agree_m: float = 0.08
    agree_yaw_deg: float = 3.0
    agree_window_s: float = 3.0
    gain: float = 0.5
    rate_m_s: float = 0.2
    rate_deg_s: float = 10.0

    def __post_init__(self) -> None:
        for name in ("gate_m", "gate_yaw_deg", "agree_m", "agree_yaw_deg", "rate_m_s"):
            if not getattr(self, name) > 0:
                raise UserError(f"LocaliserConfig.{name} {getattr(self, name)} must be positive")
        if not 0.0 < self.gain <= 1.0:
            raise UserError(f"LocaliserConfig.gain {self.gain} must be in (0, 1]")
        if self.agree_n < 2:
            raise UserError(f"LocaliserConfig.agree_n {self.agree_n} must be at least 2")


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def yaw_of(R: np.ndarray) -> float:
    """Heading [rad] of a rotation's x axis in the ground plane."""
    return math.atan2(float(R[1, 0]), float(R[0, 0]))


def rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def base_in_map(T_map_tag: np.ndarray, T_cam_tag: np.ndarray, T_base_cam: np.ndarray) -> np.ndarray:
    """T_map_base (4, 4) implied by a tag measured at T_cam_tag from a camera at T_base_cam."""
    return T_map_tag @ _inv(T_cam_tag) @ _inv(T_base_cam)


def correction_from(T_map_base: np.ndarray, p_odom: np.ndarray, R_odom: np.ndarray):
    """The planar correction (x, y, yaw) taking the odometry's base pose onto T_map_base."""
    yaw = wrap(yaw_of(T_map_base[:3, :3]) - yaw_of(R_odom))
    xy = T_map_base[:2, 3] - (rot_z(yaw) @ p_odom)[:2]
    return np.array([xy[0], xy[1], yaw])


def apply(c: np.ndarray, p_odom: np.ndarray, R_odom: np.ndarray):
    """The map-frame pose (p (3,), R (3, 3)) of an odometry pose under correction c."""
    Rz = rot_z(float(c[2]))
    return Rz @ p_odom + np.array([c[0], c[1], 0.0]), Rz @ R_odom


def planar(c: np.ndarray) -> np.ndarray:
    """The (3, 3) homogeneous transform of a planar correction (x, y, yaw): map from odometry."""
    cy, sy = math.cos(float(c[2])), math.sin(float(c[2]))
    return np.array([[cy, -sy, float(c[0])], [sy, cy, float(c[1])], [0.0, 0.0, 1.0]])


def shift_point(D: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Point p (3,) moved by the planar transform D (3, 3) (height unchanged)."""
    q = np.array(p, float)
    q[:2] = D[:2, :2] @ q[:2] + D[:2, 2]
    return q


def shift_axis(D: np.ndarray, a: np.ndarray | None) -> np.ndarray | None:
    """Direction a (3,) turned by the planar transform D (3, 3)."""
    if a is None:
        return None
    b = np.array(a, float)
    b[:2] = D[:2, :2] @ b[:2]
    return b


class Localiser:
    """The map-frame pose of the base: an odometry source plus a correction from tag fixes.

    tags: T_map_tag (4, 4) of each known tag id (`MapInfo.tags`). The correction starts at
    `initial` (x, y, yaw; zero: odometry and map frames coincide at the start)."""

    def __init__(
        self,
        odometry: Odometry,
        tags: Mapping[int, np.ndarray],
        cfg: LocaliserConfig | None = None,
        initial: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.odometry = odometry
        self.tags = {int(k): np.asarray(v, float) for k, v in tags.items()}
        self.cfg = cfg or LocaliserConfig()
        self.target = np.array(initial, float)  # the correction the fixes ask for
        self.applied = self.target.copy()  # the correction in use (follows the target)
        self.tag_fixes = 0
        self.tag_rejected = 0
        self.last_reason: str | None = None
        self._t: float | None = None
        self._p_last_fix: np.ndarray | None = None  # odometry position at the last accepted fix
        self._pending: list[tuple[float, np.ndarray]] = []  # (t, C_meas) of gated fixes

    @property
    def last_fix_odometry(self) -> np.ndarray | None:
        """The odometry position (3,) [m] at the last accepted fix (None: none yet)."""
        return None if self._p_last_fix is None else self._p_last_fix.copy()

    def step(self, data: Any) -> Any:
        """Step the odometry (after each physics step) and slew the correction."""
        out = self.odometry.step(data)
        t = getattr(data, "time", None)
        if t is not None:
            self.advance(float(t))
        return out

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The base position (3,) [m] and rotation (3, 3), map from base."""
        p, R = self.odometry.pose()
        return apply(self.applied, np.asarray(p, float), np.asarray(R, float))

    def advance(self, t: float) -> None:
        """Move the applied correction towards the target, rate-limited, up to time t [s]."""
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t if self._t is None else max(self._t, t)
        if dt <= 0.0 or np.array_equal(self.applied, self.target):
            return
        p, R = self.odometry.pose()
        p = np.asarray(p, float)
        p_now, _ = apply(self.applied, p, R)
        p_goal, _ = apply(self.target, p, R)
        dp = p_goal[:2] - p_now[:2]
        dyaw = wrap(float(self.target[2] - self.applied[2]))
        s = 1.0
        if np.linalg.norm(dp) > 1e-12:
            s = min(s, self.cfg.rate_m_s * dt / float(np.linalg.norm(dp)))
        if abs(dyaw) > 1e-12:
            s = min(s, math.radians(self.cfg.rate_deg_s) * dt / abs(dyaw))
        if s >= 1.0:
            self.applied = self.target.copy()
            return
        yaw = wrap(float(self.applied[2]) + s * dyaw)
        xy = p_now[:2] + s * dp - (rot_z(yaw) @ p)[:2]
        self.applied = np.array([xy[0], xy[1], yaw])

    def fix(self, measured: Any, tag_id: int, T_base_cam: np.ndarray, t: float) -> bool:
        """Use one tag measurement: `measured` a `perception.tags.TagDetection` or its
        T_cam_tag (4, 4); T_base_cam (4, 4) the camera mount; t the frame's time [s].
        Returns whether it was accepted (see the module docstring for the rules)."""
        self.advance(t)
        T_cam_tag = getattr(measured, "T_cam_tag", measured)
        reason = getattr(measured, "reason", None)
        if reason is None and int(tag_id) not in self.tags:
            reason = f"tag {tag_id} not on the map"
        if reason is not None:
            return self._reject(reason)
        p_odom, R_odom = (np.asarray(a, float) for a in self.odometry.pose())
        T_mb = base_in_map(self.tags[int(tag_id)], np.asarray(T_cam_tag, float), T_base_cam)
        c_meas = correction_from(T_mb, p_odom, R_odom)
        p_belief, R_belief = apply(self.target, p_odom, R_odom)
        d_m = float(np.linalg.norm(T_mb[:2, 3] - p_belief[:2]))
        d_yaw = abs(math.degrees(wrap(yaw_of(T_mb[:3, :3]) - yaw_of(R_belief))))
        last = p_odom if self._p_last_fix is None else self._p_last_fix
        walked = float(np.linalg.norm(p_odom - last))
        gate = self.cfg.gate_m + self.cfg.gate_per_m * walked
        if d_m <= gate and d_yaw <= self.cfg.gate_yaw_deg:
            self._pending.clear()
            self._accept(c_meas, self.cfg.gain, p_odom)
            return True
        self._pending = [(tp, c) for tp, c in self._pending if t - tp <= self.cfg.agree_window_s]
        self._pending.append((t, c_meas))
        agreed = self._agreed()
        if agreed is not None:
            self._pending.clear()
            self._accept(agreed, 1.0, p_odom)
            return True
        return self._reject(f"{d_m:.2f} m / {d_yaw:.1f} deg from the belief (gate {gate:.2f} m)")

    def _agreed(self) -> np.ndarray | None:
        """The mean of the last `agree_n` gated corrections if they agree, else None."""
        if len(self._pending) < self.cfg.agree_n:
            return None
        cs = np.array([c for _, c in self._pending[-self.cfg.agree_n :]])
        ref = cs[-1]
        dyaw = np.array([wrap(float(a)) for a in cs[:, 2] - ref[2]])
        if np.abs(np.degrees(dyaw)).max() > self.cfg.agree_yaw_deg:
            return None
        if np.linalg.norm(cs[:, :2] - ref[:2], axis=1).max() > self.cfg.agree_m:
            return None
        return np.array([*cs[:, :2].mean(axis=0), wrap(ref[2] + float(dyaw.mean()))])

    def _accept(self, c_meas: np.ndarray, gain: float, p_odom: np.ndarray) -> None:
        d = c_meas - self.target
        d[2] = wrap(float(d[2]))
        self.target = self.target + gain * d
        self.target[2] = wrap(float(self.target[2]))
        self._p_last_fix = p_odom.copy()
        self.tag_fixes += 1
        self.last_reason = None

    def _reject(self, reason: str) -> bool:
        self.tag_rejected += 1
        self.last_reason = reason
        return False
