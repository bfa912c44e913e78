"""Grasp executor: a state machine stepped in simulated time that picks an item and loads it.

States (`GRASP_STATES`, in order): plan -> reach -> settle -> descend -> close -> verify ->
lift -> load -> release -> rest -> done; any state may go to `failed` (with `failure`).

- plan: grasp plan (`plan_grasp`) and IK for the grasp with base height and pitch free; the
  pre-grasp and lift poses with the base fixed at the grasp's. IK failure -> failed.
- reach: arm to the pre-grasp, jaws open, while the base goes to the IK's height and pitch.
- settle: wait for the base, then re-solve grasp / pre-grasp / lift (arm only) from the
  measured base pose: the legs do not reach the commanded height exactly.
- descend, close (squeeze target), verify (gripper joint: closed on air -> failed), lift
  (straight up, then up and back to `RAISE_HEIGHT`: see there), load (`litter-loading`, base
  back to nominal), release (`open-gripper`), rest (`rest-pose`).

Use (the runtime loop, every control step)::

    ex = GraspExecutor(kind, item_pos_world, item_axis_world)
    cmd = ex.update(dt, robot_obs(data, idx))       # -> ManipulationCommand
    apply_arm_targets(model, data, idx, cmd.q)      # arm PD + gripper
    legs.set_command(BaseCommand(height=cmd.base_height_offset, pitch=cmd.base_pitch))

The item pose is given once in the world frame (from perception); the executor expresses it in
the IK's ground frame through the measured base pose at each (re-)plan.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binwalker.manipulation.grasp import (
    CLOSED_ON_AIR,
    SQUEEZE_TARGET,
    GraspPlan,
    grasp_holds_item,
    plan_grasp,
    top_down_seeds,
)
from binwalker.manipulation.ik import (
    FAIL_COLLISION,
    FAIL_OUT_OF_REACH,
    PENETRATION_TOL,
    ArmIK,
    IKResult,
    IKState,
    ToolTarget,
    default_ik,
)
from binwalker.manipulation.primitives import PrimitiveRunner, make_primitive
from binwalker.manipulation.sim import RobotObs
from binwalker.manipulation.trajectory import JointTrajectory, Keyframe
from binwalker.robot import constants as C

GRASP_STATES: tuple[str, ...] = (
    "plan",
    "reach",
    "settle",
    "descend",
    "close",
    "verify",
    "lift",
    "load",
    "release",
    "rest",
    "done",
    "failed",
)
# [rad]: while lifting, the gripper closing this much further than when the grasp was verified
# means the item is sliding out of the jaws (held items close 0.01-0.09 rad more, slipping
# ones 0.3-0.4 rad before the jaws meet).
SLIP_TRAVEL = 0.15
# [rad] per item type where held items close further: a cup tapers, and held by its wall the
# jaws close on along the taper by 0.15-0.3 rad while lifting and raising. With 0.15 only 3 of
# 40 cup grasps of `binwalker eval grasp` were loaded, all the others failed as slipping;
# without the check 15 / 16 were loaded into the cabinet, and with 0.45 the same 15
# (docs/benchmarks.md, Manipulation).
SLIP_TRAVEL_BY_KIND = {"cup": 0.45}
SETTLE_TIME = 0.4  # [s] minimum wait for the base after the reach
SETTLE_TOL = 0.004  # [m] base height within this of its value 0.1 s earlier


START_OFFSETS = ((0.0, 0.0), (-0.01, 0.01), (0.01, -0.01))  # base start offsets [m], [rad]
PRE_HEIGHTS = (0.12, 0.08, 0.05)  # [m] pre-grasp above the grasp, tried in order
LIFT_HEIGHTS = (0.15, 0.10, 0.06)  # [m] lift above the grasp, tried in order
# After the lift the item is raised to this height above the ground [m], `RAISE_BACK` [m]
# nearer the base, before the loading motion: from the lift pose that motion swings the tool
# 0.2-0.3 m out beyond the item while it rises through 0.25-0.55 m, and next to a bench it
# caught the item under the seat (0.43-0.47 m) and flung it (hard_02). From the raised pose
# the tool stays behind the item until it is above 0.55 m (for items 0.57-0.75 m ahead).
RAISE_HEIGHT = 0.6
RAISE_BACK = 0.15
RAISE_SPEED = 0.4  # speed scale of the raise (of the arm's joint speed limits)


@dataclass(frozen=True)
class GraspChain:
    """IK for grasp, pre-grasp and lift of one plan (pre/lift with the grasp's base pose)."""

    ok: bool
    grasp: IKResult
    pre: IKResult | None = None
    lift: IKResult | None = None
    message: str = ""


def _above(target: ToolTarget, dz: float) -> ToolTarget:
    return ToolTarget(target.p_ground + np.array([0.0, 0.0, dz]), target.R_ground)


def solve_grasp_chain(
    ik: ArmIK, plan: GraspPlan, state: IKState, allow_base: bool = True
) -> GraspChain:
    """Grasp IK (base free if `allow_base`), then the highest reachable pre-grasp and lift
    (`PRE_HEIGHTS`, `LIFT_HEIGHTS`) with the base fixed at the grasp solution."""
    seeds = top_down_seeds(plan.centre, plan.yaw)
    grasp = ik.solve(plan.grasp, state, allow_base=allow_base, seeds=seeds)
    if not grasp.success:
        return GraspChain(False, grasp, message=f"grasp pose unreachable ({grasp.reason}): "
                          f"{grasp.message}")  # fmt: skip
    fixed = IKState(grasp.base_height, grasp.base_pitch, grasp.q_arm)
    found = []
    for name, heights in (("pre-grasp", PRE_HEIGHTS), ("lift", LIFT_HEIGHTS)):
        res = None
        for dz in heights:
            res = ik.solve(_above(plan.grasp, dz), fixed, allow_base=False)
            if res.success:
                break
        assert res is not None
        if not res.success:
            return GraspChain(False, grasp, message=f"{name} unreachable ({res.reason}): "
                              f"{res.message}")  # fmt: skip
        found.append(res)
    return GraspChain(True, grasp, found[0], found[1])


@dataclass(frozen=True)
class GraspOptions:
    """How to grasp, as a retry chooses it: `centroid` (ignore the item's axis), a further
    wrist turn `wrist_offset` [rad] (see `plan_grasp`), and the ground height under the item
    `ground_z_world` [m] (None: level with the ground under the base)."""

    centroid: bool = False
    wrist_offset: float = 0.0
    ground_z_world: float | None = None


@dataclass(frozen=True)
class ManipulationCommand:
    """Targets for one control step: arm (6) + gripper [rad] as `q` (7,), and the base pose
    for the leg controller: height offset from C.NOMINAL_BASE_HEIGHT [m], pitch [rad]."""

    q: np.ndarray
    base_height_offset: float
    base_pitch: float


class GraspExecutor:
    """Pick one item (`kind`, centre `pos_world` [m], axis `axis_world` or None) and load it."""

    def __init__(
        self,
        kind: str,
        pos_world: np.ndarray,
        axis_world: np.ndarray | None,
        ik: ArmIK | None = None,
        base_offset_bias: float = 0.0,
        near_tolerance: float = 0.01,
        grasp_options: GraspOptions | None = None,
    ) -> None:
        self.kind = kind
        self.options = grasp_options or GraspOptions()
        self.pos_world = np.asarray(pos_world, float)
        self.axis_world = None if axis_world is None else np.asarray(axis_world, float)
        self.ik = ik or default_ik()
        # The IK's heights are absolute; a leg controller that stands `bias` [m] above the
        # height it is commanded (StandingLegs: -0.0125 m) gets the offset minus the bias.
        self.base_offset_bias = base_offset_bias
        # [m] after the base settled, an arm-only solution this close is good enough to descend
        self.near_tolerance = near_tolerance
        self.state = "plan"
        self.failure = ""
        self.t = 0.0
        self.t_state = 0.0
        self.log: list[tuple[float, str]] = [(0.0, "plan")]
        self.plan: GraspPlan | None = None
        self.ik_grasp: IKResult | None = None
        self._traj: JointTrajectory | None = None
        self._runner: PrimitiveRunner | None = None
        self._q_cmd: np.ndarray | None = None
        self._base = (C.NOMINAL_BASE_HEIGHT, 0.0)
        self._q_grasp = self._q_pre = self._q_lift = None
        self._h_hist: list[float] = []
        self._grip_held = 0.0  # gripper angle when the grasp was verified [rad]
        self._raised = False  # the lift went on to the raised pose
        self._replans = 0
        self.ik_solve_ms: list[float] = []

    # --- helpers ---------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.state in ("done", "failed")

    def _go(self, state: str) -> None:
        self.state = state
        self.t_state = 0.0
        self.log.append((self.t, state))

    def _fail(self, reason: str) -> None:
        self.failure = reason
        self._go("failed")

    def _plan_here(self, obs: RobotObs) -> GraspPlan:
        c = obs.world_to_ground(self.pos_world)
        a = None if self.axis_world is None else obs.world_dir_to_ground(self.axis_world)
        opt = self.options
        if opt.centroid:
            a = None
        gz = 0.0 if opt.ground_z_world is None else opt.ground_z_world - obs.ground_z
        return plan_grasp(self.kind, c, a, ground_z=gz, wrist_offset=opt.wrist_offset)

    def _holds(self, obs: RobotObs) -> bool:
        """The gripper stopped on the item (not on air, not held open on top of it)."""
        assert self.plan is not None
        return grasp_holds_item(obs.gripper, self.plan.jaw_open)

    def _start_traj(self, q_to: np.ndarray, gripper: float, speed: float, hold: float = 0.0):
        assert self._q_cmd is not None
        kf = Keyframe(q_arm=q_to, gripper=gripper, speed_scale=speed, hold=hold, min_time=0.4)
        self._traj = JointTrajectory(self._q_cmd, (kf,))
        self._t_traj = 0.0

    def _step_traj(self, dt: float) -> bool:
        assert self._traj is not None
        self._t_traj += dt
        self._q_cmd = self._traj.sample(self._t_traj)[0]
        return self._t_traj >= self._traj.duration

    def _start_primitive(self, name: str) -> None:
        assert self._q_cmd is not None
        opening = self.plan.jaw_open if self.plan is not None else C.GRIPPER_Q_OPEN
        self._runner = PrimitiveRunner(make_primitive(name, self._q_cmd, opening), name)

    def _command(self) -> ManipulationCommand:
        assert self._q_cmd is not None
        h, pitch = self._base
        return ManipulationCommand(
            self._q_cmd.copy(), h - C.NOMINAL_BASE_HEIGHT - self.base_offset_bias, pitch
        )

    # --- the state machine --------------------------------------------------------------------
    def update(self, dt: float, obs: RobotObs) -> ManipulationCommand:
        """Advance by dt [s] of simulated time given the robot state; returns the targets."""
        if self._q_cmd is None:
            self._q_cmd = np.concatenate([obs.q_arm, [obs.gripper]])
            self._base = (obs.base_height, obs.base_pitch)
        self.t += dt
        self.t_state += dt
        s = self.state
        if s == "plan":
            self._do_plan(obs)
        elif s == "reach":
            assert self.plan is not None and self._q_pre is not None
            if self._step_traj(dt):
                self._go("settle")
        elif s == "settle":
            self._h_hist.append(obs.base_height)
            n = int(0.1 / max(dt, 1e-6))
            if self.t_state >= SETTLE_TIME and len(self._h_hist) > n:
                if abs(self._h_hist[-1] - self._h_hist[-1 - n]) < SETTLE_TOL:
                    self._replan(obs)
        elif s == "descend":
            if self._step_traj(dt):
                self._start_traj(self._q_cmd[:6], SQUEEZE_TARGET, 1.0, hold=0.3)
                self._go("close")
        elif s == "close":
            if self._step_traj(dt):
                self._go("verify")
        elif s == "verify":
            if not self._holds(obs):
                why = "closed on air" if obs.gripper >= CLOSED_ON_AIR else "jaw held open"
                self._fail(f"grasp failed: gripper {why} ({obs.gripper:.2f} rad)")
            else:
                assert self._q_lift is not None
                self._start_traj(self._q_lift, SQUEEZE_TARGET, 0.4)
                self._grip_held = obs.gripper
                self._raised = False
                self._go("lift")
        elif s == "lift":
            if obs.gripper > self._grip_held + SLIP_TRAVEL_BY_KIND.get(self.kind, SLIP_TRAVEL):
                self._fail(
                    f"item slipping out of the jaws while lifting (gripper {self._grip_held:.2f}"
                    f" -> {obs.gripper:.2f} rad)"
                )
            elif self._step_traj(dt):
                if not self._holds(obs):
                    self._fail(f"item lost while lifting (gripper {obs.gripper:.2f} rad)")
                elif not self._raised and (q_raise := self._raise_pose(obs)) is not None:
                    self._raised = True
                    self._start_traj(q_raise, SQUEEZE_TARGET, RAISE_SPEED)
                else:
                    self._base = (C.NOMINAL_BASE_HEIGHT + self.base_offset_bias, 0.0)
                    self._start_primitive("litter-loading")
                    self._go("load")
        elif s == "load" and obs.gripper >= CLOSED_ON_AIR:
            # the jaws met: the item fell out here, on the way (not only seen at the end)
            self._fail(f"item lost while loading (gripper {obs.gripper:.2f} rad)")
        elif s in ("load", "release", "rest"):
            assert self._runner is not None
            self._q_cmd = self._runner.step(dt)
            if self._runner.done:
                if s == "load":
                    if not self._holds(obs):
                        self._fail(f"item lost while loading (gripper {obs.gripper:.2f} rad)")
                    else:
                        self._start_primitive("open-gripper")
                        self._go("release")
                elif s == "release":
                    self._start_primitive("rest-pose")
                    self._go("rest")
                else:
                    self._go("done")
        return self._command()

    def _do_plan(self, obs: RobotObs) -> None:
        try:
            self.plan = self._plan_here(obs)
        except ValueError as exc:
            self._fail(f"grasp planning failed: {exc}")
            return
        # Multi-start: the measured base pose, then two nearby base poses (the base-free solve
        # is sensitive to its start near the shoulder-vs-cabinet and joint limits).
        for dh, dp in START_OFFSETS:
            state = IKState(obs.base_height + dh, obs.base_pitch + dp, obs.q_arm)
            chain = solve_grasp_chain(self.ik, self.plan, state, allow_base=True)
            self._record(chain)
            if chain.ok:
                break
        self.ik_grasp = chain.grasp
        if not chain.ok:
            self._fail(chain.message)
            return
        assert chain.pre is not None and chain.lift is not None
        self._q_grasp, self._q_pre, self._q_lift = (
            chain.grasp.q_arm,
            chain.pre.q_arm,
            chain.lift.q_arm,
        )
        self._base = (chain.grasp.base_height, chain.grasp.base_pitch)
        self._start_traj(chain.pre.q_arm, self.plan.jaw_open, 0.6)
        self._go("reach")

    def _raise_pose(self, obs: RobotObs) -> np.ndarray | None:
        """Arm joints holding the item `RAISE_BACK` nearer and at `RAISE_HEIGHT` (orientation
        as lifted) with the base back at its nominal pose, which the base is then sent to; or
        None where the arm cannot (it then loads from the lift pose, as before)."""
        assert self.plan is not None and self._q_cmd is not None
        p = self.plan.lift.p_ground
        target = ToolTarget(
            np.array([p[0] - RAISE_BACK, p[1], RAISE_HEIGHT]), self.plan.lift.R_ground
        )
        state = IKState(C.NOMINAL_BASE_HEIGHT, 0.0, self._q_cmd[:6])
        res = self.ik.solve(target, state, allow_base=False)
        self.ik_solve_ms.append(res.solve_ms)
        if not res.success:
            return None
        self._base = (C.NOMINAL_BASE_HEIGHT + self.base_offset_bias, 0.0)
        return res.q_arm

    def _record(self, chain: GraspChain) -> None:
        self.ik_solve_ms += [r.solve_ms for r in (chain.grasp, chain.pre, chain.lift) if r]

    def _replan(self, obs: RobotObs) -> None:
        """Re-solve descent and lift from the measured base pose (arm only); if the base did
        not reach a pose the arm can work from, re-solve with the base free and settle again."""
        assert self.plan is not None and self._q_grasp is not None
        self.plan = self._plan_here(obs)
        state = IKState(obs.base_height, obs.base_pitch, self._q_grasp)
        chain = solve_grasp_chain(self.ik, self.plan, state, allow_base=False)
        self._record(chain)
        g = chain.grasp
        near = (
            not chain.ok
            and g.reason in (FAIL_OUT_OF_REACH, FAIL_COLLISION)
            and g.pos_error <= self.near_tolerance
            and self.ik.penetration(g.q)[0] <= PENETRATION_TOL
        )
        if near:
            # The legs stopped a few mm off the IK's base pose (at its limits), or the last mm
            # would bring a jaw closer to the ground than allowed: descend to the closest
            # collision-free arm pose (the jaws' margins absorb it), lift as high as reachable.
            lift = self.ik.solve(
                self.plan.lift, IKState(obs.base_height, obs.base_pitch, g.q_arm), allow_base=False
            )
            self._q_grasp = g.q_arm
            self._q_lift = (
                lift.q_arm
                if lift.pos_error < 0.05
                else g.q_arm + np.array([0.0, -0.3, 0.3, 0.0, 0.0, 0.0])
            )
            self._start_traj(g.q_arm, self.plan.jaw_open, 0.3)
            self._go("descend")
            return
        if not chain.ok:
            self._replans += 1
            if self._replans > 2:
                self._fail(f"from the settled base: {chain.message}")
                return
            retry = solve_grasp_chain(self.ik, self.plan, state, allow_base=True)
            self._record(retry)
            if not retry.ok:
                self._fail(f"from the settled base: {retry.message}")
                return
            # command the base a little further in the direction the solver moved it
            h, p = retry.grasp.base_height, retry.grasp.base_pitch
            self._base = (
                h + (h - obs.base_height) * 0.5,
                p + (p - obs.base_pitch) * 0.5,
            )
            self._h_hist.clear()
            self._go("settle")
            return
        assert chain.lift is not None
        self._q_grasp, self._q_lift = chain.grasp.q_arm, chain.lift.q_arm
        self._start_traj(chain.grasp.q_arm, self.plan.jaw_open, 0.3)
        self._go("descend")
