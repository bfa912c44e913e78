"""What the mission and manipulation layers need from a leg controller.

Two implementations: `StandingLegs` (no policy, stands still at a commanded height and pitch on
flat ground, ignores velocities) and the RL locomotion policy (`binwalker.locomotion.policy`),
which tracks all five commands.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco

from binwalker.robot import constants as C
from binwalker.robot.index import RobotIndex
from binwalker.robot.stand import StandController


@dataclass(frozen=True)
class BaseCommand:
    """Base command in the base's heading frame.

    vx, vy: linear velocity [m/s]; wz: yaw rate [rad/s]; height: offset from the nominal base
    height 0.35 m [m]; pitch: base pitch, positive nose down [rad]. stand_up: the robot has
    fallen, stand up (leg controllers with `can_stand_up`; the others ignore it).
    """

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0
    height: float = 0.0
    pitch: float = 0.0
    stand_up: bool = False


class LegController(Protocol):
    control_dt: float  # [s] between `update` calls

    def reset(self, data: mujoco.MjData) -> None: ...

    def set_command(self, cmd: BaseCommand) -> None: ...

    def update(self, data: mujoco.MjData) -> None:
        """Write the 12 leg PD targets into `data.ctrl`."""
        ...


class StandingLegs:
    """LegController that only stands (height and pitch tracked, velocities ignored)."""

    control_dt = 0.02

    def __init__(self, model: mujoco.MjModel, idx: RobotIndex) -> None:
        self._stand = StandController(model, idx, height=C.NOMINAL_BASE_HEIGHT - 0.0125)
        self.command = BaseCommand()

    def reset(self, data: mujoco.MjData) -> None:
        self.set_command(BaseCommand())

    def set_command(self, cmd: BaseCommand) -> None:
        self.command = cmd
        self._stand.set_pose(C.NOMINAL_BASE_HEIGHT - 0.0125 + cmd.height, cmd.pitch)

    def update(self, data: mujoco.MjData) -> None:
        self._stand.update(data)
