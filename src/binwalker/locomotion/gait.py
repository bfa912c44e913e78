"""Periodic trot generator: gait clock, contact suggestion and swing-height reference.

Pure functions of time and parameters, batched over environments. Legs in policy order
FL, FR, RL, RR. A leg is in stance while its phase is below the duty factor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GaitConfig:
    step_frequency: float = 1.4  # [Hz]
    duty_factor: float = 0.6  # stance fraction of a cycle
    phase_offsets: tuple[float, float, float, float] = (0.0, 0.5, 0.5, 0.0)  # trot
    swing_height: float = 0.05  # [m] apex of the swing-foot reference
    stand_threshold: float = 0.05  # |command| below which the clock stops (all feet down)


def leg_phases(t: np.ndarray, cfg: GaitConfig) -> np.ndarray:
    """Phase in [0, 1) of each leg at times `t` [s], shape (N,) -> (N, 4)."""
    t = np.asarray(t, dtype=np.float64).reshape(-1, 1)
    return (t * cfg.step_frequency + np.asarray(cfg.phase_offsets)) % 1.0


def is_moving_command(cmd_vel: np.ndarray, cfg: GaitConfig) -> np.ndarray:
    """True where the velocity command (N, 3) asks the robot to walk, shape (N,)."""
    return np.linalg.norm(cmd_vel, axis=-1) > cfg.stand_threshold


def desired_contact(phases: np.ndarray, moving: np.ndarray, cfg: GaitConfig) -> np.ndarray:
    """Contact suggestion c_des (N, 4) in {0, 1}: stance while phase < duty; all 1 when standing."""
    stance = phases < cfg.duty_factor
    return np.where(moving[:, None], stance, True).astype(np.float32)


def swing_height_reference(phases: np.ndarray, moving: np.ndarray, cfg: GaitConfig) -> np.ndarray:
    """Desired foot height above the terrain (N, 4) [m]: a sine arch over the swing phase."""
    swing = np.clip((phases - cfg.duty_factor) / (1.0 - cfg.duty_factor), 0.0, 1.0)
    arch = cfg.swing_height * np.sin(np.pi * swing) * (phases >= cfg.duty_factor)
    return np.where(moving[:, None], arch, 0.0).astype(np.float32)


def clock_features(phases: np.ndarray, moving: np.ndarray) -> np.ndarray:
    """Policy clock input (N, 8): sin and cos of each leg's phase, zeros when standing."""
    ang = 2.0 * np.pi * phases
    feats = np.concatenate([np.sin(ang), np.cos(ang)], axis=-1)
    return (feats * moving[:, None]).astype(np.float32)
