"""Locomotion configs, built by plain factory functions (`make_flat_cfg`, `make_rough_cfg`).

Edit the returned dataclass instead of subclassing. `to_dict` / `from_dict` write and read the
resolved config of a run (`config.yaml` in the run folder, loaded with `yaml.safe_load`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from binwalker.locomotion.gait import GaitConfig


def default_reward_weights() -> dict[str, float]:
    """Table I of the paper with the authors' weights, plus sharper tracking terms.

    Training history: the first 550 iterations ran with base_height 1, base_height_precise 1,
    base_pitch_precise 1 and no *_precise velocity terms; the policy crouched and walked lazily,
    so the weights were raised to the values here (see the shipped training report).
    """
    return {
        "base_linear_velocity": 2.0,
        "base_linear_velocity_precise": 2.0,
        "yaw_rate_tracking": 1.0,
        "yaw_rate_precise": 1.0,
        "base_angular_velocity": 0.25,
        "vertical_velocity": 2.0,
        "base_orientation": 5.0,
        "base_height": 2.0,
        "base_height_precise": 4.0,
        "base_pitch_precise": 2.0,
        "joint_torques": 2.5e-6,
        "joint_acceleration": 2.5e-7,
        "joint_energy": 1e-4,
        "undesired_contact": 1.0,
        "action_rate": 0.01,
        "action_smoothness": 0.001,
        "feet_contact_suggestion": 0.25,
        "feet_height_clearance": 0.25,
        "feet_to_hips": 1.5,
        # Not in Table I: a tighter clearance kernel (rewards.feet_height_clearance_precise) for
        # step-focused stages with a higher swing (gait.swing_height); 0 keeps the paper's table.
        "feet_height_clearance_precise": 0.0,
        # Not in Table I: the same kernel only while the command walks backward
        # (rewards.feet_height_clearance_backward); 0 by default (its one stage fell more).
        "feet_height_clearance_backward": 0.0,
        # Not in Table I: a wide pitch kernel (rewards.base_pitch_tracking) that still has a
        # gradient where base_pitch_precise is flat, to win back the pitch command; 0 by default.
        "base_pitch_tracking": 0.0,
        # Not in Table I: a penalty on the step the robot falls (rewards.termination); 0 keeps
        # the paper's table. Later training stages set it with --reward termination=W.
        "termination": 0.0,
    }


@dataclass
class CommandRanges:
    """Uniform command ranges. Height is an offset from the nominal 0.35 m [m]; pitch [rad]."""

    vx: tuple[float, float] = (-0.5, 0.5)
    vy: tuple[float, float] = (-0.25, 0.25)
    wz: tuple[float, float] = (-0.5, 0.5)
    height: tuple[float, float] = (-0.15, 0.05)
    pitch: tuple[float, float] = (-0.3, 0.3)
    standing_fraction: float = 0.2  # share of commands with zero velocity
    turn_fraction: float = 0.15  # share of commands turning in place (vx = vy = 0, |wz| >= 0.15)
    pose_zero_fraction: float = 0.3  # share of commands with zero height/pitch offset
    # share of commands cruising straight ahead (vx in cruise_vx, vy = 0, |wz| <= 0.1): the
    # mission's walks between items; 0 keeps uniform sampling (e.g. a step-crossing stage:
    # --env commands.cruise_fraction=0.3)
    cruise_fraction: float = 0.0
    cruise_vx: tuple[float, float] = (0.25, 0.45)
    resample_s: tuple[float, float] = (5.0, 10.0)
    # share of commands with the pose at the raised corners of its range, where the legs near
    # full stretch: height in the top pose_edge_share of its range and |pitch| in the outer
    # pose_edge_share of its half-range, either sign (the shipped stage 11's flat falls all
    # came from there: docs/benchmarks.md, Locomotion); 0 keeps uniform draws (e.g. a stage
    # that oversamples them: --env commands.pose_edge_fraction=0.25)
    pose_edge_fraction: float = 0.0
    pose_edge_share: float = 0.25


def sample_edge_pose(
    rng: np.random.Generator, c: CommandRanges, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """`n` poses at the raised corners of the command ranges (`CommandRanges.pose_edge_fraction`):
    height offsets in the top `pose_edge_share` of their range, pitches in the outer
    `pose_edge_share` of their half-range with a random sign. Returns (height, pitch)."""
    h_lo, h_hi = c.height
    height = rng.uniform(h_hi - c.pose_edge_share * (h_hi - h_lo), h_hi, n)
    p_max = max(abs(c.pitch[0]), abs(c.pitch[1]))
    mag = rng.uniform((1.0 - c.pose_edge_share) * p_max, p_max, n)
    pitch = np.clip(np.sign(rng.random(n) - 0.5) * mag, *c.pitch)
    return height, pitch


@dataclass
class Randomization:
    friction: tuple[float, float] = (0.2, 1.25)
    payload_kg: tuple[float, float] = (0.0, 1.0)  # litter in the cabinet
    base_mass_kg: tuple[float, float] = (-1.0, 2.0)  # added to the trunk
    link_mass_scale: tuple[float, float] = (0.9, 1.1)
    joint_friction_scale: tuple[float, float] = (0.2, 2.0)
    kp_delta: float = 5.0  # [N m / rad]
    kd_delta: float = 0.5  # [N m s / rad]
    push_interval_s: tuple[float, float] = (10.0, 15.0)
    push_velocity: float = 0.5  # [m/s], per axis in the horizontal plane
    # [m/s] when the upper bound is > 0: push speeds uniform in this range, in a uniform
    # direction, instead of the per-axis draw (most of which is below push_velocity); e.g. a
    # push-recovery stage: --env "randomization.push_speed=[0.4,0.8]"
    push_speed: tuple[float, float] = (0.0, 0.0)
    obs_noise: float = 1.0  # scale of the per-channel noise below (0 disables)
    action_noise: float = 0.05
    num_model_variants: int = 32
    # Share of resets with the arm at its rest pose (plus +-0.1 rad): the pose the mission walks
    # in. The rest are drawn uniformly inside the joint limits.
    arm_rest_fraction: float = 0.25
    # Share of the uniform draws kept only if the arm's centre of mass lies at least
    # arm_reach_min_m from the trunk origin in the horizontal plane: the far-reaching poses, to
    # train or score a policy on them. 0 keeps uniform draws. (They do not raise stage 7's
    # fall rate in the batched env: 0.12 / 0.11 / 0.09 falls per robot-minute with the arm's
    # centre of mass within 0.25 m / 0.25-0.35 m / beyond 0.35 m of the trunk.)
    arm_reach_fraction: float = 0.0
    # Reject uniform draws whose arm touches the robot itself (trunk, cabinet, legs, its own
    # links), as the deployed arm cannot pass through them. The training model's arm does not
    # collide with the robot, so without this two fifths of the uniform draws fold the arm
    # into the trunk or cabinet, poses the deployment evaluation never draws (it rejects them).
    arm_clear_of_robot: bool = False
    arm_reach_min_m: float = 0.35

    def __post_init__(self) -> None:
        lo, hi = self.push_speed
        if not 0.0 <= lo <= hi:
            raise ValueError(
                f"randomization.push_speed must be [lo, hi] with 0 <= lo <= hi, got {[lo, hi]}"
            )


@dataclass
class TerrainCurriculum:
    """Training terrain: a grid of tiles, rows of increasing difficulty, columns of types."""

    enabled: bool = False
    tile_size: float = 4.0  # [m]
    rows: int = 6  # difficulty levels
    cols: int = 6
    max_bump: float = 0.06  # [m] peak-to-peak at the hardest row
    max_slope: float = 0.35
    max_step: float = 0.08  # [m]
    promote_distance: float = 0.5  # fraction of the commanded distance walked to level up
    # the columns' tile types, cycled (`terrain_grid.TILE_TYPES`); e.g. a step-focused stage:
    # --env "terrain.tile_types=[steps,steps,mixed,bumps]"
    tile_types: tuple[str, ...] = ("bumps", "slope", "steps", "mixed")


@dataclass
class LocomotionEnvConfig:
    num_envs: int = 256
    physics_dt: float = 0.005  # [s]; 200 Hz training physics
    decimation: int = 4  # policy at 50 Hz
    episode_s: float = 20.0
    history: int = 5  # stacked frames
    action_scale: float = 0.25
    action_clip: float = 5.0
    action_lowpass: float = 0.8  # a = 0.8 a_new + 0.2 a_prev
    leg_kp: float = 50.0
    leg_kd: float = 2.0
    # the legs' contact time constant [s] (RobotConfig.leg_contact_timeconst); 0.02 = MuJoCo's
    # default, on which the shipped policy was trained. The deployment robot's legs are stiffer
    # (0.01 s): the shipped policy falls less on them (docs/benchmarks.md, Locomotion).
    leg_contact_timeconst: float = 0.02
    nominal_height: float = 0.35  # [m]
    max_tilt_rad: float = 1.0  # terminate beyond this roll/pitch
    min_height: float = 0.14  # [m]; terminate below
    gait: GaitConfig = field(default_factory=GaitConfig)
    commands: CommandRanges = field(default_factory=CommandRanges)
    randomization: Randomization = field(default_factory=Randomization)
    terrain: TerrainCurriculum = field(default_factory=TerrainCurriculum)
    rewards: dict[str, float] = field(default_factory=default_reward_weights)
    # Contact model. The deployment robot needs elliptic cones with impratio 10 to hold litter in
    # the gripper; a policy trained on pyramidal cones loses footing under that model (see
    # docs/benchmarks.md), so training uses the deployment contact model by default.
    contact_cone: str = "elliptic"  # "elliptic" or "pyramidal"
    impratio: float = 10.0
    solver_iterations: int = 20
    nthread: int = 2
    # physics: "rollout" (mujoco.rollout on nthread CPU threads) or "warp" (MuJoCo Warp, one
    # batch of worlds on warp_device: "auto" = a GPU when there is one, else the CPU);
    # warp_nconmax / warp_njmax: contacts / constraint rows allocated per world
    backend: str = "rollout"
    warp_device: str = "auto"
    warp_nconmax: int = 48
    warp_njmax: int = 192
    seed: int = 0


# While walking, the highest hip may rise at most this far above its nominal height [m]
# (`policy.walking_pose_envelope`). The corners of the pose range (height +0.05 m with |pitch|
# 0.3 rad) lift the rear or front hips 0.12 m, to 0.47 m, where a leg whose knee stops at
# -0.65 rad reaches at most ~0.50 m: stance legs near full stretch while they sweep. The shipped
# policy fell there (docs/benchmarks.md, Locomotion: the pose envelope).
WALKING_HIP_RISE_M = 0.05
MAX_WALKING_HIP_RISE_M = 0.2


@dataclass
class DeploymentConfig:
    """The wrapper a trained policy runs behind when deployed (`policy.LocomotionPolicy`): the
    `deployment` section of a run's or policy folder's `config.yaml`, read back by the policy
    loader (a folder without it gets these defaults)."""

    walking_hip_rise: float = WALKING_HIP_RISE_M  # pose envelope while walking [m]

    def __post_init__(self) -> None:
        if not 0.0 <= self.walking_hip_rise <= MAX_WALKING_HIP_RISE_M:
            raise ValueError(
                f"deployment.walking_hip_rise must be in [0, {MAX_WALKING_HIP_RISE_M}] m,"
                f" got {self.walking_hip_rise}"
            )


def deployment_from(data: dict[str, Any]) -> DeploymentConfig:
    """The `deployment` section of a loaded `config.yaml` (defaults where it has none); a
    KeyError names an unknown field, a ValueError a value out of range."""
    section = data.get("deployment") or {}
    if not isinstance(section, dict):
        raise ValueError(f"deployment: expected a mapping, got {section!r}")
    return _build(DeploymentConfig, section)


def make_flat_cfg() -> LocomotionEnvConfig:
    return LocomotionEnvConfig()


def make_rough_cfg() -> LocomotionEnvConfig:
    cfg = LocomotionEnvConfig()
    cfg.terrain.enabled = True
    return cfg


def make_ppo_cfg() -> dict[str, Any]:
    """rsl-rl-lib OnPolicyRunner config (PPO, asymmetric actor/critic MLPs 3 x 128 ELU)."""
    mlp = {
        "class_name": "MLPModel",
        "hidden_dims": [128, 128, 128],
        "activation": "elu",
        "obs_normalization": True,
    }
    return {
        "num_steps_per_env": 24,
        "save_interval": 50,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "actor": {
            **mlp,
            "distribution_cfg": {
                "class_name": "GaussianDistribution",
                "init_std": 1.0,
                "std_type": "scalar",
            },
        },
        "critic": dict(mlp),
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": 5,
            "num_mini_batches": 4,
            "clip_param": 0.2,
            "gamma": 0.99,
            "lam": 0.95,
            "value_loss_coef": 1.0,
            "entropy_coef": 0.005,
            "learning_rate": 1e-3,
            "max_grad_norm": 1.0,
            "schedule": "adaptive",
            "desired_kl": 0.01,
        },
        "logger": "tensorboard",
        "check_for_nan": True,
    }


def to_dict(cfg: LocomotionEnvConfig) -> dict[str, Any]:
    d = asdict(cfg)
    return copy.deepcopy(d)


def _build(cls: type, data: dict[str, Any]) -> Any:
    known = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        raise KeyError(f"unknown {cls.__name__} keys {sorted(unknown)}; expected {sorted(known)}")
    kwargs: dict[str, Any] = {}
    defaults = cls()
    for name, value in data.items():
        current = getattr(defaults, name)
        if is_dataclass(current):
            kwargs[name] = _build(type(current), value)
        elif isinstance(current, tuple):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def from_dict(data: dict[str, Any]) -> LocomotionEnvConfig:
    return _build(LocomotionEnvConfig, data)


def read_env_config(path: Path) -> LocomotionEnvConfig:
    """The env config of a run or policy folder's `config.yaml` (its "env" section)."""
    return from_dict(yaml.safe_load(path.read_text())["env"])


def apply_env_overrides(cfg: LocomotionEnvConfig, overrides: dict[str, Any]) -> LocomotionEnvConfig:
    """Return `cfg` with dotted-key settings replaced, e.g. {"randomization.friction": [0.5, 1.2]}.

    A key must name an existing setting, and the new value must have the old one's kind (number,
    flag, pair of numbers, ...): a typo or a wrong shape fails here, before any training starts.
    """
    return from_dict(_override(to_dict(cfg), overrides, "env setting"))


def apply_ppo_overrides(ppo_cfg: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """A copy of an rsl-rl runner config (`make_ppo_cfg`) with dotted-key settings replaced,
    e.g. {"algorithm.desired_kl": 0.002, "num_steps_per_env": 48}; checked as the env's."""
    return _override(copy.deepcopy(ppo_cfg), overrides, "PPO setting")


def override_settings(
    data: dict[str, Any], overrides: dict[str, Any], what: str = "setting"
) -> dict[str, Any]:
    """`data` (nested dicts, changed in place and returned) with dotted-key settings replaced,
    each checked against the old value's kind; KeyError for an unknown key, ValueError for a
    value of the wrong kind, both naming the key (`what` prefixes the message)."""
    return _override(data, overrides, what)


def _override(data: dict[str, Any], overrides: dict[str, Any], what: str) -> dict[str, Any]:
    for key, value in overrides.items():
        node = data
        *parents, leaf = key.split(".")
        for part in parents:
            if not isinstance(node.get(part), dict):
                raise KeyError(f"{what} {key!r} unknown: {part!r} is not a settings group")
            node = node[part]
        if leaf not in node or isinstance(node[leaf], dict):
            known = sorted(k for k, v in node.items() if not isinstance(v, dict))
            raise KeyError(f"{what} {key!r} unknown; expected one of {known}")
        node[leaf] = _checked_like(f"{what} {key!r}", node[leaf], value)
    return data


def _checked_like(name: str, old: Any, value: Any) -> Any:
    if isinstance(old, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {value!r}")
        return value
    if isinstance(old, (int, float)):
        if isinstance(value, str):  # YAML 1.1 reads "1e-5" (no dot) as a string
            try:
                value = float(value)
            except ValueError:
                raise ValueError(f"{name} must be a number, got {value!r}") from None
            if not math.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        if isinstance(old, float):
            return float(value)
        if not float(value).is_integer():
            raise ValueError(f"{name} must be a whole number, got {value!r}")
        return int(value)
    if isinstance(old, (list, tuple)):
        if not isinstance(value, (list, tuple)) or len(value) != len(old):
            raise ValueError(f"{name} must be a list of {len(old)}, got {value!r}")
        pairs = enumerate(zip(old, value, strict=True))
        return [_checked_like(f"{name}[{i}]", o, v) for i, (o, v) in pairs]
    if isinstance(old, str):
        if not isinstance(value, str):
            raise ValueError(f"{name} must be a string, got {value!r}")
        return value
    raise ValueError(f"{name} cannot be overridden from the command line")
