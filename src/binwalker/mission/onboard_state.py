"""Where a mission run takes the robot's state from, and how far its belief was from the truth.

With `state="estimator"` (`estimation.onboard.STATE_SOURCES`) the deployed robot knows only its
sensors: `Onboard` (IMU, encoders, foot contacts and the state estimator, updated every physics
step) feeds the locomotion policy and the mission, whose pose is the estimator's odometry
started at the scenario's start pose (the operator places the robot there). Litter tracks,
the search and the station then live in that frame. With `state="truth"` both read the
simulator, as a baseline.

`EstimationWatch` compares the believed base pose with the simulator's every 0.1 s of
simulated time, for the report's `estimation` block only: nothing the robot does reads it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from binwalker.estimation.onboard import Onboard, check_state_source
from binwalker.estimation.tag_localiser import TagLocaliser
from binwalker.runtime.loop import Observer, RuntimeLoop, StateSource
from binwalker.world.fiducials import tag_size_m
from binwalker.world.scene import Scene

WATCH_PERIOD_S = 0.1


def make_state(
    scene: Scene,
    data: mujoco.MjData,
    legs: Any,
    state: str,
    seed: int,
    tags: Mapping[int, np.ndarray] | None = None,
    camera: Any = None,
) -> StateSource | None:
    """The run's state source for `state` ("estimator": an `Onboard` started at the robot's
    current pose in `data`, its noise stream from `seed`, observed by the locomotion policy
    when `legs` runs one; with the map's `tags` (T_map_tag by id) and the mission's `camera`
    (`perception_adapter.D435Camera`) a `TagLocaliser` round it, whose pose the camera's
    frames then carry; "truth": None, everything reads the simulator)."""
    check_state_source(state)
    if state == "truth":
        return None
    onboard = Onboard(scene.model, seed=[seed, 34], ground_z=scene.ground_height)
    onboard.start(data)
    policy = getattr(legs, "inner", legs)  # RecoveringLegs wraps the policy
    if hasattr(policy, "state"):
        policy.state = onboard
    if not tags or camera is None or not hasattr(camera, "pose_source"):
        return onboard
    cfg = camera.sensor.cfg
    localiser = TagLocaliser(
        onboard,
        tags,
        {i: tag_size_m(i) for i in tags},
        camera_mount(scene.model, data),
        camera.sensor.K,
        (cfg.width, cfg.height),
    )
    camera.pose_source = localiser.pose
    return localiser


def camera_mount(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """T_base_cam (4, 4): the onboard camera's optical frame in the base (the calibrated
    mount: a rigid transform, read once from the robot's model)."""
    from binwalker.perception.d435 import base_pose_world, camera_pose_world, invert_transform

    mujoco.mj_forward(model, data)
    return invert_transform(base_pose_world(model, data)) @ camera_pose_world(model, data)


def _yaw(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


class EstimationWatch:
    """The believed pose against the truth over a run (`observer()` for the runtime loop)."""

    def __init__(self, state: StateSource, base_qpos: np.ndarray) -> None:
        self.state = state
        self.base_qpos = base_qpos
        self.errors: list[float] = []  # horizontal position error [m]
        self.yaw_errors: list[float] = []  # [deg]
        self.distance = 0.0  # walked, horizontal [m]
        self._last_p: np.ndarray | None = None

    def observer(self) -> Observer:
        return Observer(WATCH_PERIOD_S, self._observe)

    def _observe(self, t: float, data: mujoco.MjData, loop: RuntimeLoop) -> None:
        p_true = data.qpos[self.base_qpos[:3]].copy()
        R_true = np.zeros(9)
        mujoco.mju_quat2Mat(R_true, data.qpos[self.base_qpos[3:]])
        p, R = self.state.pose()
        self.errors.append(float(np.linalg.norm((p - p_true)[:2])))
        dyaw = _yaw(R) - _yaw(R_true.reshape(3, 3))
        self.yaw_errors.append(math.degrees(math.atan2(math.sin(dyaw), math.cos(dyaw))))
        if self._last_p is not None:
            self.distance += float(np.linalg.norm((p_true - self._last_p)[:2]))
        self._last_p = p_true

    def report(self, data: mujoco.MjData) -> dict[str, Any]:
        """The report's `estimation` block: final and largest horizontal position error [m],
        final yaw error [deg], distance walked [m], the tag fixes taken and rejected (0
        without a localiser)."""
        self._observe(float(data.time), data, None)  # type: ignore[arg-type]
        return {
            "position_error_m_final": round(self.errors[-1], 4),
            "position_error_m_max": round(max(self.errors), 4),
            "yaw_error_deg_final": round(self.yaw_errors[-1], 3),
            "distance_walked_m": round(self.distance, 2),
            "tag_fixes": int(getattr(self.state, "tag_fixes", 0)),
            "tag_rejected": int(getattr(self.state, "tag_rejected", 0)),
        }
