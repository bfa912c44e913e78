"""Addresses of the robot's joints, actuators and sensors in a compiled model."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from binwalker.robot import constants as C


def _joint_ids(model: mujoco.MjModel, names: tuple[str, ...]) -> np.ndarray:
    ids = []
    for name in names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise KeyError(
                f"joint {name!r} not in model; expected one of {C.LEG_JOINT_NAMES} "
                f"+ {C.ARM_JOINT_NAMES}"
            )
        ids.append(jid)
    return np.array(ids)


def _actuator_ids(model: mujoco.MjModel, names: tuple[str, ...]) -> np.ndarray:
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
    if min(ids, default=0) < 0:
        missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
        raise KeyError(f"actuators {missing} not in model")
    return np.array(ids)


@dataclass(frozen=True)
class RobotIndex:
    """qpos / qvel / ctrl addresses of the robot parts, in policy order.

    base_qpos: 7 addresses of the free joint (pos [m], quat wxyz); base_qvel: 6 (lin, ang).
    """

    base_qpos: np.ndarray
    base_qvel: np.ndarray
    leg_qpos: np.ndarray
    leg_qvel: np.ndarray
    leg_ctrl: np.ndarray
    arm_qpos: np.ndarray | None
    arm_qvel: np.ndarray | None
    arm_ctrl: np.ndarray | None
    gripper_qpos: int | None
    gripper_ctrl: int | None
    base_body: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> RobotIndex:
        base_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.BASE_BODY)
        free = int(model.body_jntadr[base_body])
        qa, va = int(model.jnt_qposadr[free]), int(model.jnt_dofadr[free])
        legs = _joint_ids(model, C.LEG_JOINT_NAMES)
        has_arm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, C.ARM_JOINT_NAMES[0]) >= 0
        arm = _joint_ids(model, C.ARM_JOINT_NAMES) if has_arm else None
        grip = int(model.jnt_qposadr[_joint_ids(model, (C.GRIPPER_JOINT,))[0]]) if has_arm else None
        return cls(
            base_qpos=np.arange(qa, qa + 7),
            base_qvel=np.arange(va, va + 6),
            leg_qpos=model.jnt_qposadr[legs].copy(),
            leg_qvel=model.jnt_dofadr[legs].copy(),
            leg_ctrl=_actuator_ids(model, C.LEG_ACTUATOR_NAMES),
            arm_qpos=None if arm is None else model.jnt_qposadr[arm].copy(),
            arm_qvel=None if arm is None else model.jnt_dofadr[arm].copy(),
            arm_ctrl=None if arm is None else _actuator_ids(model, C.ARM_ACTUATOR_NAMES),
            gripper_qpos=grip,
            gripper_ctrl=(int(_actuator_ids(model, (C.GRIPPER_ACTUATOR,))[0]) if has_arm else None),
            base_body=base_body,
        )

    def set_standing(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        x: float = 0.0,
        y: float = 0.0,
        yaw: float = 0.0,
        z: float = 0.345,
        q_arm: np.ndarray | None = None,
    ) -> None:
        """Put the robot at its default standing pose with matching servo targets."""
        data.qpos[self.base_qpos[:3]] = (x, y, z)
        data.qpos[self.base_qpos[3:]] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        data.qvel[self.base_qvel] = 0.0
        data.qpos[self.leg_qpos] = C.LEG_DEFAULT_Q
        data.ctrl[self.leg_ctrl] = C.LEG_DEFAULT_Q
        if self.arm_qpos is not None:
            arm = C.ARM_REST_Q if q_arm is None else np.asarray(q_arm, float)
            data.qpos[self.arm_qpos] = arm
            data.ctrl[self.arm_ctrl] = arm
            data.qpos[self.gripper_qpos] = C.GRIPPER_Q_CLOSED
            data.ctrl[self.gripper_ctrl] = C.GRIPPER_Q_CLOSED
        mujoco.mj_forward(model, data)
