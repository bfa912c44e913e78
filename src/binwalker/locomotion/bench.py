"""`binwalker bench train`: training throughput against the physics-only bound, same run.

env_steps_per_s: policy steps of all robots per second of whole PPO iterations (collection and
update). raw_env_steps_per_s: the same model variants and number of robots stepped with
`mujoco.rollout` alone (decimation physics steps per env step, no Python in the loop).
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
import torch


def bench_train(
    num_envs: int = 512, iterations: int = 5, seed: int = 0, update_threads: int = 2
) -> dict[str, Any]:
    from rsl_rl.runners import OnPolicyRunner

    from binwalker.locomotion.config import make_flat_cfg, make_ppo_cfg
    from binwalker.locomotion.env import LocomotionEnv
    from binwalker.locomotion.train import threads_for_update

    torch.set_num_threads(1)
    cfg = make_flat_cfg()
    cfg.num_envs, cfg.seed = num_envs, seed
    env = LocomotionEnv(cfg)
    ppo = make_ppo_cfg()
    runner = OnPolicyRunner(env, json.loads(json.dumps(ppo)), log_dir=None, device="cpu")
    threads_for_update(runner, update_threads)
    runner.learn(1)  # warm-up iteration (allocations, normaliser)
    t0 = time.perf_counter()
    runner.learn(iterations)
    train_s = time.perf_counter() - t0
    steps = iterations * ppo["num_steps_per_env"] * num_envs
    # Physics-only bound: the same models and states, controls fixed, rollout alone.
    models = [env.variants[v] for v in env.variant_of]
    control = np.repeat(env.ctrl[:, None, :], cfg.decimation, axis=1)
    state = env.state.copy()
    n_calls = iterations * ppo["num_steps_per_env"]
    t0 = time.perf_counter()
    for _ in range(n_calls):
        out, _ = env.pool.rollout(
            models,
            env.datas,
            state,
            control,
            nstep=cfg.decimation,
            skip_checks=True,
            state=env._out_state,
            sensordata=env._out_sens,
        )
        state = out[:, -1].copy()
    raw_s = time.perf_counter() - t0
    raw = n_calls * num_envs / raw_s
    rate = steps / train_s
    return {
        "env_steps_per_s": round(rate, 1),
        "raw_env_steps_per_s": round(raw, 1),
        "ratio": round(rate / raw, 3),
        "physics_steps_per_env_step": cfg.decimation,
        "raw_physics_steps_per_s": round(raw * cfg.decimation, 1),
        "num_envs": num_envs,
        "iterations": iterations,
        "nthread": cfg.nthread,
        "update_threads": update_threads,
    }
