"""Perception subcommands: dataset generation, detector training, evaluation, benchmark.

binwalker dataset perception --out DIR [--n-train N --n-val N]
binwalker train detector --data DIR/data.yaml [--epochs E --imgsz S]
binwalker eval perception --json [--n N] [--segmenter yolo|gt]
binwalker bench perception --json
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def _print(result: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(result, indent=2))
        return
    for key, value in result.items():
        print(f"{key}: {value}")


def cmd_dataset(args: argparse.Namespace) -> int:
    from binwalker.perception.dataset import DatasetConfig, generate_dataset

    if args.n_train < 1 or args.n_val < 1:
        print("error: --n-train and --n-val must be >= 1", file=sys.stderr)
        return 2
    cfg = DatasetConfig(
        n_train=args.n_train,
        n_val=args.n_val,
        width=args.width,
        height=args.height,
        seed=args.seed,
    )
    _print(generate_dataset(args.out, cfg), args.json)
    return 0


def cmd_train_detector(args: argparse.Namespace) -> int:
    from binwalker.perception.train import TrainConfig, train_detector

    cfg = TrainConfig(
        epochs=args.epochs,
        imgsz=args.imgsz,
        batch=args.batch,
        workers=args.workers,
        threads=args.threads,
        fraction=args.fraction,
        seed=args.seed,
        export_hw=tuple(args.export_hw),
        init_weights=args.init_weights or "",
    )
    try:
        report = train_detector(
            args.data, args.out, args.work, cfg, resume=args.resume, export_only=args.export_only
        )
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _print(report, args.json)
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from binwalker.perception.evaluate import EvalConfig, evaluate_perception

    if args.n < 1:
        print("error: --n must be >= 1", file=sys.stderr)
        return 2
    cfg = EvalConfig(
        n=args.n,
        seed=args.seed,
        segmenter=args.segmenter,
        clear_holes=args.clear_holes,
        conf=args.conf,
    )
    try:
        result = evaluate_perception(cfg, args.detector)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _print(result, args.json)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    from binwalker.perception.evaluate import bench_perception

    try:
        result = bench_perception(args.n, args.seed, args.detector)
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    _print(result, args.json)
    return 0


def _default_asset_dir() -> str:
    from pathlib import Path

    return str(Path(__file__).resolve().parents[1] / "assets" / "detector")


def register(groups: dict[str, Any]) -> None:
    if "dataset" not in groups:  # a top-level group, shared with other subsystems via `groups`
        g = groups["top"].add_parser("dataset", help="generate a synthetic dataset")
        groups["dataset"] = g.add_subparsers(dest="dataset_what", required=True)
    p = groups["dataset"].add_parser(
        "perception", help="render the YOLO-seg litter dataset (domain randomised)"
    )
    p.add_argument("--out", required=True, help="output folder (keep it outside git)")
    p.add_argument("--n-train", type=int, default=2000)
    p.add_argument("--n-val", type=int, default=200)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_dataset)

    p = groups["train"].add_parser(
        "detector", help="train the YOLO-seg litter detector from scratch and export ONNX"
    )
    p.add_argument("--data", required=True, help="data.yaml of `binwalker dataset perception`")
    p.add_argument("--out", default=str(_default_asset_dir()), help="folder for onnx + report")
    p.add_argument("--work", default="runs/detector", help="ultralytics run folder (checkpoints)")
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--imgsz", type=int, default=320, help="square training size [px]")
    p.add_argument(
        "--export-hw", type=int, nargs=2, default=(256, 320), help="ONNX input height width"
    )
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--threads", type=int, default=2, help="torch intra-op threads")
    p.add_argument("--fraction", type=float, default=1.0, help="share of the train split used")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resume", action="store_true", help="continue WORK/train/weights/last.pt")
    p.add_argument(
        "--init-weights",
        default=None,
        help="fine-tune from this .pt (e.g. an earlier run's best.pt) instead of from scratch",
    )
    p.add_argument(
        "--export-only", action="store_true", help="validate + export WORK/train/weights/best.pt"
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_train_detector)

    p = groups["eval"].add_parser(
        "perception", help="recall, precision, position and axis errors on random scenes"
    )
    p.add_argument("--n", type=int, default=200, help="frames")
    p.add_argument("--segmenter", choices=("yolo", "gt"), default="yolo")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--clear-holes", action="store_true", help="holes + bias on clear bottles")
    p.add_argument("--conf", type=float, default=None, help="score threshold (yolo)")
    p.add_argument("--detector", default=None, help="detector folder (default: packaged)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eval)

    p = groups["bench"].add_parser("perception", help="segment / pose / total ms per frame")
    p.add_argument("--n", type=int, default=30, help="timed frames")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--detector", default=None, help="detector folder (default: packaged)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)
