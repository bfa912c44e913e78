"""`binwalker train locomotion`: PPO (rsl-rl-lib) on the batched CPU environment.

A run folder holds `config.yaml` (env + PPO config, resolved), TensorBoard logs, checkpoints
`model_<it>.pt` and `train_report.json`. `--resume RUN_DIR` continues from the newest checkpoint
of that folder with its saved config.
"""

from __future__ import annotations

import json
import re
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from binwalker.locomotion.config import (
    LocomotionEnvConfig,
    apply_env_overrides,
    apply_ppo_overrides,
    from_dict,
    make_flat_cfg,
    make_ppo_cfg,
    make_rough_cfg,
    to_dict,
)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def threads_for_update(runner: Any, n: int) -> None:
    """Run the runner's PPO updates on `n` torch threads and the rest of training on one.

    During the update the physics thread pool is idle, so a second core is free; during
    collection torch must stay on one thread (its idle OpenMP workers would compete with the
    physics threads).
    """
    if n <= 1:
        return
    update = runner.alg.update

    def update_on_n_threads(*args: Any, **kwargs: Any) -> Any:
        torch.set_num_threads(n)
        try:
            return update(*args, **kwargs)
        finally:
            torch.set_num_threads(1)

    runner.alg.update = update_on_n_threads


def latest_checkpoint(run_dir: Path) -> Path | None:
    ckpts = sorted(run_dir.glob("model_*.pt"), key=lambda p: int(re.findall(r"\d+", p.stem)[-1]))
    return ckpts[-1] if ckpts else None


def load_checkpoint(runner: Any, path: Path) -> None:
    """Load a run checkpoint (actor, critic, optimizer, iteration) with torch's safe loader."""
    data = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(data, dict) or "actor_state_dict" not in data:
        raise ValueError(f"{path} is not an rsl-rl PPO checkpoint (no 'actor_state_dict')")
    runner.alg.load(data, None, True)
    runner.current_learning_iteration = int(data["iter"])


# the run checkpoint `binwalker export` copies beside the policy
EXPORT_CHECKPOINT = "checkpoint.pt"


def exported_policy_folder(path: Path) -> Path | None:
    """The folder made by `binwalker export` that `path` is (or whose policy.pt it is)."""
    if path.is_file() and path.name != "policy.pt":
        return None
    folder = path if path.is_dir() else path.parent
    if (folder / "policy.pt").is_file() and (folder / "export.json").is_file():
        return folder
    return None


def init_actor_from_export(runner: Any, folder: Path) -> int:
    """Copy an exported actor (TorchScript: normaliser + MLP) into the runner's actor.

    Returns the iteration the exported policy was trained to (0 when its report lacks it).
    The action noise stays the new run's (`init_std` x `--init-std-scale`).
    """
    from binwalker.locomotion.symmetric_model import actor_weights

    exported = torch.jit.load(str(folder / "policy.pt"), map_location="cpu")
    # a symmetric actor's export also holds its mirror maps, which every actor rebuilds itself
    source = actor_weights(exported.state_dict())
    actor = runner.alg.actor
    target = actor.state_dict()
    missing = [k for k in source if k not in target]
    if missing:
        raise ValueError(f"{folder}/policy.pt does not match this run's actor: {missing[:3]}")
    for key, value in source.items():
        if target[key].shape != value.shape:
            raise ValueError(
                f"{folder}/policy.pt: {key} has shape {tuple(value.shape)}, "
                f"this run's actor expects {tuple(target[key].shape)} (another observation?)"
            )
    actor.load_state_dict({**target, **source})
    report = folder / "train_report.json"
    if report.is_file():
        return int(json.loads(report.read_text()).get("iterations_total", 0))
    return 0


# rsl-rl's adaptive schedule never goes below this learning rate
ADAPTIVE_MIN_LR = 1e-5
# the rate a fresh critic learns at during the warm-up of an imported actor (rsl-rl's default
# rate), whatever rate and schedule the run's PPO then fine-tunes the actor with
CRITIC_WARMUP_LR = 1e-3


def finetune_start_lr(algorithm: dict[str, Any]) -> float:
    """The learning rate PPO starts at after the critic warm-up of an imported actor.

    With the adaptive schedule: its floor, from which the schedule raises the rate (x1.5 per
    mini-batch) until the KL reaches its target. Starting at the config's 1e-3 instead, the
    first mini-batches take steps of 1e-3, 7e-4, ... before the schedule cuts the rate: a jolt
    that spoils the imported actor (pitch RMSE in the training env 0.012 -> 0.036 and 1 -> 3
    falls in 64 robots after 25 iterations, docs/benchmarks.md). A fixed schedule keeps its rate.
    """
    if algorithm.get("schedule") == "adaptive":
        return ADAPTIVE_MIN_LR
    return float(algorithm["learning_rate"])


def _set_learning_rate(runner: Any, rate: float) -> None:
    runner.alg.learning_rate = rate
    for group in runner.alg.optimizer.param_groups:
        group["lr"] = rate


@contextmanager
def frozen_actor(runner: Any) -> Iterator[None]:
    """Hold the actor (weights, noise, observation normaliser) while the critic alone learns."""
    actor = runner.alg.actor
    params = list(actor.parameters())
    for p in params:
        p.requires_grad_(False)
    actor.update_normalization = lambda *args, **kwargs: None  # instance attribute
    try:
        yield
    finally:
        for p in params:
            p.requires_grad_(True)
        del actor.update_normalization  # the class's method again


def _load_run_config(run_dir: Path) -> tuple[LocomotionEnvConfig, dict[str, Any]]:
    path = run_dir / "config.yaml"
    if not path.is_file():
        raise FileNotFoundError(
            f"{path} not found: --resume needs a run folder made by `binwalker train locomotion`"
        )
    data = yaml.safe_load(path.read_text())
    return from_dict(data["env"]), data["ppo"]


CURRICULUM_FILE = "curriculum.json"


def _keep_curriculum(
    runner: Any, env: Any, run_dir: Path, resume: bool, start_level: int | None
) -> None:
    """Save the robots' curriculum rows with every checkpoint; restore them on resume."""
    if env.terrain is None:
        if start_level is not None:
            raise ValueError("start_level needs rough terrain")
        return
    path = run_dir / CURRICULUM_FILE
    if start_level is not None:
        if not 0 <= start_level < env.cfg.terrain.rows:
            raise ValueError(
                f"start_level must be in 0..{env.cfg.terrain.rows - 1}, got {start_level}"
            )
        env.set_levels(env.rng.integers(0, start_level + 1, env.num_envs))
    elif resume and path.is_file():
        levels = json.loads(path.read_text()).get("levels", [])
        if len(levels) == env.num_envs:
            env.set_levels(np.asarray(levels))
    save = runner.save

    def save_with_levels(path_: str, *args: Any, **kwargs: Any) -> None:
        save(path_, *args, **kwargs)
        data = {"checkpoint": Path(path_).name, "levels": env.level.tolist()}
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data))
        tmp.replace(path)

    runner.save = save_with_levels


# rsl-rl-lib's symmetry extension; `train(symmetry="actor")` sets the actor class instead
EXTENSION_MODES = ("log", "augment", "mirror-loss")


def symmetry_cfg(mode: str, mirror_loss_coef: float = 1.0) -> dict[str, Any]:
    """rsl-rl-lib `symmetry_cfg` for PPO with the mirror maps of `locomotion.symmetry`."""
    if mode not in EXTENSION_MODES:
        raise ValueError(f"symmetry {mode!r} unknown; expected one of {EXTENSION_MODES}")
    if not mirror_loss_coef >= 0:
        raise ValueError(f"mirror_loss_coef must be >= 0, got {mirror_loss_coef}")
    return {
        "data_augmentation_func": "binwalker.locomotion.symmetry:augment",
        "use_data_augmentation": mode == "augment",
        "use_mirror_loss": mode == "mirror-loss",
        "mirror_loss_coeff": float(mirror_loss_coef) if mode == "mirror-loss" else 0.0,
    }


def train(
    run_dir: Path,
    iterations: int,
    terrain: str = "flat",
    num_envs: int | None = None,
    resume: bool = False,
    seed: int = 0,
    init_from: Path | None = None,
    reward_overrides: dict[str, float] | None = None,
    entropy_coef: float | None = None,
    contact_cone: str | None = None,
    update_threads: int = 2,
    init_std_scale: float | None = None,
    env_overrides: dict[str, Any] | None = None,
    start_level: int | None = None,
    critic_warmup: int = 50,
    ppo_overrides: dict[str, Any] | None = None,
    symmetry: str | None = None,
    mirror_loss_coef: float = 1.0,
    iteration_callbacks: Sequence[Callable[..., None]] = (),
) -> dict[str, Any]:
    """Train for `iterations` PPO iterations; returns the training report.

    init_from: a checkpoint of a run (actor, critic and optimizer), or an exported policy
        folder (`binwalker export`, e.g. the shipped one): then only the actor is taken and a
        fresh critic learns for the first `critic_warmup` iterations with the actor frozen.

    reward_overrides: reward weights replacing the defaults of a new run (`--reward k=v`).
    env_overrides: env settings of a new run by dotted key
        (`--env randomization.friction=[0.4,1.25]`).
    ppo_overrides: runner and PPO settings of a new run by dotted key
        (`--ppo algorithm.desired_kl=0.002`).
    symmetry: left-right mirror symmetry of a new run (`locomotion.symmetry`, rsl-rl-lib's
        symmetry extension): "augment" adds the mirrored samples to every PPO mini-batch,
        "mirror-loss" adds mirror_loss_coef times the mirror loss, "log" only logs that loss
        (Loss/symmetry), "actor" makes the actor symmetric by construction
        (`locomotion.symmetric_model`: no mirrored samples); None: off.
    start_level: rough terrain only; spread the robots uniformly over curriculum rows
        0..start_level instead of starting them all on row 0 (or on the rows saved with the
        run, which `resume` restores otherwise).
    iteration_callbacks: rsl-rl iteration callbacks `fn(runner, it, losses, stats)`, called
        after each PPO iteration (e.g. a progress bar); they only read.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    if resume:
        env_cfg, ppo_cfg = _load_run_config(run_dir)
    else:
        env_cfg, ppo_cfg = _new_run_config(
            run_dir,
            terrain,
            num_envs=num_envs,
            seed=seed,
            entropy_coef=entropy_coef,
            contact_cone=contact_cone,
            env_overrides=env_overrides,
            ppo_overrides=ppo_overrides,
            symmetry=symmetry,
            mirror_loss_coef=mirror_loss_coef,
            reward_overrides=reward_overrides,
        )
    env, runner = _make_runner(env_cfg, ppo_cfg, run_dir, update_threads)
    runner.iteration_callbacks.extend(iteration_callbacks)
    _keep_curriculum(runner, env, run_dir, resume, start_level)
    start_it, warmup = _load_start(runner, run_dir, resume, init_from, critic_warmup)
    if init_std_scale is not None and not resume:
        _scale_action_noise(runner, init_std_scale)
    report_path = run_dir / "train_report.json"
    previous = json.loads(report_path.read_text()) if (resume and report_path.is_file()) else {}
    t0 = time.time()
    interrupted = _learn(runner, run_dir, ppo_cfg, iterations, warmup, resume)
    wall = time.time() - t0
    run = {
        "start_iteration": start_it,
        "init_from": str(init_from or ""),
        "critic_warmup": warmup,
        "init_std_scale": init_std_scale,
    }
    report = _train_report(previous, runner, env_cfg, ppo_cfg, wall, interrupted, run)
    report_path.write_text(json.dumps(report, indent=2))
    return report


def _make_runner(
    env_cfg: LocomotionEnvConfig,
    ppo_cfg: dict[str, Any],
    run_dir: Path,
    update_threads: int,
    device: str = "cpu",
) -> tuple[Any, Any]:
    """The batched env and rsl-rl's PPO runner (logging to `run_dir`, networks on `device`;
    the env steps on the CPU), torch seeded with the env's seed and on one thread outside the
    PPO updates (`threads_for_update`)."""
    from rsl_rl.runners import OnPolicyRunner

    from binwalker.locomotion.env import LocomotionEnv

    torch.manual_seed(env_cfg.seed)
    torch.set_num_threads(1)  # PPO on tiny MLPs: extra threads only spin against the physics
    env = LocomotionEnv(env_cfg)
    runner = OnPolicyRunner(
        env, json.loads(json.dumps(ppo_cfg)), log_dir=str(run_dir), device=device
    )
    threads_for_update(runner, update_threads)
    return env, runner


def _scale_action_noise(runner: Any, scale: float) -> None:
    """Multiply the actor's exploration noise (its std parameter) by `scale` > 0."""
    if not scale > 0:
        raise ValueError(f"init_std_scale must be > 0, got {scale}")
    with torch.no_grad():  # less exploration noise for a fine-tuning stage
        runner.alg.actor.distribution.std_param.mul_(scale)


def _train_report(
    previous: dict[str, Any],
    runner: Any,
    env_cfg: LocomotionEnvConfig,
    ppo_cfg: dict[str, Any],
    wall: float,
    interrupted: bool,
    run: dict[str, Any],
) -> dict[str, Any]:
    """The run folder's training report: totals over the `previous` report's runs and this
    one (from `run["start_iteration"]` to the runner's iteration, in `wall` seconds), the env's
    settings, and this run's entry (`run` with its iterations and wall time added)."""
    start_it = run["start_iteration"]
    iterations = runner.current_learning_iteration + 1 - start_it
    steps = iterations * ppo_cfg["num_steps_per_env"] * env_cfg.num_envs
    this_run = {"start_iteration": start_it, "iterations": iterations, "wall_time_s": wall}
    this_run.update((k, v) for k, v in run.items() if k != "start_iteration")
    return {
        "iterations_total": runner.current_learning_iteration + 1,
        "env_steps_total": previous.get("env_steps_total", 0) + steps,
        "wall_time_s_total": previous.get("wall_time_s_total", 0.0) + wall,
        "env_steps_per_s_last_run": steps / wall,
        "num_envs": env_cfg.num_envs,
        "terrain": "rough" if env_cfg.terrain.enabled else "flat",
        "physics_dt_s": env_cfg.physics_dt,
        "decimation": env_cfg.decimation,
        "machine": "2 CPU cores, no GPU",
        "interrupted": interrupted,
        "runs": [*previous.get("runs", []), this_run],
    }


def _new_run_config(
    run_dir: Path,
    terrain: str,
    *,
    num_envs: int | None,
    seed: int,
    entropy_coef: float | None,
    contact_cone: str | None,
    env_overrides: dict[str, Any] | None,
    ppo_overrides: dict[str, Any] | None,
    symmetry: str | None,
    mirror_loss_coef: float,
    reward_overrides: dict[str, float] | None,
) -> tuple[LocomotionEnvConfig, dict[str, Any]]:
    """Env and PPO configs of a new run, written to `run_dir`/config.yaml: the terrain's
    defaults with `train`'s settings and overrides applied (see `train`); a pyramidal contact
    cone comes with impratio 1."""
    if terrain not in ("flat", "rough"):
        raise ValueError(f"terrain {terrain!r} unknown; expected 'flat' or 'rough'")
    env_cfg = make_flat_cfg() if terrain == "flat" else make_rough_cfg()
    ppo_cfg = make_ppo_cfg()
    env_cfg.seed = seed
    if num_envs is not None:
        env_cfg.num_envs = num_envs
    if entropy_coef is not None:
        if entropy_coef < 0:
            raise ValueError(f"entropy_coef must be >= 0, got {entropy_coef}")
        ppo_cfg["algorithm"]["entropy_coef"] = float(entropy_coef)
    if contact_cone is not None:
        env_cfg.contact_cone = contact_cone
        if contact_cone == "pyramidal":
            env_cfg.impratio = 1.0
    if env_overrides:
        env_cfg = apply_env_overrides(env_cfg, env_overrides)
    if ppo_overrides:
        ppo_cfg = apply_ppo_overrides(ppo_cfg, ppo_overrides)
    if symmetry == "actor":  # an actor symmetric by construction
        from binwalker.locomotion.symmetric_model import SYMMETRIC_ACTOR

        ppo_cfg["actor"]["class_name"] = SYMMETRIC_ACTOR
    elif symmetry is not None:
        ppo_cfg["algorithm"]["symmetry_cfg"] = symmetry_cfg(symmetry, mirror_loss_coef)
    for key, value in (reward_overrides or {}).items():
        if key not in env_cfg.rewards:
            raise KeyError(f"unknown reward {key!r}; expected one of {sorted(env_cfg.rewards)}")
        env_cfg.rewards[key] = float(value)
    (run_dir / "config.yaml").write_text(
        yaml.safe_dump({"env": to_dict(env_cfg), "ppo": ppo_cfg}, sort_keys=False)
    )
    return env_cfg, ppo_cfg


def _load_start(
    runner: Any, run_dir: Path, resume: bool, init_from: Path | None, critic_warmup: int
) -> tuple[int, int]:
    """Load what the run starts from into `runner`: the newest checkpoint of `run_dir` on
    resume, else `init_from` (a run checkpoint, an export with its run checkpoint beside it,
    or an exported actor alone, which gets `critic_warmup` iterations of critic warm-up).
    Returns (the iteration the run starts at, the warm-up iterations)."""
    start_it = 0
    warmup = 0
    ckpt = latest_checkpoint(run_dir) if resume else init_from
    exported = None if resume or ckpt is None else exported_policy_folder(ckpt)
    if exported is not None and (exported / EXPORT_CHECKPOINT).is_file():
        ckpt, exported = exported / EXPORT_CHECKPOINT, None  # exported with its run state
    if exported is not None:
        start_it = init_actor_from_export(runner, exported)
        runner.current_learning_iteration = start_it
        warmup = critic_warmup
    elif ckpt is not None:
        load_checkpoint(runner, ckpt)  # our own checkpoint (optimizer state included)
        start_it = runner.current_learning_iteration + 1
        runner.current_learning_iteration = start_it
    return start_it, warmup


def _learn(
    runner: Any, run_dir: Path, ppo_cfg: dict[str, Any], iterations: int, warmup: int, resume: bool
) -> bool:
    """Run the PPO iterations, the first `warmup` of them with the actor frozen (critic
    warm-up). Ctrl-C or SIGTERM stops early and saves a checkpoint; returns whether it did."""
    previous_handler = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        if warmup > 0:  # a fresh critic learns the values of the imported actor first
            # at the critic's rate: a fixed fine-tuning rate of 1e-5 leaves the critic at value
            # loss 3.5 where 1e-3 reaches 0.2 (docs/benchmarks.md)
            _set_learning_rate(runner, CRITIC_WARMUP_LR)
            with frozen_actor(runner):
                runner.learn(num_learning_iterations=warmup, init_at_random_ep_len=True)
            _set_learning_rate(runner, finetune_start_lr(ppo_cfg["algorithm"]))
        runner.learn(
            num_learning_iterations=iterations - warmup,
            init_at_random_ep_len=not resume and warmup == 0,
        )
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM: keep the work done so far
        if runner.current_learning_iteration is not None:  # None: no iteration done yet
            runner.save(str(run_dir / f"model_{runner.current_learning_iteration}.pt"))
        return True
    finally:
        signal.signal(signal.SIGTERM, previous_handler)
    return False
