"""Record or compare a fixed-seed trace of the training env (`LocomotionEnv`).

Runs three configs (flat with frequent pushes and short episodes; rough terrain with the
curriculum; arm poses drawn clear of the robot and far-reaching, pushes at a set speed, edge
poses, cruising) for a few hundred policy steps with fixed random actions, and keeps every
step's observations, rewards, dones, time-outs, physics state, log and `last_info`.

    python tools/locomotion_env_trace.py record trace.npz
    python tools/locomotion_env_trace.py compare trace.npz   # exit 1 if anything differs

`compare` prints, per config and array, the largest absolute difference (0 means identical).

    python tools/locomotion_env_trace.py time     # main-thread CPU ms per step, 512 robots

`time` measures the Python around the physics: the main thread's CPU time per `env.step` (the
rollout's own threads excluded), flat and rough, minimum and median of 5 runs of 20 steps.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from binwalker.locomotion.config import LocomotionEnvConfig, make_flat_cfg, make_rough_cfg
from binwalker.locomotion.env import LocomotionEnv


def _flat() -> LocomotionEnvConfig:
    cfg = make_flat_cfg()
    cfg.episode_s = 1.5  # time-outs within the trace
    cfg.randomization.push_interval_s = (0.3, 0.8)
    return cfg


def _rough() -> LocomotionEnvConfig:
    cfg = make_rough_cfg()
    cfg.episode_s = 2.0
    return cfg


def _arm_push() -> LocomotionEnvConfig:
    cfg = make_flat_cfg()
    r, c = cfg.randomization, cfg.commands
    r.arm_clear_of_robot, r.arm_reach_fraction, r.arm_rest_fraction = True, 0.5, 0.1
    r.push_speed, r.push_interval_s = (0.4, 0.8), (0.2, 0.6)
    c.cruise_fraction, c.pose_edge_fraction, c.resample_s = 0.3, 0.25, (0.3, 1.0)
    return cfg


CONFIGS: dict[str, Callable[[], LocomotionEnvConfig]] = {
    "flat": _flat,
    "rough": _rough,
    "arm_push": _arm_push,
}


def run_trace(
    name: str, steps: int = 200, num_envs: int = 16, variants: int = 4, seed: int = 3
) -> dict[str, np.ndarray]:
    """Arrays of one config's trace, keyed `name/what`, stacked over steps."""
    cfg = CONFIGS[name]()
    cfg.num_envs, cfg.seed = num_envs, seed
    cfg.randomization.num_model_variants = variants
    env = LocomotionEnv(cfg)
    rng = np.random.default_rng(seed)
    if env.terrain is not None:  # robots spread over the curriculum rows
        env.set_levels(rng.integers(0, cfg.terrain.rows, num_envs))
    rec: dict[str, list[np.ndarray]] = {}

    def keep(key: str, value: np.ndarray) -> None:
        rec.setdefault(key, []).append(np.array(value, copy=True))

    obs = env.get_observations()
    keep("policy0", obs["policy"].numpy())
    keep("critic0", obs["critic"].numpy())
    for _ in range(steps):
        actions = torch.from_numpy(rng.normal(0.0, 1.5, (num_envs, 12)).astype(np.float32))
        obs, rew, done, extras = env.step(actions)
        keep("policy", obs["policy"].numpy())
        keep("critic", obs["critic"].numpy())
        keep("reward", rew.numpy())
        keep("done", done.numpy())
        keep("time_outs", extras["time_outs"].numpy())
        keep("state", env.state)
        keep("level", env.level)
        info = env.last_info
        assert info is not None
        for field in ("lin_vel_b", "ang_vel_b", "height", "pitch", "cmd", "fell"):
            keep(f"info_{field}", getattr(info, field))
        log = extras["log"]
        keep("log", np.array([log.get(k, np.nan) for k in sorted(env.ep_sums)] + [len(log)]))
    out = {f"{name}/{k}": np.stack(v) for k, v in rec.items()}
    for k, v in sorted(env.ep_sums.items()):
        out[f"{name}/ep_sum_{k}"] = v.copy()
    return out


def run_all(steps: int = 200) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name in CONFIGS:
        out.update(run_trace(name, steps))
    return out


def digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        h.update(k.encode())
        h.update(np.ascontiguousarray(arrays[k]).tobytes())
    return h.hexdigest()[:16]


def compare(ref: dict[str, np.ndarray], new: dict[str, np.ndarray]) -> bool:
    same = set(ref) == set(new)
    if not same:
        print("keys differ:", sorted(set(ref) ^ set(new)))
    for k in sorted(set(ref) & set(new)):
        a, b = ref[k], new[k]
        if a.shape != b.shape:
            print(f"{k}: shape {a.shape} != {b.shape}")
            same = False
            continue
        both_nan = np.isnan(a) & np.isnan(b) if a.dtype.kind == "f" else np.zeros(a.shape, bool)
        diff = np.where(both_nan, 0.0, np.abs(a.astype(np.float64) - b.astype(np.float64)))
        worst = float(np.max(diff)) if diff.size else 0.0
        if worst > 0 or not np.isfinite(worst):
            same = False
        print(f"{k}: max |diff| {worst:.3g}")
    return same


def step_cpu_ms(name: str, num_envs: int = 512, reps: int = 5, steps: int = 20) -> list[float]:
    """Main-thread CPU time [ms] per env step of config `name` (make_flat_cfg/make_rough_cfg
    defaults), one figure per run of `steps` steps with fixed random actions."""
    cfg = make_flat_cfg() if name == "flat" else make_rough_cfg()
    cfg.num_envs = num_envs
    env = LocomotionEnv(cfg)
    rng = np.random.default_rng(0)
    actions = [
        torch.from_numpy(rng.normal(0, 1, (num_envs, 12)).astype(np.float32)) for _ in range(10)
    ]
    for a in actions[:3]:
        env.step(a)
    out = []
    for _ in range(reps):
        t0 = time.thread_time()
        for i in range(steps):
            env.step(actions[i % len(actions)])
        out.append((time.thread_time() - t0) / steps * 1e3)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=("record", "compare", "time"))
    p.add_argument("file", type=Path, nargs="?")
    p.add_argument("--steps", type=int, default=200)
    args = p.parse_args()
    torch.set_num_threads(1)
    if args.mode == "time":
        for name in ("flat", "rough"):
            ms = step_cpu_ms(name)
            print(f"{name}: {min(ms):.2f} / {float(np.median(ms)):.2f} ms per step (min / median)")
        return 0
    if args.file is None:
        p.error("record and compare need a file")
    arrays = run_all(args.steps)
    print("digest", digest(arrays))
    if args.mode == "record":
        np.savez_compressed(args.file, **arrays)
        return 0
    with np.load(args.file) as f:
        ref = dict(f)
    ok = compare(ref, arrays)
    print("identical" if ok else "DIFFERENT")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
