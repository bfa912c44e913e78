"""`binwalker bench train`: training throughput against the physics-only bound, same run.

env_steps_per_s: policy steps of all robots per second of whole PPO iterations (collection and
update). raw_env_steps_per_s: the same model variants and number of robots stepped by the env's
physics backend alone (`mujoco.rollout`, or MuJoCo Warp with `backend="warp"`; decimation
physics steps per env step, controls fixed, no Python env code in the loop).
breakdown_s: where the timed iterations' wall time went, seconds per iteration (each section's
own time, nested sections subtracted; `other` is the rest: rsl-rl's storage and bookkeeping).
"""

from __future__ import annotations

import functools
import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch

# Section of the breakdown -> (object, attribute) pairs timed as that section.
SECTIONS: dict[str, tuple[tuple[str, str], ...]] = {
    "physics": (("pool", "rollout"),),
    "observation": (("env", "_frame"), ("env", "_make_obs")),
    "reward": (("env", "_reward_state"), ("env", "_rewards")),
    "reset_curriculum": (("env", "_end_episodes"), ("env", "_resample_commands_and_push")),
    "env_other": (("env", "step"),),
    "policy_inference": (("alg", "act"),),
    "ppo_update": (("alg", "update"), ("alg", "compute_returns")),
}


class SectionTimer:
    """Exclusive wall time of nested calls: a call's time minus that of the timed calls it
    made, summed per section."""

    def __init__(self) -> None:
        self.totals: dict[str, float] = {}
        self._stack: list[float] = []  # child time of each open call

    def wrap(self, section: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            self._stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - t0
                own = elapsed - self._stack.pop()
                self.totals[section] = self.totals.get(section, 0.0) + own
                if self._stack:
                    self._stack[-1] += elapsed

        return timed


@contextmanager
def timed_sections(timer: SectionTimer, objects: dict[str, Any]) -> Iterator[None]:
    """Replace the methods of SECTIONS on `objects` by timed wrappers (instance attributes),
    restoring them on exit."""
    patched: list[tuple[Any, str, Any]] = []  # object, attribute, its own value or None
    try:
        for section, targets in SECTIONS.items():
            for obj_name, attr in targets:
                obj = objects[obj_name]
                patched.append((obj, attr, vars(obj).get(attr)))
                setattr(obj, attr, timer.wrap(section, getattr(obj, attr)))
        yield
    finally:
        for obj, attr, own in reversed(patched):
            if own is None:
                delattr(obj, attr)
            else:
                setattr(obj, attr, own)


class _TimedPool:
    """The env's rollout pool behind an attribute the timer can replace."""

    def __init__(self, pool: Any) -> None:
        self.pool = pool

    def rollout(self, *args: Any, **kwargs: Any) -> Any:
        return self.pool.rollout(*args, **kwargs)


def bench_train(
    num_envs: int = 512,
    iterations: int = 5,
    seed: int = 0,
    update_threads: int = 2,
    backend: str = "rollout",
) -> dict[str, Any]:
    from rsl_rl.runners import OnPolicyRunner

    from binwalker.locomotion.config import make_flat_cfg, make_ppo_cfg
    from binwalker.locomotion.env import LocomotionEnv
    from binwalker.locomotion.train import threads_for_update

    torch.set_num_threads(1)
    cfg = make_flat_cfg()
    cfg.num_envs, cfg.seed, cfg.backend = num_envs, seed, backend
    env = LocomotionEnv(cfg)
    ppo = make_ppo_cfg()
    runner = OnPolicyRunner(env, json.loads(json.dumps(ppo)), log_dir=None, device="cpu")
    threads_for_update(runner, update_threads)
    runner.learn(1)  # warm-up iteration (allocations, normaliser)
    where = "pool" if env.warp is None else "warp"  # the env's physics stepper
    stepper = getattr(env, where)
    setattr(env, where, _TimedPool(stepper))
    timer = SectionTimer()
    with timed_sections(timer, {"env": env, "pool": getattr(env, where), "alg": runner.alg}):
        t0 = time.perf_counter()
        runner.learn(iterations)
        train_s = time.perf_counter() - t0
    setattr(env, where, stepper)
    steps = iterations * ppo["num_steps_per_env"] * num_envs
    raw = _raw_rate(env, iterations * ppo["num_steps_per_env"])
    rate = steps / train_s
    breakdown = {k: round(timer.totals.get(k, 0.0) / iterations, 4) for k in SECTIONS}
    breakdown["other"] = round(train_s / iterations - sum(breakdown.values()), 4)
    return {
        "env_steps_per_s": round(rate, 1),
        "raw_env_steps_per_s": round(raw, 1),
        "ratio": round(rate / raw, 3),
        "physics_steps_per_env_step": cfg.decimation,
        "raw_physics_steps_per_s": round(raw * cfg.decimation, 1),
        "backend": backend,
        "device": "cpu" if env.warp is None else str(env.warp.device),
        "num_envs": num_envs,
        "iterations": iterations,
        "nthread": cfg.nthread,
        "update_threads": update_threads,
        "iteration_s": round(train_s / iterations, 4),
        "breakdown_s": breakdown,
    }


def _raw_rate(env: Any, n_calls: int) -> float:
    """Env steps/s of the env's physics backend alone (`mujoco.rollout` or MuJoCo Warp): the
    env's models, states and robots, controls fixed, `n_calls` policy steps."""
    cfg = env.cfg
    control = np.repeat(env.ctrl[:, None, :], cfg.decimation, axis=1)
    state = env.state.copy()
    if env.warp is not None:
        t0 = time.perf_counter()
        for _ in range(n_calls):
            state, _ = env.warp.rollout(env.variant_of, state, control, cfg.decimation)
        return n_calls * env.num_envs / (time.perf_counter() - t0)
    models = [env.variants[v] for v in env.variant_of]
    out_state = np.zeros((env.num_envs, cfg.decimation, env.nstate))
    out_sens = np.zeros((env.num_envs, cfg.decimation, env.model.nsensordata))
    t0 = time.perf_counter()
    for _ in range(n_calls):
        out, _ = env.pool.rollout(
            models,
            env.datas,
            state,
            control,
            nstep=cfg.decimation,
            skip_checks=True,
            state=out_state,
            sensordata=out_sens,
        )
        state = out[:, -1].copy()
    return n_calls * env.num_envs / (time.perf_counter() - t0)
