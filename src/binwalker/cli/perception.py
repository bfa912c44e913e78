"""Perception commands: `dataset perception`, `train detector`, `eval perception`,
`eval tag`, `bench perception`."""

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
    given,
    number,
    positive,
    print_result,
)

# the packaged detector (as perception.yolo.DEFAULT_DETECTOR_DIR, without loading onnxruntime)
DETECTOR_DIR = Path(__file__).resolve().parents[1] / "assets" / "detector"


def add_dataset(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser(
        "perception", help="render the YOLO-seg litter dataset (domain randomised)"
    )
    p.add_argument("--out", required=True, help="output folder (keep it outside git)")
    p.add_argument("--n-train", type=count(), default=2000)
    p.add_argument("--n-val", type=count(), default=200)
    p.add_argument("--width", type=number(32, 4096, integer=True), default=640)
    p.add_argument("--height", type=number(32, 4096, integer=True), default=480)
    p.add_argument("--seed", type=SEED, default=0)
    add_json(p)
    p.set_defaults(func=cmd_dataset)
    return p


def cmd_dataset(args: argparse.Namespace) -> int:
    from binwalker.perception.dataset import DatasetConfig
    from binwalker.viz.watched import dataset

    cfg = DatasetConfig(
        n_train=args.n_train,
        n_val=args.n_val,
        width=args.width,
        height=args.height,
        seed=args.seed,
    )
    print_result(dataset(args.out, cfg, views.outputs(args).bars), args.json)
    return 0


def add_train_detector(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser(
        "detector", help="train the YOLO-seg litter detector from scratch and export ONNX"
    )
    p.add_argument("--data", default=None, help="data.yaml of `binwalker dataset perception`")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--out", default=None, help="folder for onnx + report (default: WORK/export)"
    )
    where.add_argument(
        "--install",
        action="store_true",
        help="write into the package's detector folder (replaces the shipped detector)",
    )
    p.add_argument(
        "--trust-checkpoint",
        default=None,
        metavar="FILE",
        help="vouch for a .pt checkpoint not written by this machine's training (a pickle: "
        "it runs code when loaded), then exit",
    )
    p.add_argument("--work", default="runs/detector", help="ultralytics run folder (checkpoints)")
    p.add_argument("--epochs", type=count(10_000), default=30)
    p.add_argument(
        "--imgsz", type=number(32, 4096, integer=True), default=320, help="square size [px]"
    )
    p.add_argument(
        "--export-hw",
        type=number(32, 4096, integer=True),
        nargs=2,
        default=(256, 320),
        help="ONNX input height width",
    )
    p.add_argument("--batch", type=count(4096), default=16)
    p.add_argument("--workers", type=number(0, 64, integer=True), default=2)
    p.add_argument("--threads", type=JOBS, default=2, help="torch intra-op threads")
    p.add_argument(
        "--fraction", type=positive(1.0), default=1.0, help="share of the train split used"
    )
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--resume", action="store_true", help="continue WORK/train/weights/last.pt")
    p.add_argument(
        "--init-weights",
        default=None,
        help="fine-tune from this .pt (e.g. an earlier run's best.pt) instead of from scratch",
    )
    p.add_argument(
        "--export-only", action="store_true", help="validate + export WORK/train/weights/best.pt"
    )
    add_json(p)
    p.set_defaults(func=cmd_train_detector)
    return p


def cmd_train_detector(args: argparse.Namespace) -> int:
    from binwalker.perception.train import TrainConfig, train_detector

    if args.trust_checkpoint is not None:
        from binwalker.perception.checkpoints import trust_checkpoint

        if not Path(args.trust_checkpoint).is_file():
            return error(f"--trust-checkpoint {args.trust_checkpoint}: not found")
        digest = trust_checkpoint(args.trust_checkpoint)
        print(f"trusted {args.trust_checkpoint} (sha256 {digest})")
        return 0
    if args.data is None:
        return error("--data DATA.yaml is required (made by `binwalker dataset perception`)")
    out = DETECTOR_DIR if args.install else Path(args.out or Path(args.work) / "export")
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
            args.data, out, args.work, cfg, resume=args.resume, export_only=args.export_only
        )
    except FileNotFoundError as exc:
        return error(str(exc))
    print_result(report, args.json)
    return 0


def add_eval(commands: Commands, name: str, help_text: str) -> argparse.ArgumentParser:
    p = commands.add_parser(name, help=help_text)
    p.add_argument("--n", type=count(), default=200, help="frames")
    p.add_argument("--segmenter", choices=("yolo", "gt"), default="yolo")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--conf", type=number(0, 1), default=None, help="score threshold (yolo)")
    p.add_argument("--detector", default=None, help="detector folder (default: packaged)")
    add_json(p)
    views.add_out(p, "report.json, perception.png")
    p.set_defaults(func=cmd_eval)
    return p


def cmd_eval(args: argparse.Namespace) -> int:
    from binwalker.perception.evaluate import EvalConfig
    from binwalker.viz.watched import eval_perception

    cfg = EvalConfig(
        n=args.n,
        seed=args.seed,
        segmenter=args.segmenter,
        conf=args.conf,
        **given(args, ["clear_holes"]),  # lab eval-perception
    )
    try:
        result, files = eval_perception(
            cfg, args.detector, views.outputs(args, prefix="eval-perception")
        )
    except FileNotFoundError as exc:
        return error(str(exc))
    print_result(result, args.json)
    views.report_files(files, args.json)
    return 0


def add_eval_tag(commands: Commands, name: str, help_text: str) -> argparse.ArgumentParser:
    """`eval tag`: the station's tag seen by the simulated D435 (`perception.tag_eval`)."""
    p = commands.add_parser(name, help=help_text, description=help_text)
    p.add_argument("--per-cell", type=count(1000), default=8, help="draws per range x angle cell")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument(
        "--width",
        type=number(64, 1920, integer=True),
        default=None,
        help="image width [px] (default 640: the mission's tag frames)",
    )
    p.add_argument(
        "--height",
        type=number(48, 1080, integer=True),
        default=None,
        help="image height [px] (default 480)",
    )
    p.add_argument("--hide-tag", action="store_true", help="a box in front of the tag")
    p.add_argument("--no-mounted", action="store_true", help="skip the robot-mounted sweep")
    add_json(p)
    p.set_defaults(func=cmd_eval_tag)
    return p


def cmd_eval_tag(args: argparse.Namespace) -> int:
    from binwalker.perception.tag_eval import TagEvalConfig, evaluate_tags

    cfg = TagEvalConfig(
        per_cell=int(args.per_cell),
        seed=int(args.seed),
        width=int(args.width or TagEvalConfig.width),
        height=int(args.height or TagEvalConfig.height),
        occluder=bool(args.hide_tag),
    )
    print_result(evaluate_tags(cfg, mounted=not args.no_mounted), args.json)
    return 0


def add_bench(commands: Commands) -> argparse.ArgumentParser:
    p = commands.add_parser("perception", help="segment / pose / total ms per frame")
    p.add_argument("--n", type=count(), default=30, help="timed frames")
    p.add_argument("--seed", type=SEED, default=0)
    p.add_argument("--detector", default=None, help="detector folder (default: packaged)")
    add_json(p)
    p.set_defaults(func=cmd_bench)
    return p


def cmd_bench(args: argparse.Namespace) -> int:
    from binwalker.perception.evaluate import bench_perception

    try:
        result = bench_perception(args.n, args.seed, args.detector)
    except FileNotFoundError as exc:
        return error(str(exc))
    print_result(result, args.json)
    return 0
