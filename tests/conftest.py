"""Shared fixtures: compiled models are cached per session (compiling takes ~0.1 s each)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import pytest

from binwalker.robot.assembly import RobotConfig, build_robot_spec


@pytest.fixture(scope="session")
def robot_model() -> mujoco.MjModel:
    """Robot alone on a flat plane (no scene objects)."""
    spec = build_robot_spec(RobotConfig(visual_meshes=False))
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1])
    return spec.compile()
