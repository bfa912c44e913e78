"""What the project shows of a run: the video, the Rerun recording, the plots and the progress
bars; and that showing it changes nothing of the run."""

from __future__ import annotations

import io
import json
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from binwalker.cli import main
from binwalker.mission import scenario as scn
from binwalker.mission.outputs import Outputs, new_folder, run_recorded
from binwalker.mission.run import RunOptions, run_scenario
from binwalker.mission.scenario import Scenario
from binwalker.viz import eval_plots, plots
from binwalker.viz import progress as pg
from binwalker.viz.frames import FrameRenderer, Snapshot, layout
from binwalker.viz.watched import EpisodeMonitor

WALL = ("wall", "video")  # report fields that differ between two identical runs

# what the Rerun recording of a run with perception must hold
RERUN_ENTITIES = (
    "/world/robot/base",
    "/world/robot/trail",
    "/world/bodies/base",
    "/world/bodies/litter0_bottle_500ml",
    "/world/map/obstacles",
    "/world/map/station",
    "/world/litter/truth",
    "/world/camera",
    "/world/camera/rgb",
    "/world/camera/depth",
    "/world/camera/segmentation",
    "/world/camera/detections",
    "/world/perception/detections",
    "/world/perception/axes",
    "/world/mission/tracks",
    "/world/mission/track_axes",
    "/world/mission/plan",
    "/mission/transitions",
    "/mission/collected",
    "/base/command/vx",
    "/base/command/wz",
    "/base/measured/vx",
)


def _png_size(path: Path) -> tuple[int, int]:
    """(width, height) of a PNG file, read from its header."""
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _without(report: dict, keys: tuple[str, ...]) -> dict:
    return {k: v for k, v in report.items() if not any(w in k for w in keys)}


class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def test_bars_only_on_a_terminal_and_never_with_json(capsys) -> None:
    assert pg.bars_wanted(False, _Stream(True))
    assert not pg.bars_wanted(True, _Stream(True))
    assert not pg.bars_wanted(False, _Stream(False))
    assert list(pg.track(range(5), "x", enabled=False)) == [0, 1, 2, 3, 4]
    assert capsys.readouterr() == ("", "")  # a disabled bar writes nothing


def test_a_recorded_run_is_the_same_run_and_writes_video_rerun_and_map(tmp_path: Path) -> None:
    """Video, Rerun log and the map's trace only read the run: its report is the same as
    without them (wall times aside). The video is H.264 1280 x 720 at 25 frames per
    simulated second; the recording holds the entities a viewer needs."""
    import imageio.v2 as imageio
    from rerun.chunk import RrdReader

    sc = scn.builtin("demo_picnic")
    sc = Scenario(sc.name, 0.8, sc.scene)
    plain = run_scenario(sc, RunOptions(segmenter="gt", camera_period_s=0.1))
    folder = new_folder(tmp_path, "run")
    opts = RunOptions(segmenter="gt", camera_period_s=0.1, video=folder / "run.mp4")
    out = Outputs(folder=folder, rerun_file=folder / "run.rrd")
    recorded, files = run_recorded(sc, opts, out)
    assert _without(recorded, WALL) == _without(plain, WALL)
    assert plain["rates_hz"]["camera_frames"] > 0  # perception ran: its entities are logged
    names = {p.name for p in files}
    assert names == {"report.json", "scenario.yaml", "map.png", "run.mp4", "run.rrd"}
    assert json.loads((folder / "report.json").read_text()) == recorded
    reader = imageio.get_reader(str(folder / "run.mp4"))
    meta = reader.get_meta_data()
    assert (meta["codec"], meta["size"], meta["fps"]) == ("h264", (1280, 720), 25.0)
    assert meta["pix_fmt"].startswith("yuv420p")
    assert 19 <= reader.count_frames() <= 21  # one frame every 0.04 s of simulated time
    entities = set(RrdReader(folder / "run.rrd").store().schema().entity_paths())
    assert not set(RERUN_ENTITIES) - entities
    w, h = _png_size(folder / "map.png")
    assert w > 600 and h > 400


def _snapshot(renderer: FrameRenderer, t: float) -> Snapshot:
    return Snapshot(
        t=t,
        qpos=renderer.data.qpos.copy(),
        state="search",
        walking=True,
        path=np.array([[0.0, 0.0], [1.0, 0.5]]),
        tracks=[],
        collected=0,
        unloaded=0,
        items=3,
        command=(0.2, 0.0, 0.1),
    )


def test_frames_fill_the_layout_and_cross_fade_between_renders() -> None:
    from binwalker.world.scene import build_scene

    panels = layout((1280, 720))
    assert sum(w * h for _, _, w, h in panels.values()) == 1280 * 720
    scene = build_scene(scn.builtin("demo_picnic").scene)
    renderer = FrameRenderer(scene, (640, 360), fps=25.0, third_every=2)
    try:
        frames = []
        for k in range(5):
            frames += renderer.push(_snapshot(renderer, 0.04 * k))
        frames += renderer.flush()
    finally:
        renderer.close()
    assert len(frames) == 5 and all(f.shape == (360, 640, 3) for f in frames)
    assert frames[0][:, :400].std() > 5  # the third-person view is drawn, not blank


def test_the_episode_monitor_keeps_command_and_measurement() -> None:
    mon = EpisodeMonitor(episodes=3, bar=False, keep=1)
    cmd = SimpleNamespace(vx=0.5, vy=0.0, wz=0.2, height=-0.05, pitch=0.1)
    err = {"vx": -0.1, "vy": 0.02, "wz": 0.0, "height": 0.01, "pitch": -0.02}
    for episode in (0, 1):
        mon.step(episode, 0.02, cmd, err)
        mon.episode_done(episode, fell=episode == 1)
    (ep,) = mon.episodes()
    assert ep["command"]["vx"] == [0.5] and ep["measured"]["vx"] == [pytest.approx(0.4)]
    assert ep["measured"]["height"] == [pytest.approx(-0.04)] and mon.falls == 1


def _synthetic_events(run_dir: Path) -> None:
    """A TensorBoard event file as rsl-rl writes one (a few of its tags)."""
    from tensorboard.compat.proto import event_pb2, summary_pb2
    from tensorboard.summary.writer.event_file_writer import EventFileWriter

    writer = EventFileWriter(str(run_dir))
    for it in range(40):
        for tag, value in (
            ("Train/mean_reward", 10 * (1 - np.exp(-it / 10))),
            ("Loss/value_function", np.exp(-it / 15)),
            ("Policy/mean_noise_std", 1.0 - it / 80),
        ):
            summary = summary_pb2.Summary(
                value=[summary_pb2.Summary.Value(tag=tag, simple_value=float(value))]
            )
            writer.add_event(event_pb2.Event(step=it, wall_time=time.time(), summary=summary))
    writer.close()


def test_the_plots_are_written(tmp_path: Path) -> None:
    stats = {"median": 9.0, "p90": 20.0, "n": 10}
    group = {"items": 10, "recall": 0.9, "position_error_mm": stats, "axis_error_deg": stats}
    perception = {
        "segmenter": "gt",
        "frames": 20,
        "recall": 0.9,
        "precision": 0.8,
        "by_range": {"0.4-0.8": group, "0.8-1.2": group},
        "by_type": {"bottle_500ml": group, "can_330ml": {**group, "recall": None}},
    }
    suite = {"items_success_rate": 0.5, "items_collected_rate": 0.75, "scenarios": 2, "items": 4}
    t = np.linspace(0, 2, 50)
    episode = {
        "episode": 0,
        "t": t,
        "command": {k: np.ones_like(t) for k, _ in eval_plots.CHANNELS},
        "measured": {k: np.sin(t) for k, _ in eval_plots.CHANNELS},
        "fell": False,
    }
    _synthetic_events(tmp_path / "train")
    written = [
        eval_plots.perception(tmp_path / "perception.png", perception),
        plots.benchmark(tmp_path / "benchmark.png", {"picnic": suite}, {"picnic": [12.0, 15.5]}),
        eval_plots.locomotion_tracking(tmp_path / "tracking.png", [episode, episode]),
        eval_plots.training(tmp_path / "training.png", tmp_path / "train"),
    ]
    for path in written:
        assert path is not None and min(_png_size(path)) > 300, path
    assert eval_plots.training(tmp_path / "none.png", tmp_path) is None  # no event files


def test_benchmark_writes_its_report_and_plot_into_the_run_folder(
    monkeypatch, tmp_path: Path, capsys
) -> None:
    from binwalker.mission import benchmark as bm

    def reports(jobs, *args, **kwargs):
        for k, (sc, *_) in enumerate(jobs):
            items = [{"type": "can_330ml", "cycle_time_s": 10.0 + k, "failure": None}]
            yield {
                "scenario": sc.name,
                "success": 1,
                "collected": 1,
                "unloaded": 1,
                "total": 1,
                "items_outside_area": 0,
                "area_m2": 2.56,
                "coverage": 1.0,
                "falls": 0,
                "stand_ups": 0,
                "sim_time_s": 30.0,
                "wall_time_s": 1.0,
                "final_state": "done",
                "abort_reason": None,
                "notes": [],
                "items": items,
                "transitions": [],
            }

    monkeypatch.setattr(bm, "reports", reports)
    argv = ["benchmark", "--suite", "reach", "--limit", "2", "--json", "--out"]
    assert main([*argv, str(tmp_path / "a")]) == 0
    out, err = capsys.readouterr()
    result = json.loads(out)  # stdout: the JSON document only
    (folder,) = (tmp_path / "a").iterdir()
    assert json.loads((folder / "report.json").read_text()) == result
    assert min(_png_size(folder / "benchmark.png")) > 300
    assert "wrote " in err and "benchmark.png" in err
    assert main([*argv, str(tmp_path / "b"), "--no-plots"]) == 0  # the report, no plot
    (folder,) = (tmp_path / "b").iterdir()
    assert sorted(p.name for p in folder.iterdir()) == ["report.json"]


def test_run_help_offers_the_views_and_refuses_a_bad_rerun_file(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for flag in ("--rerun", "--rerun-live", "--out", "--no-plots", "--video"):
        assert flag in text
    with pytest.raises(SystemExit) as exc:
        main(["run", "demo_picnic", "--rerun", "log.txt"])
    assert exc.value.code == 2 and ".rrd" in capsys.readouterr().err


def test_the_views_read_what_the_mission_controller_exposes() -> None:
    """The video, the Rerun log and the map read these attributes of the mission (a rename
    would silently blank their overlays)."""
    from binwalker.mission.controller import MissionController, map_from_scene

    sc = scn.builtin("demo_picnic").scene
    mission = MissionController(
        map_from_scene(sc.obstacles, sc.station, sc.robot), None, time_limit_s=10.0, can_walk=True
    )
    assert hasattr(mission.navigator, "path")
    cov = mission.search.coverage
    assert cov.seen.shape == cov.candidate.shape == (len(cov.ys), len(cov.xs))
    assert mission.tracks == [] and mission.target is None and mission.history == []
    assert mission.state.value == "search"
