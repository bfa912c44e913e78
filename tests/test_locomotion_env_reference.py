"""The training env's batched code against straightforward robot-by-robot references."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import torch

from binwalker.locomotion.arm_draw import ArmDraw
from binwalker.locomotion.config import make_flat_cfg, make_rough_cfg
from binwalker.locomotion.env import LocomotionEnv
from binwalker.robot import constants as C


def _rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of one unit quaternion (w, x, y, z), entry by entry."""
    w, x, y, z = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _critic_row(env: LocomotionEnv, i: int) -> np.ndarray:
    """Robot i's critic observation rebuilt from its state alone, one value at a time."""
    qp, qv = env.qpos[i], env.qvel[i]
    R = _rotation(qp[3:7])
    lin_b = [sum(R[j, k] * qv[j] for j in range(3)) for k in range(3)]
    grav_b = [-R[2, k] for k in range(3)]
    cmd = env.cmd[i]
    moving = math.sqrt(sum(float(c) ** 2 for c in cmd[:3])) > env.cfg.gait.stand_threshold
    g = env.cfg.gait
    phases = [(env.t[i] * g.step_frequency + off) % 1.0 for off in g.phase_offsets]
    clock = [math.sin(2 * math.pi * p) * moving for p in phases]
    clock += [math.cos(2 * math.pi * p) * moving for p in phases]
    frame = [*lin_b, *qv[3:6], *grav_b, *cmd]
    frame += [qp[a] - d for a, d in zip(env.idx.leg_qpos, C.LEG_DEFAULT_Q, strict=True)]
    frame += [qv[a] for a in env.idx.leg_qvel] + [*env.action[i], *clock]
    ground = env.ground_height(np.array([qp[0]]), np.array([qp[1]]))[0]
    yaw = math.atan2(R[1, 0], R[0, 0])
    dx, dy = 0.2 * math.cos(yaw), 0.2 * math.sin(yaw)
    front = env.ground_height(np.array([qp[0] + dx]), np.array([qp[1] + dy]))[0]
    back = env.ground_height(np.array([qp[0] - dx]), np.array([qp[1] - dy]))[0]
    slope = math.atan2(back - front, 0.4) if env.terrain is not None else 0.0
    touch = env._out_sens[i][:, env.sensors.foot_touch]
    contact = [float(max(touch[:, f]) > 1.0) for f in range(4)]
    p = env.variant_params[env.variant_of[i]]
    extra = [qp[2] - ground, slope, *contact, p.friction, p.added_mass, *lin_b]
    return np.array([*frame, *env.q_arm[i], *extra, env.level[i] / 10.0, 0.0])


@pytest.mark.parametrize("make", [make_flat_cfg, make_rough_cfg])
def test_critic_observations_match_a_robot_by_robot_reference(make) -> None:
    cfg = make()
    cfg.num_envs, cfg.episode_s = 6, 0.3  # time-outs (resets) within the test
    cfg.randomization.num_model_variants = 2
    cfg.randomization.push_interval_s = (1e3, 1e3)  # kicks and new commands would land after
    cfg.commands.resample_s = (1e3, 1e3)  # the frames are taken, so none in this test
    env = LocomotionEnv(cfg)
    if env.terrain is not None:
        env.set_levels(np.arange(6) % cfg.terrain.rows)
    rng = np.random.default_rng(1)
    resets = 0
    for _ in range(30):
        actions = torch.from_numpy(rng.normal(0.0, 1.5, (6, 12)).astype(np.float32))
        obs, _, done, _ = env.step(actions)
        resets += int(done.sum())
        critic = obs["critic"].numpy()
        for i in range(6):
            np.testing.assert_allclose(critic[i], _critic_row(env, i), rtol=1e-5, atol=1e-5)
    assert resets >= 6  # the reset robots' rows were rebuilt too


def _draw_one_by_one(draw: ArmDraw, count: int, rng: np.random.Generator) -> np.ndarray:
    """Arm poses drawn robot by robot and try by try (what `ArmDraw.draw` reproduces)."""
    rnd = draw.rnd
    out = np.zeros((count, 6))
    rest = rng.random(count) < rnd.arm_rest_fraction
    reach = np.zeros(count, dtype=bool)
    if rnd.arm_reach_fraction > 0:
        reach = rng.random(count) < rnd.arm_reach_fraction
    for k in range(count):
        if rest[k]:
            noise = rng.uniform(-0.1, 0.1, 6)
            out[k] = np.clip(C.ARM_REST_Q + noise, C.ARM_Q_LOWER, C.ARM_Q_UPPER)
            continue
        for _ in range(400 if reach[k] or draw.clearance else 50):
            q = rng.uniform(C.ARM_Q_LOWER, C.ARM_Q_UPPER)
            if draw.ok(q, bool(reach[k])):
                break
        out[k] = q
    return out


@pytest.mark.parametrize("clear, reach", [(False, 0.0), (True, 0.5)])
def test_arm_draw_matches_drawing_robot_by_robot(clear: bool, reach: float) -> None:
    cfg = make_flat_cfg()
    cfg.num_envs = 2
    cfg.randomization.arm_clear_of_robot, cfg.randomization.arm_reach_fraction = clear, reach
    env = LocomotionEnv(cfg)
    draw = ArmDraw(env.model, env.idx, cfg.randomization, cfg.nominal_height)
    retries = []
    retry = draw.retry
    draw.retry = lambda *args: retries.append(1) or retry(*args)  # type: ignore[method-assign]
    fast, slow = np.random.default_rng(7), np.random.default_rng(7)
    fast.integers(0, 5, 3)  # a 32-bit half left in the generator's buffer
    slow.integers(0, 5, 3)
    for count in (1, 3, 60, 2, 90):
        np.testing.assert_array_equal(draw.draw(count, fast), _draw_one_by_one(draw, count, slow))
        assert fast.bit_generator.state == slow.bit_generator.state
    assert fast.integers(0, 2**31, 4).tolist() == slow.integers(0, 2**31, 4).tolist()
    assert len(retries) >= 2  # robots whose first try failed, in the middle of a batch
    d = mujoco.MjData(env.model)  # arm_reach reads the kinematics it is given
    mujoco.mj_resetData(env.model, d)
    env.idx.set_standing(env.model, d, z=cfg.nominal_height)
    mujoco.mj_kinematics(env.model, d)
    assert env.arm_reach(d) == pytest.approx(draw.arm_reach(d))


def test_diverged_and_fell_flag_nan_inf_and_fast_dofs_as_the_elementwise_checks() -> None:
    cfg = make_flat_cfg()
    cfg.num_envs, cfg.randomization.num_model_variants = 5, 2
    env = LocomotionEnv(cfg)
    qv = env.qvel  # a view of the state
    qv[1, 7], qv[2, 0], qv[3, 9] = np.nan, -np.inf, -150.0
    env.state[4, env.qpos_adr + 8] = np.inf  # a position only
    zeros = np.zeros(5)
    fell, diverged = env._fell(zeros, env.cmd[:, 4].astype(float), zeros + 1.0, zeros > 0)
    reference = ~np.isfinite(env.qvel).all(axis=1) | (np.abs(env.qvel).max(axis=1) > 100.0)
    assert diverged.tolist() == reference.tolist() == [False, True, True, True, False]
    assert fell.tolist() == [False, True, True, True, True]
