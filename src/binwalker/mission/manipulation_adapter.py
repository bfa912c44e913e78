"""`binwalker.manipulation` (mink IK, grasp planning, primitives, grasp verification) as the
mission's `Manipulator`.

Frames: items arrive in the base frame; the IK works in its `ground` frame (origin on the ground
under the base, z up, x along the heading), reached with the measured base height and pitch.
"""

from __future__ import annotations

import numpy as np

from binwalker.manipulation.grasp import (
    JAW_OPEN_NARROW,
    grasp_holds_item,
    plan_grasp,
    top_down_seed,
)
from binwalker.manipulation.ik import ArmIK, IKResult, IKState
from binwalker.manipulation.primitives import PRIMITIVES, make_primitive
from binwalker.manipulation.reduced_model import base_to_ground
from binwalker.manipulation.trajectory import JointTrajectory, Keyframe, min_jerk
from binwalker.mission.interfaces import ArmGoal, ArmMotion, GraspSolution, ItemEstimate
from binwalker.robot import constants as C
from binwalker.world.litter import LITTER_TYPES
from binwalker.world.scene import Scene

# Detector classes (perception) -> litter types (grasp geometry).
CLASS_TO_KIND = {
    "bottle": "bottle_500ml",
    "crushed_bottle": "bottle_500ml_crushed",
    "can": "can_330ml",
    "cup": "cup",
}
BASE_RETURN_S = 1.2  # [s] for the base pose to go back to neutral during a primitive


def _goal(res: IKResult) -> ArmGoal:
    return ArmGoal(res.q_arm.copy(), float(res.height_offset), float(res.base_pitch))


def _motion(name: str, traj: JointTrajectory, a: ArmGoal, b: ArmGoal, t_base: float) -> ArmMotion:
    """A trajectory for the arm + gripper with the base height/pitch blended from a to b over
    `t_base` [s] (minimum jerk)."""
    T = max(float(t_base), 1e-6)

    def sample(t: float):
        q, _ = traj.sample(t)
        s = float(min_jerk(t / T))
        return (
            q[:6],
            float(q[6]),
            a.height + s * (b.height - a.height),
            a.pitch + s * (b.pitch - a.pitch),
        )

    return ArmMotion(name, traj.duration, sample)


class ManipulationAdapter:
    """The mission's `Manipulator` over the manipulation layer."""

    def __init__(self, scene: Scene, flat_ground: bool | None = None) -> None:
        self.ik = ArmIK()
        self.flat = scene.cfg.terrain == "flat" if flat_ground is None else flat_ground
        self._check = PRIMITIVES

    def kind_of(self, cls: str) -> str:
        if cls in LITTER_TYPES:
            return cls
        return CLASS_TO_KIND.get(cls, "bottle_500ml")

    def plan_grasp(
        self,
        item: ItemEstimate,
        q_arm: np.ndarray,
        base_height: float,
        base_pitch: float,
        allow_base: bool = True,
    ) -> GraspSolution:
        from binwalker.world.litter import litter_spec

        kind = self.kind_of(item.kind)
        c = base_to_ground(np.asarray(item.p_base, float), base_height, base_pitch)
        axis = None
        if item.axis_base is not None:
            axis = base_to_ground(np.asarray(item.axis_base, float), 0.0, base_pitch)
        # on flat ground the map says the ground is at 0; elsewhere infer it from the item
        ground_z = 0.0 if self.flat else float(c[2] - litter_spec(kind).rest_height)
        try:
            plan = plan_grasp(kind, c, axis, ground_z=ground_z)
        except ValueError as exc:
            return GraspSolution(False, f"grasp planning: {exc}")
        seed = top_down_seed(c, plan.yaw)
        state = IKState(base_height, base_pitch, np.asarray(q_arm, float))
        pre = self.ik.solve(plan.pregrasp, state, allow_base=allow_base, seeds=(seed,))
        if not pre.success:
            return GraspSolution(False, f"pre-grasp {pre.reason}: {pre.message}")
        st = IKState(pre.base_height, pre.base_pitch, pre.q_arm)
        grasp = self.ik.solve(plan.grasp, st, allow_base=allow_base, seeds=(seed,))
        if not grasp.success:
            return GraspSolution(False, f"grasp {grasp.reason}: {grasp.message}")
        st = IKState(grasp.base_height, grasp.base_pitch, grasp.q_arm)
        lift = self.ik.solve(plan.lift, st, allow_base=allow_base, seeds=(seed,))
        lift_goal = _goal(lift) if lift.success else _goal(pre)
        return GraspSolution(True, "", _goal(pre), _goal(grasp), lift_goal, plan.jaw_open)

    def move(
        self,
        q_from: ArmGoal,
        q_to: ArmGoal,
        gripper_from: float,
        gripper_to: float,
        name: str = "move",
    ) -> ArmMotion:
        traj = JointTrajectory(
            np.append(q_from.q_arm, gripper_from),
            (Keyframe(np.asarray(q_to.q_arm, float), gripper_to, min_time=0.5, speed_scale=0.5),),
        )
        return _motion(name, traj, q_from, q_to, traj.duration)

    def primitive(self, name: str, start: ArmGoal, gripper: float) -> ArmMotion:
        if name == "release":
            name = "open-gripper"  # box-opening already lowered the handle: let go of it
        q_now = np.append(start.q_arm, gripper)
        traj = make_primitive(name, q_now, JAW_OPEN_NARROW)
        neutral = ArmGoal(start.q_arm, 0.0, 0.0)
        return _motion(name, traj, start, neutral, min(BASE_RETURN_S, traj.duration))

    def holding(self, q_gripper: float) -> bool:
        return grasp_holds_item(q_gripper)


def rest_goal() -> ArmGoal:
    return ArmGoal(C.ARM_REST_Q.copy())
