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

from binwalker.mission.retry import AttemptPlan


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
class ArmMotion:
    """A joint-space motion on simulated time: `sample(t)` -> (q_arm (6,), q_gripper, height,
    pitch) for t in [0, duration] [s]; beyond `duration` it holds the last sample."""

    name: str
    duration: float
    sample: Callable[[float], tuple[np.ndarray, float, float, float]] = field(repr=False)


# Phases of a grasp session, in order; the mission's states of the same names follow them.
GRASP_PHASES: tuple[str, ...] = (
    "ik",
    "pre-grasp",
    "grasp",
    "verify",
    "litter-loading",
    "open-gripper",
    "rest-pose",
    "done",
)


class GraspSession(Protocol):
    """One pick-and-load of one item, stepped in simulated time by the mission.

    phase: one of GRASP_PHASES or "failed"; failure: why (when failed); failure_kind: "ik"
    (no reachable grasp), "missed" (closed on air) or "dropped" (lost after closing). A
    session may also have `lost_at`: the world position (3,) [m] of the gripper when a
    dropped item was lost (None: not known).
    """

    phase: str
    failure: str
    failure_kind: str

    def update(self, dt: float, proprio: Proprio) -> ArmGoal:
        """Advance by dt [s]; returns the arm goal (q_arm, height offset, pitch) and sets
        `gripper` (the gripper target [rad])."""
        ...

    @property
    def gripper(self) -> float: ...


class Manipulator(Protocol):
    """The manipulation layer as the mission uses it."""

    def start_grasp(
        self,
        kind: str,
        p_world: np.ndarray,
        axis_world: np.ndarray | None,
        attempt: AttemptPlan | None = None,
    ) -> GraspSession:
        """A session that plans (IK with base height and pitch), reaches the pre-grasp,
        descends and closes, verifies and lifts, loads the item into the cabinet, opens the
        gripper and returns to the rest pose. The item comes from perception (world frame);
        `attempt` (None: the default grasp) gives the mode, wrist turn and ground height."""
        ...

    def primitive(self, name: str, start: ArmGoal, gripper: float) -> ArmMotion:
        """One of the paper's primitives (`litter-loading`, `box-reaching`, `box-opening`,
        `rest-pose`, `open-gripper`, `close-gripper`) from the current state, or `release`
        (let go of the handle after box-opening)."""
        ...


@dataclass(frozen=True)
class Proprio:
    """The robot's own state as the mission sees it (its state estimate), sim time t [s].

    p_world (3,) base position [m]; yaw, roll, pitch [rad]; tilt: angle of the base z axis from
    vertical [rad]; q_arm (6,), q_gripper [rad]; ground_z: ground height under the base [m]
    from the prior map (0 on flat ground); fix_walk_m: the distance walked [m] since the pose
    was last fixed against the map (a tag); 0 when the pose is
    known exactly (the simulator's truth), None when it rests on odometry alone.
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
    fix_walk_m: float | None = 0.0

    def base_to_world(self, p_base: np.ndarray) -> np.ndarray:
        return self.p_world + self.R_world_base @ np.asarray(p_base, float)

    def world_to_base(self, p_world: np.ndarray) -> np.ndarray:
        return self.R_world_base.T @ (np.asarray(p_world, float) - self.p_world)
