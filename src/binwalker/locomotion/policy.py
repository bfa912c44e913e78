"""The trained locomotion policy as a `LegController` for the deployed robot (500 Hz physics).

Loads `policy.onnx` + `config.yaml` from a policy folder (default: the one shipped in the
package, `binwalker/assets/locomotion/`), builds the same observations as the training env from
one `MjData`, runs onnxruntime at 50 Hz and writes the 12 leg PD targets into `data.ctrl`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from binwalker.artefacts import verify_policy_dir
from binwalker.locomotion import gait
from binwalker.locomotion.config import (
    MAX_WALKING_HIP_RISE_M,
    DeploymentConfig,
    LocomotionEnvConfig,
    deployment_from,
    from_dict,
)
from binwalker.locomotion.interface import BaseCommand
from binwalker.locomotion.observation import (
    FrameHistory,
    base_frame_quantities,
    proprio_frame,
)
from binwalker.locomotion.symmetry import symmetrized
from binwalker.robot import constants as C
from binwalker.robot.index import RobotIndex

DEFAULT_POLICY_DIR = Path(__file__).resolve().parent.parent / "assets" / "locomotion"

# the pose envelope's default and bound live with the config's `deployment` section
HIP_RISE_FROM_CONFIG = "config"  # LocomotionPolicy(walking_hip_rise=...): the folder's setting
HIP_X_M = float(np.abs(C.HIP_POS_BASE[:, 0]).max())  # hips ahead of / behind the base origin


def check_walking_hip_rise(value: float | None) -> None:
    """Raise ValueError unless `value` is None (no envelope) or in [0, MAX_WALKING_HIP_RISE_M]."""
    if value is not None and not 0.0 <= value <= MAX_WALKING_HIP_RISE_M:
        raise ValueError(
            f"walking_hip_rise must be in [0, {MAX_WALKING_HIP_RISE_M}] m or None (no envelope),"
            f" got {value}"
        )


def walking_pose_envelope(
    cmd: BaseCommand, max_hip_rise: float, min_height: float, walking: bool
) -> BaseCommand:
    """The command the policy is given: while `walking`, the height offset lowered (never
    below `min_height`) so that the highest hip, `height + HIP_X_M * sin|pitch|` above its
    nominal height, stays within `max_hip_rise`; the pitch and every pose while standing are
    kept. Standing poses are where the IK asks for the corners (grasping)."""
    if not walking:
        return cmd
    limit = max_hip_rise - HIP_X_M * np.sin(abs(cmd.pitch))
    if cmd.height <= limit:
        return cmd
    return replace(cmd, height=float(max(limit, min_height)))


def read_deployment(config_data: dict) -> DeploymentConfig:
    """The deployment settings of a loaded policy `config.yaml`; ArtefactError when bad."""
    from binwalker.artefacts import ArtefactError

    try:
        return deployment_from(config_data)
    except (KeyError, TypeError, ValueError) as exc:
        raise ArtefactError(f"policy config: field `deployment`: {exc}") from None


def policy_deployment(policy_dir: Path = DEFAULT_POLICY_DIR) -> DeploymentConfig:
    """The deployment settings in `policy_dir`/config.yaml (defaults where it has none)."""
    import yaml

    path = Path(policy_dir) / "config.yaml"
    data = yaml.safe_load(path.read_text()) if path.is_file() else {}
    return read_deployment(data if isinstance(data, dict) else {})


def shipped_policy_available(policy_dir: Path = DEFAULT_POLICY_DIR) -> bool:
    """Whether `policy_dir` (default: the shipped one) holds a policy: policy.onnx + config.yaml."""
    return (policy_dir / "policy.onnx").is_file() and (policy_dir / "config.yaml").is_file()


class ProprioSource(Protocol):
    """What the policy observes of the robot when it does not read the simulator: base linear
    velocity [m/s], angular rate [rad/s] and gravity direction in the base frame, leg joint
    angles minus the default pose [rad] and velocities [rad/s], each (1, n)
    (`estimation.onboard.Onboard`)."""

    def policy_inputs(self) -> tuple[np.ndarray, ...]: ...


class LocomotionPolicy:
    """LegController running the exported RL policy.

    symmetrize: act with the policy's left-right symmetric part, the mean of its action and the
    mirror image of its action for the mirrored observation (`symmetry.symmetrized`); two
    forward passes per control step. A policy trained without symmetry learns a side (the
    shipped stage-7 network fell to its left in 3 of 4 falls; docs/benchmarks.md, Locomotion).
    The shipped policy is symmetric already (an actor symmetric by construction, trained with
    `--symmetry actor`; its ONNX graph computes the mean), so this changes nothing for it.

    walking_hip_rise: the pose envelope while walking (`walking_pose_envelope`) in metres, None
    to give the policy every command as it comes; by default the policy folder's
    `deployment.walking_hip_rise` (`config.DeploymentConfig`; WALKING_HIP_RISE_M when the
    folder's config has no such section). `command` is the command as requested,
    `policy_command` what the network sees.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        idx: RobotIndex,
        policy_dir: Path = DEFAULT_POLICY_DIR,
        num_threads: int = 1,
        symmetrize: bool = False,
        walking_hip_rise: float | str | None = HIP_RISE_FROM_CONFIG,
    ) -> None:
        import onnxruntime as ort

        if walking_hip_rise != HIP_RISE_FROM_CONFIG:
            check_walking_hip_rise(walking_hip_rise)  # type: ignore[arg-type]

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = num_threads
        opts.inter_op_num_threads = 1
        # files present, config valid, ONNX loadable with the shapes the config implies
        files = verify_policy_dir(policy_dir, opts)
        self.cfg: LocomotionEnvConfig = from_dict(files.config_data["env"])
        self.session = files.session
        self.model, self.idx = model, idx
        self.control_dt = self.cfg.physics_dt * self.cfg.decimation
        self.history = FrameHistory(1, self.cfg.history)
        if walking_hip_rise == HIP_RISE_FROM_CONFIG:
            walking_hip_rise = read_deployment(files.config_data).walking_hip_rise
        self.walking_hip_rise: float | None = walking_hip_rise  # type: ignore[assignment]
        self.command = BaseCommand()
        self.policy_command = BaseCommand()
        self.action = np.zeros((1, 12), np.float32)
        self.t = 0.0
        self._fresh = True
        self.last_obs: np.ndarray | None = None  # the observation of the last update
        self.symmetrize = symmetrize
        self.state: ProprioSource | None = None  # None: observe the simulator's truth

    def reset(self, data: mujoco.MjData) -> None:
        self.action[:] = 0.0
        self.t = 0.0
        self._fresh = True

    def set_command(self, cmd: BaseCommand) -> None:
        self.command = cmd
        self.policy_command = cmd
        if self.walking_hip_rise is not None:
            vel = np.array([[cmd.vx, cmd.vy, cmd.wz]])
            walking = bool(gait.is_moving_command(vel, self.cfg.gait)[0])
            low = self.cfg.commands.height[0]
            self.policy_command = walking_pose_envelope(cmd, self.walking_hip_rise, low, walking)

    def _cmd_array(self) -> np.ndarray:
        c = self.policy_command
        return np.array([[c.vx, c.vy, c.wz, c.height, c.pitch]], np.float32)

    def _gait_state(self, cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The gait clock's leg phases (1, 4) now and whether `cmd` (1, 5) walks, (1,)."""
        phases = gait.leg_phases(np.array([self.t]), self.cfg.gait)
        return phases, gait.is_moving_command(cmd[:, :3], self.cfg.gait)

    def swing_legs(self) -> np.ndarray:
        """(4,) True for the legs the gait clock has in swing at the next `update`."""
        phases, moving = self._gait_state(self._cmd_array())
        return gait.desired_contact(phases, moving, self.cfg.gait)[0] < 0.5

    def observe(self, data: mujoco.MjData) -> np.ndarray:
        """Actor observation (1, 5 * 58 + 6), as in training: base velocity, rate, gravity and
        leg joints from `state` when set (the robot's sensors and estimator, `ProprioSource`),
        else from the simulator state; the arm joints from `data`."""
        if self.state is not None:  # what the robot's own sensors and estimator say
            lin_b, ang_b, grav_b, q_rel, qd = self.state.policy_inputs()
        else:  # the simulator's truth
            qp = data.qpos[None, self.idx.base_qpos]
            qv = data.qvel[None, self.idx.base_qvel]
            lin_b, ang_b, grav_b = base_frame_quantities(qp[:, 3:7], qv[:, 0:3], qv[:, 3:6])
            q_rel = data.qpos[None, self.idx.leg_qpos] - C.LEG_DEFAULT_Q
            qd = data.qvel[None, self.idx.leg_qvel]
        cmd = self._cmd_array()
        phases, moving = self._gait_state(cmd)
        clock = gait.clock_features(phases, moving)
        frame = proprio_frame(lin_b, ang_b, grav_b, cmd, q_rel, qd, self.action, clock)
        if self._fresh:
            self.history.reset(np.array([0]), frame)
            self._fresh = False
        else:
            self.history.push(frame)
        q_arm = data.qpos[None, self.idx.arm_qpos].astype(np.float32)
        return np.concatenate([self.history.stacked(), q_arm], axis=1)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Raw policy actions (N, 12) for actor observations (N, D), before clipping."""
        if self.symmetrize:
            return symmetrized(self._network, obs)
        return self._network(obs)

    def _network(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run(["actions"], {"obs": obs.astype(np.float32)})[0]

    def update(self, data: mujoco.MjData) -> None:
        obs = self.observe(data)
        self.last_obs = obs
        raw = self.act(obs)
        a = np.clip(raw, -self.cfg.action_clip, self.cfg.action_clip)
        self.action = (
            self.cfg.action_lowpass * a + (1.0 - self.cfg.action_lowpass) * self.action
        ).astype(np.float32)
        data.ctrl[self.idx.leg_ctrl] = C.LEG_DEFAULT_Q + self.cfg.action_scale * self.action[0]
        self.t += self.control_dt
