"""Locomotion tasks and training recipes, by name (`binwalker train locomotion --task/--recipe`).

A **task** is a name bound to three factory functions: its env config (`LocomotionEnvConfig`),
its PPO config (rsl-rl-lib runner dict) and its curriculum (`Curriculum`: what a stage sets up
when it starts). A **recipe** is a named list of stages as data; each stage trains one task for
some iterations with dotted-key overrides of the task's resolved config, and starts from the
previous stage's last checkpoint (actor, critic, optimizer).

The resolved config of a task is one mapping, written as `config.yaml` by every run::

    task: aliengo-z1-rough
    env: {...}          # LocomotionEnvConfig (config.to_dict)
    ppo: {...}          # rsl-rl-lib OnPolicyRunner config
    curriculum: {...}   # Curriculum
    deployment: {...}   # config.DeploymentConfig, read back by policy.LocomotionPolicy

and overrides name its keys: `env.rewards.base_pitch_precise`, `ppo.algorithm.entropy_coef`,
`curriculum.action_std_max`, `deployment.walking_hip_rise`. An unknown key or a value of the
wrong kind is a `UserError` naming it. Registering from user code is one call::

    register_task("my-flat", env=my_env_cfg)                  # PPO and curriculum: defaults
    register_recipe("my-recipe", [Stage("walk", "my-flat", 800),
                                  Stage("rough", "aliengo-z1-rough", 400,
                                        {"env.rewards.termination": 1.0})])

Factories are called on every lookup, so each resolved config is a fresh copy.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from binwalker.errors import UserError
from binwalker.locomotion.config import (
    DeploymentConfig,
    LocomotionEnvConfig,
    deployment_from,
    from_dict,
    make_flat_cfg,
    make_ppo_cfg,
    override_settings,
    to_dict,
)


@dataclass
class Curriculum:
    """What a stage sets up when it starts (the terrain grid itself is `env.terrain`)."""

    # rough terrain: the robots start spread uniformly over curriculum rows 0..start_level
    start_level: int = 0
    # cap on the actor's exploration noise (action std) at the stage start; 0 keeps it.
    # Fine-tuning stages cap it: with an std of 0.86, 65 % of training episodes fell under the
    # deployment's elliptic cones; the shipped policy's stage 5 halved it to 0.43
    action_std_max: float = 0.0

    def __post_init__(self) -> None:
        if self.start_level < 0:
            raise ValueError(f"curriculum.start_level must be >= 0, got {self.start_level}")
        if self.action_std_max < 0:
            raise ValueError(f"curriculum.action_std_max must be >= 0, got {self.action_std_max}")


@dataclass(frozen=True)
class Task:
    """A name bound to the factories of its configs."""

    name: str
    env: Callable[[], LocomotionEnvConfig]
    ppo: Callable[[], dict[str, Any]] = make_ppo_cfg
    curriculum: Callable[[], Curriculum] = Curriculum
    deployment: Callable[[], DeploymentConfig] = DeploymentConfig
    iterations: int = 1000  # `--task NAME` trains this long unless --iterations says otherwise
    description: str = ""


@dataclass(frozen=True)
class Stage:
    """One stage of a recipe: `iterations` PPO iterations of `task` with `overrides`
    (dotted keys of the resolved config -> values)."""

    name: str
    task: str
    iterations: int
    overrides: Mapping[str, Any] = field(default_factory=dict)
    why: str = ""  # what the stage is for, printed by --list


@dataclass(frozen=True)
class Recipe:
    name: str
    stages: tuple[Stage, ...]
    description: str = ""


_TASKS: dict[str, Task] = {}
_RECIPES: dict[str, Recipe] = {}


def register_task(
    name: str,
    env: Callable[[], LocomotionEnvConfig],
    ppo: Callable[[], dict[str, Any]] = make_ppo_cfg,
    curriculum: Callable[[], Curriculum] = Curriculum,
    deployment: Callable[[], DeploymentConfig] = DeploymentConfig,
    iterations: int = 1000,
    description: str = "",
    replace: bool = False,
) -> Task:
    """Register a task under `name` (UserError if taken, unless `replace`); returns it."""
    if not name or any(c.isspace() for c in name):
        raise UserError(f"task name {name!r}: expected a non-empty name without spaces")
    if name in _TASKS and not replace:
        raise UserError(f"task {name!r} is registered already (pass replace=True to change it)")
    _check_iterations(f"task {name!r}", iterations)
    task = Task(name, env, ppo, curriculum, deployment, iterations, description)
    previous = _TASKS.get(name)
    _TASKS[name] = task
    try:
        resolve(task.name)  # its factories run and build valid configs
    except Exception:
        if previous is None:
            del _TASKS[name]
        else:
            _TASKS[name] = previous
        raise
    return task


def register_recipe(
    name: str, stages: Sequence[Stage], description: str = "", replace: bool = False
) -> Recipe:
    """Register a recipe under `name`; each stage's task must be registered and its overrides
    valid (checked now: UserError naming the stage). Returns it."""
    if not name or any(c.isspace() for c in name):
        raise UserError(f"recipe name {name!r}: expected a non-empty name without spaces")
    if name in _RECIPES and not replace:
        raise UserError(f"recipe {name!r} is registered already (pass replace=True to change it)")
    if not stages:
        raise UserError(f"recipe {name!r}: expected at least one stage")
    names = [s.name for s in stages]
    if len(set(names)) != len(names):
        raise UserError(f"recipe {name!r}: stage names must differ, got {names}")
    for stage in stages:
        _check_iterations(f"recipe {name!r} stage {stage.name!r}", stage.iterations)
        try:
            resolve(stage.task, stage.overrides)
        except UserError as exc:
            raise UserError(f"recipe {name!r} stage {stage.name!r}: {exc}") from None
    recipe = Recipe(name, tuple(stages), description)
    _RECIPES[name] = recipe
    return recipe


def _check_iterations(what: str, iterations: int) -> None:
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise UserError(f"{what}: iterations must be a whole number >= 1, got {iterations!r}")


def get_task(name: str) -> Task:
    if name not in _TASKS:
        raise UserError(f"task {name!r} unknown; expected one of {sorted(_TASKS)}")
    return _TASKS[name]


def get_recipe(name: str) -> Recipe:
    if name not in _RECIPES:
        raise UserError(f"recipe {name!r} unknown; expected one of {sorted(_RECIPES)}")
    return _RECIPES[name]


def list_tasks() -> list[str]:
    return sorted(_TASKS)


def list_recipes() -> list[str]:
    return sorted(_RECIPES)


def task_recipe(name: str, iterations: int | None = None) -> Recipe:
    """A task trained alone: a recipe of one stage named after it (`--task NAME`)."""
    task = get_task(name)
    n = task.iterations if iterations is None else iterations
    return Recipe(name, (Stage(name, name, n),), task.description)


def resolve(task_name: str, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The resolved config of `task_name` with `overrides` applied and checked: a fresh
    mapping {task, env, ppo, curriculum, deployment} (see the module docstring)."""
    task = get_task(task_name)
    data = {
        "task": task.name,
        "env": to_dict(task.env()),
        "ppo": copy.deepcopy(task.ppo()),
        "curriculum": asdict(task.curriculum()),
        "deployment": asdict(task.deployment()),
    }
    return apply_overrides(data, overrides or {})


def apply_overrides(data: dict[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """`data` (a resolved config) with dotted-key `overrides` applied, then rebuilt through its
    dataclasses so their own checks run; UserError naming the key on any mistake."""
    groups = ("env", "ppo", "curriculum", "deployment")
    for key in overrides:
        if key.split(".")[0] not in groups:
            raise UserError(
                f"setting {key!r} unknown: a key starts with one of {list(groups)}, "
                "e.g. env.commands.turn_fraction"
            )
    try:
        override_settings(data, dict(overrides), "setting")
        data["env"] = to_dict(from_dict(data["env"]))
        data["curriculum"] = asdict(Curriculum(**data["curriculum"]))
        rows = data["env"]["terrain"]["rows"]
        if data["curriculum"]["start_level"] >= rows:
            raise ValueError(
                f"curriculum.start_level must be below env.terrain.rows ({rows}),"
                f" got {data['curriculum']['start_level']}"
            )
        data["deployment"] = asdict(deployment_from(data))
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(str(exc).strip("\"'")) from None
    return json.loads(json.dumps(data))  # plain YAML/JSON data: lists, not tuples


def config_sha256(config: Any) -> str:
    """SHA-256 of a resolved config (or a list of them) as canonical JSON."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=list)
    return hashlib.sha256(text.encode()).hexdigest()


def registry() -> dict[str, Any]:
    """The registry as data (`--list --json`): tasks and recipes with their stages."""
    return {
        "tasks": [
            {"name": t.name, "iterations": t.iterations, "description": t.description}
            for t in (_TASKS[n] for n in list_tasks())
        ],
        "recipes": [
            {
                "name": r.name,
                "description": r.description,
                "iterations": sum(s.iterations for s in r.stages),
                "stages": [
                    {
                        "name": s.name,
                        "task": s.task,
                        "iterations": s.iterations,
                        "overrides": dict(s.overrides),
                        "why": s.why,
                    }
                    for s in r.stages
                ],
            }
            for r in (_RECIPES[n] for n in list_recipes())
        ],
    }


def format_registry() -> str:
    """The registry as text (`--list`)."""
    data = registry()
    lines = ["tasks:"]
    for t in data["tasks"]:
        lines.append(f"  {t['name']:<24} {t['iterations']:>6} it  {t['description']}")
    lines.append("recipes:")
    for r in data["recipes"]:
        lines.append(f"  {r['name']} ({r['iterations']} it): {r['description']}")
        for i, s in enumerate(r["stages"], 1):
            sets = " ".join(f"{k}={v}" for k, v in s["overrides"].items())
            lines.append(
                f"    {i}. {s['name']:<10} {s['task']:<22} {s['iterations']:>6} it  {sets}"
            )
            if s["why"]:
                lines.append(f"       {s['why']}")
    return "\n".join(lines)


# ---- the tasks and recipe of the shipped policy -------------------------------------------


def aliengo_z1_flat_cfg() -> LocomotionEnvConfig:
    """The shipped policy's final env settings (its `config.yaml`) on flat ground: the
    deployment contact model, tracking terms raised where stages 2-11 found the policy lazy,
    a lifted swing, commands held 2-6 s, arm poses clear of the robot."""
    cfg = make_flat_cfg()
    cfg.num_envs = 512
    cfg.rewards.update(
        base_linear_velocity_precise=4.0,  # stage 9: walked 0.13 m/s slow at 0.45 m/s
        yaw_rate_precise=3.0,  # stages 5-6: in-place turns too slow
        base_pitch_precise=6.0,  # stage 11: pitch RMSE at the bar with 2-6 s holds
        feet_height_clearance_precise=1.0,  # stage 8: backward walks shuffled
    )
    cfg.commands.resample_s = (2.0, 6.0)  # stage 10: falls came just after command changes
    cfg.randomization.arm_clear_of_robot = True  # stage 8: the deployment never draws them
    # the curriculum grid the rough task switches on: row 0 flat, row 1 the rough protocol's
    cfg.terrain.rows = 2
    cfg.terrain.max_bump = 0.05
    cfg.terrain.max_slope = 0.3
    cfg.terrain.max_step = 0.05
    return cfg


def aliengo_z1_rough_cfg() -> LocomotionEnvConfig:
    """`aliengo_z1_flat_cfg` on the two-row curriculum (flat; bumps 5 cm, slopes 0.3, steps
    5 cm): the ground of the shipped policy's stages 8-11."""
    cfg = aliengo_z1_flat_cfg()
    cfg.terrain.enabled = True
    return cfg


def aliengo_z1_rough_full_cfg() -> LocomotionEnvConfig:
    """The six-row curriculum up to bumps 6 cm, slopes 0.35, steps 8 cm (`TerrainCurriculum`'s
    defaults), harder than the rough protocol."""
    cfg = aliengo_z1_rough_cfg()
    defaults = type(cfg.terrain)(enabled=True)
    cfg.terrain = defaults
    return cfg


def aliengo_z1_flat_push_cfg() -> LocomotionEnvConfig:
    """Flat ground with pushes of 0.4-0.8 m/s in a uniform direction every 10-15 s."""
    cfg = aliengo_z1_flat_cfg()
    cfg.randomization.push_speed = (0.4, 0.8)
    return cfg


def aliengo_z1_ppo_cfg() -> dict[str, Any]:
    """The shipped policy's PPO: an actor left-right symmetric by construction, entropy 0.001,
    a checkpoint every 25 iterations."""
    from binwalker.locomotion.symmetric_model import SYMMETRIC_ACTOR

    ppo = make_ppo_cfg()
    ppo["actor"]["class_name"] = SYMMETRIC_ACTOR
    ppo["algorithm"]["entropy_coef"] = 0.001
    ppo["save_interval"] = 25
    return ppo


def _register_builtin() -> None:
    common = {"ppo": aliengo_z1_ppo_cfg}
    register_task(
        "aliengo-z1-flat",
        aliengo_z1_flat_cfg,
        iterations=2500,
        description="flat ground, the shipped policy's final settings",
        **common,
    )
    register_task(
        "aliengo-z1-rough",
        aliengo_z1_rough_cfg,
        iterations=1000,
        description="two-row curriculum: flat, and bumps 5 cm / slopes 0.3 / steps 5 cm",
        **common,
    )
    register_task(
        "aliengo-z1-rough-full",
        aliengo_z1_rough_full_cfg,
        iterations=1000,
        description="six-row curriculum up to bumps 6 cm, slopes 0.35, steps 8 cm",
        **common,
    )
    register_task(
        "aliengo-z1-flat-push",
        aliengo_z1_flat_push_cfg,
        iterations=1000,
        description="flat ground, pushes of 0.4-0.8 m/s in any direction",
        **common,
    )
    register_recipe(
        "shipped",
        SHIPPED_STAGES,
        description="the shipped policy's settings from the first iteration, in three stages",
    )


SHIPPED_STAGES = (
    Stage(
        "walk",
        "aliengo-z1-flat",
        1500,
        {"ppo.algorithm.entropy_coef": 0.005},
        why="learn to walk and track the five commands on flat ground with the final reward "
        "weights, elliptic cones and the symmetric actor; rsl-rl's entropy 0.005 to explore",
    ),
    Stage(
        "settle",
        "aliengo-z1-flat",
        1000,
        {"curriculum.action_std_max": 0.43},
        why="less exploration noise (action std capped at 0.43, entropy 0.001): with std 0.86 "
        "most episodes fell under elliptic cones",
    ),
    Stage(
        "rough",
        "aliengo-z1-rough",
        1000,
        why="the two-row curriculum, robots starting on the flat row and promoted to the rough "
        "protocol's ground",
    ),
)

_register_builtin()
