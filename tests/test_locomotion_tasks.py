"""The task registry and recipes (`locomotion.tasks`), staged training and its resume
(`locomotion.staged`, `binwalker train locomotion`), and the deployment settings read back by
the policy loader."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from binwalker.cli import main
from binwalker.errors import UserError
from binwalker.locomotion import tasks
from binwalker.locomotion.config import from_dict, make_flat_cfg, to_dict
from binwalker.locomotion.policy import DEFAULT_POLICY_DIR

# a robot batch small enough for seconds of CPU per stage
TINY = {
    "env.num_envs": 4,
    "env.randomization.num_model_variants": 2,
    "ppo.num_steps_per_env": 4,
    "ppo.algorithm.num_mini_batches": 1,
}
REPORT_KEYS = {
    "command",
    "git_commit",
    "config_sha256",
    "seed",
    "stages",
    "wall_time_s_total",
    "deployment",
    "iterations_total",
    "complete",
    "interrupted",
    "resumed_with",
}


@pytest.fixture
def registry(monkeypatch):
    """The registry, restored after the test."""
    monkeypatch.setattr(tasks, "_TASKS", dict(tasks._TASKS))
    monkeypatch.setattr(tasks, "_RECIPES", dict(tasks._RECIPES))
    return tasks


def test_unknown_names_list_the_choices() -> None:
    with pytest.raises(UserError, match=r"task 'nope' unknown.*aliengo-z1-flat.*aliengo-z1-rough"):
        tasks.get_task("nope")
    with pytest.raises(UserError, match=r"recipe 'nope' unknown.*'shipped'"):
        tasks.get_recipe("nope")
    with pytest.raises(UserError, match="task 'nope' unknown"):
        tasks.resolve("nope")


def test_each_lookup_resolves_a_fresh_copy() -> None:
    a = tasks.resolve("aliengo-z1-flat")
    a["env"]["rewards"]["base_height"] = -1.0
    assert tasks.resolve("aliengo-z1-flat")["env"]["rewards"]["base_height"] == 2.0
    assert set(a) == {"task", "env", "ppo", "curriculum", "deployment"}


def test_overrides_are_checked_and_name_the_bad_key() -> None:
    ok = tasks.resolve(
        "aliengo-z1-flat",
        {"env.commands.resample_s": [3, 7], "env.rewards.termination": 2, "ppo.save_interval": 5},
    )
    assert ok["env"]["commands"]["resample_s"] == [3.0, 7.0]
    assert ok["env"]["rewards"]["termination"] == 2.0 and ok["ppo"]["save_interval"] == 5
    bad = [
        ({"env.rewards.nope": 1.0}, "env.rewards.nope"),
        ({"env.commands.vx": 0.5}, "env.commands.vx.*list of 2"),
        ({"env.terrain.enabled": "yes"}, "env.terrain.enabled.*true or false"),
        ({"ppo.num_steps_per_env": 2.5}, "ppo.num_steps_per_env.*whole number"),
        ({"rewards.base_height": 1.0}, "setting 'rewards.base_height' unknown.*'env'"),
        ({"curriculum.start_level": -1}, "curriculum.start_level must be >= 0"),
        ({"curriculum.start_level": 2}, "below env.terrain.rows"),
        ({"deployment.walking_hip_rise": 0.5}, "walking_hip_rise must be in"),
        ({"env.randomization.push_speed": [0.9, 0.1]}, "push_speed"),
    ]
    for overrides, named in bad:
        with pytest.raises(UserError, match=named):
            tasks.resolve("aliengo-z1-flat", overrides)


def test_registering_is_one_call_and_checks_its_stages(registry) -> None:
    def bumpy():
        cfg = make_flat_cfg()
        cfg.terrain.enabled = True
        return cfg

    task = registry.register_task("bumpy", bumpy, iterations=7)
    assert registry.get_task("bumpy") is task and "bumpy" in registry.list_tasks()
    assert registry.resolve("bumpy")["env"]["terrain"]["enabled"] is True
    recipe = registry.register_recipe(
        "two", [tasks.Stage("a", "bumpy", 3), tasks.Stage("b", "aliengo-z1-flat", 4)]
    )
    assert (
        [s.name for s in registry.get_recipe("two").stages]
        == ["a", "b"]
        == [s.name for s in recipe.stages]
    )
    listed = registry.registry()
    assert {"name": "bumpy", "iterations": 7, "description": ""} in listed["tasks"]
    two = next(r for r in listed["recipes"] if r["name"] == "two")
    assert two["iterations"] == 7 and [s["task"] for s in two["stages"]] == [
        "bumpy",
        "aliengo-z1-flat",
    ]
    with pytest.raises(UserError, match="registered already"):
        registry.register_task("bumpy", bumpy)

    def reversed_push():
        cfg = make_flat_cfg()
        cfg.randomization.push_speed = (0.5, 0.1)  # set after the dataclass checked itself
        return cfg

    with pytest.raises(UserError, match="push_speed"):
        registry.register_task("broken", reversed_push)
    assert "broken" not in registry.list_tasks()  # a task that does not build stays out
    with pytest.raises(UserError, match=r"stage 'x'.*env.nope"):
        registry.register_recipe("bad", [tasks.Stage("x", "bumpy", 2, {"env.nope": 1})])
    with pytest.raises(UserError, match=r"stage 'x'.*task 'missing' unknown"):
        registry.register_recipe("bad", [tasks.Stage("x", "missing", 2)])
    with pytest.raises(UserError, match="iterations must be"):
        registry.register_recipe("bad", [tasks.Stage("x", "bumpy", 0)])
    with pytest.raises(UserError, match="stage names must differ"):
        registry.register_recipe("bad", [tasks.Stage("x", "bumpy", 1)] * 2)
    assert "bad" not in registry.list_recipes()


def test_the_shipped_recipe_ends_on_the_shipped_policy_settings() -> None:
    shipped = yaml.safe_load((DEFAULT_POLICY_DIR / "config.yaml").read_text())
    recipe = tasks.get_recipe("shipped")
    last = tasks.resolve(recipe.stages[-1].task, recipe.stages[-1].overrides)
    assert last["env"] == json.loads(json.dumps(to_dict(from_dict(shipped["env"]))))
    assert last["ppo"] == shipped["ppo"]
    assert last["deployment"] == shipped["deployment"]
    first = tasks.resolve(recipe.stages[0].task, recipe.stages[0].overrides)
    assert first["env"]["terrain"]["enabled"] is False  # it learns to walk on flat ground
    assert first["env"]["rewards"] == last["env"]["rewards"]  # the final weights from the start


def _train(*argv: str) -> int:
    return main(["train", "locomotion", *argv, "--json", "--no-plots", "--update-threads", "1"])


def test_a_two_stage_recipe_trains_stops_and_resumes_at_its_second_stage(
    registry, tmp_path: Path, capsys
) -> None:
    registry.register_recipe(
        "tiny",
        [
            tasks.Stage("flat", "aliengo-z1-flat", 2, TINY),
            tasks.Stage(
                "rough",
                "aliengo-z1-rough",
                2,
                {**TINY, "curriculum.action_std_max": 0.5, "deployment.walking_hip_rise": 0.04},
            ),
        ],
    )
    run, whole = tmp_path / "run", tmp_path / "whole"
    assert (
        _train("--recipe", "tiny", "--run-dir", str(run), "--stop-after", "flat", "--seed", "3")
        == 0
    )
    stopped = json.loads(capsys.readouterr().out)
    assert stopped["complete"] is False and stopped["iterations_total"] == 2
    assert [s["iterations_done"] for s in stopped["stages"]] == [2, 0]
    assert _train("--resume", str(run)) == 0
    report = json.loads(capsys.readouterr().out)
    assert report == json.loads((run / "train_report.json").read_text())
    assert REPORT_KEYS <= set(report) and report["complete"] is True
    assert report["command"] == (
        f"binwalker train locomotion --recipe tiny --run-dir {run} --stop-after flat --seed 3"
        " --json --no-plots --update-threads 1"
    )
    assert report["resumed_with"] == [
        f"binwalker train locomotion --resume {run} --json --no-plots --update-threads 1"
    ]
    assert report["seed"] == 3 and report["iterations_total"] == 4
    assert len(report["git_commit"]) == 40
    assert [(s["name"], s["first_iteration"], s["iterations_done"]) for s in report["stages"]] == [
        ("flat", 0, 2),
        ("rough", 2, 2),
    ]
    assert report["stages"][1]["overrides"]["curriculum.action_std_max"] == 0.5
    assert all(s["wall_time_s"] > 0 for s in report["stages"])
    assert report["wall_time_s_total"] == pytest.approx(
        sum(s["wall_time_s"] for s in report["stages"])
    )
    assert report["deployment"] == {"walking_hip_rise": 0.04}
    # each checkpoint has the config it was trained with beside it; the hashes are of those
    plan = yaml.safe_load((run / "plan.yaml").read_text())
    for ckpt in sorted(run.glob("model_*.pt")):
        it = int(ckpt.stem.split("_")[1])
        config = yaml.safe_load(ckpt.with_suffix(".yaml").read_text())
        stage = 0 if it < 2 else 1
        assert config == plan["stages"][stage]["config"] and config["env"]["seed"] == 3
        assert tasks.config_sha256(config) == report["stages"][stage]["config_sha256"]
    assert (run / "model_1.pt").is_file() and (run / "model_3.pt").is_file()
    assert tasks.config_sha256([s["config"] for s in plan["stages"]]) == report["config_sha256"]
    assert list(run.glob("events.out.tfevents.*"))  # rsl-rl's TensorBoard writer
    # the export takes the checkpoint's own config: its deployment settings reach the loader
    from binwalker.locomotion.export import export_policy
    from binwalker.locomotion.policy import policy_deployment

    export_policy(run / "model_1.pt", run, tmp_path / "flat_export")
    assert policy_deployment(tmp_path / "flat_export").walking_hip_rise == 0.05
    export_policy(run / "model_3.pt", run, tmp_path / "export")
    assert policy_deployment(tmp_path / "export").walking_hip_rise == 0.04
    # the same recipe in one go: the same plan and report shape
    assert _train("--recipe", "tiny", "--run-dir", str(whole), "--seed", "3") == 0
    once = json.loads(capsys.readouterr().out)
    assert set(once) == set(report) and once["config_sha256"] == report["config_sha256"]
    assert [set(s) for s in once["stages"]] == [set(s) for s in report["stages"]]
    assert once["resumed_with"] == [] and once["iterations_total"] == 4
    # a finished run, a used folder, overrides on a resume: refused before any work
    for argv, named in [
        (["--resume", str(run)], "complete"),
        (["--recipe", "tiny", "--run-dir", str(run)], "--resume"),
        (["--resume", str(run), "--env", "num_envs=8"], "new runs only"),
        (["--recipe", "tiny", "--run-dir", str(tmp_path / "x"), "--stop-after", "no"], "'flat'"),
    ]:
        assert _train(*argv) == 2
        assert named in capsys.readouterr().err


def test_list_prints_the_tasks_and_recipes_with_their_stages(capsys) -> None:
    assert main(["train", "locomotion", "--list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed == tasks.registry()
    shipped = next(r for r in listed["recipes"] if r["name"] == "shipped")
    assert [s["name"] for s in shipped["stages"]] == [s.name for s in tasks.SHIPPED_STAGES]
    assert main(["train", "locomotion", "--list"]) == 0
    text = capsys.readouterr().out
    assert "aliengo-z1-rough" in text and "shipped" in text and "settle" in text


def test_the_policy_loader_reads_the_deployment_settings(tmp_path: Path) -> None:
    from binwalker.artefacts import ArtefactError, verify_policy_dir
    from binwalker.locomotion.policy import LocomotionPolicy, policy_deployment
    from binwalker.locomotion.protocol import EvalProtocol, eval_config
    from binwalker.robot.assembly import RobotConfig
    from binwalker.world.scene import SceneConfig, build_scene

    assert policy_deployment().walking_hip_rise == 0.05
    folder = tmp_path / "policy"
    shutil.copytree(DEFAULT_POLICY_DIR, folder)
    data = yaml.safe_load((folder / "config.yaml").read_text())
    data["deployment"]["walking_hip_rise"] = 0.03
    (folder / "config.yaml").write_text(yaml.safe_dump(data))
    assert eval_config(EvalProtocol(policy=str(folder))).walking_hip_rise == 0.03
    scene = build_scene(SceneConfig(station=None, robot_cfg=RobotConfig(visual_meshes=False)))
    assert LocomotionPolicy(scene.model, scene.index, folder).walking_hip_rise == 0.03
    assert (
        LocomotionPolicy(scene.model, scene.index, folder, walking_hip_rise=None).walking_hip_rise
        is None
    )
    assert (
        eval_config(EvalProtocol(policy=str(folder), walking_hip_rise=0.04)).walking_hip_rise
        == 0.04
    )
    del data["deployment"]  # a folder exported before the section existed: the default
    (folder / "config.yaml").write_text(yaml.safe_dump(data))
    assert eval_config(EvalProtocol(policy=str(folder))).walking_hip_rise == 0.05
    data["deployment"] = {"walking_hip_rise": 0.9}
    (folder / "config.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ArtefactError, match="deployment"):
        verify_policy_dir(folder)


def test_a_run_interrupted_inside_a_stage_resumes_inside_it(registry, tmp_path: Path) -> None:
    from binwalker.locomotion import staged

    registry.register_recipe(
        "tiny",
        [
            tasks.Stage("flat", "aliengo-z1-flat", 1, TINY),
            tasks.Stage("rough", "aliengo-z1-rough", 3, TINY),
        ],
    )

    def stop_at_2(runner, it, losses, stats) -> None:
        if it == 2:
            raise KeyboardInterrupt  # as Ctrl-C: the checkpoint of iteration 2 is kept

    run = tmp_path / "run"
    start = staged.StartRequest(recipe="tiny", run_dir=run)
    session = staged.Session(command="first", update_threads=1)
    report = staged.prepare(start, session).train([stop_at_2])
    assert report["interrupted"] is True and report["complete"] is False
    assert [s["iterations_done"] for s in report["stages"]] == [1, 2]  # 1 and 2 done
    assert (run / "model_2.pt").is_file() and (run / "model_2.yaml").is_file()
    resumed = staged.prepare(staged.StartRequest(resume=run), session)
    assert resumed.iterations_left == 1
    report = resumed.train([])
    assert report["complete"] is True and report["interrupted"] is False
    assert [s["iterations_done"] for s in report["stages"]] == [1, 3]
    assert report["iterations_total"] == 4 and report["resumed_with"] == ["first"]
