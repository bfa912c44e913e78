"""`binwalker.manipulation` as the mission's `Manipulator`: its `GraspExecutor` (grasp plan,
mink IK with base height and pitch, pre-grasp, descent, squeeze, verification from the gripper
joint, lift, litter-loading, open-gripper, rest-pose) drives the mission's grasp states, and
its primitives drive retreats and the unloading chain.

The item's pose comes from perception (world frame, through the robot's state estimate); the
executor expresses it in the IK's ground frame from the measured base pose at each re-plan.
"""

from __future__ import annotations

import numpy as np

from binwalker.manipulation.executor import GraspExecutor, GraspOptions
from binwalker.manipulation.grasp import JAW_OPEN_NARROW
from binwalker.manipulation.ik import ArmIK
from binwalker.manipulation.primitives import make_primitive
from binwalker.manipulation.sim import RobotObs
from binwalker.manipulation.trajectory import JointTrajectory, min_jerk
from binwalker.mission.interfaces import ArmGoal, ArmMotion, Proprio
from binwalker.mission.litter_kinds import kind_of
from binwalker.mission.retry import AttemptPlan
from binwalker.robot import constants as C
from binwalker.world.scene import Scene

BASE_RETURN_S = 1.2  # [s] for the base pose to go back to neutral during a primitive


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


# GraspExecutor states -> the mission's grasp phases
_PHASE_OF = {
    "plan": "ik",
    "reach": "pre-grasp",
    "settle": "pre-grasp",
    "descend": "grasp",
    "close": "grasp",
    "verify": "verify",
    "lift": "verify",
    "load": "litter-loading",
    "release": "open-gripper",
    "rest": "rest-pose",
    "done": "done",
    "failed": "failed",
}
_FAILURE_KIND = {
    "plan": "ik",
    "settle": "ik",
    "verify": "missed",
    "close": "missed",
    "lift": "dropped",
    "load": "dropped",
}


class ExecutorSession:
    """The manipulation layer's `GraspExecutor` as the mission's `GraspSession`."""

    def __init__(self, executor: GraspExecutor) -> None:
        self.ex = executor
        self.gripper = C.GRIPPER_Q_CLOSED
        self.failure = ""
        self.failure_kind = ""
        self.lost_at: np.ndarray | None = None  # world position of the tool at a drop [m]

    @property
    def phase(self) -> str:
        return _PHASE_OF[self.ex.state]

    def update(self, dt: float, proprio: Proprio) -> ArmGoal:
        obs = RobotObs(  # q_arm, gripper, base position, base rotation, ground height
            np.asarray(proprio.q_arm, float),
            float(proprio.q_gripper),
            np.asarray(proprio.p_world, float),
            np.asarray(proprio.R_world_base, float),
            float(proprio.ground_z),
        )
        cmd = self.ex.update(dt, obs)
        if self.ex.state == "failed" and not self.failure:
            before = self.ex.log[-2][1] if len(self.ex.log) >= 2 else "plan"
            self.failure = self.ex.failure
            self.failure_kind = _FAILURE_KIND.get(before, "missed")
            if self.failure_kind == "dropped":
                self.lost_at = self._tool_world(obs)
        self.gripper = float(cmd.q[6])
        return ArmGoal(cmd.q[:6].copy(), float(cmd.base_height_offset), float(cmd.base_pitch))

    def _tool_world(self, obs: RobotObs) -> np.ndarray:
        """The tool's position in the world frame [m] at the measured pose `obs`."""
        q = np.concatenate([[obs.base_height, obs.base_pitch], obs.q_arm])
        p, _ = self.ex.ik.tool_pose(q)
        c, s = np.cos(obs.base_yaw), np.sin(obs.base_yaw)
        x = obs.base_pos[0] + c * p[0] - s * p[1]
        y = obs.base_pos[1] + s * p[0] + c * p[1]
        return np.array([x, y, p[2] + obs.ground_z])


class ManipulationAdapter:
    """The mission's `Manipulator` over the manipulation layer (executor + primitives).

    base_offset_bias [m]: how far the leg controller stands above the commanded height
    (StandingLegs: -0.0125; the locomotion policy: 0)."""

    def __init__(self, scene: Scene, base_offset_bias: float = 0.0) -> None:
        self.ik = ArmIK()
        self.bias = base_offset_bias

    def start_grasp(
        self,
        kind: str,
        p_world: np.ndarray,
        axis_world: np.ndarray | None,
        attempt: AttemptPlan | None = None,
    ) -> ExecutorSession:
        opt = GraspOptions()
        if attempt is not None:
            opt = GraspOptions(attempt.mode == "centroid", attempt.wrist_yaw, attempt.ground_z)
        ex = GraspExecutor(
            kind_of(kind),
            p_world,
            axis_world,
            ik=self.ik,
            base_offset_bias=self.bias,
            grasp_options=opt,
        )
        return ExecutorSession(ex)

    def primitive(self, name: str, start: ArmGoal, gripper: float) -> ArmMotion:
        if name == "release":
            name = "open-gripper"  # box-opening already lowered the handle: let go of it
        q_now = np.append(start.q_arm, gripper)
        traj = make_primitive(name, q_now, JAW_OPEN_NARROW)
        neutral = ArmGoal(start.q_arm, 0.0, 0.0)
        return _motion(name, traj, start, neutral, min(BASE_RETURN_S, traj.duration))
