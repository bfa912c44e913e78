"""Arm poses drawn at the training env's resets, for many robots at once.

Each robot takes blocks of six uniform draws from the env's generator, in robot order: a robot
near the rest pose one block (its noise), any other robot one block per try until a pose
passes the checks. Nearly every try passes, so all robots' first blocks are drawn as one array
and checked; the generator is then set back and drawn again up to just after the first robot
whose first try failed, which draws its retries one at a time, and the rest follow the same
way. The poses and the generator's state afterwards are those of drawing robot by robot, try
by try.
"""

from __future__ import annotations

import mujoco
import numpy as np

from binwalker.locomotion.config import Randomization
from binwalker.robot import constants as C
from binwalker.robot.arm_clearance import ArmClearance
from binwalker.robot.index import RobotIndex

REST_NOISE = 0.1  # [rad] half-width of the uniform noise around the rest pose
LOW_LINK_M = 0.08 + 0.15  # lowest link above the ground [m]: 8 cm, 0.15 m for crouch and pitch
_SPAN = np.asarray(C.ARM_Q_UPPER, dtype=float) - np.asarray(C.ARM_Q_LOWER, dtype=float)


class ArmDraw:
    """Draws arm poses (see the module text) for robots standing at `nominal_height` [m]."""

    def __init__(
        self, model: mujoco.MjModel, idx: RobotIndex, rnd: Randomization, nominal_height: float
    ) -> None:
        self.model, self.idx, self.rnd = model, idx, rnd
        self.clearance = ArmClearance() if rnd.arm_clear_of_robot else None
        self.data = mujoco.MjData(model)
        mujoco.mj_resetData(model, self.data)
        idx.set_standing(model, self.data, z=nominal_height)
        body = mujoco.mjtObj.mjOBJ_BODY
        self.arm_bodies = [
            mujoco.mj_name2id(model, body, b) for b in (*C.ARM_BODY_NAMES[2:], C.GRIPPER_BODY)
        ]
        self.tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, C.TOOL_SITE)
        self.arm_first_body = mujoco.mj_name2id(model, body, C.ARM_BODY_NAMES[1])

    def draw(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """(count, 6) arm poses [rad]: a share `arm_rest_fraction` near the rest pose
        (+-0.1 rad), the rest uniform inside the joint limits, rejecting poses that put a link
        within 8 cm of the ground under a standing robot, and, with `arm_clear_of_robot`, poses
        that touch the robot itself. A share `arm_reach_fraction` of those draws also rejects
        poses whose arm centre of mass is nearer than `arm_reach_min_m` to the trunk origin
        (horizontally)."""
        rnd = self.rnd
        out = np.zeros((count, 6))
        rest = rng.random(count) < rnd.arm_rest_fraction
        reach = np.zeros(count, dtype=bool)
        if rnd.arm_reach_fraction > 0:  # drawn only then: the default keeps the random stream
            reach = rng.random(count) < rnd.arm_reach_fraction
        k = 0
        while k < count:
            start = rng.bit_generator.state
            u = rng.random((count - k, 6))
            first = np.where(
                rest[k:, None],
                np.clip(C.ARM_REST_Q + (-REST_NOISE + 2 * REST_NOISE * u), *_LIMITS),
                C.ARM_Q_LOWER + _SPAN * u,
            )
            failed = self._first_failure(first, rest[k:], reach[k:])
            if failed is None:
                out[k:] = first
                return out
            out[k : k + failed] = first[:failed]
            rng.bit_generator.state = start  # then on to just after the failed robot's first try
            rng.random((failed + 1, 6))
            k += failed
            out[k] = self.retry(bool(reach[k]), rng)
            k += 1
        return out

    def _first_failure(self, q: np.ndarray, rest: np.ndarray, reach: np.ndarray) -> int | None:
        """Index of the first robot not near the rest pose whose pose `q[j]` fails the checks,
        None when all pass."""
        for j in np.nonzero(~rest)[0]:
            if not self.ok(q[j], bool(reach[j])):
                return int(j)
        return None

    def retry(self, reach: bool, rng: np.random.Generator) -> np.ndarray:
        """The pose of a robot whose first try failed: further tries, one draw each, up to 400
        tries in all with the reach or clearance checks and 50 without; the last try when none
        passes."""
        tries = 400 if reach or self.clearance else 50
        q = np.zeros(6)
        for _ in range(tries - 1):
            q = rng.uniform(C.ARM_Q_LOWER, C.ARM_Q_UPPER)
            if self.ok(q, reach):
                break
        return q

    def ok(self, q: np.ndarray, reach: bool) -> bool:
        """Whether arm pose `q` passes the checks of `draw` (with the reach check if `reach`)."""
        d = self.data
        d.qpos[self.idx.arm_qpos] = q
        mujoco.mj_kinematics(self.model, d)
        low = min(d.xpos[self.arm_bodies, 2].min(), d.site_xpos[self.tool, 2])
        if low <= LOW_LINK_M:
            return False
        if self.clearance is not None and self.clearance.touches_robot(q):
            return False
        return not reach or self.arm_reach() >= self.rnd.arm_reach_min_m

    def arm_reach(self, d: mujoco.MjData | None = None) -> float:
        """Horizontal distance [m] from the trunk origin to the arm's centre of mass (the arm
        from its first moving link to the gripper), for the kinematics already in `d` (this
        drawer's own data when None)."""
        d = self.data if d is None else d
        mujoco.mj_comPos(self.model, d)
        com = d.subtree_com[self.arm_first_body]
        return float(np.hypot(*(com[:2] - d.qpos[self.idx.base_qpos[:2]])))


_LIMITS = (C.ARM_Q_LOWER, C.ARM_Q_UPPER)
