"""Joint-space keyframe trajectories with minimum-jerk timing, stepped in simulated time.

A `JointTrajectory` goes from a start configuration through `Keyframe`s; each segment is a
minimum-jerk (quintic, zero velocity and acceleration at both ends) blend whose duration is the
shortest that keeps every joint within its speed limit: peak speed of a minimum-jerk segment is
1.875 * |dq| / T, so T = max(T_min, 1.875 * max_j |dq_j| / v_max_j). The gripper joint is part
of the configuration (index 6) with its own speed limit.

No clocks, sleeps or threads: `sample(t)` is a pure function of the trajectory time t [s].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ARM_SPEED_LIMIT = 3.0  # [rad/s] Z1 joint speed (vendor: about pi rad/s)
GRIPPER_SPEED_LIMIT = 3.0  # [rad/s]
MIN_JERK_PEAK = 1.875  # peak of d/ds of 10 s^3 - 15 s^4 + 6 s^5


def min_jerk(s: np.ndarray | float) -> np.ndarray | float:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of the phase s in [0, 1] (clipped)."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def min_jerk_rate(s: np.ndarray | float) -> np.ndarray | float:
    """d(min_jerk)/ds = 30 s^2 (1 - s)^2."""
    s = np.clip(s, 0.0, 1.0)
    return 30.0 * s * s * (1.0 - s) ** 2


@dataclass(frozen=True)
class Keyframe:
    """A target for the arm (6,) [rad] and the gripper [rad]; None keeps the previous value.

    hold: time to stay at the keyframe after reaching it [s]; min_time: shortest segment [s];
    speed_scale: fraction of the joint speed limits used for this segment (0, 1].
    """

    q_arm: np.ndarray | None = None
    gripper: float | None = None
    hold: float = 0.0
    min_time: float = 0.3
    speed_scale: float = 0.6


class JointTrajectory:
    """Arm + gripper trajectory through keyframes from `q_start` (7,) = (arm 6, gripper)."""

    def __init__(
        self,
        q_start: np.ndarray,
        keyframes: tuple[Keyframe, ...],
        v_max: np.ndarray | None = None,
    ) -> None:
        q = np.asarray(q_start, float).copy()
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_start must be 7 finite joint angles (6 arm + gripper), got {q}")
        if not keyframes:
            raise ValueError("a trajectory needs at least one keyframe")
        self.v_max = (
            np.array([ARM_SPEED_LIMIT] * 6 + [GRIPPER_SPEED_LIMIT]) if v_max is None else v_max
        )
        points = [q]
        durations, holds = [], []
        for k, kf in enumerate(keyframes):
            if not 0.0 < kf.speed_scale <= 1.0:
                raise ValueError(
                    f"keyframe {k}: speed_scale must be in (0, 1], got {kf.speed_scale}"
                )
            nxt = points[-1].copy()
            if kf.q_arm is not None:
                arm = np.asarray(kf.q_arm, float)
                if arm.shape != (6,) or not np.all(np.isfinite(arm)):
                    raise ValueError(f"keyframe {k}: q_arm must be 6 finite angles, got {arm}")
                nxt[:6] = arm
            if kf.gripper is not None:
                nxt[6] = float(kf.gripper)
            dq = np.abs(nxt - points[-1])
            t_speed = MIN_JERK_PEAK * float(np.max(dq / (self.v_max * kf.speed_scale)))
            durations.append(max(kf.min_time, t_speed))
            holds.append(max(0.0, kf.hold))
            points.append(nxt)
        self.points = np.array(points)  # (K + 1, 7)
        self.durations = np.array(durations)
        self.holds = np.array(holds)
        # Segment k occupies [starts[k], starts[k] + durations[k]], then its hold.
        self.starts = np.concatenate([[0.0], np.cumsum(self.durations + self.holds)[:-1]])
        self.duration = float(np.sum(self.durations + self.holds))

    @property
    def keyframes_q(self) -> np.ndarray:
        """Configurations reached at the end of each segment, (K, 7)."""
        return self.points[1:]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (7,) [rad] and velocity (7,) [rad/s] at trajectory time t [s]."""
        if t >= self.duration:
            return self.points[-1].copy(), np.zeros(7)
        k = int(np.searchsorted(self.starts, t, side="right") - 1)
        k = max(0, k)
        tau = t - self.starts[k]
        T = self.durations[k]
        a, b = self.points[k], self.points[k + 1]
        if tau >= T:
            return b.copy(), np.zeros(7)
        s = tau / T
        return a + (b - a) * min_jerk(s), (b - a) * min_jerk_rate(s) / T

    def peak_speed(self) -> np.ndarray:
        """Largest speed per joint over the trajectory [rad/s], (7,)."""
        return np.max(
            MIN_JERK_PEAK * np.abs(np.diff(self.points, axis=0)) / self.durations[:, None], axis=0
        )
