"""Grasp planning maths (pure functions) and grasp verification from the gripper joint.

Gripper geometry (`binwalker.robot.z1`): the jaws close along link06 z; the fixed jaw's inner
face is the plane z6 = JAW_FACE_Z, its pad spans x6 = 0.10 .. 0.20 m; the tool site is at
x6 = 0.15 m. A top-down grasp points x6 straight down, aligns y6 with the item's axis (so the
jaws close across it), and places the tool so that the item centre ends between the jaws:
at x6 = s_c (the fixed jaw tip `tip_clearance` above the ground) and z6 = JAW_FACE_Z + width/2
+ `side_margin` (the moving jaw then pushes the item the last `side_margin` onto the fixed jaw).

The axis sign is ambiguous (a and -a are the same item); the plan takes the sign whose y6 is
closest to the arm's natural wrist orientation at that azimuth, i.e. the smaller wrist turn.
Items without an axis (cups) get a centroid grasp at the natural wrist orientation.

All positions are in the IK's `ground` frame (see `reduced_model`): origin on the ground under
the base, z up, x along the heading.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binwalker.manipulation.ik import ToolTarget
from binwalker.robot import constants as C
from binwalker.robot.z1 import JAW_FACE_Z, TOOL_POS_LINK6
from binwalker.world.litter import litter_spec

FIXED_JAW_TIP_X6 = 0.20  # [m] along link06 x
TIP_CLEARANCE = 0.008  # [m] fixed-jaw tip above the ground at the grasp
THIN_TIP_FRACTION = 0.15  # tip clearance / item thickness for thin items
SIDE_MARGIN = 0.008  # [m] gap between the item and the fixed jaw during the descent
# [m] for thin items (crushed bottles): the wide-open moving jaw is wholly above a 3 cm item, so
# the gap can be wider on the fixed side. With 8 mm the fixed jaw, 7-12 mm off through the
# perceived position, came down on the item's edge and tilted it: 0/3 reach-suite crushed
# bottles held after 3 attempts each; 3/3 with 16 mm and with 24 mm. But the moving jaw then
# sweeps the item that far across the ground onto the fixed jaw, and it ends up held off
# centre: of 16 `eval grasp` crushed bottles (exact positions) 3 were loaded with 20 mm, 9
# with 16 mm, 14 with 12 mm (docs/benchmarks.md, Manipulation).
THIN_SIDE_MARGIN = 0.012
THIN_ITEM = 0.04  # [m] items thinner than this get THIN_SIDE_MARGIN
PREGRASP_HEIGHT = 0.12  # [m] above the grasp pose
LIFT_HEIGHT = 0.15  # [m] above the grasp pose
JAW_OPEN_NARROW = -1.2  # [rad] opening for items up to 70 mm wide
JAW_OPEN_WIDE = -1.5  # [rad] for wider items
CLOSED_ON_AIR = -0.15  # [rad]: a gripper joint above this after closing holds nothing
# [rad]: a jaw that closed less than this from its opening did not close round the item (it
# came down on top of it and is held open). Centred items of 65-85 mm close ~0.45 rad.
MIN_CLOSE_TRAVEL = 0.2
SQUEEZE_TARGET = 0.1  # [rad] closing target (past closed, for a squeeze)
SEED_Q1_LIMIT = 0.42  # [rad] joint1 of the clipped IK seeds


@dataclass(frozen=True)
class GraspPlan:
    """A top-down grasp: tool targets (ground frame), jaw opening and the item geometry.

    centre: item centre [m]; axis: unit horizontal axis or None (centroid grasp);
    width: item extent across the jaws [m]; yaw: azimuth of link06 y [rad];
    wrist_turn: rotation of link06 about its x from the natural orientation [rad].
    """

    kind: str
    centre: np.ndarray
    axis: np.ndarray | None
    width: float
    yaw: float
    wrist_turn: float
    R_tool: np.ndarray
    pregrasp: ToolTarget
    grasp: ToolTarget
    lift: ToolTarget
    jaw_open: float


def natural_yaw(c_ground: np.ndarray) -> float:
    """Azimuth [rad] of link06 y for a top-down tool with joint6 = 0 reaching `c_ground`.

    With joint5 = 0 the wrist keeps link06 y perpendicular to the arm's vertical plane, whose
    azimuth is that of the item seen from joint1's axis.
    """
    mount = C.ARM_MOUNT_POS_BASE
    q1 = np.arctan2(c_ground[1] - mount[1], c_ground[0] - mount[0])
    return float(q1 + np.pi / 2)


def wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def grasp_yaw(c_ground: np.ndarray, axis_ground: np.ndarray | None) -> tuple[float, float]:
    """(yaw of link06 y, wrist turn) [rad] for an item at `c_ground` with axis `axis_ground`.

    The axis is projected onto the ground plane; of its two signs the one needing the smaller
    wrist turn (|turn| <= pi/2) is used. No axis, or a (near) vertical one: the natural yaw.
    """
    nat = natural_yaw(c_ground)
    if axis_ground is None:
        return nat, 0.0
    a = np.asarray(axis_ground, float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"axis must be a finite (3,) vector or None, got {axis_ground!r}")
    horiz = float(np.hypot(a[0], a[1]))
    if horiz < 0.2 * max(float(np.linalg.norm(a)), 1e-12):
        return nat, 0.0  # (near) vertical axis: grasp about the centroid
    yaw = float(np.arctan2(a[1], a[0]))
    turn = wrap(yaw - nat)
    if not -np.pi / 2 + 1e-9 < turn <= np.pi / 2 + 1e-9:  # ties (exactly 90 deg) turn +
        yaw, turn = wrap(yaw + np.pi), wrap(turn + np.pi)
    return yaw, turn


def top_down_rotation(yaw: float) -> np.ndarray:
    """Tool rotation (columns = link06 x, y, z in the ground frame): x down, y at `yaw`."""
    x6 = np.array([0.0, 0.0, -1.0])
    y6 = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    return np.column_stack([x6, y6, np.cross(x6, y6)])


def item_width(kind: str) -> float:
    """Extent of item `kind` across the jaws for a top-down grasp [m]."""
    ls = litter_spec(kind)
    return float(ls.diameter)


def plan_grasp(
    kind: str,
    c_ground: np.ndarray,
    axis_ground: np.ndarray | None,
    ground_z: float = 0.0,
    tip_clearance: float | None = None,
    side_margin: float | None = None,
    wrist_offset: float = 0.0,
) -> GraspPlan:
    """Top-down grasp of an item of `kind` centred at `c_ground` [m] with axis `axis_ground`.

    ground_z: ground height under the item [m]. Items whose type has no axis (cups) get a
    centroid grasp whatever `axis_ground` says. tip_clearance: fixed-jaw tip above the ground
    [m]; default TIP_CLEARANCE, less for thin items (THIN_TIP_FRACTION of their thickness).
    side_margin: gap between the item and the fixed jaw [m]; default SIDE_MARGIN,
    THIN_SIDE_MARGIN for thin items. wrist_offset: a further turn of the jaws about the
    vertical [rad] (a retry: pi for the opposite jaw orientation), added to the yaw and the
    wrist turn.
    """
    c = np.asarray(c_ground, float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"c_ground must be a finite (3,) position [m], got {c_ground!r}")
    ls = litter_spec(kind)
    if tip_clearance is None:  # thin items (crushed bottles): jaws closer to the ground
        tip_clearance = min(TIP_CLEARANCE, THIN_TIP_FRACTION * ls.thickness)
    if side_margin is None:
        side_margin = THIN_SIDE_MARGIN if ls.thickness < THIN_ITEM else SIDE_MARGIN
    axis = None if not ls.has_axis or axis_ground is None else np.asarray(axis_ground, float)
    yaw, turn = grasp_yaw(c, axis)
    if not np.isfinite(wrist_offset):
        raise ValueError(f"wrist_offset must be finite [rad], got {wrist_offset!r}")
    if wrist_offset:
        yaw, turn = wrap(yaw + wrist_offset), wrap(turn + wrist_offset)
    R = top_down_rotation(yaw)
    width = item_width(kind)
    tool_z = ground_z + tip_clearance + (FIXED_JAW_TIP_X6 - TOOL_POS_LINK6[0])
    s_c = TOOL_POS_LINK6[0] + tool_z - c[2]  # item centre along link06 x
    centre_l6 = np.array([s_c, 0.0, JAW_FACE_Z + width / 2 + side_margin])
    tool_l6 = np.asarray(TOOL_POS_LINK6)
    p_grasp = c - R @ (centre_l6 - tool_l6)
    up = np.array([0.0, 0.0, 1.0])
    if axis is not None:
        h = np.array([axis[0], axis[1], 0.0])
        axis = h / np.linalg.norm(h) if np.linalg.norm(h) > 1e-9 else None
    return GraspPlan(
        kind=kind,
        centre=c,
        axis=axis,
        width=width,
        yaw=yaw,
        wrist_turn=turn,
        R_tool=R,
        pregrasp=ToolTarget(p_grasp + PREGRASP_HEIGHT * up, R),
        grasp=ToolTarget(p_grasp, R),
        lift=ToolTarget(p_grasp + LIFT_HEIGHT * up, R),
        jaw_open=JAW_OPEN_NARROW if width <= 0.07 else JAW_OPEN_WIDE,
    )


def top_down_seed(c_ground: np.ndarray, yaw: float) -> np.ndarray:
    """An arm pose (6,) [rad] pointing the tool down towards `c_ground` with link06 y at `yaw`.

    Used to seed the IK; joint2 + joint3 + joint4 = pi/2 makes link06 x vertical.
    """
    mount = C.ARM_MOUNT_POS_BASE
    q1 = float(np.arctan2(c_ground[1] - mount[1], c_ground[0] - mount[0]))
    q2, q3 = 2.9, -1.6
    q6 = wrap(q1 + np.pi / 2 - yaw)
    q = np.array([q1, q2, q3, np.pi / 2 - q2 - q3, 0.0, q6])
    return np.clip(q, C.ARM_Q_LOWER, C.ARM_Q_UPPER)


def top_down_seeds(c_ground: np.ndarray, yaw: float) -> tuple[np.ndarray, ...]:
    """A few IK seeds for a top-down grasp: `top_down_seed`, a more folded variant, and both
    with joint1 limited to +-SEED_Q1_LIMIT (the cabinet front stops the shoulder beyond it)."""
    base = top_down_seed(c_ground, yaw)
    folded = base.copy()
    folded[1], folded[2] = 2.5, -2.1
    folded[3] = np.pi / 2 - folded[1] - folded[2]
    seeds = [base, folded]
    if abs(base[0]) > SEED_Q1_LIMIT:
        for q in (base, folded):
            q = q.copy()
            turn = q[0] - np.clip(q[0], -SEED_Q1_LIMIT, SEED_Q1_LIMIT)
            q[0] -= turn
            q[4] = np.clip(turn, C.ARM_Q_LOWER[4], C.ARM_Q_UPPER[4])  # wrist yaw takes the rest
            seeds.append(q)
    return tuple(np.clip(q, C.ARM_Q_LOWER, C.ARM_Q_UPPER) for q in seeds)


def grasp_holds_item(
    gripper_q: float,
    jaw_open: float | None = None,
    threshold: float = CLOSED_ON_AIR,
    min_travel: float = MIN_CLOSE_TRAVEL,
) -> bool:
    """True when the closed gripper stopped on something between the jaws.

    Closed on air the moving jaw reaches the fixed one (q ~ 0, above `threshold` [rad]); on a
    30-90 mm item between the jaws it stops between about -0.3 and -1.3 rad. With the opening
    `jaw_open` [rad] the grasp started from, the jaw must also have closed at least
    `min_travel` [rad] from it: a jaw that came down on top of the item stays at its opening,
    and its joint angle alone would read as a grasp.
    """
    if jaw_open is not None and gripper_q < jaw_open + min_travel:
        return False
    return bool(gripper_q < threshold)
