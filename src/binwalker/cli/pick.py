"""`binwalker eval pick`: picking measured in the mission loop on generated single-item scenes
(`binwalker.mission.pick_eval`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from binwalker.cli.common import (
    JOBS,
    SEED,
    Commands,
    add_json,
    add_ray,
    check_ray,
    count,
    error,
    print_json,
)
from binwalker.cli.mission import add_state
from binwalker.world.litter import LITTER_TYPES
from binwalker.world.terrain import TERRAINS

SEGMENTERS = ("auto", "yolo", "gt")  # auto: YOLO when a detector is installed, else gt
DEFAULT_OUT = "runs/eval_pick"


def add_eval_pick(commands: Commands, name: str, help_text: str) -> argparse.ArgumentParser:
    p = commands.add_parser(name, help=help_text, description=help_text)
    add_json(p)
    p.add_argument(
        "--trials", type=count(10_000), default=40, help="trials per terrain and litter type"
    )
    p.add_argument("--terrain", choices=TERRAINS, default=None, help="one terrain (default: all)")
    p.add_argument("--type", choices=LITTER_TYPES, default=None, help="one type (default: all)")
    p.add_argument("--seed", type=SEED, default=0, help="first trial seed (trials: seed + k)")
    p.add_argument("--jobs", type=JOBS, default=1, help="trials run at a time, one process each")
    add_ray(p, "trials")
    p.add_argument("--segmenter", default="auto", choices=SEGMENTERS, help="perception segmenter")
    add_state(p)
    p.add_argument(
        "--out",
        default=DEFAULT_OUT,
        help="folder for report.json, trials.jsonl (each trial's record as it ends) and the "
        f"failed trials' scenarios (default {DEFAULT_OUT})",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="go on with the evaluation in --out: run only the trials its trials.jsonl lacks",
    )
    p.set_defaults(func=cmd_eval_pick)
    return p


def cmd_eval_pick(args: argparse.Namespace) -> int:
    from binwalker.mission.pick_eval import eval_pick, pick_table, write_outputs

    check_ray(args.ray)
    try:  # checked before any trial runs
        Path(args.out).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        return error(f"--out {args.out}: cannot create the folder ({exc.strerror})")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    result = eval_pick(
        trials=int(args.trials),
        terrains=TERRAINS if args.terrain is None else (args.terrain,),
        types=LITTER_TYPES if args.type is None else (args.type,),
        seed=int(args.seed),
        jobs=int(args.jobs),
        ray=args.ray,
        segmenter=args.segmenter,
        state=args.state,
        log_dir=args.out,
        resume=bool(args.resume),
    )
    try:
        files = write_outputs(result, args.out)
    except OSError as exc:
        return error(f"--out {args.out}: cannot write ({exc.strerror})")
    for f in result["failed_trials"]:
        print(f"failed: {f['scenario']} ({f['failure_detail']}): {f['replay']}", file=sys.stderr)
    if args.json:
        print_json(result)
    else:
        print(pick_table(result))
    print(f"written: {', '.join(str(p) for p in files)}", file=sys.stderr)
    return 0
