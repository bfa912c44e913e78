"""The Z1 jaw gripper closes on a 65 mm bottle and holds it while the arm moves."""

from __future__ import annotations

import mujoco
import numpy as np

from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig, build_robot_spec
from binwalker.robot.index import RobotIndex
from binwalker.robot.z1 import JAW_FACE_Z
from binwalker.world.litter import add_litter

# Tool pointing straight down in front of the robot: pitch sum q2 + q3 + q4 = pi / 2.
Q_DOWN = np.array([0.0, 1.2, -0.9, np.pi / 2 - 0.3, 0.0, 0.0])


def _fixed_base_with_bottle() -> tuple[mujoco.MjModel, mujoco.MjData, RobotIndex]:
    spec = build_robot_spec(RobotConfig(visual_meshes=False, with_cabinet=False))
    spec.delete(spec.body(C.BASE_BODY).first_joint())  # weld the trunk to the world
    add_litter(spec, "bottle_500ml", "bottle", 0.0, 0.0, 0.0)
    model = spec.compile()
    data = mujoco.MjData(model)
    idx = RobotIndex.from_model(model)
    return model, data, idx


def test_jaws_close_on_a_bottle_and_hold_it_while_the_arm_moves() -> None:
    model, data, idx = _fixed_base_with_bottle()
    model.opt.gravity[:] = 0.0  # place the bottle first, then switch gravity on
    data.qpos[idx.leg_qpos] = C.LEG_DEFAULT_Q
    data.ctrl[idx.leg_ctrl] = C.LEG_DEFAULT_Q
    data.qpos[idx.arm_qpos] = Q_DOWN
    data.ctrl[idx.arm_ctrl] = Q_DOWN
    data.qpos[idx.gripper_qpos] = -1.2
    data.ctrl[idx.gripper_ctrl] = -1.2
    mujoco.mj_forward(model, data)
    b6 = model.body("link06").id
    R6, p6 = data.xmat[b6].reshape(3, 3).copy(), data.xpos[b6].copy()
    assert R6[2, 0] < -0.99  # link06 x points down
    # Bottle centre between the jaws, its axis along link06 y.
    centre_l6 = np.array([0.175, 0.0, JAW_FACE_Z + 0.0335])
    bottle = model.body("bottle")
    jnt = model.jnt_qposadr[bottle.jntadr[0]]
    data.qpos[jnt : jnt + 3] = p6 + R6 @ centre_l6
    quat = np.zeros(4)
    mat = np.column_stack([R6[:, 0], R6[:, 2], R6[:, 1]])  # body z (bottle axis) = link06 y
    if np.linalg.det(mat) < 0:
        mat[:, 0] *= -1
    mujoco.mju_mat2Quat(quat, mat.ravel())
    data.qpos[jnt + 3 : jnt + 7] = quat
    data.ctrl[idx.gripper_ctrl] = 0.1  # close, with the small squeeze target
    for _ in range(500):
        mujoco.mj_step(model, data)
    model.opt.gravity[:] = (0, 0, -9.81)
    for _ in range(500):
        mujoco.mj_step(model, data)
    grip = data.qpos[idx.gripper_qpos]
    assert -1.2 < grip < -0.3, f"gripper at {grip:.3f} rad: not closed on the bottle"

    def rel() -> np.ndarray:
        R, p = data.xmat[b6].reshape(3, 3), data.xpos[b6]
        return R.T @ (data.xpos[bottle.id] - p)

    held = rel()
    # Lift and swing the arm: shoulder up 0.4 rad and base yaw 0.8 rad over 2 s.
    target = Q_DOWN + np.array([0.8, 0.4, 0.0, 0.0, 0.0, 0.0])
    for k in range(1000):
        s = min(1.0, k / 800)
        data.ctrl[idx.arm_ctrl] = Q_DOWN + s * (target - Q_DOWN)
        mujoco.mj_step(model, data)
    moved = np.linalg.norm(data.xpos[b6] - p6)
    assert moved > 0.1
    slip = np.linalg.norm(rel() - held)
    assert slip < 0.01, f"bottle slipped {slip * 1000:.1f} mm in the jaws"
