"""Inverse kinematics with mink over the reduced model (base height, base pitch, six Z1 joints).

Problem (paper Sec. III-B): a FrameTask on the tool site (position and orientation), a posture
regularisation on the arm, and a posture regularisation on the two base DoFs with a much larger
cost, so the base moves only when the arm alone cannot reach. Limits: joint ranges
(`ConfigurationLimit`, built once) and collision avoidance (`CollisionAvoidanceLimit`) between
the arm links / jaws and the ground, trunk, cabinet, handle and camera. QP solver: daqp.
Iterations stop as soon as the tool is within `converge_*` of the target, or when the steps
stall. Success: position error <= 5 mm and orientation error <= 3 deg; otherwise the result says
why (out of reach, joint limits, collision), never raises for an unreachable target.

Use::

    ik = ArmIK()                      # builds the reduced model, tasks and limits once
    res = ik.solve(ToolTarget(p_ground, R_ground), IKState(height, pitch, q_arm))
    if res.success:
        arm_pd_targets = res.q_arm                  # (6,) [rad]
        base_cmd_height = res.height_offset         # [m] offset from C.NOMINAL_BASE_HEIGHT
        base_cmd_pitch = res.base_pitch             # [rad], + nose down

Targets are in the `ground` frame of `reduced_model` (origin under the base, z up, x along the
heading); `target_from_base` converts a target expressed in the current base frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import mink
import mujoco
import numpy as np

from binwalker.manipulation.reduced_model import (
    ENV_GEOMS,
    ReducedModel,
    base_to_ground,
    build_reduced_model,
    rot_y,
)
from binwalker.robot import constants as C

FAIL_OUT_OF_REACH = "out_of_reach"
FAIL_JOINT_LIMIT = "joint_limit"
FAIL_COLLISION = "collision"
FAIL_SOLVER = "solver_failed"
FAIL_BAD_INPUT = "bad_input"
# Shoulder (joint2 axis) to tool site with the arm straight: 0.35 + 0.225 + 0.07 + 0.049 + 0.15 [m].
MAX_REACH = 0.84
# How far a measured base pose may lie outside the IK's ranges for an arm-only solve [m], [rad].
MEASURED_MARGIN = (0.03, 0.08)
PENETRATION_TOL = 0.001  # [m] a solution overlapping an obstacle by more is refused


@dataclass(frozen=True)
class ToolTarget:
    """Desired tool-site pose in the ground frame: position (3,) [m], rotation (3, 3)."""

    p_ground: np.ndarray
    R_ground: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.p_ground, float)
        R = np.asarray(self.R_ground, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"ToolTarget.p_ground must be a finite (3,) array [m], got {p!r}")
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
            raise ValueError(f"ToolTarget.R_ground must be a (3, 3) rotation matrix, got {R!r}")
        if np.linalg.det(R) < 0:
            raise ValueError("ToolTarget.R_ground has det -1: a reflection, not a rotation")
        object.__setattr__(self, "p_ground", p)
        object.__setattr__(self, "R_ground", R)


@dataclass(frozen=True)
class IKState:
    """Current robot state the IK starts from: base height [m], pitch [rad], arm joints (6)."""

    height: float = C.NOMINAL_BASE_HEIGHT
    pitch: float = 0.0
    q_arm: np.ndarray = field(default_factory=lambda: C.ARM_REST_Q.copy())


@dataclass(frozen=True)
class IKConfig:
    """Weights and tolerances. Costs are mink task costs (residual weights)."""

    position_cost: float = 1.0
    orientation_cost: float = 0.3
    arm_posture_cost: float = 1e-3
    base_posture_cost: tuple[float, float] = (0.3, 0.3)  # height [1/m], pitch [1/rad]
    frame_lm_damping: float = 1e-3
    max_iters: int = 40
    polish_scale: float = 0.01  # posture costs in the second phase
    polish_iters: int = 40
    polish_max_error: float = 0.03  # [m] no polish phase beyond this error
    patience: int = 8  # iterations without a 0.1 mm gain before a phase stops
    converge_pos: float = 5e-4  # [m] early exit
    converge_ori: float = np.deg2rad(0.3)  # [rad] early exit
    success_pos: float = 0.005  # [m]
    success_ori: float = np.deg2rad(3.0)  # [rad]
    min_dist_ground: float = 0.002  # [m], jaw tips may come close to the ground
    min_dist_body: float = 0.004  # [m] to trunk, cabinet, handle, camera
    solver: str = "daqp"
    avoid: tuple[str, ...] = ENV_GEOMS  # environment geoms the arm keeps away from
    height_range: tuple[float, float] = (C.NOMINAL_BASE_HEIGHT - 0.10, C.NOMINAL_BASE_HEIGHT + 0.05)
    pitch_range: tuple[float, float] = (-0.30, 0.30)


@dataclass(frozen=True)
class IKResult:
    """Outcome of one `ArmIK.solve` call.

    q_arm: arm joints (6) [rad] for the arm PD; base_height: absolute base height [m] above the
    ground; base_pitch [rad, + nose down]; errors of the final tool pose; `reason` is "" on
    success, else one of the FAIL_* codes, and `message` explains in words.
    """

    success: bool
    q_arm: np.ndarray
    base_height: float
    base_pitch: float
    pos_error: float  # [m]
    ori_error: float  # [rad]
    iterations: int
    solve_ms: float
    reason: str = ""
    message: str = ""

    @property
    def height_offset(self) -> float:
        """Base height relative to `C.NOMINAL_BASE_HEIGHT` [m] (`BaseCommand.height`)."""
        return self.base_height - C.NOMINAL_BASE_HEIGHT

    @property
    def q(self) -> np.ndarray:
        """Reduced-model configuration [height, pitch, q_arm (6)]."""
        return np.concatenate([[self.base_height, self.base_pitch], self.q_arm])


def target_from_base(
    p_base: np.ndarray, R_base: np.ndarray, height: float, pitch: float
) -> ToolTarget:
    """A tool target given in the current base frame (base at `height` [m], `pitch` [rad])."""
    return ToolTarget(base_to_ground(p_base, height, pitch), rot_y(pitch) @ np.asarray(R_base))


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle [rad] of the relative rotation R_a^T R_b."""
    c = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


class ArmIK:
    """mink IK on the reduced model; tasks and limits are built once and reused."""

    def __init__(self, cfg: IKConfig | None = None, reduced: ReducedModel | None = None) -> None:
        self.cfg = cfg = cfg or IKConfig()
        self.reduced = reduced or build_reduced_model(cfg.height_range, cfg.pitch_range)
        model = self.reduced.model
        self.model = model
        self.configuration = mink.Configuration(model)
        self.frame_task = mink.FrameTask(
            C.TOOL_SITE,
            "site",
            position_cost=cfg.position_cost,
            orientation_cost=cfg.orientation_cost,
            lm_damping=cfg.frame_lm_damping,
        )
        cost = np.full(model.nv, cfg.arm_posture_cost)
        cost[:2] = cfg.base_posture_cost
        self._posture_cost = cost
        self.posture_task = mink.PostureTask(model, cost=cost)
        self.tasks = [self.frame_task, self.posture_task]
        ground = self.reduced.ground_geom
        unknown = set(cfg.avoid) - set(ENV_GEOMS)
        if unknown:
            raise ValueError(f"IKConfig.avoid has unknown geoms {sorted(unknown)}; use {ENV_GEOMS}")
        bodies = [model.geom(n).id for n in cfg.avoid if n != "ik_ground"]
        self.limits: list[mink.Limit] = [
            mink.ConfigurationLimit(model),
            mink.CollisionAvoidanceLimit(
                model,
                [(list(self.reduced.arm_geoms), [ground] if "ik_ground" in cfg.avoid else [])],
                minimum_distance_from_collisions=cfg.min_dist_ground,
                collision_detection_distance=0.05,
            ),
            mink.CollisionAvoidanceLimit(
                model,
                [(list(self.reduced.arm_geoms), bodies)],
                minimum_distance_from_collisions=cfg.min_dist_body,
                collision_detection_distance=0.06,
            ),
        ]
        self.freeze_base = [mink.DofFreezingTask(model, dof_indices=[0, 1])]
        avoided = ([ground] if "ik_ground" in cfg.avoid else []) + bodies
        self._pairs = [(g1, g2) for g1 in self.reduced.arm_geoms for g2 in avoided]
        self._fromto = np.zeros(6)
        self._site = model.site(C.TOOL_SITE).id
        self._lower = model.jnt_range[:, 0].copy()
        self._upper = model.jnt_range[:, 1].copy()
        self._wide_ik: ArmIK | None = None

    def _in_range(self, state: IKState) -> bool:
        (h0, h1), (p0, p1) = self.cfg.height_range, self.cfg.pitch_range
        return h0 - 1e-6 <= state.height <= h1 + 1e-6 and p0 - 1e-6 <= state.pitch <= p1 + 1e-6

    def _wide_ok(self, state: IKState) -> bool:
        (h0, h1), (p0, p1) = self.cfg.height_range, self.cfg.pitch_range
        mh, mp = MEASURED_MARGIN
        return h0 - mh <= state.height <= h1 + mh and p0 - mp <= state.pitch <= p1 + mp

    def _wide(self) -> ArmIK:
        if self._wide_ik is None:
            (h0, h1), (p0, p1) = self.cfg.height_range, self.cfg.pitch_range
            mh, mp = MEASURED_MARGIN
            wide = replace(
                self.cfg, height_range=(h0 - mh, h1 + mh), pitch_range=(p0 - mp, p1 + mp)
            )
            self._wide_ik = ArmIK(wide)
        return self._wide_ik

    def penetration(self, q: np.ndarray) -> tuple[float, str]:
        """Deepest penetration [m] (> 0 when geoms overlap) between the arm and the avoided
        environment geoms at reduced configuration `q`, and the pair's names."""
        self.configuration.update(np.asarray(q, float))
        m, d = self.model, self.configuration.data
        worst, pair = 0.0, ""
        for g1, g2 in self._pairs:
            dist = mujoco.mj_geomDistance(m, d, g1, g2, 0.01, self._fromto)
            if -dist > worst:
                worst = -dist
                pair = f"{m.body(m.geom_bodyid[g1]).name}-{m.geom(g2).name}"
        return worst, pair

    def tool_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics: tool position (3,) [m] and rotation (3, 3) in the ground frame."""
        self.configuration.update(np.asarray(q, float))
        data = self.configuration.data
        return data.site_xpos[self._site].copy(), data.site_xmat[self._site].reshape(3, 3).copy()

    def solve(
        self,
        target: ToolTarget,
        state: IKState,
        allow_base: bool = True,
        seeds: tuple[np.ndarray, ...] = (),
        posture_q_arm: np.ndarray | None = None,
    ) -> IKResult:
        """Solve for `target` from `state`; tries each seed (6,), then the state's arm pose.

        allow_base=False freezes height and pitch at the state's values (arm-only IK).
        posture_q_arm: arm posture the regulariser pulls towards (default: the start pose).
        """
        t0 = time.perf_counter()
        q_start = np.concatenate([[state.height, state.pitch], np.asarray(state.q_arm, float)])
        if q_start.shape != (8,) or not np.all(np.isfinite(q_start)):
            return self._bad(f"state must hold a finite height, pitch and 6 arm joints: {state}")
        if not allow_base and not self._in_range(state) and self._wide_ok(state):
            # Arm-only from a measured base pose a little outside the commandable range (the legs
            # sag under load): solve on a copy of the model with wider base ranges.
            return self._wide().solve(target, state, False, seeds, posture_q_arm)
        if not self._in_range(state) and not (allow_base and self._wide_ok(state)):
            lo, hi = self.cfg.height_range, self.cfg.pitch_range
            return self._bad(
                f"base height {state.height:.3f} m / pitch {state.pitch:.3f} rad outside the "
                f"IK ranges {lo} m / {hi} rad"
            )
        # A measured base a little outside the ranges starts the base-free solve from the
        # nearest commandable pose; arm joints beyond their limits are clipped likewise.
        q_start = np.clip(q_start, self._lower, self._upper)
        self.frame_task.set_target(
            mink.SE3.from_rotation_and_translation(
                mink.SO3.from_matrix(target.R_ground), target.p_ground
            )
        )
        best: tuple[np.ndarray, float, float, int] | None = None
        iters_total = 0
        for k, q_seed_arm in enumerate((*seeds, q_start[2:])):
            q0 = q_start.copy()
            q0[2:] = np.clip(q_seed_arm, self._lower[2:], self._upper[2:])
            if k < len(seeds) and self.penetration(q0)[0] > 0.0:
                continue  # collision avoidance cannot leave a start inside an obstacle
            posture = q0.copy()
            posture[:2] = q_start[:2]
            if posture_q_arm is not None:
                posture[2:] = posture_q_arm
            q, pe, oe, it, ok = self._iterate(q0, posture, target, allow_base)
            iters_total += it
            if not ok:
                continue
            if best is None or pe + 0.1 * oe < best[1] + 0.1 * best[2]:
                best = (q, pe, oe, it)
            if pe <= self.cfg.success_pos and oe <= self.cfg.success_ori:
                break
        ms = (time.perf_counter() - t0) * 1e3
        if best is None:
            return IKResult(
                False, q_start[2:].copy(), state.height, state.pitch, np.inf, np.inf,
                iters_total, ms, FAIL_SOLVER, f"the QP solver ({self.cfg.solver}) found no step",
            )  # fmt: skip
        q, pe, oe, _ = best
        success = pe <= self.cfg.success_pos and oe <= self.cfg.success_ori
        reason, message = ("", "") if success else self._diagnose(q, target, pe, oe)
        depth, pair = self.penetration(q)
        if success and depth > PENETRATION_TOL:
            success, reason = False, FAIL_COLLISION
            message = f"solution penetrates {pair} by {depth * 1000:.1f} mm"
        ms = (time.perf_counter() - t0) * 1e3
        h, th = float(q[0]), float(q[1])
        return IKResult(success, q[2:].copy(), h, th, pe, oe, iters_total, ms, reason, message)

    def _iterate(
        self, q0: np.ndarray, posture: np.ndarray, target: ToolTarget, allow_base: bool
    ) -> tuple[np.ndarray, float, float, int, bool]:
        """Two phases: full regularisation, then (if not converged) the posture costs scaled
        by `polish_scale`, so the posture pull cannot hold the tool short of the target."""
        cfg = self.cfg
        conf = self.configuration
        conf.update(q0)
        self.posture_task.set_target(posture)
        constraints = None if allow_base else self.freeze_base
        pe = oe = np.inf
        it = 0
        for scale in (1.0, cfg.polish_scale):
            if scale != 1.0 and pe > cfg.polish_max_error:
                break  # far off: the posture pull is not what holds the tool back
            self.posture_task.set_cost(self._posture_cost * scale)
            best_pe, since = np.inf, 0
            for _ in range(cfg.max_iters if scale == 1.0 else cfg.polish_iters):
                it += 1
                try:
                    vel = mink.solve_ik(
                        conf, self.tasks, 1.0, cfg.solver, limits=self.limits,
                        constraints=constraints,
                    )  # fmt: skip
                except mink.NoSolutionFound:
                    return conf.q.copy(), pe, oe, it, False
                conf.integrate_inplace(vel, 1.0)
                p, R = self.tool_pose(conf.q)
                pe = float(np.linalg.norm(p - target.p_ground))
                oe = rotation_angle(R, target.R_ground)
                if pe <= cfg.converge_pos and oe <= cfg.converge_ori:
                    return conf.q.copy(), pe, oe, it, True
                if np.max(np.abs(vel)) < 1e-4:
                    break  # stalled
                if pe < best_pe - 1e-4:
                    best_pe, since = pe, 0
                else:
                    since += 1
                    if since >= cfg.patience:
                        break  # no progress (blocked by a limit or an obstacle)
        return conf.q.copy(), pe, oe, it, True

    def _diagnose(self, q: np.ndarray, target: ToolTarget, pe: float, oe: float) -> tuple[str, str]:
        names = ("height", "pitch", *C.ARM_JOINT_NAMES)
        at_limit = [
            n
            for n, v, lo, hi in zip(names, q, self._lower, self._upper, strict=True)
            if min(v - lo, hi - v) < 1e-3
        ]
        self.configuration.update(q)
        model, data = self.model, self.configuration.data
        close = []
        fromto = np.zeros(6)
        for g1 in self.reduced.arm_geoms:
            for g2 in self.reduced.env_geoms:
                dist = mujoco.mj_geomDistance(model, data, g1, g2, 0.05, fromto)
                on_ground = g2 == self.reduced.ground_geom
                lim = self.cfg.min_dist_ground if on_ground else self.cfg.min_dist_body
                if dist < lim + 0.003:
                    b = model.body(model.geom_bodyid[g1]).name
                    close.append(f"{b}-{model.geom(g2).name}")
        shoulder = base_to_ground(C.ARM_MOUNT_POS_BASE + np.array([0, 0, 0.1035]), q[0], q[1])
        reach = float(np.linalg.norm(target.p_ground - shoulder))
        err = f"tool error {pe * 1000:.1f} mm / {np.rad2deg(oe):.1f} deg"
        if reach > MAX_REACH:
            return (
                FAIL_OUT_OF_REACH,
                f"{err}: target {reach:.3f} m from the shoulder (> {MAX_REACH} m)",
            )
        if close:
            return FAIL_COLLISION, f"{err}: blocked by collision avoidance ({', '.join(close)})"
        if reach > 0.70 or (at_limit and pe > self.cfg.success_pos):
            return (
                FAIL_OUT_OF_REACH,
                f"{err}: target {reach:.3f} m from the shoulder; at limits: {at_limit or 'none'}",
            )
        if at_limit:
            return FAIL_JOINT_LIMIT, f"{err}: joints at their limits: {at_limit}"
        return FAIL_OUT_OF_REACH, f"{err}: no configuration found within the iteration budget"

    def _bad(self, message: str) -> IKResult:
        return IKResult(
            False, np.full(6, np.nan), np.nan, np.nan, np.inf, np.inf, 0, 0.0,
            FAIL_BAD_INPUT, message,
        )  # fmt: skip


_DEFAULT_IK: ArmIK | None = None


def default_ik() -> ArmIK:
    """A process-wide `ArmIK` with the default config (built on first use)."""
    global _DEFAULT_IK
    if _DEFAULT_IK is None:
        _DEFAULT_IK = ArmIK()
    return _DEFAULT_IK


def solve_ik(
    target: ToolTarget,
    state: IKState | None = None,
    allow_base: bool = True,
    seeds: tuple[np.ndarray, ...] = (),
) -> IKResult:
    """Solve the IK with the default `ArmIK` (see `ArmIK.solve`)."""
    return default_ik().solve(target, state or IKState(), allow_base=allow_base, seeds=seeds)
