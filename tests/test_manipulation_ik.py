"""mink IK over the reduced model: geometry matches the robot, reachable and unreachable targets."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binwalker.manipulation.ik import (
    FAIL_BAD_INPUT,
    FAIL_OUT_OF_REACH,
    ArmIK,
    IKState,
    ToolTarget,
    rotation_angle,
)
from binwalker.manipulation.reduced_model import base_to_ground, ground_to_base
from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig, build_robot_spec
from binwalker.robot.index import RobotIndex


@pytest.fixture(scope="module")
def ik() -> ArmIK:
    return ArmIK()


def test_reduced_model_tool_pose_matches_the_full_robot(ik: ArmIK) -> None:
    model = build_robot_spec(RobotConfig(visual_meshes=False)).compile()
    data = mujoco.MjData(model)
    idx = RobotIndex.from_model(model)
    tool = model.site(C.TOOL_SITE).id
    rng = np.random.default_rng(0)
    for _ in range(5):
        h, pitch = rng.uniform(0.26, 0.39), rng.uniform(-0.3, 0.3)
        q = rng.uniform(C.ARM_Q_LOWER, C.ARM_Q_UPPER)
        data.qpos[idx.base_qpos[:3]] = (0.0, 0.0, h)
        data.qpos[idx.base_qpos[3:]] = (np.cos(pitch / 2), 0.0, np.sin(pitch / 2), 0.0)
        data.qpos[idx.arm_qpos] = q
        mujoco.mj_kinematics(model, data)
        p_ik, R_ik = ik.tool_pose(np.concatenate([[h, pitch], q]))
        np.testing.assert_allclose(p_ik, data.site_xpos[tool], atol=1e-9)
        np.testing.assert_allclose(R_ik, data.site_xmat[tool].reshape(3, 3), atol=1e-9)


def test_base_frame_conversions_are_inverse() -> None:
    p = np.array([[0.5, 0.1, -0.3], [0.2, -0.2, 0.1]])
    back = ground_to_base(base_to_ground(p, 0.3, 0.2), 0.3, 0.2)
    np.testing.assert_allclose(back, p, atol=1e-12)
    # nose down: a point ahead of the base goes down
    assert base_to_ground(np.array([1.0, 0, 0]), 0.3, 0.2)[2] < 0.3


def test_reachable_target_converges_within_tolerance(ik: ArmIK) -> None:
    q_true = np.array([0.1, 2.6, -1.2, 0.3, 0.2, 0.5])
    p, R = ik.tool_pose(np.concatenate([[0.30, 0.1], q_true]))
    res = ik.solve(ToolTarget(p, R), IKState(0.30, 0.1, C.ARM_REST_Q))
    assert res.success, res.message
    assert res.pos_error <= 0.005 and res.ori_error <= np.deg2rad(3.0)
    p2, R2 = ik.tool_pose(res.q)
    assert np.linalg.norm(p2 - p) == pytest.approx(res.pos_error, abs=1e-9)
    assert rotation_angle(R2, R) < np.deg2rad(3.0)
    assert res.reason == "" and res.iterations < 80


def test_base_moves_only_when_the_arm_cannot_reach(ik: ArmIK) -> None:
    h0 = 0.3375
    # A target the arm reaches from the standing base: the base stays (within 1 cm / 0.02 rad).
    p, R = ik.tool_pose(np.concatenate([[h0, 0.0], [0.2, 2.2, -1.4, 0.5, 0.1, 0.3]]))
    res = ik.solve(ToolTarget(p, R), IKState(h0, 0.0, C.ARM_REST_Q))
    assert res.success
    assert abs(res.base_height - h0) < 0.01 and abs(res.base_pitch) < 0.02
    # A low target near the ground needs the base (arm alone fails, with base succeeds).
    R_down = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    low = ToolTarget(np.array([0.75, 0.0, 0.06]), R_down)
    arm_only = ik.solve(low, IKState(h0, 0.0, C.ARM_REST_Q), allow_base=False)
    with_base = ik.solve(low, IKState(h0, 0.0, C.ARM_REST_Q))
    assert not arm_only.success and arm_only.reason
    assert arm_only.base_height == pytest.approx(h0, abs=1e-9)
    assert arm_only.base_pitch == pytest.approx(0.0, abs=1e-9)
    assert with_base.success, with_base.message
    assert with_base.base_height < h0 - 0.02 or with_base.base_pitch > 0.02


def test_unreachable_target_fails_with_a_reason(ik: ArmIK) -> None:
    R_down = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])
    res = ik.solve(ToolTarget(np.array([1.6, 0.0, 0.06]), R_down), IKState())
    assert not res.success
    assert res.reason == FAIL_OUT_OF_REACH
    assert "mm" in res.message and "shoulder" in res.message
    assert res.pos_error > 0.2


def test_target_inside_the_trunk_is_refused(ik: ArmIK) -> None:
    R = np.eye(3)
    res = ik.solve(ToolTarget(np.array([0.0, 0.0, 0.34]), R), IKState(0.34, 0.0, C.ARM_REST_Q))
    assert not res.success and res.reason in ("collision", "out_of_reach", "joint_limit")


def test_bad_inputs_are_reported(ik: ArmIK) -> None:
    with pytest.raises(ValueError, match="rotation"):
        ToolTarget(np.zeros(3), np.ones((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        ToolTarget(np.array([np.nan, 0, 0]), np.eye(3))
    res = ik.solve(ToolTarget(np.array([0.5, 0, 0.1]), np.eye(3)), IKState(0.9, 0.0))
    assert res.reason == FAIL_BAD_INPUT and "outside the IK ranges" in res.message
