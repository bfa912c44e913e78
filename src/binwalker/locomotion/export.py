"""`binwalker export`: a training checkpoint -> TorchScript + ONNX with the normaliser inside.

Checkpoints are read with `torch.load(weights_only=True)` (tensors and plain containers only).
The exported folder is what the package ships: `policy.onnx`, `policy.pt`, `config.yaml` (env
config of the run, needed to rebuild observations) and `train_report.json` when present.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from binwalker.errors import dumps
from binwalker.locomotion.observation import actor_obs_dim


def build_actor(run_config: dict[str, Any]) -> torch.nn.Module:
    """The rsl-rl actor a run config describes (its class: `MLPModel`, or the symmetric actor
    of `--symmetry actor`), with fresh weights."""
    from rsl_rl.models import MLPModel
    from tensordict import TensorDict

    from binwalker.locomotion.symmetric_model import SYMMETRIC_ACTOR, SymmetricMLPModel

    env = run_config["env"]
    dim = actor_obs_dim(int(env["history"]))
    actor_cfg = dict(run_config["ppo"]["actor"])
    classes = {"MLPModel": MLPModel, SYMMETRIC_ACTOR: SymmetricMLPModel}
    name = actor_cfg.pop("class_name")
    if name not in classes:
        raise ValueError(f"actor class {name!r} unknown; expected one of {sorted(classes)}")
    obs = TensorDict({"policy": torch.zeros(1, dim)}, batch_size=[1])
    return classes[name](obs, {"actor": ["policy"]}, "actor", 12, **actor_cfg)


def load_actor(checkpoint: Path, run_config: dict[str, Any]) -> torch.nn.Module:
    """Rebuild the rsl-rl actor from its config (`build_actor`) and load the checkpoint's
    weights."""
    actor = build_actor(run_config)
    state = torch.load(checkpoint, map_location="cpu", weights_only=True)
    if "actor_state_dict" not in state:
        raise KeyError(f"{checkpoint} has no 'actor_state_dict': not an rsl-rl PPO checkpoint")
    actor.load_state_dict(state["actor_state_dict"])
    actor.eval()
    return actor


def export_policy(
    checkpoint: Path, run_dir: Path, out_dir: Path, symmetric: bool | None = None
) -> dict[str, Any]:
    """Write policy.onnx and policy.pt (normaliser included) plus the run config to `out_dir`.

    `symmetric`: None exports the actor class the run config names. True exports the actor's
    left-right symmetric part, (f(o) + M_a f(M_o o)) / 2 (`symmetric_model.SymmetricMLPModel`,
    which loads a plain actor's weights unchanged); False the plain network f itself (the same
    weights of a symmetric actor, without the mirror). The written config.yaml names the
    exported class, and its `deployment` section the wrapper settings the policy loader applies.
    `out_dir` may not be `run_dir` (the files are copied from it)."""
    from binwalker.locomotion.symmetric_model import SYMMETRIC_ACTOR

    # the config the checkpoint was trained with (`model_<it>.yaml` beside it, written by
    # `train locomotion --task/--recipe`), else the run's
    config_path = checkpoint.with_suffix(".yaml")
    if not config_path.is_file():
        config_path = run_dir / "config.yaml"
    if not config_path.is_file():
        raise FileNotFoundError(f"{config_path} not found: export needs the run's config.yaml")
    if out_dir.resolve() == run_dir.resolve():
        raise ValueError(f"export into the run folder itself ({out_dir}): choose another --out")
    run_config = yaml.safe_load(config_path.read_text())
    source_class = run_config["ppo"]["actor"]["class_name"]
    if symmetric is not None:
        run_config["ppo"]["actor"]["class_name"] = SYMMETRIC_ACTOR if symmetric else "MLPModel"
    actor = load_actor(checkpoint, run_config)
    out_dir.mkdir(parents=True, exist_ok=True)
    onnx_module = actor.as_onnx().to("cpu").eval()
    dummy = onnx_module.get_dummy_inputs()
    torch.onnx.export(
        onnx_module,
        dummy,
        str(out_dir / "policy.onnx"),
        export_params=True,
        opset_version=18,
        input_names=["obs"],
        output_names=["actions"],
        dynamic_axes={"obs": {0: "batch"}, "actions": {0: "batch"}},
        dynamo=False,
    )
    jit_module = torch.jit.script(actor.as_jit().to("cpu").eval())
    jit_module.save(str(out_dir / "policy.pt"))
    if run_config["ppo"]["actor"]["class_name"] != source_class:
        (out_dir / "config.yaml").write_text(yaml.safe_dump(run_config, sort_keys=False))
    else:
        shutil.copy(config_path, out_dir / "config.yaml")
    # the whole run state (critic and optimizer too): `train locomotion --init-from OUT_DIR`
    # goes on from it; loaded with torch's safe loader
    shutil.copy(checkpoint, out_dir / "checkpoint.pt")
    report = run_dir / "train_report.json"
    if report.is_file():
        shutil.copy(report, out_dir / "train_report.json")
    max_err = verify_onnx(out_dir, actor)
    info = {
        "checkpoint": str(checkpoint),
        "out_dir": str(out_dir),
        "onnx_vs_torch_max_abs_err": max_err,
        "actor_class": run_config["ppo"]["actor"]["class_name"],
        "trained_actor_class": source_class,
    }
    (out_dir / "export.json").write_text(dumps(info))
    return info


def verify_onnx(out_dir: Path, actor: torch.nn.Module, n: int = 64, seed: int = 0) -> float:
    """Max |onnx - torch| over random observations (the export test asserts <= 1e-5)."""
    import onnxruntime as ort

    rng = np.random.default_rng(seed)
    dim = actor.obs_dim
    obs = rng.normal(0.0, 1.0, (n, dim)).astype(np.float32)
    sess = ort.InferenceSession(str(out_dir / "policy.onnx"), providers=["CPUExecutionProvider"])
    onnx_out = sess.run(["actions"], {"obs": obs})[0]
    from tensordict import TensorDict

    with torch.inference_mode():
        torch_out = actor(TensorDict({"policy": torch.from_numpy(obs)}, batch_size=[n])).numpy()
    return float(np.max(np.abs(onnx_out - torch_out)))
