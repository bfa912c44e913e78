"""The long measuring commands with their progress bars and plots: `eval locomotion`,
`eval perception`, `eval grasp`, `dataset perception` and `train locomotion`.

Each runs the library function unchanged, watching it through the callbacks it offers (they
only read), and writes its report and plots into a run folder when `Outputs.folder` is set
(the training run folder always gets its plot).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from binwalker.mission.outputs import Outputs, write_json
from binwalker.viz import progress as pg
from binwalker.viz.eval_plots import CHANNELS

TRACED_EPISODES = 3  # episodes whose commands and measurements the tracking plot shows


class EpisodeMonitor:
    """`locomotion.evaluate.evaluate`'s monitor: a bar over the episodes (falls so far) and
    the command and measured velocity, height offset and pitch of the first `keep`."""

    def __init__(self, episodes: int, bar: bool, keep: int = TRACED_EPISODES) -> None:
        self.keep, self.falls = keep, 0
        self.traces: dict[int, dict[str, Any]] = {}
        self.bar = pg.bar(episodes, "episodes", bar, unit="ep")

    def step(self, episode: int, t: float, cmd: Any, errors: dict[str, float]) -> None:
        if episode >= self.keep:
            return
        tr = self.traces.setdefault(
            episode,
            {
                "episode": episode,
                "t": [],
                "command": {k: [] for k, _ in CHANNELS},
                "measured": {k: [] for k, _ in CHANNELS},
                "fell": False,
            },
        )
        tr["t"].append(t)
        for key, _ in CHANNELS:
            c = float(getattr(cmd, key))
            tr["command"][key].append(c)
            tr["measured"][key].append(c + float(errors[key]))

    def episode_done(self, episode: int, fell: bool) -> None:
        self.falls += int(fell)
        if episode in self.traces:
            self.traces[episode]["fell"] = fell
        self.bar.set_postfix_str(f"falls {self.falls}", refresh=False)
        self.bar.update(1)

    def episodes(self) -> list[dict[str, Any]]:
        return [self.traces[k] for k in sorted(self.traces)]


def eval_locomotion(protocol: Any, out: Outputs) -> tuple[dict[str, Any], list[Path]]:
    """`protocol.run_protocol` with a bar (episodes, or seeds with `--seeds`) and, in
    `out.folder`, report.json and tracking.png (one seed) or seeds.png (pooled)."""
    from binwalker.locomotion.protocol import run_protocol
    from binwalker.viz import eval_plots

    seeds = protocol.seeds
    monitor = EpisodeMonitor(protocol.episodes, out.bars and not seeds)
    with pg.bar(len(seeds or []), "seeds", out.bars and bool(seeds), unit="seed") as sbar:
        try:
            result = run_protocol(protocol, monitor=monitor, on_seed=lambda s, r: sbar.update(1))
        finally:
            monitor.bar.close()
    files: list[Path] = []
    if out.folder is not None:
        files.append(write_json(out.folder / "report.json", result))
        if out.plots and seeds:
            files.append(eval_plots.locomotion_seeds(out.folder / "seeds.png", result))
        elif out.plots:
            title = (
                f"eval locomotion ({result['terrain']}, push {result['push_m_s']} m/s): "
                f"command vs measured, first {len(monitor.episodes())} episodes"
            )
            path = out.folder / "tracking.png"
            files.append(eval_plots.locomotion_tracking(path, monitor.episodes(), title))
    return result, files


def eval_perception(
    cfg: Any, detector_dir: str | None, out: Outputs
) -> tuple[dict[str, Any], list[Path]]:
    """`perception.evaluate.evaluate_perception` with a bar over the frames and, in
    `out.folder`, report.json and perception.png."""
    from binwalker.perception.evaluate import evaluate_perception
    from binwalker.viz import eval_plots

    with pg.bar(cfg.n, "frames", out.bars, unit="frame") as bar:
        result = evaluate_perception(cfg, detector_dir, on_frame=lambda: bar.update(1))
    files: list[Path] = []
    if out.folder is not None:
        files.append(write_json(out.folder / "report.json", result))
        if out.plots:
            files.append(eval_plots.perception(out.folder / "perception.png", result))
    return result, files


def dataset(folder: str, cfg: Any, bars: bool) -> dict[str, Any]:
    """`perception.dataset.generate_dataset` with a bar over the images (train and val)."""
    from binwalker.perception.dataset import generate_dataset

    with pg.bar(cfg.n_train + cfg.n_val, "images", bars, unit="img") as bar:
        return generate_dataset(folder, cfg, on_frame=lambda: bar.update(1))


def eval_grasp(trials: int, seed: int, unload_trials: int | None, bars: bool) -> dict[str, Any]:
    """`manipulation.evaluation.eval_grasp` with a bar over its grasp and unloading trials."""
    from binwalker.manipulation.evaluation import GRASP_KINDS
    from binwalker.manipulation.evaluation import eval_grasp as run

    total = trials * len(GRASP_KINDS) + (trials if unload_trials is None else unload_trials)
    with pg.bar(total, "trials", bars, unit="trial") as bar:
        return run(trials, seed=seed, unload_trials=unload_trials, on_trial=lambda: bar.update(1))


class TrainBar:
    """An rsl-rl iteration callback: a bar over the PPO iterations with the ETA and the mean
    episode return."""

    def __init__(self, iterations: int) -> None:
        self.bar = pg.bar(iterations, "PPO iterations", True, unit="it")

    def __call__(self, runner: Any, it: int, losses: dict, stats: dict) -> None:
        buf = getattr(getattr(runner, "logger", None), "step_buffers", {}) or {}
        rewards = buf.get("Training/mean_reward") or buf.get("Train/mean_reward")
        if rewards:
            self.bar.set_postfix_str(f"return {float(np.mean(rewards)):.2f}", refresh=False)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def train_locomotion(
    run_dir: Path, iterations: int, out: Outputs, json_output: bool, **kwargs: Any
) -> tuple[dict[str, Any], list[Path]]:
    """`locomotion.train.train` watched as `watch_training` does."""
    from binwalker.locomotion.train import train

    def work(callbacks: list[Any]) -> dict[str, Any]:
        return train(run_dir, iterations, iteration_callbacks=callbacks, **kwargs)

    return watch_training(run_dir, iterations, out, json_output, work)


def watch_training(
    run_dir: Path,
    iterations: int,
    out: Outputs,
    json_output: bool,
    work: Callable[[list[Any]], dict[str, Any]],
) -> tuple[dict[str, Any], list[Path]]:
    """Run `work(iteration_callbacks)` (a training run in `run_dir` of `iterations` PPO
    iterations); with `out.bars`, a bar with the ETA stands for rsl-rl's per-iteration
    printout (which goes to run_dir/train.log instead). Then, unless `out.plots` is off,
    training.png from the run's TensorBoard logs."""
    from binwalker.viz import eval_plots

    files: list[Path] = []
    if out.bars and not json_output:
        bar = TrainBar(iterations)
        run_dir.mkdir(parents=True, exist_ok=True)
        log = run_dir / "train.log"
        pg.say(f"training log: {log}; TensorBoard: tensorboard --logdir {run_dir}", True)
        try:
            with open(log, "a") as f, contextlib.redirect_stdout(f):
                report = work([bar])
        finally:
            bar.close()
        files.append(log)
    else:
        report = work([])
    if out.plots:
        png = eval_plots.training(run_dir / "training.png", run_dir)
        if png is not None:
            files.append(png)
        else:
            print(f"no TensorBoard logs in {run_dir}: no training plot", file=sys.stderr)
    return report, files
