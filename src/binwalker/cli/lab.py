"""`binwalker lab`: the research diagnostics (docs/lab.md).

A lab command is a user command with its research flags (`binwalker eval locomotion` ->
`binwalker lab eval-locomotion`: its words joined by hyphens; the research flags are listed
under "research flags" in its help), or a diagnostic of its own (`lab eval-locomotion-batch`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from binwalker.cli import locomotion, manipulation, perception
from binwalker.cli.common import Commands, add_group, add_json, print_json

RESEARCH = "research flags"


def register(commands: Commands) -> None:
    lab = add_group(
        commands,
        "lab",
        "research diagnostics: commands with their research flags (docs/lab.md)",
        "Research diagnostics (docs/lab.md). Each `lab A-B` command is `binwalker A B` with its "
        "research flags; eval-locomotion-batch has no user counterpart.",
    )
    _add_eval_locomotion(lab)
    _add_eval_locomotion_batch(lab)
    _add_train_locomotion(lab)
    _add_export(lab)
    p = perception.add_eval(
        lab, "eval-perception", "eval perception + holes in the depth of clear bottles"
    )
    p.add_argument_group(RESEARCH).add_argument(
        "--clear-holes", action="store_true", help="holes + bias on clear bottles"
    )
    for name, add, what in (
        ("eval-grasp", manipulation.add_eval_grasp, "eval grasp"),
        ("bench-ik", manipulation.add_bench_ik, "bench ik"),
    ):
        p = add(lab, name, f"{what} + a what-if cabinet position")
        p.add_argument_group(RESEARCH).add_argument(
            "--cabinet-x",
            type=float,
            default=None,
            help="what-if cabinet x [m]: the cabinet's bottom centre at this base x instead of "
            "the committed robot.cabinet.CABINET_POS_BASE (reported as cabinet_pos_base)",
        )


def _add_train_locomotion(lab: Commands) -> None:
    p = locomotion.add_train_run(
        lab,
        "train-locomotion",
        "one training run (from scratch, a checkpoint or an export) + PPO, symmetry, curriculum",
    )
    g = p.add_argument_group(RESEARCH)
    g.add_argument(
        "--critic-warmup",
        type=int,
        default=50,
        help="with --init-from an exported policy: iterations in which only the new critic learns",
    )
    g.add_argument(
        "--ppo",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a runner/PPO setting of a new run by dotted key, e.g. "
        "algorithm.desired_kl=0.002 or num_steps_per_env=48 (repeatable)",
    )
    g.add_argument(
        "--entropy-coef", type=float, default=None, help="PPO entropy coefficient of a new run"
    )
    g.add_argument(
        "--symmetry",
        choices=("log", "augment", "mirror-loss", "actor"),  # train.EXTENSION_MODES + actor
        default=None,
        help="left-right mirror symmetry of a new run: augment (mirrored samples in every PPO"
        " mini-batch), mirror-loss, log (only log the mirror loss), or actor (an actor"
        " symmetric by construction); default off",
    )
    g.add_argument(
        "--mirror-loss-coef", type=float, default=1.0, help="with --symmetry mirror-loss"
    )
    g.add_argument(
        "--contact-cone",
        choices=("elliptic", "pyramidal"),
        default=None,
        help="friction cone of a new run's training model (default: elliptic, as deployed)",
    )
    g.add_argument(
        "--init-std-scale",
        type=float,
        default=None,
        help="multiply the action noise std of the --init-from checkpoint (fine-tuning)",
    )
    g.add_argument(
        "--start-level",
        type=int,
        default=None,
        help="rough terrain: spread the robots over curriculum rows 0..N at the start "
        "(default: row 0, or on --resume the rows saved with the run)",
    )


def _add_export(lab: Commands) -> None:
    p = locomotion.add_export(lab, "export", "export + the symmetric-part and plain-net forms")
    form = p.add_argument_group(RESEARCH).add_mutually_exclusive_group()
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


def _add_eval_locomotion(lab: Commands) -> None:
    p = locomotion.add_eval(
        lab,
        "eval-locomotion",
        "eval locomotion + contact, command, policy diagnostics",
    )
    g = p.add_argument_group(RESEARCH)
    g.add_argument(
        "--push-jitter",
        type=float,
        default=2.0,
        help="[s] each push (every 10 s from 5 s) lands up to this much later, uniform at random;"
        " 0: all at one gait phase (5 and 15 s are whole trot cycles)",
    )
    g.add_argument(
        "--fixed-vx",
        type=float,
        default=None,
        help="walk at this speed with random heading (default 0.4 on rough, 0.35 on steps)",
    )
    g.add_argument(
        "--fixed-wz",
        type=float,
        default=0.0,
        help="with a fixed speed: turn at this rate [rad/s], random sign (arcs)",
    )
    g.add_argument(
        "--spawn-spread",
        type=float,
        default=0.0,
        help="start episodes anywhere within this many metres of the origin (rough ground)",
    )
    _add_contact_diagnostics(g)
    _add_policy_diagnostics(g)


def _add_contact_diagnostics(g: argparse._ArgumentGroup) -> None:
    g.add_argument(
        "--pyramidal",
        action="store_true",
        help="diagnostic: deployment model with the training contact model",
    )
    g.add_argument(
        "--contact-timeconst",
        type=float,
        default=None,
        help="diagnostic: every geom's contact time constant [s] (default: the model's, 0.02;"
        " smaller is stiffer ground)",
    )
    g.add_argument(
        "--leg-contact-timeconst",
        type=float,
        default=None,
        help="the robot's leg contact time constant [s] (default: the deployed robot's); to"
        " score a policy on a robot it was not trained for",
    )


def _add_policy_diagnostics(g: argparse._ArgumentGroup) -> None:
    g.add_argument(
        "--symmetrize",
        action="store_true",
        help="act with the policy's left-right symmetric part: the mean of its action and the"
        " mirrored action for the mirrored observation",
    )
    g.add_argument(
        "--pose-edge",
        action="store_true",
        help="stress test: every height / pitch command at the raised corners of the pose range"
        " (top quarter of the height range, outer quarter of the pitch range), where the legs"
        " near full stretch",
    )
    g.add_argument(
        "--walking-hip-rise",
        type=float,
        default=None,
        help="the policy's pose envelope: while walking, lower the height command so the highest"
        " hip rises at most this far above nominal [m] (default: policy.WALKING_HIP_RISE_M,"
        " 0.05)",
    )
    g.add_argument(
        "--no-pose-envelope",
        action="store_true",
        help="give the policy every command as drawn (the raw policy)",
    )


def _add_eval_locomotion_batch(lab: Commands) -> None:
    p = lab.add_parser(
        "eval-locomotion-batch",
        help="the policy in the batched training env, many robots",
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
    add_json(p)
    p.set_defaults(func=cmd_eval_locomotion_batch)


def cmd_eval_locomotion_batch(args: argparse.Namespace) -> int:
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
        print_json(results[0] if len(results) == 1 else {"results": results})
        return 0
    for r in results:
        print(_batch_line(r))
    return 0


def _batch_line(r: dict) -> str:
    """One scored policy in a line: falls, RMSE, and RMSE clear of the falls."""
    rmse = " ".join(f"{k} {v:.3f}" for k, v in r["rmse"].items())
    clear = " ".join(
        f"{k} {v:.3f}" if v is not None else f"{k} -" for k, v in r["rmse_clear_of_falls"].items()
    )
    name = r.get("checkpoint", r["policy_dir"])
    return (
        f"{name}: falls {r['falls']}/{r['robots']}, RMSE {rmse}; "
        f"clear of falls ({r['fall_lead_s']:g} s before each left out) {clear}"
    )
