"""Keyframes of the cabinet primitives, fitted to the cabinet model with the reduced-model IK.

`design_keyframes()` reads the cabinet geometry from the reduced model (which takes it from
`binwalker.robot.cabinet`), solves the IK for each keyframe and checks it (tool error, wrist
orientation, collision clearance of the arm against trunk, cabinet walls and camera). The result
is cached per process; when the cabinet moves, the keyframes follow.

Poses (robot standing at `DESIGN_HEIGHT`, pitch 0, arm only):

- `load`: the held item's centre over the cabinet's opening, the wrist pointing back with the
  fixed jaw on top (opening the gripper drops the item). Fixed joint values, verified.
- `carry`: a via pose between a ground grasp and `load` (arm high, item clear of the front).
- `hook`: the handle bar between the jaws, jaws horizontal, the fixed jaw under the bar
  (link06 z up), the jaws' heading free (solved); `pre_hook`: 8 cm back along the jaws;
  `lifts`: the tool 0.04 / 0.08 / 0.12 m above `hook`; `box_up`: the arm folded up, turned to
  the hook's joint1, as the via pose for turning.

If the handle cannot be reached (`CabinetKeyframes.box_reachable` False), `box_problem` says
why (for example joint1 blocked by the cabinet's front wall).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from binwalker.manipulation.reduced_model import CABINET_WALLS, build_reduced_model
from binwalker.robot import constants as C
from binwalker.robot.z1 import JAW_FACE_Z, TOOL_POS_LINK6

DESIGN_HEIGHT = C.NOMINAL_BASE_HEIGHT - 0.0125  # [m], as `StandingLegs` stands
HELD_CENTRE_L6 = (0.175, 0.0, JAW_FACE_Z + 0.0325)  # a 65 mm item held in the jaws [m]
BAR_RADIUS = 0.011  # [m], the handle bar
PRE_HOOK_BACK = 0.08  # [m] along the jaws
LIFT_STEPS = (0.04, 0.08, 0.12)  # [m]; the handle needs 0.114
Q_LOAD = np.array([0.0, 1.62, -2.86, -1.50, 0.0, 0.0])
Q_CARRY = np.array([0.0, 2.2, -2.2, -0.6, 0.0, 0.0])
HOOK_SEED = np.array([2.3, 0.75, -1.7, 1.2, 0.45, -0.3])
MIN_CLEARANCE = 0.004  # [m]


@dataclass(frozen=True)
class CabinetKeyframes:
    """Arm keyframes (6,) [rad] for the cabinet primitives; see the module docstring."""

    load: np.ndarray
    carry: np.ndarray
    box_up: np.ndarray
    pre_hook: np.ndarray
    hook: np.ndarray
    lifts: tuple[np.ndarray, ...]
    load_item_base: np.ndarray  # held item's centre at `load`, base frame [m]
    handle_base: np.ndarray  # handle bar centre, base frame [m]
    box_reachable: bool
    box_problem: str = ""


class _Designer:
    def __init__(self) -> None:
        self.rm = build_reduced_model(link6_sites={"held": HELD_CENTRE_L6})
        m = self.rm.model
        self.model = m
        self.conf = mink.Configuration(m)
        walls = [m.geom(n).id for n in ("ik_trunk", "ik_camera", *CABINET_WALLS)]
        self.walls = walls
        self.limits = [
            mink.ConfigurationLimit(m),
            mink.CollisionAvoidanceLimit(
                m,
                [(list(self.rm.arm_geoms), walls)],
                minimum_distance_from_collisions=0.006,
                collision_detection_distance=0.05,
            ),
        ]
        self.freeze = [mink.DofFreezingTask(m, dof_indices=[0, 1])]

    def q(self, q_arm: np.ndarray) -> np.ndarray:
        return np.concatenate([[DESIGN_HEIGHT, 0.0], q_arm])

    def pose(self, site: str, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Site position (base frame) and rotation at arm pose `q_arm`."""
        self.conf.update(self.q(q_arm))
        sid = self.model.site(site).id
        p = self.conf.data.site_xpos[sid].copy()
        p[2] -= DESIGN_HEIGHT
        return p, self.conf.data.site_xmat[sid].reshape(3, 3).copy()

    def clearance(self, q_arm: np.ndarray) -> tuple[float, str]:
        self.conf.update(self.q(q_arm))
        m, d = self.model, self.conf.data
        fromto = np.zeros(6)
        best, pair = np.inf, ""
        for g1 in self.rm.arm_geoms:
            for g2 in self.walls:
                dist = mujoco.mj_geomDistance(m, d, g1, g2, 0.1, fromto)
                if dist < best:
                    best, pair = dist, f"{m.body(m.geom_bodyid[g1]).name}-{m.geom(g2).name}"
        return float(best), pair

    def solve(
        self, site: str, R: np.ndarray, p_base: np.ndarray, seed: np.ndarray, ori_cost: list[float]
    ) -> tuple[np.ndarray, float]:
        task = mink.FrameTask(
            site, "site", position_cost=1.0, orientation_cost=ori_cost, lm_damping=1e-3
        )
        post = mink.PostureTask(self.model, cost=np.array([1.0, 1.0] + [1e-3] * 6))
        self.conf.update(self.q(seed))
        post.set_target(self.conf.q.copy())
        target = np.asarray(p_base, float) + np.array([0.0, 0.0, DESIGN_HEIGHT])
        task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), target))
        for _ in range(150):
            vel = mink.solve_ik(
                self.conf, [task, post], 1.0, "daqp", limits=self.limits, constraints=self.freeze
            )
            self.conf.integrate_inplace(vel, 1.0)
        q = self.conf.q[2:].copy()
        p, _ = self.pose(site, q)
        return q, float(np.linalg.norm(p - p_base))


@functools.lru_cache(maxsize=4)
def design_keyframes(cabinet_key: tuple[float, ...] | None = None) -> CabinetKeyframes:
    """Design (or fetch from the cache) the keyframes for the current cabinet geometry.

    cabinet_key: only used as the cache key (pass the cabinet position when it changes).
    """
    des = _Designer()
    m = des.model
    gid = m.geom("ik_handle").id
    handle = m.geom_pos[gid].copy()  # in the base (trunk) body frame
    load_item, _ = des.pose("held", Q_LOAD)
    problems = []
    clear_load, pair = des.clearance(Q_LOAD)
    if clear_load < MIN_CLEARANCE:
        problems.append(f"load pose collides ({pair}, {clear_load * 1000:.1f} mm)")
    # Hook: jaws horizontal, link06 z up, heading free (orientation cost 0 about link06 z).
    x6 = np.array([-1.0, 0.0, 0.0])
    y6 = np.array([0.0, -1.0, 0.0])
    R = np.column_stack([x6, y6, np.cross(x6, y6)])
    tool = handle - R @ (
        np.array([TOOL_POS_LINK6[0], 0.0, JAW_FACE_Z + BAR_RADIUS]) - TOOL_POS_LINK6
    )
    hook, err = des.solve(C.TOOL_SITE, R, tool, HOOK_SEED, [0.3, 0.3, 0.0])
    _, R_hook = des.pose(C.TOOL_SITE, hook)
    tilt = np.degrees(np.arccos(np.clip(R_hook[2, 2], -1, 1)))
    if err > 0.003 or tilt > 3.0:
        problems.append(
            f"handle hook not reachable: tool error {err * 1000:.1f} mm, jaw tilt {tilt:.1f} deg"
        )
    clear_hook, pair = des.clearance(hook)
    if clear_hook < MIN_CLEARANCE:
        problems.append(f"hook pose collides ({pair}, {clear_hook * 1000:.1f} mm)")
    p_hook, _ = des.pose(C.TOOL_SITE, hook)
    pre, err_pre = des.solve(
        C.TOOL_SITE, R_hook, p_hook - PRE_HOOK_BACK * R_hook[:, 0], hook, [0.3] * 3
    )
    lifts = []
    q = hook
    for dz in LIFT_STEPS:
        q, err_l = des.solve(C.TOOL_SITE, R_hook, p_hook + np.array([0, 0, dz]), q, [0.3] * 3)
        if err_l > 0.004:
            problems.append(f"handle lift {dz:.2f} m: tool error {err_l * 1000:.1f} mm")
        lifts.append(q)
    if err_pre > 0.004:
        problems.append(f"pre-hook: tool error {err_pre * 1000:.1f} mm")
    box_up = np.array([pre[0], 1.6, -2.6, 1.0, pre[4], pre[5]])
    # joint1 sweep from 0 to the hook's joint1 with the arm folded up must be collision-free.
    for s in np.linspace(0.0, 1.0, 25):
        qs = np.array([box_up[0] * s, *box_up[1:4], box_up[4] * s, box_up[5] * s])
        c, pair = des.clearance(qs)
        if c < 0.0:
            problems.append(f"turning joint1 to {qs[0]:.2f} rad collides ({pair})")
            break
    return CabinetKeyframes(
        load=Q_LOAD.copy(),
        carry=Q_CARRY.copy(),
        box_up=box_up,
        pre_hook=pre,
        hook=hook,
        lifts=tuple(lifts),
        load_item_base=load_item,
        handle_base=handle,
        box_reachable=not problems,
        box_problem="; ".join(problems),
    )
