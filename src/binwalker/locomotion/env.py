"""Batched MuJoCo locomotion environment on the CPU, implementing rsl-rl-lib's `VecEnv`.

N robots live in one process as rows of a full-physics state array; each policy step advances
all of them `decimation` physics steps with `mujoco.rollout` (C, threaded across cores, one
domain-randomised model variant per robot). Python only touches batched numpy arrays: actions
in, observations and rewards out.

Shapes: actions (N, 12); observations {"policy": (N, 5 * 58 + 6), "critic": (N, 58 + 6 + 13)}.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from binwalker.locomotion import gait
from binwalker.locomotion.arm_draw import ArmDraw
from binwalker.locomotion.config import LocomotionEnvConfig, sample_edge_pose
from binwalker.locomotion.model import (
    build_training_spec,
    make_variants,
    sensor_layout,
)
from binwalker.locomotion.observation import (
    FrameHistory,
    add_noise,
    base_frame_quantities,
    proprio_frame,
    quat_to_mat,
    roll_pitch_yaw,
)
from binwalker.locomotion.rewards import RewardState, compute_rewards
from binwalker.locomotion.terrain_grid import TerrainGrid
from binwalker.locomotion.warp_backend import warp_rollout_for
from binwalker.robot import constants as C
from binwalker.robot.arm_clearance import ArmClearance  # noqa: F401  (re-exported)
from binwalker.robot.index import RobotIndex
from binwalker.robot.stand import FOOT_RADIUS, nominal_feet_base

MAX_QVEL = 100.0  # [rad/s, m/s]; beyond this in any dof the physics has diverged


@dataclass
class StepInfo:
    """Per-step arrays kept for evaluation (N robots)."""

    lin_vel_b: np.ndarray
    ang_vel_b: np.ndarray
    height: np.ndarray
    pitch: np.ndarray
    cmd: np.ndarray
    fell: np.ndarray


@dataclass
class Pose:
    """Base pose of k robots: positions qp (k, nq), rotations R (k, 3, 3), roll, pitch and
    yaw (k,) [rad] (`observation.roll_pitch_yaw`)."""

    qp: np.ndarray
    R: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray


def _as_slice(index: np.ndarray) -> slice | np.ndarray:
    """`index` as a slice when it is a run of consecutive integers (a view, not a copy)."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


def _peak(sens: np.ndarray, channels: slice) -> np.ndarray:
    """Largest reading (N, k) of sensor `channels` over the physics steps of `sens`
    (N, steps, nsensordata): `.max(axis=1)`, nan included, without its strided reduction."""
    out = sens[:, 0, channels].copy()
    for i in range(1, sens.shape[1]):
        np.maximum(out, sens[:, i, channels], out=out)
    return out


class LocomotionEnv(VecEnv):
    def __init__(self, cfg: LocomotionEnvConfig, device: str = "cpu") -> None:
        c = cfg.commands
        for name in ("pose_edge_fraction", "pose_edge_share"):
            if not 0.0 <= getattr(c, name) <= 1.0:
                raise ValueError(f"commands.{name} must be in [0, 1], got {getattr(c, name)}")
        self.cfg = cfg
        self.device = device
        self.num_envs = cfg.num_envs
        self.num_actions = 12
        self.rng = np.random.default_rng(cfg.seed)
        self.terrain = TerrainGrid(cfg.terrain, seed=cfg.seed) if cfg.terrain.enabled else None
        spec = build_training_spec(cfg, self.terrain.heightfield if self.terrain else None)
        self.model = spec.compile()
        self.idx = RobotIndex.from_model(self.model)
        self.sensors = sensor_layout(self.model)
        self.variants, self.variant_params = make_variants(
            self.model, cfg.randomization, cfg, self.rng
        )
        self.variant_of = self.rng.integers(0, len(self.variants), self.num_envs)
        self._variant_models = np.empty(len(self.variants), dtype=object)
        self._variant_models[:] = self.variants
        self._variant_table = np.array(  # the critic's friction and added mass per variant
            [[p.friction, p.added_mass] for p in self.variant_params], dtype=np.float32
        )
        self.datas = [mujoco.MjData(self.model) for _ in range(cfg.nthread)]
        self.pool = mujoco.rollout.Rollout(nthread=cfg.nthread)
        self.warp = warp_rollout_for(cfg, self.model, self.variants)  # None: mujoco.rollout
        self.dt = cfg.physics_dt * cfg.decimation
        self.max_episode_length = int(round(cfg.episode_s / self.dt))
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long)

        # State template and layout (time, qpos, qvel, act, ...).
        d = mujoco.MjData(self.model)
        self.idx.set_standing(self.model, d, z=cfg.nominal_height)
        self.spec_full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.nstate = mujoco.mj_stateSize(self.model, self.spec_full)
        template = np.empty(self.nstate)
        mujoco.mj_getState(self.model, d, template, self.spec_full)
        self.qpos_adr = 1
        self.qvel_adr = 1 + self.model.nq
        assert np.allclose(template[self.qpos_adr : self.qvel_adr], d.qpos)
        self.template = template
        self.state = np.tile(template, (self.num_envs, 1))
        self.ctrl = np.tile(d.ctrl.copy(), (self.num_envs, 1))
        self._scratch = mujoco.MjData(self.model)
        self._arm_draw = ArmDraw(self.model, self.idx, cfg.randomization, cfg.nominal_height)
        self._out_state = np.zeros((self.num_envs, cfg.decimation, self.nstate))
        self._out_sens = np.zeros((self.num_envs, cfg.decimation, self.model.nsensordata))
        self._control = np.zeros((self.num_envs, cfg.decimation, self.model.nu))
        self._leg_qpos, self._leg_qvel = _as_slice(self.idx.leg_qpos), _as_slice(self.idx.leg_qvel)

        n = self.num_envs
        self.feet_xy_ref = (nominal_feet_base()[:, :2] - C.HIP_POS_BASE[:, :2]).astype(np.float32)
        self.cmd = np.zeros((n, 5), np.float32)
        self.cmd_timer = np.zeros(n)
        self.push_timer = np.zeros(n)
        self.t = np.zeros(n)  # gait clock time [s]
        self.action = np.zeros((n, 12), np.float32)  # filtered, unscaled
        self.q_des = np.tile(C.LEG_DEFAULT_Q, (n, 1)).astype(np.float32)
        self.q_des_prev = self.q_des.copy()
        self.q_des_prev2 = self.q_des.copy()
        self.qd_prev = np.zeros((n, 12), np.float32)
        self.q_arm = np.tile(C.ARM_REST_Q, (n, 1)).astype(np.float32)
        self.level = np.zeros(n, dtype=int)
        self.origin = np.zeros((n, 2))
        self.history = FrameHistory(n, cfg.history)
        self.ep_sums: dict[str, np.ndarray] = {}  # rows of _sum_table
        self._sum_table = np.zeros((0, n))
        self.last_info: StepInfo | None = None
        self._obs: TensorDict | None = None
        self.reset_all()

    # ------------------------------------------------------------------ state access
    @property
    def qpos(self) -> np.ndarray:
        return self.state[:, self.qpos_adr : self.qpos_adr + self.model.nq]

    @property
    def qvel(self) -> np.ndarray:
        return self.state[:, self.qvel_adr : self.qvel_adr + self.model.nv]

    def ground_height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.terrain is None:
            return np.zeros_like(np.asarray(x, dtype=float))
        return self.terrain.heightfield.height_at(x, y)

    # ------------------------------------------------------------------ resets
    def _sample_arm(self, count: int) -> np.ndarray:
        """Arm poses (count, 6) [rad] of reset robots (`arm_draw.ArmDraw.draw`)."""
        return self._arm_draw.draw(count, self.rng)

    def arm_reach(self, d: mujoco.MjData) -> float:
        """Horizontal distance [m] from the trunk origin to the arm's centre of mass (the arm
        from its first moving link to the gripper), for the kinematics already in `d`."""
        return self._arm_draw.arm_reach(d)

    def _sample_commands(self, ids: np.ndarray) -> None:
        c = self.cfg.commands
        k = len(ids)
        r = self.rng
        cmd = np.stack(
            [
                r.uniform(*c.vx, k),
                r.uniform(*c.vy, k),
                r.uniform(*c.wz, k),
                r.uniform(*c.height, k),
                r.uniform(*c.pitch, k),
            ],
            axis=1,
        )
        u = r.random(k)
        standing = u < c.standing_fraction
        cmd[standing, :3] = 0.0
        # turning in place: no translation, |wz| at least 0.15 rad/s (the mission turns in
        # place near obstacles and at the station; uniform sampling rarely asks for it)
        turning = (u >= c.standing_fraction) & (u < c.standing_fraction + c.turn_fraction)
        cmd[turning, :2] = 0.0
        wz_max = min(abs(c.wz[0]), abs(c.wz[1]))
        mag = r.uniform(min(0.15, wz_max), wz_max, k)
        cmd[turning, 2] = (np.sign(r.random(k) - 0.5) * mag)[turning]
        if c.cruise_fraction > 0:  # drawn only then: the default keeps the random stream
            lo = c.standing_fraction + c.turn_fraction
            cruising = (u >= lo) & (u < lo + c.cruise_fraction)
            n = int(cruising.sum())
            cmd[cruising, 0] = r.uniform(*c.cruise_vx, n)
            cmd[cruising, 1] = 0.0
            cmd[cruising, 2] = r.uniform(-0.1, 0.1, n)
        zero_pose = r.random(k) < c.pose_zero_fraction
        cmd[zero_pose, 3:] = 0.0
        if c.pose_edge_fraction > 0:  # drawn only then, as cruising above
            edge = r.random(k) < c.pose_edge_fraction
            cmd[edge, 3], cmd[edge, 4] = sample_edge_pose(r, c, int(edge.sum()))
        self.cmd[ids] = cmd
        self.cmd_timer[ids] = r.uniform(*c.resample_s, k)

    def _reset(self, ids: np.ndarray) -> None:
        if len(ids) == 0:
            return
        k = len(ids)
        r = self.rng
        if self.terrain is not None:
            self.origin[ids] = self.terrain.spawn_points(self.level[ids], r)
        x = self.origin[ids, 0] + r.uniform(-0.5, 0.5, k)
        y = self.origin[ids, 1] + r.uniform(-0.5, 0.5, k)
        yaw = r.uniform(-np.pi, np.pi, k)
        st = np.tile(self.template, (k, 1))
        qp = st[:, self.qpos_adr : self.qpos_adr + self.model.nq]
        qp[:, 0] = x
        qp[:, 1] = y
        qp[:, 2] = self.ground_height(x, y) + self.cfg.nominal_height + 0.02
        qp[:, 3] = np.cos(yaw / 2)
        qp[:, 4:6] = 0.0
        qp[:, 6] = np.sin(yaw / 2)
        q_leg = C.LEG_DEFAULT_Q + r.uniform(-0.1, 0.1, (k, 12))
        qp[:, self.idx.leg_qpos] = q_leg
        arm = self._sample_arm(k)
        qp[:, self.idx.arm_qpos] = arm
        self.state[ids] = st
        self.variant_of[ids] = r.integers(0, len(self.variants), k)
        self.q_arm[ids] = arm
        self.ctrl[np.ix_(ids, self.idx.arm_ctrl)] = arm
        self.ctrl[np.ix_(ids, self.idx.leg_ctrl)] = q_leg
        self.action[ids] = 0.0
        self.q_des[ids] = q_leg
        self.q_des_prev[ids] = q_leg
        self.q_des_prev2[ids] = q_leg
        self.qd_prev[ids] = 0.0
        self.t[ids] = r.uniform(0, 1.0 / self.cfg.gait.step_frequency, k)
        self.push_timer[ids] = r.uniform(*self.cfg.randomization.push_interval_s, k)
        self._sample_commands(ids)
        self.episode_length_buf[torch.from_numpy(np.asarray(ids, dtype=np.int64))] = 0

    def set_levels(self, levels: np.ndarray) -> None:
        """Put every robot on the given curriculum rows (clipped to the grid) and reset all."""
        if self.terrain is None:
            raise ValueError("set_levels needs rough terrain (cfg.terrain.enabled)")
        levels = np.asarray(levels, dtype=int)
        if levels.shape != (self.num_envs,):
            raise ValueError(f"levels must have shape ({self.num_envs},), got {levels.shape}")
        self.level[:] = np.clip(levels, 0, self.cfg.terrain.rows - 1)
        self.reset_all()

    def reset_all(self) -> None:
        self._reset(np.arange(self.num_envs))
        pose = self._pose()
        frame, _ = self._frame(pose)
        self.history.reset(np.arange(self.num_envs), frame)
        ground = np.stack([self._height(pose), self._terrain_pitch(pose)], axis=1)
        self._obs = self._make_obs(frame, np.zeros((self.num_envs, 4)), ground)

    # ------------------------------------------------------------------ observations
    def _pose(self, ids: np.ndarray | None = None) -> Pose:
        """Positions, base rotations and ZYX angles of the robots `ids` (all when None) in the
        current state, computed once and shared by the observations and the rewards."""
        qp = self.qpos if ids is None else self.qpos[ids]
        R = quat_to_mat(qp[:, 3:7])
        roll, pitch, yaw = roll_pitch_yaw(R)
        return Pose(qp, R, roll, pitch, yaw)

    def _frame(
        self, pose: Pose, ids: np.ndarray | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Observation frames (k, 58) of the robots `ids` (all when None) whose `pose` it is,
        and the base-frame velocities, gravity, gait phases and moving flags behind them."""
        rows = slice(None) if ids is None else ids
        qp, qv = pose.qp, self.qvel[rows]
        lin_b, ang_b, grav_b = base_frame_quantities(qp[:, 3:7], qv[:, 0:3], qv[:, 3:6], pose.R)
        cmd = self.cmd[rows]
        phases = gait.leg_phases(self.t[rows], self.cfg.gait)
        moving = gait.is_moving_command(cmd[:, :3], self.cfg.gait)
        clock = gait.clock_features(phases, moving)
        q_rel = qp[:, self._leg_qpos] - C.LEG_DEFAULT_Q
        qd = qv[:, self._leg_qvel]
        frame = proprio_frame(lin_b, ang_b, grav_b, cmd, q_rel, qd, self.action[rows], clock)
        extras = {
            "lin_b": lin_b,
            "ang_b": ang_b,
            "grav_b": grav_b,
            "phases": phases,
            "moving": moving,
        }
        return frame, extras

    def _make_obs(self, frame: np.ndarray, contact: np.ndarray, ground: np.ndarray) -> TensorDict:
        """Actor and critic observations from this step's frames (N, 58), foot contacts (N, 4)
        and base height above the terrain and terrain pitch (N, 2), all robots."""
        noisy = add_noise(frame, self.cfg.randomization.obs_noise, self.rng)
        self.history.frames[:, -1] = noisy
        actor = np.concatenate([self.history.stacked(), self.q_arm], axis=1, dtype=np.float32)
        critic = np.concatenate(
            [
                frame,
                self.q_arm,
                ground,
                contact,
                self._variant_table[self.variant_of],  # friction, added mass
                frame[:, 0:3],  # true base velocity
                self.level[:, None] / 10.0,
                np.zeros((self.num_envs, 1)),
            ],
            axis=1,
            dtype=np.float32,
        )
        return TensorDict(
            {"policy": torch.from_numpy(actor), "critic": torch.from_numpy(critic)},
            batch_size=[self.num_envs],
        )

    def _height(self, pose: Pose) -> np.ndarray:
        """Base height above the terrain [m] of the robots whose `pose` it is, (k,)."""
        qp = pose.qp
        return qp[:, 2] - self.ground_height(qp[:, 0], qp[:, 1])

    def _terrain_pitch(self, pose: Pose) -> np.ndarray:
        """Terrain slope along the heading [rad] under the robots whose `pose` it is, (k,):
        nose-down positive when going downhill (0 on flat ground)."""
        if self.terrain is None:
            return np.zeros(len(pose.yaw))
        qp, yaw = pose.qp, pose.yaw
        dx, dy = 0.2 * np.cos(yaw), 0.2 * np.sin(yaw)
        h_front = self.ground_height(qp[:, 0] + dx, qp[:, 1] + dy)
        h_back = self.ground_height(qp[:, 0] - dx, qp[:, 1] - dy)
        return np.arctan2(h_back - h_front, 0.4)

    def get_observations(self) -> TensorDict:
        assert self._obs is not None
        return self._obs

    # ------------------------------------------------------------------ step
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """One policy step of every robot: actions (N, 12) in, (observations, rewards (N,),
        dones (N,), extras) out. Robots that fell or timed out are reset before the returned
        observations are taken; `extras["time_outs"]` marks the timed-out ones."""
        self._apply_actions(actions)
        sens = self._simulate()
        pose = self._pose()
        frame, ex = self._frame(pose)
        rs, contact, fell, diverged = self._reward_state(sens, ex, pose)
        reward, parts = self._rewards(rs)
        # A robot whose physics blew up (rare solver divergence: no real joint or base reaches
        # these speeds) ends its episode with no reward, so one bad step cannot swamp the batch.
        if diverged.any():
            reward = np.where(diverged, 0.0, reward).astype(np.float32)
            for value in parts.values():
                value[diverged] = 0.0
        timeout = self.episode_length_buf.numpy() >= self.max_episode_length
        done = fell | timeout
        self._add_to_episode_sums(parts)
        self.last_info = StepInfo(
            ex["lin_b"], ex["ang_b"], rs.height, rs.pitch, self.cmd.copy(), fell
        )
        self._resample_commands_and_push()
        done_ids = np.nonzero(done)[0]
        ground = np.stack([rs.height, rs.terrain_pitch], axis=1)
        log = self._end_episodes(done_ids, fell, diverged, frame, ground)
        self.history.push(frame)
        if len(done_ids):
            self.history.reset(done_ids, frame[done_ids])
        self._obs = self._make_obs(frame, contact, ground)
        extras = {"time_outs": torch.from_numpy(timeout & ~fell), "log": log}
        return (self._obs, torch.from_numpy(reward), torch.from_numpy(done), extras)

    def _add_to_episode_sums(self, parts: dict[str, np.ndarray]) -> None:
        """Add each weighted term (N,) to its episode sum. The sums are the rows of one table
        (`ep_sums` maps each term to its row), a row added the first time a term comes."""
        new = [name for name in parts if name not in self.ep_sums]
        if new:
            table = np.zeros((len(self.ep_sums) + len(new), self.num_envs))
            table[: len(self.ep_sums)] = self._sum_table
            self._sum_table = table
            self.ep_sums = {name: table[i] for i, name in enumerate([*self.ep_sums, *new])}
        for name, value in parts.items():
            self.ep_sums[name] += value

    def _rewards(self, rs: RewardState) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The step reward (N,) float32 and each weighted term (N,), from `rs`."""
        return compute_rewards(rs, self.cfg.rewards, self.dt)

    def _apply_actions(self, actions: torch.Tensor) -> None:
        """Clip the policy's actions (N, 12) to +-action_clip, add the action noise, low-pass
        them into `self.action` and set the legs' joint targets [rad] (kept two steps back for
        the smoothness rewards) as the position controls."""
        cfg, rnd = self.cfg, self.cfg.randomization
        a = np.clip(
            actions.detach().cpu().numpy().astype(np.float32), -cfg.action_clip, cfg.action_clip
        )
        if rnd.action_noise > 0:
            a = a + self.rng.normal(0.0, rnd.action_noise, a.shape).astype(np.float32)
        self.action = cfg.action_lowpass * a + (1.0 - cfg.action_lowpass) * self.action
        self.q_des_prev2 = self.q_des_prev
        self.q_des_prev = self.q_des
        self.q_des = (C.LEG_DEFAULT_Q + cfg.action_scale * self.action).astype(np.float32)
        self.ctrl[:, self.idx.leg_ctrl] = self.q_des

    def _simulate(self) -> np.ndarray:
        """Advance every robot `decimation` physics steps on its model variant with the controls
        held (on `cfg.backend`); advances the gait clock and episode lengths. Returns the
        sensor readings of each physics step (N, decimation, nsensordata) (on the rollout
        backend a view of a buffer reused every step)."""
        self._control[:] = self.ctrl[:, None, :]
        if self.warp is not None:
            self.state, sens = self.warp.rollout(
                self.variant_of, self.state, self._control, self.cfg.decimation
            )
        else:
            state, sens = self.pool.rollout(
                self._variant_models[self.variant_of].tolist(),
                self.datas,
                self.state,
                self._control,
                nstep=self.cfg.decimation,
                skip_checks=True,
                state=self._out_state,
                sensordata=self._out_sens,
            )
            self.state = state[:, -1].copy()
        self.t += self.dt
        self.episode_length_buf += 1
        return sens

    def _reward_state(
        self, sens: np.ndarray, ex: dict[str, np.ndarray], pose: Pose
    ) -> tuple[RewardState, np.ndarray, np.ndarray, np.ndarray]:
        """What the rewards read after a step, with the robots that fell as `terminated`, from
        the step's sensor readings `sens` (N, decimation, nsensordata), the frame extras `ex`
        of `_frame` and the `pose` of all robots. Also returns the measured foot contact (N, 4)
        in {0, 1} (any physics step of the policy step over 1 N), the robots that fell (N,)
        bool (`_fell`) and those whose physics diverged (N,) bool. Keeps the joint velocities
        for the next step's accelerations."""
        cfg, s = self.cfg, self.sensors
        sens_last = sens[:, -1]
        contact = (_peak(sens, s.foot_touch) > 1.0).astype(np.float32)
        touching = _peak(sens, s.undesired_touch) > 1.0  # the trunk first
        height = self._height(pose)
        qd = self.qvel[:, self.idx.leg_qvel]  # a copy, column-major: sums add in this order
        qdd = (qd - self.qd_prev) / self.dt
        self.qd_prev = qd.astype(np.float32)
        foot_h, feet_xy_h = self._feet(sens_last, pose)
        phases, moving = ex["phases"], ex["moving"]
        c_des = gait.desired_contact(phases, moving, cfg.gait)
        fell, diverged = self._fell(pose.roll, pose.pitch, height, touching[:, 0])
        rs = RewardState(
            lin_vel_b=ex["lin_b"],
            ang_vel_b=ex["ang_b"],
            cmd=self.cmd,
            height=height,
            height_des=cfg.nominal_height + self.cmd[:, 3],
            pitch=pose.pitch,
            roll=pose.roll,
            terrain_pitch=self._terrain_pitch(pose),
            tau=sens_last[:, s.leg_torque],
            qd=qd,
            qdd=qdd,
            q_des=self.q_des,
            q_des_prev=self.q_des_prev,
            q_des_prev2=self.q_des_prev2,
            contact=contact,
            contact_des=c_des,
            swing=1.0 - c_des,
            foot_height=foot_h,
            foot_height_des=gait.swing_height_reference(phases, moving, cfg.gait),
            feet_xy_h=feet_xy_h,
            feet_xy_ref=self.feet_xy_ref,
            undesired_contacts=touching.sum(axis=1),
            terminated=fell,
        )
        return rs, contact, fell, diverged

    def _feet(self, sens_last: np.ndarray, pose: Pose) -> tuple[np.ndarray, np.ndarray]:
        """Foot heights above the terrain (N, 4) [m] (sole, i.e. foot centre minus its radius)
        and foot minus hip (N, 4, 2) [m] in the horizontal (yaw) frame, from the last physics
        step's sensors (N, nsensordata) and the `pose` of all robots."""
        feet_w = sens_last[:, self.sensors.foot_pos].reshape(-1, 4, 3)
        foot_h = (
            feet_w[:, :, 2] - FOOT_RADIUS - self.ground_height(feet_w[:, :, 0], feet_w[:, :, 1])
        )
        cy, sy = np.cos(pose.yaw)[:, None], np.sin(pose.yaw)[:, None]
        hip_w = pose.qp[:, None, :3] + np.einsum("nij,kj->nki", pose.R, C.HIP_POS_BASE)
        dxy = feet_w[:, :, :2] - hip_w[:, :, :2]
        feet_xy_h = np.stack(
            [cy * dxy[..., 0] + sy * dxy[..., 1], -sy * dxy[..., 0] + cy * dxy[..., 1]], axis=-1
        )
        return foot_h, feet_xy_h

    def _fell(
        self, roll: np.ndarray, pitch: np.ndarray, height: np.ndarray, base_contact: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(fell, diverged), both (N,) bool. Fell: roll or pitch off the commanded pitch beyond
        max_tilt_rad [rad], base height above the terrain under min_height [m], the trunk
        touching anything, non-finite positions, or diverged physics (any dof faster than
        MAX_QVEL)."""
        cfg = self.cfg
        qp, qv = self.qpos, self.qvel
        diverged = ~(np.abs(qv).max(axis=1) <= MAX_QVEL)  # also where any is nan or inf
        fell = (
            (np.abs(roll) > cfg.max_tilt_rad)
            | (np.abs(pitch - self.cmd[:, 4]) > cfg.max_tilt_rad)
            | (height < cfg.min_height)
            | base_contact
            | ~np.isfinite(qp).all(axis=1)
            | diverged
        )
        return fell, diverged

    def _resample_commands_and_push(self) -> None:
        """Count down the command and push timers [s]; draw new commands where they ran out,
        then kick the robots whose push is due (horizontal base velocity) and restart their
        push timers."""
        rnd = self.cfg.randomization
        self.cmd_timer -= self.dt
        resample = np.nonzero(self.cmd_timer <= 0)[0]
        self._sample_commands(resample)
        self.push_timer -= self.dt
        push = np.nonzero(self.push_timer <= 0)[0]
        if len(push) and (rnd.push_velocity > 0 or rnd.push_speed[1] > 0):
            self.state[push, self.qvel_adr : self.qvel_adr + 2] += self._push_kicks(len(push))
            self.push_timer[push] = self.rng.uniform(*rnd.push_interval_s, len(push))

    def _end_episodes(
        self,
        done_ids: np.ndarray,
        fell: np.ndarray,
        diverged: np.ndarray,
        frame: np.ndarray,
        ground: np.ndarray,
    ) -> dict[str, float]:
        """Log and reset the robots `done_ids` whose episodes ended: mean episode reward per
        term [1/s], fall rate and divergences among them; on rough terrain move them up or down
        the curriculum first. Their rows of `frame` (N, 58) and `ground` (N, 2: height above
        the terrain, terrain pitch) are replaced by the reset robots' values. Returns the log
        (empty when no episode ended)."""
        log: dict[str, float] = {}
        if not len(done_ids):
            return log
        if self.ep_sums:
            means = self._sum_table[:, done_ids].mean(axis=1) / self.cfg.episode_s
            terms = zip(self.ep_sums, means, strict=True)
            log.update({f"/reward/{name}": float(m) for name, m in terms})
            self._sum_table[:, done_ids] = 0.0
        log["/episode/fall_rate"] = float(np.mean(fell[done_ids]))
        log["/episode/diverged"] = float(np.sum(diverged[done_ids]))
        if self.terrain is not None:
            self._update_levels(done_ids, fell)
            log["/terrain/level_mean"] = float(self.level.mean())
        self._reset(done_ids)
        pose = self._pose(done_ids)
        frame[done_ids] = self._frame(pose, done_ids)[0]
        ground[done_ids, 0] = self._height(pose)
        ground[done_ids, 1] = self._terrain_pitch(pose)
        return log

    def _push_kicks(self, k: int) -> np.ndarray:
        """k horizontal velocity kicks [m/s]: each axis uniform within +-push_velocity, or, when
        `push_speed` is set, a speed uniform in that range in a uniform direction (the deployment
        evaluation pushes at one speed in a random direction)."""
        rnd = self.cfg.randomization
        if rnd.push_speed[1] > 0:
            speed = self.rng.uniform(*rnd.push_speed, k)
            ang = self.rng.uniform(-np.pi, np.pi, k)
            return np.stack([speed * np.cos(ang), speed * np.sin(ang)], axis=1)
        return self.rng.uniform(-rnd.push_velocity, rnd.push_velocity, (k, 2))

    def _update_levels(self, ids: np.ndarray, fell: np.ndarray) -> None:
        assert self.terrain is not None
        walked = np.linalg.norm(self.qpos[ids, :2] - self.origin[ids], axis=1)
        up = (walked > self.cfg.terrain.tile_size * 0.5) & ~fell[ids]
        down = fell[ids]
        self.level[ids] = np.clip(
            self.level[ids] + up.astype(int) - down.astype(int), 0, self.cfg.terrain.rows - 1
        )
