"""What the mission needs from perception and manipulation, as small Protocols and typed data.

The runtime loop passes data one way: camera -> `Perceiver` -> mission -> (`Manipulator`: IK,
grasp plans, primitives; velocity and pose commands) -> leg controller + arm PD -> physics.
Adapters in `binwalker.mission.adapters` wrap the real subsystems (`binwalker.perception`,
`binwalker.manipulation`) into these Protocols.

Frames: `world` (z up), `base` (trunk: x forward, y left, z up).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np


@dataclass(frozen=True)
class CameraFrame:
    """One onboard RGB-D capture at sim time `t` [s].

    rgb (H, W, 3) uint8; depth (H, W) float32 [m] (0 = invalid); segmentation (H, W) int32 geom
    ids or None (only a ground-truth segmenter may use it).
    """

    t: float
    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray | None = None


@dataclass(frozen=True)
class ItemEstimate:
    """A litter item seen by perception, in the base frame at capture time.

    kind: class name (e.g. "bottle_500ml"); p_base (3,) [m] item centre; axis_base (3,) unit
    principal axis or None (no clear axis: centroid grasp); score in [0, 1].
    """

    kind: str
    p_base: np.ndarray
    axis_base: np.ndarray | None
    score: float = 1.0


class Camera(Protocol):
    def capture(self, data: mujoco.MjData, t: float) -> CameraFrame: ...


class Perceiver(Protocol):
    def reset(self) -> None: ...

    def process(self, frame: CameraFrame) -> list[ItemEstimate]:
        """Detections in one frame ([] when nothing is seen)."""
        ...


@dataclass(frozen=True)
class ArmGoal:
    """A configuration for the arm PD and the leg controller's pose command.

    q_arm (6,) [rad]; height: base height offset from nominal [m]; pitch [rad, + nose down].
    """

    q_arm: np.ndarray
    height: float = 0.0
    pitch: float = 0.0


@dataclass(frozen=True)
class GraspSolution:
    """IK result for one item: the configurations above it, at it and after lifting it."""

    ok: bool
    reason: str = ""
    pre_grasp: ArmGoal | None = None
    grasp: ArmGoal | None = None
    lift: ArmGoal | None = None
    jaw_open: float = -1.2  # gripper opening for the approach [rad]


@dataclass(frozen=True)
class ArmMotion:
    """A joint-space motion on simulated time: `sample(t)` -> (q_arm (6,), q_gripper, height,
    pitch) for t in [0, duration] [s]; beyond `duration` it holds the last sample."""

    name: str
    duration: float
    sample: Callable[[float], tuple[np.ndarray, float, float, float]] = field(repr=False)


class Manipulator(Protocol):
    """The manipulation layer as the mission uses it."""

    def plan_grasp(self, item: ItemEstimate, q_arm: np.ndarray) -> GraspSolution:
        """IK for pre-grasp, grasp and lift of `item` from the current arm configuration."""
        ...

    def move(self, q_from: ArmGoal, q_to: ArmGoal, gripper: float, name: str = "move") -> ArmMotion:
        """A smooth joint-space motion between two goals with the gripper held at `gripper`."""
        ...

    def primitive(self, name: str, start: ArmGoal, gripper: float) -> ArmMotion:
        """One of the paper's primitives (`litter-loading`, `box-reaching`, `box-opening`,
        `rest-pose`, `open-gripper`, `close-gripper`) from the current state, or `release`
        (handle back down after box-opening, then open the jaws)."""
        ...

    def holding(self, q_gripper: float) -> bool:
        """Grasp verification from the gripper joint [rad]: closed on an item, not on air."""
        ...


@dataclass(frozen=True)
class Proprio:
    """The robot's own state as the mission sees it (its state estimate), sim time t [s].

    p_world (3,) base position [m]; yaw, roll, pitch [rad]; tilt: angle of the base z axis from
    vertical [rad]; q_arm (6,), q_gripper [rad]; ground_z: ground height under the base [m]
    from the prior map (0 on flat ground).
    """

    t: float
    p_world: np.ndarray
    yaw: float
    pitch: float
    tilt: float
    q_arm: np.ndarray
    q_gripper: float
    R_world_base: np.ndarray
    ground_z: float = 0.0

    def base_to_world(self, p_base: np.ndarray) -> np.ndarray:
        return self.p_world + self.R_world_base @ np.asarray(p_base, float)

    def world_to_base(self, p_world: np.ndarray) -> np.ndarray:
        return self.R_world_base.T @ (np.asarray(p_world, float) - self.p_world)
