"""BinWalker: autonomous litter collection with a legged manipulator, in MuJoCo."""

import os

# Headless rendering by default (software EGL works on machines without a GPU).
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
