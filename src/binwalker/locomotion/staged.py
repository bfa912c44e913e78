"""Train a recipe's stages one after another in one run folder, and resume it.

A run folder (`binwalker train locomotion --recipe NAME --run-dir DIR`) holds:

- `plan.yaml`: the run as data: recipe, seed, the run's own overrides and each stage (name,
  task, iterations, its first iteration, overrides, resolved config). `--resume DIR` reads it.
- `config.yaml`: the resolved config of the stage being trained (`tasks` module docstring);
  `model_<it>.pt` checkpoints (iterations counted over the whole run) with `model_<it>.yaml`,
  the resolved config each was trained with, beside each; `curriculum.json` (rough stages).
- TensorBoard event files (rsl-rl's writer, one per stage and session, iterations as steps).
- `train_report.json` (`report` below), rewritten after every stage and on interruption.

The stage a run is in follows from its newest checkpoint: stage k covers iterations
first_k .. first_k + iterations_k - 1, so `--resume` goes on at the iteration after it, in the
right stage, with that stage's config.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import torch
import yaml

from binwalker.errors import UserError, dumps
from binwalker.locomotion.config import from_dict
from binwalker.locomotion.tasks import (
    Recipe,
    config_sha256,
    get_recipe,
    resolve,
    task_recipe,
)
from binwalker.locomotion.train import (
    _keep_curriculum,
    _learn,
    _make_runner,
    latest_checkpoint,
    load_checkpoint,
)

PLAN_FILE = "plan.yaml"
REPORT_FILE = "train_report.json"


@dataclass(frozen=True)
class Session:
    """How this process trains: the command line it came from, torch threads for the PPO
    update, the networks' device, a stage to stop after (its name; None: the last), rsl-rl
    iteration callbacks `fn(runner, it, losses, stats)`."""

    command: str
    update_threads: int = 2
    device: str = "cpu"
    stop_after: str | None = None
    iteration_callbacks: Sequence[Callable[..., None]] = ()


@dataclass(frozen=True)
class StartRequest:
    """What `binwalker train locomotion` asks for: a `task` or `recipe` from scratch (in
    `run_dir`, default runs/locomotion/NAME) with `overrides` on every stage and iterations
    set or scaled, or `resume` a run folder (then nothing else may be given)."""

    task: str | None = None
    recipe: str | None = None
    resume: Path | None = None
    run_dir: Path | None = None
    seed: int = 0
    overrides: Mapping[str, Any] = field(default_factory=dict)
    iterations: int | None = None
    iterations_scale: float | None = None


@dataclass(frozen=True)
class PreparedRun:
    """A checked run, ready to train: `train(iteration_callbacks)` returns the report."""

    run_dir: Path
    iterations_left: int
    train: Callable[[list[Any]], dict[str, Any]]


def prepare(start: StartRequest, session: Session) -> PreparedRun:
    """Check `start` (UserError on a bad name, key, value or folder) before any training."""
    if start.resume is not None:
        given = start.overrides or start.iterations or start.iterations_scale or start.run_dir
        if given:
            raise UserError(
                "--resume continues a run with its own settings: --env, --reward, --set, "
                "--iterations, --iterations-scale and --run-dir apply to new runs only"
            )
        run_dir = start.resume
        plan = read_plan(run_dir)
        if session.stop_after is not None:
            _stage_index(plan, session.stop_after)
        left = _total(plan) - _next_iteration(run_dir)
        if left <= 0:
            raise UserError(f"{run_dir}: the run is complete ({_total(plan)} iterations)")
        return PreparedRun(run_dir, left, lambda cb: resume_run(run_dir, _with(session, cb)))
    if start.task is not None:
        recipe = task_recipe(start.task)
    else:
        recipe = get_recipe(str(start.recipe))
    plan = plan_run(recipe, start.seed, start.overrides, start.iterations, start.iterations_scale)
    run_dir = start.run_dir or Path("runs/locomotion") / recipe.name
    used = latest_checkpoint(run_dir) is not None or (run_dir / PLAN_FILE).is_file()
    if used and _rank() == 0:  # the other ranks may already see rank 0's plan.yaml
        raise UserError(
            f"{run_dir} holds a run already: --resume {run_dir} continues it, or choose another"
            " --run-dir"
        )
    if session.stop_after is not None:
        _stage_index(plan, session.stop_after)
    return PreparedRun(
        run_dir, _total(plan), lambda cb: train_plan(run_dir, plan, _with(session, cb))
    )


def _with(session: Session, callbacks: Sequence[Callable[..., None]]) -> Session:
    return replace(session, iteration_callbacks=(*session.iteration_callbacks, *callbacks))


def _total(plan: dict[str, Any]) -> int:
    last = plan["stages"][-1]
    return int(last["first_iteration"] + last["iterations"])


def _next_iteration(run_dir: Path) -> int:
    ckpt = latest_checkpoint(run_dir)
    return 0 if ckpt is None else _iteration_of(ckpt) + 1


def read_plan(run_dir: Path) -> dict[str, Any]:
    path = run_dir / PLAN_FILE
    if not path.is_file():
        raise UserError(
            f"{path} not found: --resume takes a run folder made by `binwalker train locomotion"
            " --task/--recipe`"
        )
    return yaml.safe_load(path.read_text())


def resolve_device(name: str) -> str:
    """`cpu`, `cuda:N`, or `cuda`: cuda:LOCAL_RANK (torchrun sets it; 0 otherwise)."""
    if name == "cuda":
        return f"cuda:{int(os.getenv('LOCAL_RANK', '0'))}"
    if name == "cpu" or (name.startswith("cuda:") and name[5:].isdigit()):
        return name
    raise UserError(f"--device {name!r}: expected cpu, cuda or cuda:N")


def summary(report: dict[str, Any], run_dir: Path) -> str:
    """A few lines on a finished (or stopped) run."""
    lines = [f"run {run_dir}: {report['recipe']}, {report['iterations_total']} iterations"]
    for s in report["stages"]:
        lines.append(
            f"  {s['name']:<12} {s['task']:<22} {s['iterations_done']:>6} / {s['iterations']}"
            f" iterations  {s['wall_time_s']:.0f} s"
        )
    state = "complete" if report["complete"] else "stopped: --resume " + str(run_dir)
    lines.append(f"  {state}; report {run_dir / REPORT_FILE}")
    return "\n".join(lines)


def plan_run(
    recipe: Recipe,
    seed: int = 0,
    overrides: Mapping[str, Any] | None = None,
    iterations: int | None = None,
    iterations_scale: float | None = None,
) -> dict[str, Any]:
    """The plan of a new run: each stage's iterations (`iterations` sets every stage's,
    `iterations_scale` multiplies them, at least 1 each) and resolved config (the stage's
    overrides, then the run's `overrides`, then the seed). UserError on a bad override."""
    if iterations is not None and iterations < 1:
        raise UserError(f"--iterations must be >= 1, got {iterations}")
    if iterations_scale is not None and not iterations_scale > 0:
        raise UserError(f"--iterations-scale must be > 0, got {iterations_scale}")
    run_overrides = dict(overrides or {})
    stages, first = [], 0
    for stage in recipe.stages:
        n = stage.iterations if iterations is None else iterations
        if iterations_scale is not None:
            n = max(1, round(n * iterations_scale))
        merged = {**stage.overrides, **run_overrides, "env.seed": seed}
        try:
            config = resolve(stage.task, merged)
        except UserError as exc:
            raise UserError(f"stage {stage.name!r}: {exc}") from None
        stages.append(
            {
                "name": stage.name,
                "task": stage.task,
                "iterations": n,
                "first_iteration": first,
                "overrides": {k: v for k, v in merged.items() if k != "env.seed"},
                "config": config,
            }
        )
        first += n
    return {"recipe": recipe.name, "seed": seed, "overrides": run_overrides, "stages": stages}


def train_plan(run_dir: Path, plan: dict[str, Any], session: Session) -> dict[str, Any]:
    """Train a new run's `plan` (`plan_run`) in `run_dir`; returns the report."""
    if _rank() == 0:
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / PLAN_FILE).write_text(yaml.safe_dump(plan, sort_keys=False))
    return _train_from(run_dir, plan, _new_report(plan, session.command), session)


def resume_run(run_dir: Path, session: Session) -> dict[str, Any]:
    """Continue the run in `run_dir` from its newest checkpoint, in the stage it falls in."""
    plan = read_plan(run_dir)
    report_path = run_dir / REPORT_FILE
    report = json.loads(report_path.read_text()) if report_path.is_file() else _new_report(plan, "")
    report["resumed_with"].append(session.command)
    return _train_from(run_dir, plan, report, session)


def _train_from(
    run_dir: Path, plan: dict[str, Any], report: dict[str, Any], session: Session
) -> dict[str, Any]:
    stages = plan["stages"]
    total = stages[-1]["first_iteration"] + stages[-1]["iterations"]
    ckpt = latest_checkpoint(run_dir)
    next_it = _iteration_of(ckpt) + 1 if ckpt is not None else 0
    if next_it >= total:
        raise UserError(f"{run_dir}: the run is complete ({total} iterations)")
    k = next(i for i, s in enumerate(stages) if next_it < s["first_iteration"] + s["iterations"])
    last = len(stages) - 1 if session.stop_after is None else _stage_index(plan, session.stop_after)
    if last < k:
        raise UserError(
            f"--stop-after {session.stop_after!r}: the run is past it, in stage"
            f" {stages[k]['name']!r}"
        )
    if _world_size() > 1:  # rsl-rl-lib sets up the process group once per process
        last = k
    for i in range(k, last + 1):
        stage = stages[i]
        fresh = next_it == stage["first_iteration"]
        t0 = time.time()
        interrupted, runner, env_cfg = _train_stage(run_dir, stage, ckpt, fresh, next_it, session)
        if runner.current_learning_iteration is None:  # stopped before its first iteration
            runner.current_learning_iteration = next_it - 1
        entry = report["stages"][i]
        entry["wall_time_s"] += time.time() - t0
        entry["iterations_done"] = runner.current_learning_iteration + 1 - stage["first_iteration"]
        report["env_steps_total"] += (
            (runner.current_learning_iteration + 1 - next_it)
            * stage["config"]["ppo"]["num_steps_per_env"]
            * env_cfg.num_envs
        )
        _finish_report(report, runner, interrupted, session.device)
        if _rank() == 0:
            (run_dir / REPORT_FILE).write_text(dumps(report))
        _barrier()
        if interrupted:
            break
        ckpt = latest_checkpoint(run_dir)
        next_it = stage["first_iteration"] + stage["iterations"]
    return report


def _train_stage(
    run_dir: Path,
    stage: dict[str, Any],
    ckpt: Path | None,
    fresh: bool,
    next_it: int,
    session: Session,
) -> tuple[bool, Any, Any]:
    """Train `stage` from iteration `next_it` to its end, starting from `ckpt` (None: from
    scratch). A `fresh` stage sets up its curriculum (start rows, noise cap); otherwise the
    rows saved with the run come back. Returns (interrupted, runner, env config)."""
    config = stage["config"]
    env_cfg = from_dict(config["env"])
    env_cfg.seed += _rank()  # each process of a distributed run collects its own episodes
    if _rank() == 0:
        (run_dir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    env, runner = _make_runner(
        env_cfg, config["ppo"], run_dir, session.update_threads, session.device
    )
    runner.iteration_callbacks.extend(session.iteration_callbacks)
    curriculum = config["curriculum"]
    start_level = curriculum["start_level"] if fresh and env.terrain is not None else None
    _keep_curriculum(runner, env, run_dir, not fresh, start_level)
    _save_config_beside_checkpoints(runner, config)
    if ckpt is not None:
        load_checkpoint(runner, ckpt)  # actor, critic, optimizer; its iteration
        if runner.current_learning_iteration != next_it - 1:
            raise UserError(f"{ckpt} holds iteration {runner.current_learning_iteration}")
    if fresh and curriculum["action_std_max"] > 0:
        cap_action_std(runner, curriculum["action_std_max"])
    remaining = stage["first_iteration"] + stage["iterations"] - next_it
    interrupted = _learn(runner, run_dir, config["ppo"], remaining, 0, resume=False)
    return interrupted, runner, env_cfg


def cap_action_std(runner: Any, cap: float) -> None:
    """Lower the actor's exploration noise (action std) to at most `cap` in each action."""
    dist = runner.alg.actor.distribution
    with torch.no_grad():
        if hasattr(dist, "std_param"):
            dist.std_param.clamp_(max=cap)
        else:  # std_type "log"
            dist.log_std_param.clamp_(max=float(torch.log(torch.tensor(cap))))


def _save_config_beside_checkpoints(runner: Any, config: dict[str, Any]) -> None:
    save = runner.save
    text = yaml.safe_dump(config, sort_keys=False)

    def save_with_config(path: str, *args: Any, **kwargs: Any) -> None:
        save(path, *args, **kwargs)
        Path(path).with_suffix(".yaml").write_text(text)

    runner.save = save_with_config


def _new_report(plan: dict[str, Any], command: str) -> dict[str, Any]:
    stages = plan["stages"]
    last = stages[-1]["config"]
    return {
        "recipe": plan["recipe"],
        "command": command,
        "resumed_with": [],
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
        "config_sha256": config_sha256([s["config"] for s in stages]),
        "seed": plan["seed"],
        "overrides": plan["overrides"],
        "stages": [
            {
                "name": s["name"],
                "task": s["task"],
                "iterations": s["iterations"],
                "first_iteration": s["first_iteration"],
                "overrides": s["overrides"],
                "config_sha256": config_sha256(s["config"]),
                "iterations_done": 0,
                "wall_time_s": 0.0,
            }
            for s in stages
        ],
        "iterations_total": 0,
        "env_steps_total": 0,
        "wall_time_s_total": 0.0,
        "complete": False,
        "interrupted": False,
        "deployment": last["deployment"],
        "num_envs": last["env"]["num_envs"],
        "device": "cpu",
        "cpu_count": os.cpu_count(),
        "last_iteration": {},
    }


def _finish_report(report: dict[str, Any], runner: Any, interrupted: bool, device: str) -> None:
    stages = report["stages"]
    report["iterations_total"] = runner.current_learning_iteration + 1
    report["wall_time_s_total"] = sum(s["wall_time_s"] for s in stages)
    report["complete"] = all(s["iterations_done"] >= s["iterations"] for s in stages)
    report["interrupted"] = interrupted
    report["device"] = device
    report["world_size"] = _world_size()
    report["last_iteration"] = _last_iteration_stats(runner)


def _last_iteration_stats(runner: Any) -> dict[str, float]:
    """rsl-rl's running means over the last 100 episodes (reward, episode length)."""
    logger = runner.logger
    out: dict[str, float] = {}
    for key, buf in getattr(logger, "step_buffers", {}).items():
        if buf:
            out[key.rsplit("/", 1)[-1]] = float(sum(buf) / len(buf))  # e.g. mean_reward
    lengths = getattr(logger, "length_buffer", [])
    if lengths:
        out["mean_episode_length"] = float(sum(lengths) / len(lengths))
    return out


def _stage_index(plan: dict[str, Any], name: str) -> int:
    names = [s["name"] for s in plan["stages"]]
    if name not in names:
        raise UserError(f"--stop-after {name!r}: no such stage; expected one of {names}")
    return names.index(name)


def _iteration_of(ckpt: Path) -> int:
    return int(ckpt.stem.rsplit("_", 1)[-1])


def _git(*args: str) -> str | None:
    """`git ARGS` in the package's source tree (None outside a git checkout)."""
    here = Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), *args], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def _rank() -> int:
    """This process's rank in a distributed run (torchrun sets RANK; 0 otherwise)."""
    return int(os.getenv("RANK", "0"))


def _world_size() -> int:
    return int(os.getenv("WORLD_SIZE", "1"))


def _barrier() -> None:
    if torch.distributed.is_available() and torch.distributed.is_initialized():
        torch.distributed.barrier()
