"""Slow: a short PPO run on the real environment raises the return."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from binwalker.locomotion.config import make_flat_cfg, make_ppo_cfg
from binwalker.locomotion.env import LocomotionEnv


def _mean_return(env: LocomotionEnv, policy, steps: int = 150) -> float:
    env.reset_all()
    obs = env.get_observations()
    total = np.zeros(env.num_envs)
    with torch.inference_mode():
        for _ in range(steps):
            obs, rew, _, _ = env.step(policy(obs))
            total += rew.numpy()
    return float(total.mean())


@pytest.mark.slow
def test_short_ppo_run_raises_the_return() -> None:
    from rsl_rl.runners import OnPolicyRunner

    torch.manual_seed(0)
    torch.set_num_threads(1)
    cfg = make_flat_cfg()
    cfg.num_envs = 128
    cfg.randomization.num_model_variants = 4
    env = LocomotionEnv(cfg)
    runner = OnPolicyRunner(env, json.loads(json.dumps(make_ppo_cfg())), log_dir=None)
    before = _mean_return(env, runner.get_inference_policy())
    runner.learn(40)
    after = _mean_return(env, runner.get_inference_policy())
    assert after > before + 0.5, f"return {before:.2f} -> {after:.2f}"
