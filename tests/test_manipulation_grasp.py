"""Grasp-pose maths on hand-made axes (no simulator), and grasp verification thresholds."""

from __future__ import annotations

import numpy as np
import pytest

from binwalker.manipulation.grasp import (
    CLOSED_ON_AIR,
    FIXED_JAW_TIP_X6,
    MIN_CLOSE_TRAVEL,
    PREGRASP_HEIGHT,
    SIDE_MARGIN,
    THIN_SIDE_MARGIN,
    THIN_TIP_FRACTION,
    TIP_CLEARANCE,
    grasp_holds_item,
    grasp_yaw,
    natural_yaw,
    plan_grasp,
    top_down_rotation,
    top_down_seed,
    wrap,
)
from binwalker.manipulation.ik import ArmIK, IKState
from binwalker.robot import constants as C
from binwalker.robot.z1 import JAW_FACE_Z, TOOL_POS_LINK6
from binwalker.world.litter import litter_spec


def test_top_down_rotation_points_down_with_y_at_yaw() -> None:
    for yaw in (-2.0, 0.0, 0.7, 3.0):
        R = top_down_rotation(yaw)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 0], [0, 0, -1], atol=1e-12)
        np.testing.assert_allclose(R[:, 1], [np.cos(yaw), np.sin(yaw), 0], atol=1e-12)


def test_axis_sign_is_resolved_to_the_smaller_wrist_turn() -> None:
    c = np.array([0.6, 0.0, 0.03])
    nat = natural_yaw(c)
    assert nat == pytest.approx(np.pi / 2)  # straight ahead: link06 y along base +y
    for yaw in np.linspace(-np.pi, np.pi, 17):
        a = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        y1, t1 = grasp_yaw(c, a)
        y2, t2 = grasp_yaw(c, -a)
        assert abs(t1) <= np.pi / 2 + 1e-9
        assert wrap(y1 - y2) == pytest.approx(0.0, abs=1e-9)  # a and -a: the same grasp
        assert t1 == pytest.approx(t2, abs=1e-9)
        # link06 y is parallel to the axis
        assert abs(np.cos(y1) * a[0] + np.sin(y1) * a[1]) == pytest.approx(1.0)


def test_axis_along_the_reach_direction_needs_a_quarter_turn() -> None:
    c = np.array([0.6, 0.0, 0.03])
    yaw, turn = grasp_yaw(c, np.array([1.0, 0.0, 0.0]))
    assert abs(turn) == pytest.approx(np.pi / 2)
    assert abs(np.sin(yaw)) == pytest.approx(0.0, abs=1e-12)


def test_vertical_or_missing_axis_gives_the_natural_centroid_grasp() -> None:
    c = np.array([0.5, 0.2, 0.045])
    for axis in (None, np.array([0.0, 0.05, 1.0])):
        yaw, turn = grasp_yaw(c, axis)
        assert turn == 0.0 and yaw == pytest.approx(natural_yaw(c))
    plan = plan_grasp("cup", c, np.array([1.0, 0.0, 0.0]))  # cups: the axis is ignored
    assert plan.axis is None and plan.wrist_turn == 0.0


@pytest.mark.parametrize("kind", ["bottle_500ml", "can_330ml", "bottle_500ml_crushed", "cup"])
def test_item_centre_ends_between_the_jaws(kind: str) -> None:
    c = np.array([0.55, -0.12, 0.0325 if kind != "cup" else 0.045])
    a = np.array([np.cos(0.4), np.sin(0.4), 0.0])
    plan = plan_grasp(kind, c, a)
    R, p = plan.grasp.R_ground, plan.grasp.p_ground
    # item centre in link06 coordinates
    tool = np.asarray(TOOL_POS_LINK6)
    centre_l6 = R.T @ (c - p) + tool
    margin = THIN_SIDE_MARGIN if kind == "bottle_500ml_crushed" else SIDE_MARGIN
    assert centre_l6[2] == pytest.approx(JAW_FACE_Z + plan.width / 2 + margin)
    assert 0.10 < centre_l6[0] < 0.20  # along the jaw pads
    assert centre_l6[1] == pytest.approx(0.0, abs=1e-12)
    # the fixed jaw's tip is TIP_CLEARANCE above the ground (less for thin items)
    tip = p + R @ (np.array([FIXED_JAW_TIP_X6, 0, 0]) - tool)
    thickness = litter_spec(kind).thickness
    assert tip[2] == pytest.approx(min(TIP_CLEARANCE, THIN_TIP_FRACTION * thickness))
    assert 0.002 < tip[2] < thickness / 2
    # pre-grasp straight above, same orientation
    np.testing.assert_allclose(plan.pregrasp.p_ground - p, [0, 0, PREGRASP_HEIGHT], atol=1e-12)
    np.testing.assert_allclose(plan.pregrasp.R_ground, R)
    assert plan.lift.p_ground[2] > plan.pregrasp.p_ground[2]


def test_planned_grasp_is_reachable_from_the_top_down_seed() -> None:
    ik = ArmIK()
    c = np.array([0.55, 0.1, 0.0325])
    plan = plan_grasp("bottle_500ml", c, np.array([0.0, 1.0, 0.0]))
    seed = top_down_seed(c, plan.yaw)
    res = ik.solve(plan.grasp, IKState(0.3375, 0.0, C.ARM_REST_Q), seeds=(seed,))
    assert res.success, res.message


def test_grasp_verification_threshold() -> None:
    assert grasp_holds_item(-0.7)  # closed on a 65 mm bottle
    assert not grasp_holds_item(0.05)  # closed on air (squeeze target 0.1)
    assert not grasp_holds_item(CLOSED_ON_AIR + 0.01)
    # Jaw opened to -1.2 rad: closing round a bottle stops near -0.76 rad; a jaw that came down
    # on top of the bottle stays near (or beyond) its opening, which alone would read as held.
    assert grasp_holds_item(-0.76, jaw_open=-1.2)
    assert not grasp_holds_item(-1.25, jaw_open=-1.2)
    assert not grasp_holds_item(-1.2 + MIN_CLOSE_TRAVEL - 0.01, jaw_open=-1.2)
    assert not grasp_holds_item(0.05, jaw_open=-1.2)


def test_bad_inputs_raise_clear_errors() -> None:
    with pytest.raises(ValueError, match="unknown litter type"):
        plan_grasp("banana", np.zeros(3), None)
    with pytest.raises(ValueError, match="c_ground"):
        plan_grasp("cup", np.array([np.nan, 0, 0]), None)
    with pytest.raises(ValueError, match="axis"):
        grasp_yaw(np.zeros(3), np.array([1.0, 0.0]))


def test_side_margin_can_be_set() -> None:
    c = np.array([0.65, 0.05, 0.015])
    plan = plan_grasp("bottle_500ml_crushed", c, None, side_margin=0.01)
    centre_l6 = plan.R_tool.T @ (c - plan.grasp.p_ground) + np.asarray(TOOL_POS_LINK6)
    assert centre_l6[2] == pytest.approx(JAW_FACE_Z + plan.width / 2 + 0.01)


def test_a_wrist_offset_turns_the_jaws_about_the_vertical() -> None:
    c = np.array([0.62, 0.05, 0.0325])
    axis = np.array([0.0, 1.0, 0.0])
    base = plan_grasp("bottle_500ml", c, axis)
    flipped = plan_grasp("bottle_500ml", c, axis, wrist_offset=np.pi)
    assert wrap(flipped.yaw - base.yaw) == pytest.approx(-np.pi)
    assert wrap(flipped.wrist_turn - base.wrist_turn) == pytest.approx(-np.pi)
    # the opposite jaw orientation: the fixed jaw on the item's other side, centre unchanged
    off = base.grasp.p_ground[:2] - c[:2]
    off_f = flipped.grasp.p_ground[:2] - c[:2]
    assert np.dot(off, off_f) < 0.0
    turned = plan_grasp("bottle_500ml", c, axis, wrist_offset=np.radians(30))
    assert wrap(turned.yaw - base.yaw) == pytest.approx(np.radians(30))
    with pytest.raises(ValueError, match="wrist_offset"):
        plan_grasp("bottle_500ml", c, axis, wrist_offset=float("nan"))


def test_the_ground_under_the_item_sets_the_grasp_height() -> None:
    c = np.array([0.62, 0.0, 0.0325 + 0.05])  # on a 5 cm bump
    flat = plan_grasp("bottle_500ml", c, np.array([0.0, 1.0, 0.0]))
    bump = plan_grasp("bottle_500ml", c, np.array([0.0, 1.0, 0.0]), ground_z=0.05)
    assert bump.grasp.p_ground[2] - flat.grasp.p_ground[2] == pytest.approx(0.05)
