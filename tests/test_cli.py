"""The command line: the user tree, the lab tree, groups without a command, --version, and
that each command hands its flags to the library unchanged."""

from __future__ import annotations

import ast
import sys
import types
from importlib import metadata
from pathlib import Path

import pytest

from binwalker.cli import build_parser, main
from binwalker.cli.common import fields_of, parse_settings, parse_weights
from binwalker.errors import UserError
from binwalker.locomotion.protocol import EvalProtocol, ProtocolError, eval_config

USER_COMMANDS = (
    "inspect",
    "render",
    "demo",
    "run",
    "benchmark",
    "states",
    "train",
    "export",
    "eval",
    "bench",
    "dataset",
)
LAB_COMMANDS = (
    "eval-locomotion",
    "eval-locomotion-batch",
    "train-locomotion",
    "export",
    "eval-perception",
    "eval-grasp",
    "bench-ik",
)
# research flags: in `binwalker lab ...`, never in the user commands
EVAL_DIAGNOSTICS = (
    "--push-jitter",
    "--fixed-vx",
    "--fixed-wz",
    "--spawn-spread",
    "--pyramidal",
    "--contact-timeconst",
    "--leg-contact-timeconst",
    "--symmetrize",
    "--pose-edge",
    "--walking-hip-rise",
    "--no-pose-envelope",
)
TRAIN_RESEARCH = (
    "--critic-warmup",
    "--ppo",
    "--entropy-coef",
    "--symmetry",
    "--mirror-loss-coef",
    "--contact-cone",
    "--init-std-scale",
    "--start-level",
)
SRC = Path(__file__).resolve().parents[1] / "src" / "binwalker"


def _help(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_help_lists_the_user_commands_and_no_research_flag(capsys) -> None:
    text = _help(capsys)
    for command in (*USER_COMMANDS, "lab"):
        assert f"\n    {command} " in text or f"\n    {command}\n" in text, command
    assert "locomotion-batch" not in text
    user_help = "".join(
        _help(capsys, *argv)
        for argv in (("eval", "locomotion"), ("train", "locomotion"), ("export",))
    )
    for flag in (*EVAL_DIAGNOSTICS, *TRAIN_RESEARCH, "--symmetric", "--plain"):
        assert flag not in user_help, flag
    eval_help = _help(capsys, "eval")
    assert "locomotion-batch" not in eval_help
    assert "--clear-holes" not in _help(capsys, "eval", "perception")
    assert "--cabinet-x" not in _help(capsys, "eval", "grasp") + _help(capsys, "bench", "ik")


def test_lab_help_lists_the_diagnostics(capsys) -> None:
    text = _help(capsys, "lab")
    for command in LAB_COMMANDS:
        assert f"\n    {command} " in text or f"\n    {command}\n" in text, command
    eval_help = _help(capsys, "lab", "eval-locomotion")
    for flag in (*EVAL_DIAGNOSTICS, "--seeds", "--jobs", "--push", "--terrain"):
        assert flag in eval_help, flag
    train_help = _help(capsys, "lab", "train-locomotion")
    for flag in (*TRAIN_RESEARCH, "--run-dir", "--reward", "--env"):
        assert flag in train_help, flag
    assert "{log,augment,mirror-loss,actor}" in train_help
    assert "--plain" in _help(capsys, "lab", "export")
    assert "--conditions-of" in _help(capsys, "lab", "eval-locomotion-batch")
    assert "--clear-holes" in _help(capsys, "lab", "eval-perception")
    assert "--cabinet-x" in _help(capsys, "lab", "eval-grasp") + _help(capsys, "lab", "bench-ik")


def test_version_is_the_package_version(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"binwalker {metadata.version('binwalker')}\n"


@pytest.mark.parametrize(
    ("group", "commands"),
    [
        ("eval", ("cabinet", "locomotion", "perception", "grasp")),
        ("train", ("locomotion", "detector")),
        ("bench", ("sim", "train", "perception", "ik")),
        ("lab", LAB_COMMANDS),
        ("dataset", ("perception",)),
        ("", USER_COMMANDS),
    ],
)
def test_a_group_without_a_command_prints_its_help(capsys, group: str, commands) -> None:
    assert main([group] if group else []) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(f"usage: binwalker {group}".rstrip())
    assert "_what" not in err and "required" not in err
    for command in commands:
        assert f"\n    {command}" in err, command


def test_every_protocol_field_is_a_lab_flag_with_the_protocol_default() -> None:
    parser = build_parser()
    lab = parser.parse_args(["lab", "eval-locomotion"])
    user = parser.parse_args(["eval", "locomotion"])
    assert EvalProtocol(**fields_of(EvalProtocol, lab)) == EvalProtocol()
    assert EvalProtocol(**fields_of(EvalProtocol, user)) == EvalProtocol()
    flags = set(vars(lab)) - {"func", "json", "out", "no_plots"}  # out, no_plots: the files
    assert flags == {f for f in EvalProtocol.__dataclass_fields__}
    assert set(vars(user)) < set(vars(lab))


def test_the_protocol_sets_terrain_speeds_and_checks_its_flags() -> None:
    assert eval_config(EvalProtocol()).fixed_vx is None
    assert eval_config(EvalProtocol(terrain="rough")).fixed_vx == 0.4
    assert eval_config(EvalProtocol(terrain="steps")).fixed_vx == 0.35
    assert eval_config(EvalProtocol(terrain="rough", fixed_vx=0.2)).fixed_vx == 0.2
    assert eval_config(EvalProtocol(no_pose_envelope=True)).walking_hip_rise is None
    assert eval_config(EvalProtocol(walking_hip_rise=0.03)).walking_hip_rise == 0.03
    for bad, flag in (
        (EvalProtocol(step_height=0.5), "--step-height"),
        (EvalProtocol(walking_hip_rise=0.3), "--walking-hip-rise"),
        (EvalProtocol(walking_hip_rise=0.03, no_pose_envelope=True), "--no-pose-envelope"),
    ):
        with pytest.raises(ProtocolError, match=flag):
            eval_config(bad)
    assert main(["eval", "locomotion", "--step-height", "0.5"]) == 2


def _train_defaults() -> dict[str, object]:
    """The keyword defaults of `locomotion.train.train`, read from its source (importing it
    would import torch, which must not share a process with the EGL rendering tests)."""
    tree = ast.parse((SRC / "locomotion" / "train.py").read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "train")
    names = [a.arg for a in fn.args.args][-len(fn.args.defaults) :]
    return {k: ast.literal_eval(v) for k, v in zip(names, fn.args.defaults, strict=True)}


@pytest.fixture
def fake_train(monkeypatch) -> list[dict[str, object]]:
    """`locomotion.train.train` replaced by a recorder of its keyword arguments."""
    calls: list[dict[str, object]] = []

    def train(run_dir, iterations, **kwargs):
        calls.append({"run_dir": run_dir, "iterations": iterations, **kwargs})
        return {"iterations": iterations}

    fake = types.ModuleType("binwalker.locomotion.train")
    fake.train = train
    monkeypatch.setitem(sys.modules, "binwalker.locomotion.train", fake)
    return calls


def test_lab_train_locomotion_hands_the_flags_to_train(fake_train, capsys) -> None:
    defaults = _train_defaults()
    argv = ["--run-dir", "/tmp/r", "--iterations", "3", "--reward", "a=2", "--env", "b.c=[1,2]"]
    research = {k.lstrip("-").replace("-", "_") for k in TRAIN_RESEARCH} - {"ppo"}
    # with no research flag: train's defaults
    assert main(["lab", "train-locomotion", *argv]) == 0
    lab = fake_train.pop()
    assert lab["reward_overrides"] == {"a": 2.0} and lab["env_overrides"] == {"b.c": [1, 2]}
    assert {k: v for k, v in lab.items() if k in research} == {k: defaults[k] for k in research}
    assert lab["ppo_overrides"] == {}
    lab_flags = ["--symmetry", "actor", "--ppo", "save_interval=25", "--critic-warmup", "100"]
    assert main(["lab", "train-locomotion", *argv, *lab_flags, "--json"]) == 0
    lab = fake_train.pop()
    assert lab["symmetry"] == "actor" and lab["critic_warmup"] == 100
    assert lab["ppo_overrides"] == {"save_interval": 25}
    assert '"iterations": 3' in capsys.readouterr().out


def test_override_flags_parse_or_name_the_bad_item() -> None:
    assert parse_weights(["base_height=3", "x=-1e-2"]) == {"base_height": 3.0, "x": -0.01}
    assert parse_settings(["a.b=[0.4,1.25]", "c=true"]) == {"a.b": [0.4, 1.25], "c": True}
    with pytest.raises(UserError, match="--reward 'foo' must be TERM=WEIGHT"):
        parse_weights(["foo"])
    with pytest.raises(UserError, match="--ppo '=3' must be KEY=VALUE"):
        parse_settings(["=3"], "--ppo", "algorithm.desired_kl=0.002")


def test_no_subsystem_has_a_cli_module_of_its_own() -> None:
    """The parsing is in binwalker.cli, the work in the library modules."""
    assert not sorted(SRC.glob("*/cli.py"))
    assert (SRC / "cli" / "__main__.py").is_file()  # python -m binwalker.cli


def _fake_report(name: str, success: int, cycle: float | None, wall: float) -> dict:
    items = [
        {"type": "can_330ml", "cycle_time_s": cycle, "failure": None if success else "dropped"}
    ]
    return {
        "scenario": name,
        "success": success,
        "collected": 1,
        "unloaded": success,
        "total": 1,
        "items_outside_area": 0,
        "area_m2": 48.6,
        "coverage": 0.5 + 0.25 * success,
        "falls": 1 - success,
        "stand_ups": 0,
        "sim_time_s": 30.0,
        "wall_time_s": wall,
        "final_state": "done",
        "abort_reason": None,
        "notes": ["n"],
        "items": items,
        "transitions": [{"t": 9.5, "from": "search", "to": "walk-to-station", "why": ""}],
    }


def test_benchmark_sums_its_scenarios_and_prints_one_line_per_suite(monkeypatch, capsys) -> None:
    from binwalker.mission import benchmark as bm

    def reports(jobs, n_jobs, ray=None):
        assert n_jobs == 3 and [j[1:] for j in jobs] == [("gt", None, "estimator")] * 2
        yield _fake_report(jobs[0][0].name, 1, 12.0, 1.25)
        yield _fake_report(jobs[1][0].name, 0, None, 2.5)

    monkeypatch.setattr(bm, "reports", reports)
    assert (
        main(["benchmark", "--suite", "reach", "--limit", "2", "--jobs", "3", "--segmenter", "gt"])
        == 0
    )
    out, err = capsys.readouterr()
    assert out == (
        "reach: items_success_rate=0.5 cycle_time_s_mean=12.0 coverage_mean=0.625 scenarios=2\n"
        "  note: n\n"
    )
    assert err == "[reach] reach_00: 1/1 (wall 1.25 s)\n[reach] reach_01: 0/1 (wall 2.5 s)\n"
    r = bm.benchmark(["reach"], 2, progress=False, segmenter="gt", jobs=3)["reach"]
    assert (r["items"], r["falls"], r["items_collected_rate"], r["wall_time_s"]) == (2, 1, 1.0, 3.8)
    assert [row["scenario"] for row in r["runs"]] == ["reach_00", "reach_01"]
    assert r["runs"][1]["failures"] == ["dropped"] and r["runs"][0]["t_walk_to_station_s"] == 9.5
    assert r["estimation"] is None  # the fake reports ran on nothing that estimates


def test_benchmark_totals_the_estimators_errors_over_its_runs() -> None:
    from binwalker.mission import benchmark as bm

    reps = [_fake_report(f"r{k}", 1, 10.0, 1.0) for k in range(2)]
    for k, rep in enumerate(reps):
        rep["state"] = "estimator"
        rep["estimation"] = {
            "position_error_m_final": 0.01 * (k + 1),
            "position_error_m_max": 0.05 * (k + 1),
            "yaw_error_deg_final": -0.5 * (k + 1),
            "distance_walked_m": 9.0,
            "tag_fixes": 10 + k,
            "tag_rejected": 0,
        }
    rows = [bm.benchmark_row(r) for r in reps]
    totals = bm.suite_totals(reps, rows, reps)  # type: ignore[arg-type]
    assert totals["state"] == "estimator" and rows[1]["estimation"]["tag_fixes"] == 11
    reps[0]["cycle_phases_s"] = {"approach": 4.0, "grasp": 2.0}  # 1 item collected each
    reps[1]["cycle_phases_s"] = {"approach": 6.0, "grasp": 1.0}
    reps[1]["collected"] = 3
    assert bm.phases_totals(reps) == {"approach": 5.5, "grasp": 1.25}
    assert totals["estimation"] == {
        "position_error_m_final_max": 0.02,
        "position_error_m_max": 0.1,
        "yaw_error_deg_final_max": 1.0,
        "tag_fixes": 21,
    }
