"""CLI: `binwalker bench ik --json` and `binwalker eval grasp --json [--trials N]`.

`--cabinet-x X` (both) rebuilds everything with the cabinet's bottom centre at base x = X [m]
instead of the committed `binwalker.robot.cabinet.CABINET_POS_BASE`: a what-if for the robot
geometry, reported in the output as `cabinet_pos_base`.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

import numpy as np


def _set_cabinet(x: float | None) -> None:
    if x is None:
        return
    from binwalker.robot import cabinet

    pos = np.array(cabinet.CABINET_POS_BASE, float)
    pos[0] = x
    cabinet.CABINET_POS_BASE = pos


def _print(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(result, indent=2))
    else:
        for k, v in result.items():
            print(f"{k}: {v}")


def cmd_bench_ik(args: argparse.Namespace) -> int:
    from binwalker.manipulation.evaluation import bench_ik

    if not 0.005 <= args.step <= 0.3:
        print(f"error: --step {args.step} m out of range; expected 0.005..0.3", flush=True)
        return 2
    _set_cabinet(args.cabinet_x)
    _print(bench_ik(step_xy=args.step, n_yaw=args.yaws), args.json)
    return 0


def cmd_eval_grasp(args: argparse.Namespace) -> int:
    from binwalker.manipulation.evaluation import eval_grasp

    if args.trials < 1:
        print(f"error: --trials must be >= 1, got {args.trials}", flush=True)
        return 2
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    _set_cabinet(args.cabinet_x)
    _print(eval_grasp(args.trials, seed=args.seed, unload_trials=args.unload_trials), args.json)
    return 0


def register(groups: dict) -> None:
    """Add `bench ik` and `eval grasp` to the CLI groups."""
    p = groups["bench"].add_parser("ik", help="mink IK speed and ground reach with/without base")
    p.add_argument("--json", action="store_true")
    p.add_argument("--step", type=float, default=0.05, help="grid step in x and y [m]")
    p.add_argument("--yaws", type=int, default=8, help="item yaws over [0, pi)")
    p.add_argument("--cabinet-x", type=float, default=None, help="what-if cabinet x [m]")
    p.set_defaults(func=cmd_bench_ik)

    p = groups["eval"].add_parser("grasp", help="real grasps, loading and unloading in sim")
    p.add_argument("--json", action="store_true")
    p.add_argument("--trials", type=int, default=40, help="random reachable poses per item type")
    p.add_argument("--unload-trials", type=int, default=None, help="default: --trials")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cabinet-x", type=float, default=None, help="what-if cabinet x [m]")
    p.set_defaults(func=cmd_eval_grasp)
