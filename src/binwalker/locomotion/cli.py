"""Locomotion subcommands: `train locomotion`, `export`, `eval locomotion`, `bench train`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import yaml


def _train(args: argparse.Namespace) -> int:
    from binwalker.locomotion.train import train

    report = train(
        Path(args.run_dir),
        args.iterations,
        terrain=args.terrain,
        num_envs=args.num_envs,
        resume=args.resume,
        seed=args.seed,
        init_from=Path(args.init_from) if args.init_from else None,
        reward_overrides=_parse_overrides(args.reward),
        entropy_coef=args.entropy_coef,
        contact_cone=args.contact_cone,
        update_threads=args.update_threads,
        init_std_scale=args.init_std_scale,
        env_overrides=_parse_dotted_overrides(args.env),
        start_level=args.start_level,
        critic_warmup=args.critic_warmup,
        ppo_overrides=_parse_dotted_overrides(args.ppo, "--ppo", "algorithm.desired_kl=0.002"),
        symmetry=args.symmetry,
        mirror_loss_coef=args.mirror_loss_coef,
    )
    print(json.dumps(report, indent=2) if args.json else f"trained: {report}")
    return 0


def _parse_overrides(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        try:
            out[key] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise SystemExit(f"error: --reward {item!r} must be TERM=WEIGHT, e.g. base_height=3")
    return out


def _parse_dotted_overrides(
    items: list[str], flag: str = "--env", example: str = "randomization.friction=[0.4,1.25]"
) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"error: {flag} {item!r} must be KEY=VALUE, e.g. {example}")
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise SystemExit(f"error: {flag} {item!r}: value is not YAML ({exc})") from None
    return out


def register(groups: dict[str, Any]) -> None:
    p = groups["train"].add_parser("locomotion", help="train the locomotion policy (PPO)")
    p.add_argument("--run-dir", default="runs/locomotion/flat", help="run folder")
    p.add_argument("--iterations", type=int, default=1500)
    p.add_argument("--terrain", choices=("flat", "rough"), default="flat")
    p.add_argument("--num-envs", type=int, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir")
    p.add_argument(
        "--init-from",
        default=None,
        help="checkpoint to start a new run from, or an exported policy folder (actor only, "
        "e.g. src/binwalker/assets/locomotion)",
    )
    p.add_argument(
        "--critic-warmup",
        type=int,
        default=50,
        help="with --init-from an exported policy: iterations in which only the new critic learns",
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
    p.add_argument(
        "--ppo",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a runner/PPO setting of a new run by dotted key, e.g. "
        "algorithm.desired_kl=0.002 or num_steps_per_env=48 (repeatable)",
    )
    p.add_argument(
        "--entropy-coef", type=float, default=None, help="PPO entropy coefficient of a new run"
    )
    p.add_argument(
        "--symmetry",
        choices=("log", "augment", "mirror-loss", "actor"),  # train.EXTENSION_MODES + actor
        default=None,
        help="left-right mirror symmetry of a new run: augment (mirrored samples in every PPO"
        " mini-batch), mirror-loss, log (only log the mirror loss), or actor (an actor"
        " symmetric by construction); default off",
    )
    p.add_argument(
        "--mirror-loss-coef", type=float, default=1.0, help="with --symmetry mirror-loss"
    )
    p.add_argument(
        "--contact-cone",
        choices=("elliptic", "pyramidal"),
        default=None,
        help="friction cone of a new run's training model (default: elliptic, as deployed)",
    )
    p.add_argument(
        "--update-threads",
        type=int,
        default=2,
        help="torch threads for the PPO update only (1 when other jobs share the cores)",
    )
    p.add_argument(
        "--init-std-scale",
        type=float,
        default=None,
        help="multiply the action noise std of the --init-from checkpoint (fine-tuning)",
    )
    p.add_argument(
        "--start-level",
        type=int,
        default=None,
        help="rough terrain: spread the robots over curriculum rows 0..N at the start "
        "(default: row 0, or on --resume the rows saved with the run)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_train)
    _register_more(groups)


def _export(args: argparse.Namespace) -> int:
    from binwalker.locomotion.export import export_policy
    from binwalker.locomotion.train import latest_checkpoint

    run_dir = Path(args.run_dir)
    ckpt = Path(args.checkpoint) if args.checkpoint else latest_checkpoint(run_dir)
    if ckpt is not None and not ckpt.is_file() and (run_dir / ckpt).is_file():
        ckpt = run_dir / ckpt  # a bare model_<it>.pt names a checkpoint of the run
    if ckpt is None or not ckpt.is_file():
        want = args.checkpoint or "model_*.pt"
        print(f"error: no checkpoint found (looked for {want} in {run_dir})")
        return 2
    try:
        info = export_policy(ckpt, run_dir, Path(args.out), symmetric=args.symmetric)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}")
        return 2
    print(json.dumps(info, indent=2))
    return 0


def _eval(args: argparse.Namespace) -> int:
    from binwalker.locomotion.evaluate import EvalConfig, evaluate, evaluate_seeds
    from binwalker.locomotion.policy import (
        DEFAULT_POLICY_DIR,
        WALKING_HIP_RISE_M,
        check_walking_hip_rise,
    )

    hip_rise = WALKING_HIP_RISE_M if args.walking_hip_rise is None else args.walking_hip_rise
    if args.no_pose_envelope and args.walking_hip_rise is not None:
        raise SystemExit("--walking-hip-rise and --no-pose-envelope exclude each other")
    try:  # before any worker starts: one bound, the policy's own
        check_walking_hip_rise(hip_rise)
    except ValueError as e:
        raise SystemExit(f"--walking-hip-rise: {e}") from None

    cfg = EvalConfig(
        terrain=args.terrain,
        episodes=args.episodes,
        episode_s=args.episode_s,
        push=args.push,
        push_jitter_s=args.push_jitter,
        pyramidal=args.pyramidal,
        contact_timeconst=args.contact_timeconst,
        leg_contact_timeconst=args.leg_contact_timeconst,
        symmetrize=args.symmetrize,
        pose_edge=args.pose_edge,
        walking_hip_rise=None if args.no_pose_envelope else hip_rise,
        fixed_vx=args.fixed_vx,
        fixed_wz=args.fixed_wz,
        step_height=args.step_height,
        spawn_spread=args.spawn_spread,
        seed=args.seed,
    )
    if cfg.terrain in ("rough", "steps") and cfg.fixed_vx is None:
        cfg.fixed_vx = 0.4 if cfg.terrain == "rough" else 0.35
    if not 0.0 <= cfg.step_height <= 0.2:
        raise SystemExit(f"--step-height {cfg.step_height} m: expected 0 to 0.2 m")
    policy_dir = Path(args.policy) if args.policy else DEFAULT_POLICY_DIR
    if args.seeds:
        result = evaluate_seeds(cfg, args.seeds, policy_dir, jobs=args.jobs)
    else:
        result = evaluate(cfg, policy_dir)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    from binwalker.locomotion.bench import bench_train

    result = bench_train(
        num_envs=args.num_envs, iterations=args.iterations, update_threads=args.update_threads
    )
    print(json.dumps(result, indent=2) if args.json else result)
    return 0


def _register_more(groups: dict[str, Any]) -> None:
    p = groups["bench"].add_parser("train", help="training env steps/s vs the physics bound")
    p.add_argument("--num-envs", type=int, default=512)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument(
        "--update-threads",
        type=int,
        default=2,
        help="torch threads for the PPO update only (1 when other jobs share the cores)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_bench)

    p = groups["top"].add_parser(
        "export", help="export a locomotion checkpoint to ONNX/TorchScript"
    )
    p.add_argument("--run-dir", default="runs/locomotion/flat")
    p.add_argument(
        "--checkpoint", default=None, help="model_<it>.pt in --run-dir, or a path (default: newest)"
    )
    p.add_argument("--out", default="src/binwalker/assets/locomotion")
    form = p.add_mutually_exclusive_group()
    form.add_argument(
        "--symmetric",
        dest="symmetric",
        action="store_const",
        const=True,
        default=None,
        help="export the actor's left-right symmetric part (the mean of its action and the"
        " mirrored action for the mirrored observation), as --symmetrize acts",
    )
    form.add_argument(
        "--plain",
        dest="symmetric",
        action="store_const",
        const=False,
        help="export the plain network f of a symmetric actor (from a --symmetry actor run)",
    )
    p.set_defaults(func=_export)

    p = groups["eval"].add_parser("locomotion", help="evaluate the policy (500 Hz sim-to-sim)")
    p.add_argument(
        "--terrain",
        choices=("flat", "rough", "steps"),
        default="flat",
        help="steps: concentric rings of steps (--step-height) round the start",
    )
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--episode-s", type=float, default=20.0)
    p.add_argument("--push", type=float, default=0.0, help="push magnitude [m/s]")
    p.add_argument(
        "--push-jitter",
        type=float,
        default=2.0,
        help="[s] each push (every 10 s from 5 s) lands up to this much later, uniform at random;"
        " 0: all at one gait phase (5 and 15 s are whole trot cycles)",
    )
    p.add_argument(
        "--fixed-vx",
        type=float,
        default=None,
        help="walk at this speed with random heading (default 0.4 on rough, 0.35 on steps)",
    )
    p.add_argument(
        "--fixed-wz",
        type=float,
        default=0.0,
        help="with a fixed speed: turn at this rate [rad/s], random sign (arcs)",
    )
    p.add_argument("--step-height", type=float, default=0.05, help="steps terrain [m]")
    p.add_argument(
        "--spawn-spread",
        type=float,
        default=0.0,
        help="start episodes anywhere within this many metres of the origin (rough ground)",
    )
    p.add_argument("--policy", default=None, help="policy folder (default: shipped)")
    p.add_argument(
        "--pyramidal",
        action="store_true",
        help="diagnostic: deployment model with the training contact model",
    )
    p.add_argument(
        "--contact-timeconst",
        type=float,
        default=None,
        help="diagnostic: every geom's contact time constant [s] (default: the model's, 0.02;"
        " smaller is stiffer ground)",
    )
    p.add_argument(
        "--leg-contact-timeconst",
        type=float,
        default=None,
        help="the robot's leg contact time constant [s] (default: the deployed robot's); to"
        " score a policy on a robot it was not trained for",
    )
    p.add_argument(
        "--symmetrize",
        action="store_true",
        help="act with the policy's left-right symmetric part: the mean of its action and the"
        " mirrored action for the mirrored observation",
    )
    p.add_argument(
        "--pose-edge",
        action="store_true",
        help="stress test: every height / pitch command at the raised corners of the pose range"
        " (top quarter of the height range, outer quarter of the pitch range), where the legs"
        " near full stretch",
    )
    p.add_argument(
        "--walking-hip-rise",
        type=float,
        default=None,
        help="the policy's pose envelope: while walking, lower the height command so the highest"
        " hip rises at most this far above nominal [m] (default: policy.WALKING_HIP_RISE_M,"
        " 0.05)",
    )
    p.add_argument(
        "--no-pose-envelope",
        action="store_true",
        help="give the policy every command as drawn (the raw policy)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        help="run each of these seeds instead of --seed: falls summed, RMSE pooled (e.g. 0 1 2 3)",
    )
    p.add_argument("--jobs", type=int, default=1, help="with --seeds: processes at a time")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_eval)

    p = groups["eval"].add_parser(
        "locomotion-batch",
        help="diagnostic: the policy in the batched training env (many robots, any contact model)",
    )
    p.add_argument(
        "--policy",
        action="append",
        default=None,
        metavar="PATH",
        help="policy folder, or a run checkpoint (runs/.../model_<it>.pt, exported on the fly); "
        "repeat to score several under the same conditions (default: shipped)",
    )
    p.add_argument(
        "--conditions-of",
        default=None,
        metavar="DIR",
        help="take the command ranges and randomization from this policy folder's config "
        "(e.g. src/binwalker/assets/locomotion) instead of the evaluated policy's",
    )
    p.add_argument("--contact-cone", choices=("elliptic", "pyramidal"), default="elliptic")
    p.add_argument("--impratio", type=float, default=10.0)
    p.add_argument("--physics-dt", type=float, default=0.002, help="[s]")
    p.add_argument("--robots", type=int, default=256)
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--arm",
        choices=("random", "rest", "reach", "clear"),
        default="random",
        help="arm pose of every robot: uniform inside the limits, at rest, uniform among the"
        " far-reaching poses (arm centre of mass >= randomization.arm_reach_min_m from the"
        " trunk), or uniform among the poses clear of the robot itself (the deployment draw)",
    )
    p.add_argument(
        "--command-scale", type=float, default=1.0, help="shrink the velocity command ranges"
    )
    p.add_argument(
        "--friction", type=float, default=None, help="one ground friction (default: the range)"
    )
    p.add_argument(
        "--obs-noise",
        type=float,
        default=None,
        metavar="SCALE",
        help="observation noise scale (default: the config's randomization.obs_noise; 0 gives"
        " the deployment robot's noise-free observations)",
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_eval_batch)


def _eval_batch(args: argparse.Namespace) -> int:
    from binwalker.locomotion.batch_eval import score_policies
    from binwalker.locomotion.policy import DEFAULT_POLICY_DIR

    policies = [Path(p) for p in args.policy] if args.policy else [DEFAULT_POLICY_DIR]
    try:
        results = score_policies(
            policies,
            contact_cone=args.contact_cone,
            impratio=args.impratio,
            physics_dt=args.physics_dt,
            robots=args.robots,
            seconds=args.seconds,
            seed=args.seed,
            arm=args.arm,
            command_scale=args.command_scale,
            friction=args.friction,
            conditions_of=Path(args.conditions_of) if args.conditions_of else None,
            obs_noise=args.obs_noise,
        )
    except (FileNotFoundError, ValueError, KeyError) as exc:
        print(f"error: {exc}")
        return 2
    if args.json:  # one policy: its result; several: {"results": [...]} in the given order
        out = results[0] if len(results) == 1 else {"results": results}
        print(json.dumps(out, indent=2))
        return 0
    for r in results:
        rmse = " ".join(f"{k} {v:.3f}" for k, v in r["rmse"].items())
        clear = " ".join(
            f"{k} {v:.3f}" if v is not None else f"{k} -"
            for k, v in r["rmse_clear_of_falls"].items()
        )
        name = r.get("checkpoint", r["policy_dir"])
        print(
            f"{name}: falls {r['falls']}/{r['robots']}, RMSE {rmse}; "
            f"clear of falls ({r['fall_lead_s']:g} s before each left out) {clear}"
        )
    return 0
