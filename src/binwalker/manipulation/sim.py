"""Simulation helpers for manipulation: arm servo targets with gravity compensation, robot
state as the manipulation layer sees it, and a small standing-robot test world.

The arm's MuJoCo position servos track `ctrl`; like the Z1's own controller we add gravity
compensation by shifting each target by tau_gravity / kp, so the joints settle on the commanded
angles under load (without it the shoulder sags ~0.01 rad, ~6 mm at the tool).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig, build_robot_spec
from binwalker.robot.index import RobotIndex
from binwalker.robot.stand import StandController
from binwalker.world.litter import add_litter


@dataclass(frozen=True)
class RobotObs:
    """What the manipulation layer reads from the robot each control step.

    q_arm (6) [rad]; gripper [rad]; base_pos (3) [m] and base_rot (3, 3) in the world frame;
    ground_z: ground height under the base [m].
    """

    q_arm: np.ndarray
    gripper: float
    base_pos: np.ndarray
    base_rot: np.ndarray
    ground_z: float = 0.0

    @property
    def base_height(self) -> float:
        """Base origin above the ground [m]."""
        return float(self.base_pos[2] - self.ground_z)

    @property
    def base_pitch(self) -> float:
        """Base pitch [rad], + nose down: the angle of base x below the horizontal."""
        x = self.base_rot[:, 0]
        return float(np.arctan2(-x[2], np.hypot(x[0], x[1])))

    @property
    def base_yaw(self) -> float:
        x = self.base_rot[:, 0]
        return float(np.arctan2(x[1], x[0]))

    def world_to_ground(self, p_world: np.ndarray) -> np.ndarray:
        """A world point in the IK's ground frame (origin under the base, x along heading)."""
        c, s = np.cos(self.base_yaw), np.sin(self.base_yaw)
        d = np.asarray(p_world, float) - np.array([self.base_pos[0], self.base_pos[1], 0.0])
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2] - self.ground_z])

    def world_dir_to_ground(self, v_world: np.ndarray) -> np.ndarray:
        c, s = np.cos(self.base_yaw), np.sin(self.base_yaw)
        v = np.asarray(v_world, float)
        return np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])


def robot_obs(data: mujoco.MjData, idx: RobotIndex, ground_z: float = 0.0) -> RobotObs:
    """`RobotObs` from the simulator state (ground truth base pose)."""
    if idx.arm_qpos is None or idx.gripper_qpos is None:
        raise ValueError("the model has no arm: build it with RobotConfig(with_arm=True)")
    return RobotObs(
        q_arm=data.qpos[idx.arm_qpos].copy(),
        gripper=float(data.qpos[idx.gripper_qpos]),
        base_pos=data.xpos[idx.base_body].copy(),
        base_rot=data.xmat[idx.base_body].reshape(3, 3).copy(),
        ground_z=ground_z,
    )


def apply_arm_targets(
    model: mujoco.MjModel, data: mujoco.MjData, idx: RobotIndex, q_des: np.ndarray
) -> None:
    """Write arm (6) + gripper targets (7,) [rad] into `data.ctrl`, gravity-compensated."""
    if idx.arm_ctrl is None or idx.arm_qvel is None or idx.gripper_ctrl is None:
        raise ValueError("the model has no arm: build it with RobotConfig(with_arm=True)")
    q_des = np.asarray(q_des, float)
    kp = model.actuator_gainprm[idx.arm_ctrl, 0]
    tau_g = data.qfrc_bias[idx.arm_qvel]  # gravity (+ small Coriolis) at the current state
    target = np.clip(q_des[:6], C.ARM_Q_LOWER, C.ARM_Q_UPPER) + tau_g / kp
    data.ctrl[idx.arm_ctrl] = target
    data.ctrl[idx.gripper_ctrl] = q_des[6]


@dataclass
class StandingWorld:
    """The robot standing on flat ground with some litter: for manipulation tests and evals."""

    model: mujoco.MjModel
    data: mujoco.MjData
    idx: RobotIndex
    stand: StandController
    items: dict[str, str]  # body name -> litter kind

    def step(self, n: int = 1, leg_every: int = 5) -> None:
        """n physics steps; the stand controller updates every `leg_every` steps."""
        for k in range(n):
            if k % leg_every == 0:
                self.stand.update(self.data)
            mujoco.mj_step(self.model, self.data)

    def item_pos(self, name: str) -> np.ndarray:
        return self.data.xpos[self.model.body(name).id].copy()

    def inside_cabinet(self, name: str) -> bool:
        """True when the item's centre is inside the cabinet's storage volume."""
        site = self.model.site(C.CABINET_INSIDE_SITE).id
        R = self.data.site_xmat[site].reshape(3, 3)
        local = R.T @ (self.item_pos(name) - self.data.site_xpos[site])
        return bool(np.all(np.abs(local) <= self.model.site_size[site] + 1e-3))


def build_standing_world(
    items: tuple[tuple[str, str, float, float, float, float], ...] = (),
    height: float = C.NOMINAL_BASE_HEIGHT - 0.0125,
) -> StandingWorld:
    """Robot at the origin (heading +x) standing at `height` [m], with items
    (name, kind, x, y, yaw, ground_z) in the world frame; ground_z > 0 drops an item from there.
    """
    spec = build_robot_spec(RobotConfig(visual_meshes=False, with_camera=False))
    spec.worldbody.add_geom(
        name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], friction=[1, 0.01, 0.001]
    )
    kinds = {}
    for name, kind, x, y, yaw, gz in items:
        add_litter(spec, kind, name, x, y, yaw, ground_z=gz)
        kinds[name] = kind
    model = spec.compile()
    data = mujoco.MjData(model)
    idx = RobotIndex.from_model(model)
    idx.set_standing(model, data, z=height)
    stand = StandController(model, idx, height=height)
    world = StandingWorld(model, data, idx, stand, kinds)
    world.step(250)  # settle on the ground (0.5 s)
    return world
