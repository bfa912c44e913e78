"""Locomotion commands: `train locomotion`, `export`, `eval locomotion`, `bench train`.

Each `add_*` adds the flags a user needs; `binwalker lab` adds the research ones to the same
commands (`cli.lab`), and the handlers pass on whichever the parser defines."""

from __future__ import annotations

import argparse
from pathlib import Path

from binwalker.cli import views
from binwalker.cli.common import (
    JOBS,
    SEED,
    Commands,
    add_json,
    count,
    error,
    fields_of,
    given,
    number,
    parse_settings,
    parse_weights,
    positive,
    print_json,
    print_result,
)
from binwalker.estimation.onboard import STATE_SOURCES

# keyword arguments of `locomotion.train.train` that only `binwalker lab train-locomotion` sets
LAB_TRAIN_OPTIONS = (
    "critic_warmup",
    "entropy_coef",
    "symmetry",
    "mirror_loss_coef",
    "contact_cone",
    "init_std_scale",
    "start_level",
)


def add_train(commands: Commands, name: str, help_text: str) -> argparse.ArgumentParser:
    """`binwalker train locomotion`: a registered task or recipe from scratch, or --resume."""
    p = commands.add_parser(
        name,
        help=help_text,
        description="Train a registered task or recipe (locomotion.tasks) from scratch, or "
        "resume a run; --list shows the registry.",
    )
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--task", default=None, help="train this task alone (see --list)")
    what.add_argument("--recipe", default=None, help="train this recipe's stages (see --list)")
    what.add_argument("--resume", default=None, metavar="DIR", help="continue the run in DIR")
    what.add_argument("--list", action="store_true", help="print the tasks and recipes")
    p.add_argument(
        "--run-dir", default=None, help="folder of a new run (default: runs/locomotion/NAME)"
    )
    p.add_argument("--seed", type=SEED, default=0)
    n = p.add_mutually_exclusive_group()
    n.add_argument("--iterations", type=count(), default=None, help="PPO iterations of every stage")
    n.add_argument(
        "--iterations-scale",
        type=positive(100),
        default=None,
        help="multiply every stage's iterations (at least 1 each), e.g. 0.01 for a quick try",
    )
    p.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an env setting of every stage by dotted key, e.g. commands.turn_fraction=0.25"
        " (repeatable)",
    )
    p.add_argument(
        "--reward",
        action="append",
        default=[],
        metavar="TERM=WEIGHT",
        help="a reward weight of every stage (repeatable)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any key of the resolved config, e.g. curriculum.action_std_max=0.4 or "
        "deployment.walking_hip_rise=0.04 (repeatable)",
    )
    p.add_argument("--stop-after", default=None, metavar="STAGE", help="stop after this stage")
    add_backend(p)
    p.add_argument(
        "--device",
        default="cpu",
        help="the networks' device: cpu, cuda (cuda:LOCAL_RANK under torchrun) or cuda:N",
    )
    add_update_threads(p)
    add_json(p)
    views.add_no_plots(p)
    p.set_defaults(func=cmd_train)
    return p


def cmd_train(args: argparse.Namespace) -> int:
    import shlex

    from binwalker.locomotion import staged, tasks
    from binwalker.viz.watched import watch_training

    if args.list:
        if args.json:
            print_json(tasks.registry())
        else:
            print(tasks.format_registry())
        return 0
    overrides = {f"env.{k}": v for k, v in parse_settings(args.env).items()}
    overrides.update({f"env.rewards.{k}": v for k, v in parse_weights(args.reward).items()})
    overrides.update(parse_settings(args.set, "--set", "env.commands.turn_fraction=0.25"))
    if args.backend is not None:
        overrides["env.backend"] = args.backend
    command = "binwalker " + shlex.join(getattr(args, "argv", []))
    start = staged.StartRequest(
        task=args.task,
        recipe=args.recipe,
        resume=Path(args.resume) if args.resume else None,
        run_dir=Path(args.run_dir) if args.run_dir else None,
        seed=args.seed,
        overrides=overrides,
        iterations=args.iterations,
        iterations_scale=args.iterations_scale,
    )
    session = staged.Session(
        command=command,
        update_threads=args.update_threads,
        device=staged.resolve_device(args.device),
        stop_after=args.stop_after,
    )
    run = staged.prepare(start, session)
    report, files = watch_training(
        run.run_dir, run.iterations_left, views.outputs(args), args.json, run.train
    )
    if args.json:
        print_json(report)
    else:
        print(staged.summary(report, run.run_dir))
    views.report_files(files, args.json)
    return 1 if report["interrupted"] else 0


def add_train_run(commands: Commands, name: str, help_text: str) -> argparse.ArgumentParser:
    """One training run with its flags (`binwalker lab train-locomotion`): from scratch, from a
    checkpoint or from an exported policy."""
    p = commands.add_parser(name, help=help_text)
    p.add_argument("--run-dir", default="runs/locomotion/flat", help="run folder")
    p.add_argument("--iterations", type=count(), default=1500)
    p.add_argument("--terrain", choices=("flat", "rough"), default="flat")
    p.add_argument("--num-envs", type=count(65536), default=None)
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    p.add_argument(
        "--init-from",
        default=None,
        help="checkpoint to start a new run from, or an exported policy folder (actor only, "
        "e.g. src/binwalker/assets/locomotion)",
    )
    p.add_argument(
        "--reward",
        action="append",
        default=[],
        metavar="TERM=WEIGHT",
        help="override a reward weight of a new run (repeatable)",
    )
    p.add_argument(
        "--env",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override an env setting of a new run by dotted key, e.g. "
        "commands.turn_fraction=0.25 (repeatable)",
    )
    add_update_threads(p)
    add_json(p)
    views.add_no_plots(p)
    p.set_defaults(func=cmd_train_run)
    return p


def cmd_train_run(args: argparse.Namespace) -> int:
    from binwalker.viz.watched import train_locomotion

    options = {
        "reward_overrides": parse_weights(args.reward),
        "env_overrides": parse_settings(args.env),
    }
    if hasattr(args, "ppo"):  # lab train-locomotion
        options["ppo_overrides"] = parse_settings(args.ppo, "--ppo", "algorithm.desired_kl=0.002")
    options.update(given(args, LAB_TRAIN_OPTIONS))
    report, files = train_locomotion(
        Path(args.run_dir),
        args.iterations,
        views.outputs(args),
        args.json,
        terrain=args.terrain,
        num_envs=args.num_envs,
        resume=args.resume,
        seed=args.seed,
        init_from=Path(args.init_from) if args.init_from else None,
        update_threads=args.update_threads,
        **options,
    )
    if args.json:
        print_json(report)
    else:
        print(f"trained: {report}")
    views.report_files(files, args.json)
    return 0


def add_export(commands: Commands, name: str, help_text: str) -> argparse.ArgumentParser:
    p = commands.add_parser(name, help=help_text)
    p.add_argument("--run-dir", default="runs/locomotion/flat")
    p.add_argument(
        "--checkpoint", default=None, help="model_<it>.pt in --run-dir, or a path (default: newest)"
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--out", default=None, help="output folder (default: runs/export)")
    where.add_argument(
        "--install",
        action="store_true",
        help="write into the package's shipped policy folder (replaces the shipped policy)",
    )
    p.set_defaults(func=cmd_export)
    return p


def cmd_export(args: argparse.Namespace) -> int:
    from binwalker.locomotion.checkpoints import find_checkpoint
    from binwalker.locomotion.export import export_policy
    from binwalker.locomotion.policy import DEFAULT_POLICY_DIR

    run_dir = Path(args.run_dir)
    out = DEFAULT_POLICY_DIR if args.install else Path(args.out or "runs/export")
    try:
        ckpt = find_checkpoint(run_dir, args.checkpoint)
        info = export_policy(ckpt, run_dir, out, **given(args, ["symmetric"]))
    except (FileNotFoundError, ValueError, KeyError) as exc:
        return error(str(exc))
    print_json(info)
    return 0


def add_eval(commands: Commands, name: str, help_text: str) -> argparse.ArgumentParser:
    """The standard protocol's flags (`locomotion.protocol.EvalProtocol`)."""
    p = commands.add_parser(name, help=help_text)
    p.add_argument(
        "--terrain",
        choices=("flat", "rough", "steps"),
        default="flat",
        help="steps: concentric rings of steps (--step-height) round the start",
    )
    p.add_argument("--episodes", type=count(), default=50)
    p.add_argument("--episode-s", type=positive(3600), default=20.0)
    p.add_argument("--push", type=number(0, 5), default=0.0, help="push magnitude [m/s]")
    p.add_argument("--step-height", type=number(0, 0.5), default=0.05, help="steps terrain [m]")
    p.add_argument("--policy", default=None, help="policy folder (default: shipped)")
    p.add_argument(
        "--state",
        choices=STATE_SOURCES,
        default="truth",
        help="what the policy observes: the robot's sensors and state estimator, or the "
        "simulator's truth (default; falls and tracking are measured on the truth either way)",
    )
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        help="run each of these seeds instead of --seed: falls summed, RMSE pooled (e.g. 0 1 2 3)",
    )
    p.add_argument("--jobs", type=JOBS, default=1, help="with --seeds: processes at a time")
    add_json(p)
    views.add_out(p, "report.json, tracking.png (seeds.png with --seeds)")
    p.set_defaults(func=cmd_eval)
    return p


def cmd_eval(args: argparse.Namespace) -> int:
    from binwalker.locomotion.protocol import EvalProtocol, eval_config
    from binwalker.viz.watched import eval_locomotion

    protocol = EvalProtocol(**fields_of(EvalProtocol, args))
    eval_config(protocol)  # a bad request (ProtocolError) stops before any episode runs
    result, files = eval_locomotion(protocol, views.outputs(args, prefix="eval-locomotion"))
    print_result(result, args.json)
    views.report_files(files, args.json)
    return 0


def add_update_threads(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--update-threads",
        type=JOBS,
        default=2,
        help="torch threads for the PPO update only (1 when other jobs share the cores)",
    )


def add_bench_train(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser("train", help="training env steps/s vs the physics bound")
    p.add_argument("--num-envs", type=count(65536), default=512)
    p.add_argument("--iterations", type=count(), default=5)
    add_backend(p)
    add_update_threads(p)
    add_json(p)
    p.set_defaults(func=cmd_bench_train)
    return p


def add_backend(p: argparse.ArgumentParser) -> None:
    from binwalker.locomotion.warp_backend import BACKENDS

    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="physics: rollout (mujoco.rollout on CPU threads, the default) or warp (MuJoCo"
        " Warp: a GPU when there is one, else the CPU; --env warp_device=cpu|cuda:N)",
    )


def cmd_bench_train(args: argparse.Namespace) -> int:
    from binwalker.locomotion.bench import bench_train

    result = bench_train(
        num_envs=args.num_envs,
        iterations=args.iterations,
        update_threads=args.update_threads,
        backend=args.backend or "rollout",
    )
    if args.json:
        print_json(result)
    else:
        print(result)
    return 0
