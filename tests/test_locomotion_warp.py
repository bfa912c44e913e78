"""The training env on MuJoCo Warp (its CPU device here) against the `mujoco.rollout` backend.

Tolerances: MuJoCo Warp computes in float32 and solves contacts its own way. On flat ground one
env step (4 physics steps) from the same state and actions agrees within 1e-5 m / rad in qpos
and 1e-3 in qvel (measured: 4e-7 and 1e-5 over three steps), the policy's observations within
1e-3 and the reward within 1e-5. On rough ground the first step agrees as closely; later steps
can differ by 0.1 rad/s in a joint whose foot touches down, where the two compute the heightfield
contacts differently, so the test there is one step.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from binwalker.locomotion.bench import bench_train
from binwalker.locomotion.config import LocomotionEnvConfig
from binwalker.locomotion.env import LocomotionEnv
from binwalker.locomotion.warp_backend import check_backend

N = 4


def _pair(terrain: bool, **warp: object) -> tuple[LocomotionEnv, LocomotionEnv]:
    cfg = LocomotionEnvConfig(num_envs=N, nthread=1)
    cfg = dataclasses.replace(cfg, terrain=dataclasses.replace(cfg.terrain, enabled=terrain))
    on_warp = dataclasses.replace(cfg, backend="warp", warp_device="cpu", **warp)
    return LocomotionEnv(cfg), LocomotionEnv(on_warp)


@pytest.mark.parametrize("terrain", [False, True], ids=["flat", "rough"])
def test_one_env_step_on_warp_matches_mujoco_rollout(terrain: bool) -> None:
    ref, env = _pair(terrain)
    assert env.warp is not None and ref.warp is None
    # the variants' randomised fields are per-world fields of the one warp model
    assert {"geom_friction", "body_mass", "actuator_gainprm"} <= set(env.warp.fields)
    assert np.array_equal(ref.state, env.state)
    actions = 0.3 * torch.randn(N, 12, generator=torch.Generator().manual_seed(0))
    obs_ref, rew_ref, done_ref, _ = ref.step(actions)
    obs, rew, done, _ = env.step(actions)
    assert np.abs(env.qpos - ref.qpos).max() < 1e-5
    assert np.abs(env.qvel - ref.qvel).max() < 1e-3
    assert (obs["policy"] - obs_ref["policy"]).abs().max().item() < 1e-3
    assert (rew - rew_ref).abs().max().item() < 1e-5 and torch.equal(done, done_ref)
    # the step moved the robots: the agreement is not that of two idle copies
    assert np.abs(env.qvel).max() > 0.01


def test_too_few_constraint_rows_on_warp_say_which_setting_to_raise() -> None:
    _, env = _pair(False, warp_njmax=4)
    with pytest.raises(RuntimeError, match="warp_njmax"):
        env.step(torch.zeros(N, 12))


def test_an_unknown_backend_is_named() -> None:
    with pytest.raises(ValueError, match=r"'mjx'.*rollout.*warp"):
        check_backend("mjx")


def test_bench_train_on_warp_times_the_warp_stepper() -> None:
    out = bench_train(num_envs=N, iterations=1, update_threads=1, backend="warp")
    assert out["backend"] == "warp" and out["device"] == "cpu"
    assert out["env_steps_per_s"] > 0 and out["raw_env_steps_per_s"] > 0
    assert out["breakdown_s"]["physics"] > 0  # the warp stepper's time, not the idle pool's
