"""Bad input on the command line: exit status 2, one `error: ...` line naming what is wrong,
no traceback; and a fuzz test of the scenario and command-list parsers."""

from __future__ import annotations

import random
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from binwalker.artefacts import ArtefactError, verify_detector_dir, verify_policy_dir
from binwalker.cli import main
from binwalker.errors import UserError
from binwalker.locomotion.policy import DEFAULT_POLICY_DIR
from binwalker.mission import launch
from binwalker.perception.yolo import DEFAULT_DETECTOR_DIR
from scenario_data import good_scenario

SCENARIO = good_scenario()


def _write(path: Path, text: str | bytes) -> str:
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return str(path)


def _scenario(tmp: Path, **changes) -> str:
    data = {**SCENARIO, **changes}
    return _write(tmp / "scenario.yaml", yaml.safe_dump(data))


def _broken_policy(tmp: Path, what: str) -> str:
    d = tmp / f"policy_{what}"
    shutil.copytree(DEFAULT_POLICY_DIR, d)
    if what == "no_onnx":
        (d / "policy.onnx").unlink()
    elif what == "random_onnx":
        (d / "policy.onnx").write_bytes(random.Random(0).randbytes(4096))
    elif what == "empty_onnx":
        (d / "policy.onnx").write_bytes(b"")
    elif what == "bad_config":
        (d / "config.yaml").write_text("env: {history: [1, 2\n")
    elif what == "wrong_config":
        (d / "config.yaml").write_text("env: {history: 3}\n")  # the network wants 5 frames
    return str(d)


def _cases(tmp: Path) -> list[tuple[list[str], str]]:
    """(argv, what the one error line must name)."""
    ok = _scenario(tmp)
    far = tmp / "far.yaml"
    far.write_text(yaml.safe_dump(SCENARIO).replace("x: 1.0", "x: 1e6"))
    dup = tmp / "dup.yaml"
    dup.write_text(yaml.safe_dump(SCENARIO) + "seed: 4\n")
    on_robot = tmp / "on_robot.yaml"
    on_robot.write_text(yaml.safe_dump({**SCENARIO, "station": {"x": 0.2, "y": 0.0}}))
    nan_cmds = _write(tmp / "nan.yaml", "- {duration: 2.0, vx: .nan}\n")
    bad_cmds = _write(tmp / "bad.yaml", "- {duration: 2.0, vx: [\n")
    return [
        (["bench", "perception", "--n", "0"], "--n"),
        (["bench", "perception", "--n", "-3"], "--n"),
        (["bench", "sim", "--seconds", "0"], "--seconds"),
        (["bench", "sim", "--seconds", "-1"], "--seconds"),
        (["bench", "sim", "--seconds", "nan"], "--seconds"),
        (["render", "--seed", "-1", "--out", str(tmp / "x.png")], "--seed"),
        (["render", "--out", str(tmp)], "--out"),
        (["render", "--out", "/proc/binwalker/x.png"], "--out"),
        (["run", ok, "--segmenter", "bogus"], "--segmenter"),
        (["run", ok, "--video", "/proc/binwalker/x.mp4"], "--video"),
        (["run", ok, "--time-limit", "nan"], "--time-limit"),
        (["run", ok, "--time-limit", "inf"], "--time-limit"),
        (["run", ok, "--time-limit", "0"], "--time-limit"),
        (["eval", "perception", "--conf", "nan"], "--conf"),
        (["eval", "perception", "--conf", "5"], "--conf"),
        (["run", _write(tmp / "bin.yaml", b"\x00\x01binary\xff")], "a binary file"),
        (["run", _write(tmp / "latin.yaml", "name: caf\xe9".encode("latin-1"))], "not UTF-8"),
        (["run", str(far)], "`litter[0]`"),
        (["run", str(dup)], "duplicate key 'seed'"),
        (["run", str(on_robot)], "overlaps `station`"),
        (["run", ok, "--commands", nan_cmds], "`vx` must be a finite number"),
        (["run", ok, "--commands", bad_cmds], "not valid YAML"),
        (["run", ok, "--commands", str(tmp / "missing.yaml")], "cannot read"),
        (["run", ok, "--policy", _broken_policy(tmp, "no_onnx")], "policy.onnx: not found"),
        (["run", ok, "--policy", _broken_policy(tmp, "random_onnx")], "not a loadable ONNX"),
        (["run", ok, "--policy", _broken_policy(tmp, "empty_onnx")], "empty file"),
        (["run", ok, "--policy", _broken_policy(tmp, "bad_config")], "config.yaml"),
        (["run", ok, "--policy", _broken_policy(tmp, "wrong_config")], "input shape"),
        (["run", ok, "--policy", str(tmp / "nowhere")], "not found"),
        (["benchmark", "--suite", "nope"], "--suite"),
        (["benchmark", "--jobs", "0"], "--jobs"),
        (["eval", "locomotion", "--episodes", "0"], "--episodes"),
        (["eval", "grasp", "--trials", "-1"], "--trials"),
        (["dataset", "perception", "--out", str(tmp / "d"), "--n-train", "0"], "--n-train"),
        (["train", "detector"], "--data"),
        (["export", "--out", str(tmp / "e"), "--install"], "--install"),
        (["eval", "locomotion", "--step-height", "0.4"], "--step-height"),
        (["bench", "ik", "--step", "0.5"], "--step"),
        (["train", "locomotion", "--task", "aliengo-z1-flat", "--reward", "x=nan"], "finite"),
        (["train", "locomotion", "--task", "aliengo-z1-flat", "--env", "a=[1,"], "--env"),
        (["train", "locomotion", "--task", "aliengo-z1-flat", "--env", "nope=1"], "env.nope"),
        (["train", "locomotion", "--task", "nope"], "aliengo-z1-flat"),
        (["train", "locomotion", "--recipe", "nope"], "shipped"),
        (["train", "locomotion", "--resume", str(tmp / "nowhere")], "plan.yaml"),
        (["lab", "train-locomotion", "--run-dir", str(tmp / "r"), "--reward", "x=nan"], "finite"),
    ]


def test_every_bad_input_is_one_error_line_with_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    for argv, named in _cases(tmp_path):
        try:
            rc = main(argv)
        except SystemExit as stop:  # argparse refusing an option
            rc = stop.code
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert rc == 2, (argv, rc, err)
        assert len(lines) == 1 and lines[0].startswith("error: "), (argv, err)
        assert named in lines[0], (argv, lines[0])
        assert "Traceback" not in err and out == "", argv


def test_a_refused_run_prints_no_traceback_as_a_process(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "binwalker.cli", "run", _scenario(tmp_path), "--time-limit", "nan"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.startswith("error: ") and "Traceback" not in proc.stderr


def test_version_and_strict_json(capsys: pytest.CaptureFixture[str]) -> None:
    import json

    from binwalker.cli.common import print_json

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.startswith("binwalker ")
    print_json({"a": float("nan"), "b": [float("inf"), 1.5], "c": (1, float("-inf"))})
    text = capsys.readouterr().out
    assert json.loads(text) == {"a": None, "b": [None, 1.5], "c": [1, None]}
    assert "NaN" not in text and "Infinity" not in text


def test_a_json_command_prints_only_its_json_on_stdout(capsys: pytest.CaptureFixture[str]):
    from binwalker.cli.common import json_output, print_json

    with json_output(True):
        print("a library's banner")  # e.g. rsl-rl's model summary
        print_json({"x": 1})
    out, err = capsys.readouterr()
    assert out == '{\n  "x": 1\n}\n' and "banner" in err


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: (d / "litter_seg.onnx").write_bytes(b"\x08\x01garbage"), "not a loadable ONNX"),
        (lambda d: (d / "detector.yaml").write_text("classes: [a, b\n"), "not valid YAML"),
        (lambda d: (d / "detector.yaml").write_text("classes: []\n"), "`classes`"),
        (lambda d: (d / "detector.yaml").write_text("x: 1\nx: 2\n"), "duplicate key"),
        (lambda d: (d / "litter_seg.onnx").unlink(), "litter_seg.onnx: not found"),
        (
            lambda d: (d / "detector.yaml").write_text(
                (d / "detector.yaml").read_text().replace("- cup\n", "")
            ),
            "output shapes",
        ),
    ],
)
def test_a_broken_detector_folder_names_the_file(tmp_path: Path, edit, match: str) -> None:
    d = tmp_path / "det"
    shutil.copytree(DEFAULT_DETECTOR_DIR, d)
    verify_detector_dir(d)  # the copy is good
    edit(d)
    with pytest.raises(ArtefactError, match=match):
        verify_detector_dir(d)


def test_the_shipped_artefacts_verify() -> None:
    assert verify_policy_dir(DEFAULT_POLICY_DIR).obs_dim > 0
    assert verify_detector_dir(DEFAULT_DETECTOR_DIR).config_data["classes"]


# --- fuzz: corrupted scenario and command files ------------------------------------------

_JUNK = [
    "",
    "[",
    "]",
    "{",
    "}",
    ":",
    "- ",
    "nan",
    ".inf",
    "1e999",
    "-1e6",
    "'x'",
    "null",
    "\t",
    "&a",
    "*a",
    "!!python/object:os.system",
    "\x00",
    "\xff",
    "?",
    "%",
    "@",
    "true",
    "[1, 2]",
]


def _corrupt(text: str, rng: random.Random) -> bytes:
    """One random corruption: a byte flip, a cut, a junk token, a line dropped or repeated."""
    data = bytearray(text.encode())
    kind = rng.randrange(5)
    pos = rng.randrange(max(1, len(data)))
    if kind == 0 and data:
        data[pos] = rng.randrange(256)
    elif kind == 1:
        del data[pos:]
    elif kind == 2:
        data[pos:pos] = rng.choice(_JUNK).encode("utf-8", "surrogateescape")
    else:
        lines = bytes(data).split(b"\n")
        k = rng.randrange(len(lines))
        if kind == 3:
            del lines[k]
        else:
            lines.insert(k, lines[k])
        data = bytearray(b"\n".join(lines))
    return bytes(data)


def test_fuzzed_scenarios_and_command_lists_are_accepted_or_refused_cleanly(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(launch, "check_artefacts", lambda policy, segmenter: None)
    rng = random.Random(1234)
    scenario_text = yaml.safe_dump(SCENARIO, default_flow_style=None)
    commands_text = (
        "- {duration: 2.0, vx: 0.3}\n- {duration: 1.0, wz: 0.2}\n- {duration: 1, action: unload}\n"
    )
    good = _scenario(tmp_path)
    outcomes = {"accepted": 0, "refused": 0}
    for k in range(300):
        path = tmp_path / f"s{k}.yaml"
        path.write_bytes(_corrupt(scenario_text, rng))
        req = launch.RunRequest(scenario=str(path), progress=False)
        try:
            launch.prepare_run(req)
            outcomes["accepted"] += 1
        except UserError as exc:
            assert str(exc) and "\n" not in str(exc).strip()
            outcomes["refused"] += 1
    for k in range(200):
        path = tmp_path / f"c{k}.yaml"
        path.write_bytes(_corrupt(commands_text, rng))
        req = launch.RunRequest(scenario=good, commands=str(path), progress=False)
        try:
            launch.prepare_run(req)
            outcomes["accepted"] += 1
        except UserError as exc:
            assert str(exc)
            outcomes["refused"] += 1
    # both outcomes happen: the corruptions are neither all harmless nor all fatal
    assert outcomes["accepted"] > 20 and outcomes["refused"] > 100, outcomes


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_an_interrupted_run_writes_its_report_and_a_playable_video(tmp_path: Path, sig: str):
    import json
    import signal
    import time

    import imageio.v2 as imageio

    video = tmp_path / "run.mp4"
    cmd = [sys.executable, "-m", "binwalker.cli", "run", "tests/reach_bottle", "--json"]
    proc = subprocess.Popen(
        [*cmd, "--video", str(video)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    t0 = time.monotonic()
    while not (video.exists() and video.stat().st_size > 0) and time.monotonic() - t0 < 120:
        time.sleep(0.2)  # frames are being written: the loop is running
    time.sleep(1.0)
    proc.send_signal(getattr(signal, sig))
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err[-2000:]
    report = json.loads(out)
    assert report["final_state"] == "interrupted"
    assert report["abort_reason"].startswith(f"interrupted by {sig} at t = ")
    assert 0 < report["sim_time_s"] < 60 and "Traceback" not in err
    frames = imageio.get_reader(str(video)).count_frames()
    assert frames > 0
