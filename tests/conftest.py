"""Shared fixtures: compiled models are cached per session (compiling takes ~0.1 s each)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
# detector checkpoints trusted by the tests' own training runs go to a store of their own
os.environ["BINWALKER_TRUST_FILE"] = str(
    Path(tempfile.mkdtemp(prefix="binwalker-trust-")) / "trusted_checkpoints.json"
)

import mujoco
import pytest

# Importing tensordict (rsl-rl's, through torch.compile's triton probe) in a process that has
# already rendered with MuJoCo (EGL or OSMesa) crashes it with a segmentation fault on these
# machines; import it before any test renders, so that the tests may run in any order.
try:
    import tensordict  # noqa: F401
except ImportError:  # the training extra is not installed: nothing imports it later
    pass

from binwalker.robot.assembly import RobotConfig, build_robot_spec


@pytest.fixture(scope="session")
def robot_model() -> mujoco.MjModel:
    """Robot alone on a flat plane (no scene objects)."""
    spec = build_robot_spec(RobotConfig(visual_meshes=False))
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    return spec.compile()


@pytest.fixture(scope="session")
def shipped_network_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder whose checkpoint holds the shipped policy's network (its weights are
    those of the exported TorchScript module, less the mirror maps) with the shipped config."""
    import shutil

    import torch
    import yaml

    from binwalker.locomotion.export import build_actor
    from binwalker.locomotion.policy import DEFAULT_POLICY_DIR
    from binwalker.locomotion.symmetric_model import actor_weights

    run = tmp_path_factory.mktemp("shipped_network")
    shutil.copy(DEFAULT_POLICY_DIR / "config.yaml", run / "config.yaml")
    config = yaml.safe_load((run / "config.yaml").read_text())
    config["ppo"]["actor"]["class_name"] = "MLPModel"  # the state dict is the same either way
    actor = build_actor(config)
    shipped = torch.jit.load(str(DEFAULT_POLICY_DIR / "policy.pt")).state_dict()
    actor.load_state_dict({**actor.state_dict(), **actor_weights(shipped)})
    torch.save({"actor_state_dict": actor.state_dict()}, run / "model_7.pt")
    return run / "model_7.pt"
