"""`binwalker eval locomotion`: the shipped policy in the deployment simulation (sim-to-sim).

The deployed robot (full cabinet mechanism, elliptic cones, 500 Hz physics, policy at 50 Hz),
not the training model. Each episode: random arm pose inside the limits and clear of the
robot, cabinet loaded with litter, random commands over vx, vy, wz, height and pitch (the
training ranges) held 5-10 s, optional pushes. Tracking RMSE is measured in steady state:
samples within `settle_s` after a command change are left out (`rmse_all` keeps them).
Episode k of seed s draws from its own streams (`[s, k]`; pushes `[s, k, 1]`), so every policy
meets the same episodes, whatever it did in the earlier ones. `swing` reports how high the
swinging feet rise and how often they scuff the ground, per band of commanded forward speed
(`locomotion.swing`): the shipped policy's flat falls come mostly on fast backward walks,
where its swings are lowest and scuff most.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from binwalker.estimation.onboard import Onboard, check_state_source
from binwalker.locomotion.config import WALKING_HIP_RISE_M, CommandRanges, sample_edge_pose
from binwalker.locomotion.interface import BaseCommand
from binwalker.locomotion.model import set_contact_model
from binwalker.locomotion.observation import quat_to_mat, roll_pitch_yaw
from binwalker.locomotion.policy import DEFAULT_POLICY_DIR, LocomotionPolicy
from binwalker.locomotion.swing import SwingMonitor, pool_swing
from binwalker.locomotion.symmetry import mirror_error
from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig
from binwalker.robot.index import RobotIndex
from binwalker.runtime.processes import map_in_processes
from binwalker.world.litter import add_litter
from binwalker.world.scene import Scene, SceneConfig, build_scene
from binwalker.world.terrain import RoughTerrainConfig

LOAD = ("bottle_500ml", "bottle_500ml", "can_330ml", "bottle_500ml_crushed")


@dataclass
class EvalConfig:
    terrain: str = "flat"
    episodes: int = 50
    episode_s: float = 20.0
    push: float = 0.0  # [m/s] magnitude of horizontal velocity kicks, every 10 s from t = 5 s
    # each push lands up to this much [s] later, uniform at random. 0: every push at 5, 15 s,
    # whole trot cycles at 1.4 Hz, so all at one gait phase (FL and RR touching down). Push
    # times and directions have their own random stream: the arm poses and commands of an
    # episode are the same with and without pushes
    push_jitter_s: float = 2.0
    settle_s: float = 1.0
    fixed_vx: float | None = None  # rough-ground protocol: walk at this speed, random heading
    fixed_wz: float = 0.0  # with fixed_vx: turning at this rate [rad/s] (random sign): arcs
    # terrain "steps": concentric rings of steps this tall [m] (`RoughTerrainConfig.step_rings`)
    step_height: float = 0.05
    # start each episode at a random point of a square this far [m] either side of the origin
    # (rough ground: the origin is a flat spawn disc, and slow walks or arcs from it stay on it)
    spawn_spread: float = 0.0
    pyramidal: bool = False  # diagnostic: the training contact model (pyramidal cones, impratio 1)
    # diagnostic: every geom's contact time constant [s] (solref[0]; MuJoCo's default 0.02 lets
    # a standing robot's feet sink 5-13 mm; 0.01: 2-4 mm, 0.005: under 1 mm). None: the model's
    contact_timeconst: float | None = None
    # the robot's leg contact time constant [s] (RobotConfig.leg_contact_timeconst; None: as
    # deployed), to score a policy on a robot other than the one it was trained for
    leg_contact_timeconst: float | None = None
    # act with the policy's left-right symmetric part (LocomotionPolicy(symmetrize=True))
    symmetrize: bool = False
    # stress test: every command's height and pitch drawn at the raised corners of the pose
    # range (`config.sample_edge_pose` with the policy's `pose_edge_share`), where the legs near
    # full stretch; velocities as usual. Not the paper's protocol: a harder one, to rank policies
    # on the poses their flat falls came from with more falls per episode
    pose_edge: bool = False
    # pose envelope while walking [m] (LocomotionPolicy(walking_hip_rise=...)); None: none
    walking_hip_rise: float | None = WALKING_HIP_RISE_M
    # what the policy observes: "estimator" (`estimation.onboard`) or "truth" (the simulator's
    # state); tracking errors and falls are measured on the truth either way
    state: str = "truth"
    seed: int = 0


TERRAINS = ("flat", "rough", "steps")


def _loaded_scene(cfg: EvalConfig) -> Scene:
    if cfg.terrain not in TERRAINS:
        raise ValueError(f"terrain {cfg.terrain!r} unknown; expected one of {TERRAINS}")
    robot = RobotConfig()
    if cfg.leg_contact_timeconst is not None:
        robot = dataclasses.replace(robot, leg_contact_timeconst=cfg.leg_contact_timeconst)
    if cfg.terrain == "steps":
        rings = RoughTerrainConfig(size=30.0, step_height=cfg.step_height, step_rings=True)
        return build_scene(
            SceneConfig(seed=cfg.seed, terrain="rough", station=None, rough=rings, robot_cfg=robot)
        )
    rough = RoughTerrainConfig(size=30.0)  # the scenarios' rough ground, on a larger square
    return build_scene(
        SceneConfig(seed=cfg.seed, terrain=cfg.terrain, station=None, rough=rough, robot_cfg=robot)
    )


def add_cabinet_load(scene: Scene) -> Scene:
    """Rebuild the scene with litter items that start above the cabinet and drop in."""
    spec = scene.spec
    for k, kind in enumerate(LOAD):
        add_litter(
            spec,
            kind,
            f"load{k}_{kind}",
            -0.05 + 0.05 * (k % 2),
            -0.06 + 0.04 * k,
            0.3 * k,
            ground_z=0.55 + 0.08 * k,
        )
    model = spec.compile()
    return Scene(
        scene.cfg, spec, model, scene.litter_names, scene.heightfield, RobotIndex.from_model(model)
    )


def _spawn_point(scene: Scene, spread: float, rng: np.random.Generator) -> tuple[float, float]:
    """A point within `spread` [m] of the origin where the ground under the feet is level to
    within 2 cm (the robot starts standing, not with a foot inside a step)."""
    ox, oy = np.meshgrid(np.linspace(-0.4, 0.4, 9), np.linspace(-0.3, 0.3, 7))
    for _ in range(100):
        x, y = rng.uniform(-spread, spread, 2)
        if scene.heightfield is None or np.ptp(scene.heightfield.height_at(x + ox, y + oy)) < 0.02:
            break
    return float(x), float(y)


def _random_arm(
    model: mujoco.MjModel, data: mujoco.MjData, idx: RobotIndex, rng: np.random.Generator
) -> np.ndarray:
    """Uniform inside the limits, rejecting poses that touch the robot or come near the ground."""
    first = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.ARM_BODY_NAMES[1])
    last = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.GRIPPER_BODY)
    tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, C.TOOL_SITE)
    q_saved = data.qpos.copy()
    q = C.ARM_REST_Q
    for _ in range(200):
        q = rng.uniform(C.ARM_Q_LOWER, C.ARM_Q_UPPER)
        data.qpos[idx.arm_qpos] = q
        mujoco.mj_forward(model, data)
        if data.site_xpos[tool, 2] - data.qpos[idx.base_qpos[2]] < -0.1:
            continue
        bodies = model.geom_bodyid[
            [data.contact[i].geom1 for i in range(data.ncon)]
            + [data.contact[i].geom2 for i in range(data.ncon)]
        ]
        if not np.any((bodies >= first) & (bodies <= last)):
            break  # no contact involves the arm
    data.qpos[:] = q_saved
    return q


def sample_command(rng: np.random.Generator, cfg: EvalConfig, c: CommandRanges) -> BaseCommand:
    """One command of the protocol, drawn from `rng`: the policy's command ranges `c` (the
    rough protocol's fixed speed when `cfg.fixed_vx`; raised pitched poses with `pose_edge`)."""
    if cfg.fixed_vx is not None:
        wz = cfg.fixed_wz if rng.random() < 0.5 else -cfg.fixed_wz
        return BaseCommand(cfg.fixed_vx, 0.0, wz, 0.0, 0.0)
    vx, vy, wz = rng.uniform(*c.vx), rng.uniform(*c.vy), rng.uniform(*c.wz)
    if rng.random() < c.standing_fraction:
        vx = vy = wz = 0.0
    height, pitch = rng.uniform(*c.height), rng.uniform(*c.pitch)
    if cfg.pose_edge:
        h, p = sample_edge_pose(rng, c, 1)
        height, pitch = float(h[0]), float(p[0])
    return BaseCommand(vx, vy, wz, height, pitch)


def _command_list(c: BaseCommand) -> list[float]:
    """vx, vy, wz, height, pitch of `c`, rounded for the report."""
    return [round(v, 3) for v in (c.vx, c.vy, c.wz, c.height, c.pitch)]


MIRROR_SAMPLE_EVERY = 10  # control steps between the observations kept for `mirror_error`


def falls_by_side(fall_events: list[dict[str, Any]]) -> dict[str, int]:
    """Falls that rolled onto the robot's left side (roll < -1 rad), its right (roll > 1 rad),
    or neither (too low, diverged). A mirror-symmetric policy falls to either side alike."""
    rolls = [e["roll"] for e in fall_events]
    left, right = sum(r < -1.0 for r in rolls), sum(r > 1.0 for r in rolls)
    return {"left": left, "right": right, "other": len(rolls) - left - right}


def tracking_gains(pairs: list[tuple[float, float, float, float]]) -> dict[str, float | None]:
    """Least-squares slope of the settled base height and pitch (relative to nominal) on their
    commands, from (h_cmd, h, pitch_cmd, pitch) samples: 1 tracks the command in full, 0.35
    moves a third of the way. An RMSE alone does not tell a gain from noise. None when the
    commands did not vary."""
    a = np.asarray(pairs, dtype=float).reshape(-1, 4)

    def slope(x: np.ndarray, y: np.ndarray) -> float | None:
        if len(x) < 2 or np.ptp(x) < 1e-6:
            return None
        xc = x - x.mean()
        return float(np.dot(xc, y - y.mean()) / np.dot(xc, xc))

    return {"height": slope(a[:, 0], a[:, 1]), "pitch": slope(a[:, 2], a[:, 3])}


KEYS = ("vx", "vy", "wz", "height", "pitch")  # tracked channels, as in BaseCommand


@dataclass
class _Tally:
    """What the episodes of one `evaluate` run gather: tracking errors (measured minus
    commanded: vx, vy [m/s] in the base frame, wz [rad/s], height above the ground minus
    nominal + commanded [m], pitch [rad]) of the settled samples (`errs`) and of all
    (`errs_all`), settled (h_cmd, h, pitch_cmd, pitch) pairs, falls, fall and push events, and
    the actor observations sampled for the mirror error."""

    errs: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in KEYS})
    errs_all: dict[str, list[float]] = field(default_factory=lambda: {k: [] for k in KEYS})
    pose_pairs: list[tuple[float, float, float, float]] = field(default_factory=list)
    falls: int = 0
    fall_events: list[dict[str, Any]] = field(default_factory=list)
    push_events: list[dict[str, Any]] = field(default_factory=list)
    mirror_obs: list[np.ndarray] = field(default_factory=list)
    monitor: Any = None  # `evaluate`'s monitor (None: none)

    def add(
        self, e: dict[str, float], settled: bool, pose: tuple[float, float, float, float]
    ) -> None:
        """One control step's errors `e`; `pose`: (h_cmd, h, pitch_cmd, pitch), kept if
        `settled`."""
        for key, val in e.items():
            self.errs_all[key].append(float(val))
            if settled:
                self.errs[key].append(float(val))
        if settled:
            self.pose_pairs.append(pose)


class _Pushes:
    """Horizontal velocity kicks of `cfg.push` [m/s] in a random direction, every 10 s from
    t = 5 s, each up to `cfg.push_jitter_s` later; times and directions from `rng` alone."""

    def __init__(self, cfg: EvalConfig, rng: np.random.Generator) -> None:
        self.cfg, self.rng = cfg, rng
        self.base = 5.0  # [s] the next push's time before its jitter
        self.next_t = self.base + rng.uniform(0.0, cfg.push_jitter_s)

    def due(self, t: float) -> bool:
        """Whether a push is due at time `t` [s] (never when `cfg.push` is 0)."""
        return self.cfg.push > 0 and t >= self.next_t

    def kick(self, data: mujoco.MjData, idx: RobotIndex, t: float, episode: int) -> dict[str, Any]:
        """Add the kick to the base velocity in `data`; returns the push event (the kick in
        the base frame [m/s]) and schedules the next push."""
        ang = self.rng.uniform(-np.pi, np.pi)
        kick = self.cfg.push * np.array([np.cos(ang), np.sin(ang), 0.0])
        data.qvel[idx.base_qvel[:2]] += kick[:2]
        kick_b = quat_to_mat(data.qpos[None, idx.base_qpos[3:7]])[0].T @ kick
        event = {
            "episode": episode,
            "t_s": round(t, 2),
            "kick_base_m_s": [round(float(v), 3) for v in kick_b[:2]],
        }
        self.base += 10.0
        self.next_t = self.base + self.rng.uniform(0.0, self.cfg.push_jitter_s)
        return event


def _deployment_scene(cfg: EvalConfig) -> Scene:
    """The loaded deployment scene of `cfg`, with its contact-model diagnostics applied."""
    scene = add_cabinet_load(_loaded_scene(cfg))
    model = scene.model
    if cfg.pyramidal:
        set_contact_model(model.opt, "pyramidal", 1.0)
    if cfg.contact_timeconst is not None:
        if cfg.contact_timeconst < 2 * model.opt.timestep:
            raise ValueError(
                f"contact_timeconst {cfg.contact_timeconst} s: expected at least twice the "
                f"physics step ({2 * model.opt.timestep} s)"
            )
        model.geom_solref[:, 0] = cfg.contact_timeconst
    return scene


def evaluate(
    cfg: EvalConfig, policy_dir: Path = DEFAULT_POLICY_DIR, monitor: Any = None
) -> dict[str, Any]:
    """Run `cfg.episodes` episodes of the policy in `policy_dir` on the deployment robot;
    returns the report (falls, tracking RMSE, swing figures, events, settings).

    monitor: an observer with `step(episode, t, command, errors)` (every control step: the
    `BaseCommand` and the tracking errors, measured minus commanded) and
    `episode_done(episode, fell)`; it only reads."""
    t_wall = time.perf_counter()
    if cfg.push_jitter_s < 0:
        raise ValueError(f"push_jitter_s must be >= 0, got {cfg.push_jitter_s}")
    scene = _deployment_scene(cfg)
    data = mujoco.MjData(scene.model)
    policy = LocomotionPolicy(
        scene.model,
        scene.index,
        policy_dir,
        symmetrize=cfg.symmetrize,
        walking_hip_rise=cfg.walking_hip_rise,
    )
    check_state_source(cfg.state)
    if cfg.state == "estimator":
        policy.state = Onboard(scene.model)
    swing = SwingMonitor(scene.model)
    tally = _Tally(monitor=monitor)
    for episode in range(cfg.episodes):
        fell = _run_episode(cfg, scene, data, policy, swing, episode, tally)
        tally.falls += int(fell)
        if monitor is not None:
            monitor.episode_done(episode, fell)
    report = _report(cfg, scene, policy, swing, tally, policy_dir)
    report["wall_time_s"] = time.perf_counter() - t_wall
    report["policy_dir"] = str(policy_dir)
    return report


def _start_episode(
    cfg: EvalConfig,
    scene: Scene,
    data: mujoco.MjData,
    policy: LocomotionPolicy,
    swing: SwingMonitor,
    rng: np.random.Generator,
) -> np.ndarray:
    """Reset the scene in `data` to an episode's start: spawn point (with `spawn_spread`), a
    random heading and a random arm pose clear of the robot (held by its controls); resets
    the policy and the swing monitor. Returns the arm pose [rad]."""
    model, idx = scene.model, scene.index
    scene.reset(data)
    if cfg.spawn_spread > 0:  # the robot and its cabinet load, moved together
        x0, y0 = _spawn_point(scene, cfg.spawn_spread, rng)
        for adr in model.jnt_qposadr[model.jnt_type == mujoco.mjtJoint.mjJNT_FREE]:
            data.qpos[adr : adr + 3] += (x0, y0, scene.ground_height(x0, y0))
    yaw0 = rng.uniform(-np.pi, np.pi)
    data.qpos[idx.base_qpos[3:]] = (np.cos(yaw0 / 2), 0, 0, np.sin(yaw0 / 2))
    q_arm = _random_arm(model, data, idx, rng)
    data.qpos[idx.arm_qpos] = q_arm
    data.ctrl[idx.arm_ctrl] = q_arm
    mujoco.mj_forward(model, data)
    policy.reset(data)
    swing.reset()
    return q_arm


def _run_episode(
    cfg: EvalConfig,
    scene: Scene,
    data: mujoco.MjData,
    policy: LocomotionPolicy,
    swing: SwingMonitor,
    episode: int,
    tally: _Tally,
) -> bool:
    """One episode: commands held 5-10 s, pushes, the policy at its control rate, until the
    episode ends or the robot falls (roll beyond 1 rad, base under 0.14 m above the ground,
    or non-finite state). Samples and events go to `tally`; returns whether it fell."""
    model, idx = scene.model, scene.index
    # Each episode has its own random streams: one policy's fall (which ends its episode
    # early) does not change the episodes that follow, so policies scored on one seed meet
    # the same arm poses, commands and pushes.
    rng = np.random.default_rng([cfg.seed, episode])
    pushes = _Pushes(cfg, np.random.default_rng([cfg.seed, episode, 1]))
    q_arm = _start_episode(cfg, scene, data, policy, swing, rng)
    onboard = policy.state if isinstance(policy.state, Onboard) else None
    if onboard is not None:  # its own noise stream per episode
        onboard.start(data, seed=[cfg.seed, episode, 2])
    cmd = sample_command(rng, cfg, policy.cfg.commands)
    prev = cmd
    policy.set_command(cmd)
    next_change = rng.uniform(5.0, 10.0)
    since_change = 0.0
    decim = int(round(policy.control_dt / model.opt.timestep))
    nominal = policy.cfg.nominal_height
    for k in range(int(round(cfg.episode_s / policy.control_dt))):
        t = k * policy.control_dt
        if t >= next_change:
            prev, cmd = cmd, sample_command(rng, cfg, policy.cfg.commands)
            policy.set_command(cmd)
            next_change += rng.uniform(5.0, 10.0)
            since_change = 0.0
        if pushes.due(t):
            tally.push_events.append(pushes.kick(data, idx, t, episode))
        in_swing = policy.swing_legs()
        policy.update(data)
        if k % MIRROR_SAMPLE_EVERY == 0 and policy.last_obs is not None:
            tally.mirror_obs.append(policy.last_obs)
        for _ in range(decim):
            mujoco.mj_step(model, data)
            if onboard is not None:
                onboard.step(data)
        swing.update(data, in_swing, cmd.vx, scene.ground_height)
        since_change += policy.control_dt
        qp = data.qpos[idx.base_qpos]
        R = quat_to_mat(qp[None, 3:7])
        roll, pitch, _ = roll_pitch_yaw(R)
        height = qp[2] - scene.ground_height(qp[0], qp[1])
        if abs(roll[0]) > 1.0 or height < 0.14 or not np.isfinite(qp).all():
            pose = (float(roll[0]), float(pitch[0]), float(height))
            event = _fall_event(episode, t, since_change, pose, cmd, prev, q_arm)
            tally.fall_events.append(event)
            return True
        v_b = R[0].T @ data.qvel[idx.base_qvel[:3]]
        w_b = data.qvel[idx.base_qvel[3:]]
        e = {
            "vx": v_b[0] - cmd.vx,
            "vy": v_b[1] - cmd.vy,
            "wz": w_b[2] - cmd.wz,
            "height": height - (nominal + cmd.height),
            "pitch": pitch[0] - cmd.pitch,
        }
        pose_pair = (cmd.height, height - nominal, cmd.pitch, float(pitch[0]))
        tally.add(e, since_change >= cfg.settle_s, pose_pair)
        if tally.monitor is not None:
            tally.monitor.step(episode, t, cmd, e)
    return False


def _fall_event(
    episode: int,
    t: float,
    since_change: float,
    pose: tuple[float, float, float],
    cmd: BaseCommand,
    prev: BaseCommand,
    q_arm: np.ndarray,
) -> dict[str, Any]:
    """The report's record of a fall at time `t` [s] of `episode`, `since_change` [s] after
    the last command change; pose: (roll [rad], pitch [rad], height above the ground [m])."""
    roll, pitch, height = pose
    return {
        "episode": episode,
        "t_s": round(t, 2),
        "since_command_s": round(since_change, 2),
        "roll": round(roll, 3),
        "pitch": round(pitch, 3),
        "height_m": round(height, 3),
        "command": _command_list(cmd),
        "previous_command": _command_list(prev),
        "arm_q": [round(float(v), 2) for v in q_arm],
    }


def _rmse(d: dict[str, list[float]]) -> dict[str, float]:
    """Root mean square per channel (NaN for a channel without samples)."""
    return {k: float(np.sqrt(np.mean(np.square(v)))) if v else float("nan") for k, v in d.items()}


def _report(
    cfg: EvalConfig,
    scene: Scene,
    policy: LocomotionPolicy,
    swing: SwingMonitor,
    tally: _Tally,
    policy_dir: Path,
) -> dict[str, Any]:
    """`evaluate`'s report from the gathered `tally`, less its wall time and policy folder."""
    model = scene.model
    return {
        "episodes": cfg.episodes,
        "falls": tally.falls,
        "falls_by_side": falls_by_side(tally.fall_events),
        "mirror_error": mirror_error(policy.act, np.concatenate(tally.mirror_obs)),
        "mirror_samples": len(tally.mirror_obs),
        "fall_events": tally.fall_events,
        "push_events": tally.push_events,
        "falls_per_episode": tally.falls / cfg.episodes,
        "rmse": _rmse(tally.errs),
        "rmse_all": _rmse(tally.errs_all),
        "rmse_samples": len(tally.errs["vx"]),
        "tracking_gain": tracking_gains(tally.pose_pairs),
        "swing": swing.summary(),
        "terrain": cfg.terrain,
        "state": cfg.state,
        "push_m_s": cfg.push,
        "push_jitter_s": cfg.push_jitter_s,
        "episode_s": cfg.episode_s,
        "physics_hz": round(1.0 / model.opt.timestep),
        "policy_hz": round(1.0 / policy.control_dt),
        "settle_s": cfg.settle_s,
        "fixed_vx": cfg.fixed_vx,
        "fixed_wz": cfg.fixed_wz if cfg.fixed_vx is not None else None,
        "spawn_spread_m": cfg.spawn_spread,
        "step_height_m": cfg.step_height if cfg.terrain == "steps" else None,
        "contact_model": "pyramidal, impratio 1" if cfg.pyramidal else "elliptic, impratio 10",
        "contact_timeconst_s": cfg.contact_timeconst,
        "leg_contact_timeconst_s": scene.cfg.robot_cfg.leg_contact_timeconst,
        "policy_leg_contact_timeconst_s": policy.cfg.leg_contact_timeconst,
        "symmetrize": cfg.symmetrize,
        "pose_edge": cfg.pose_edge,
        "walking_hip_rise_m": cfg.walking_hip_rise,
    }


def _evaluate_job(job: tuple[EvalConfig, Path]) -> dict[str, Any]:
    return evaluate(*job)


# the settings `evaluate_seeds` reports once, from the first seed's report (all seeds share them)
SEED_SETTINGS = (
    "terrain",
    "state",
    "push_m_s",
    "push_jitter_s",
    "episode_s",
    "physics_hz",
    "policy_hz",
    "contact_model",
    "contact_timeconst_s",
    "leg_contact_timeconst_s",
    "policy_leg_contact_timeconst_s",
    "symmetrize",
    "pose_edge",
    "walking_hip_rise_m",
)


def _pooled_rmse(runs: list[dict[str, Any]], n: np.ndarray) -> dict[str, float]:
    """Per channel, the RMSE over the settled samples of all `runs` (`evaluate` reports with
    n (len(runs),) samples each): sqrt(sum n_i rmse_i^2 / sum n_i); NaN without samples."""
    return {
        k: float(
            np.sqrt(
                np.dot([r["rmse"][k] ** 2 if r["rmse_samples"] else 0.0 for r in runs], n) / n.sum()
            )
        )
        if n.sum() > 0
        else float("nan")
        for k in runs[0]["rmse"]
    }


def evaluate_seeds(
    cfg: EvalConfig,
    seeds: Sequence[int],
    policy_dir: Path = DEFAULT_POLICY_DIR,
    jobs: int = 1,
    on_seed: Callable[[int, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """`evaluate` on each of `seeds` (cfg.seed is ignored), `jobs` processes at a time: falls
    summed, RMSE pooled over every settled sample of every seed, and each seed's figures.
    `on_seed(seed, report)` is called as each seed's report comes in."""
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and at least one, got {seeds}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    t_wall = time.perf_counter()
    jobs_in = [(dataclasses.replace(cfg, seed=s), policy_dir) for s in seeds]
    runs = []
    for seed, run in zip(seeds, map_in_processes(_evaluate_job, jobs_in, jobs), strict=True):
        runs.append(run)
        if on_seed is not None:
            on_seed(seed, run)
    n = np.array([r["rmse_samples"] for r in runs], dtype=float)
    pooled = _pooled_rmse(runs, n)
    episodes = sum(r["episodes"] for r in runs)
    falls = sum(r["falls"] for r in runs)
    m = np.array([r["mirror_samples"] for r in runs], dtype=float)
    mirror = float(np.sqrt(np.dot([r["mirror_error"] ** 2 for r in runs], m) / m.sum()))
    return {
        "seeds": seeds,
        "episodes": episodes,
        "falls": falls,
        "falls_per_episode": falls / episodes,
        "falls_by_side": {
            k: sum(r["falls_by_side"][k] for r in runs) for k in ("left", "right", "other")
        },
        "mirror_error": mirror,
        "mirror_samples": int(m.sum()),
        "rmse": pooled,
        "rmse_samples": int(n.sum()),
        "swing": pool_swing([r["swing"] for r in runs]),
        "per_seed": [
            {
                "seed": s,
                "falls": r["falls"],
                "falls_by_side": r["falls_by_side"],
                "mirror_error": r["mirror_error"],
                "rmse": r["rmse"],
                "tracking_gain": r["tracking_gain"],
            }
            for s, r in zip(seeds, runs, strict=True)
        ],
        "fall_events": [
            {"seed": s, **e} for s, r in zip(seeds, runs, strict=True) for e in r["fall_events"]
        ],
        **{k: runs[0][k] for k in SEED_SETTINGS},
        "jobs": jobs,
        "wall_time_s": time.perf_counter() - t_wall,
        "policy_dir": str(policy_dir),
    }
