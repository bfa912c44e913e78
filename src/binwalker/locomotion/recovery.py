"""Standing up after a fall: a scripted joint-space sequence for the legs and the arm, then the
locomotion policy again.

On rough ground the robot falls onto a side (the hard suite's falls: hard_04 and hard_09 lay on
their right side, roll 1.15 and 1.72 rad). The legs alone cannot roll it back: pushing the
lower legs against the ground at full hip torque left the roll where it was. The arm can: turned
to the low side and leant down onto the ground it levers the base over onto its belly. From
there the legs stand up with gravity feed-forward (`standing_targets`), and the policy takes
over standing still.

Phases (`PHASES`, durations in seconds at the control rate, cosine-blended between targets):

- tuck (1.0): legs folded (hips 0, thigh 1.3, calf -2.6 rad), arm turned towards the low side;
- roll (1.5): the upper arm leans down onto the ground on that side and rolls the base over;
- fold (1.0): arm back to its rest pose, legs still folded;
- crouch (0.8): feet under the hips, base at `CROUCH_HEIGHT`, with gravity feed-forward;
- rise (1.5): base height up to the standing height.

Lying on the belly already (|roll| < `BELLY_ROLL`), tuck and roll are skipped. A robot on its
back is not recovered (the sequence runs, the robot stays down; the mission gives up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from binwalker.locomotion.interface import BaseCommand, LegController
from binwalker.robot import constants as C
from binwalker.robot.index import RobotIndex
from binwalker.robot.stand import stance_leg_q, standing_targets

LEG_TUCK = np.array([0.0, 1.3, -2.6] * 4)  # [rad] legs folded under the base
ARM_PUSH_Q2, ARM_PUSH_Q3 = 2.2, -1.5  # [rad] upper arm leant down onto the ground
CROUCH_HEIGHT = 0.17  # [m]
STAND_HEIGHT = C.NOMINAL_BASE_HEIGHT - 0.0125  # [m] what the feed-forward stance reaches
BELLY_ROLL = 0.5  # [rad]


@dataclass(frozen=True)
class Phase:
    name: str
    duration: float  # [s]


PHASES: tuple[Phase, ...] = (
    Phase("tuck", 1.0),
    Phase("roll", 1.5),
    Phase("fold", 1.0),
    Phase("crouch", 0.8),
    Phase("rise", 1.5),
)


def base_roll(data: mujoco.MjData, idx: RobotIndex) -> float:
    """Roll of the base about its x axis [rad] (positive: left side up)."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, data.qpos[idx.base_qpos][3:7])
    return math.atan2(R[7], R[8])


class StandUpSequence:
    """One run of the phases from the state at `start`; `step` writes the leg PD targets and
    returns the arm + gripper targets (7,); `done` once the rise is over."""

    def __init__(self, model: mujoco.MjModel, idx: RobotIndex, data: mujoco.MjData) -> None:
        self.model, self.idx = model, idx
        roll = base_roll(data, idx)
        self.side = 1.0 if roll >= 0.0 else -1.0  # +1: lying on its right side
        on_belly = abs(roll) < BELLY_ROLL
        self.phases = tuple(p for p in PHASES if not (on_belly and p.name in ("tuck", "roll")))
        self.t = 0.0
        self.k = 0
        self._legs_from = data.qpos[idx.leg_qpos].copy()
        self._arm_from = data.qpos[idx.arm_qpos].copy()
        self.arm = self._arm_from.copy()

    @property
    def done(self) -> bool:
        return self.k >= len(self.phases)

    @property
    def phase(self) -> str:
        return "done" if self.done else self.phases[self.k].name

    def _targets(self, name: str) -> tuple[np.ndarray, np.ndarray, float | None]:
        """(legs, arm) targets at the end of phase `name`, and the base height of a stance
        phase (None: plain joint targets)."""
        arm_side = C.ARM_REST_Q.copy()
        arm_side[0] = -self.side * math.pi / 2
        if name == "tuck":
            return LEG_TUCK, arm_side, None
        if name == "roll":
            push = arm_side.copy()
            push[1:4] = [ARM_PUSH_Q2, ARM_PUSH_Q3, 0.0]
            return LEG_TUCK, push, None
        if name == "fold":
            return LEG_TUCK, C.ARM_REST_Q, None
        height = CROUCH_HEIGHT if name == "crouch" else STAND_HEIGHT
        return stance_leg_q(height, 0.0), C.ARM_REST_Q, height

    def step(self, data: mujoco.MjData, dt: float) -> np.ndarray:
        if self.done:
            raise RuntimeError("the stand-up sequence is over: start a new one")
        ph = self.phases[self.k]
        self.t += dt
        s = min(self.t / ph.duration, 1.0)
        a = 0.5 - 0.5 * math.cos(math.pi * s)
        legs, arm, height = self._targets(ph.name)
        if ph.name == "rise":  # the stance follows the height ramp
            legs = stance_leg_q(CROUCH_HEIGHT + a * (STAND_HEIGHT - CROUCH_HEIGHT), 0.0)
            q_legs = legs
        else:
            q_legs = (1.0 - a) * self._legs_from + a * legs
        if height is not None:
            q_legs = standing_targets(self.model, data, self.idx, q_legs)
        data.ctrl[self.idx.leg_ctrl] = q_legs
        self.arm = (1.0 - a) * self._arm_from + a * arm
        if s >= 1.0:
            self._legs_from, self._arm_from = legs.copy(), np.asarray(arm, float).copy()
            self.k, self.t = self.k + 1, 0.0
        return np.append(self.arm, C.GRIPPER_Q_CLOSED)


class RecoveringLegs:
    """A leg controller (the locomotion policy) that can stand up after a fall.

    `BaseCommand.stand_up` starts a `StandUpSequence` (again after one has ended, while the
    command still asks); during it the sequence drives the legs and, through `arm_override`,
    the arm; afterwards the inner controller is reset and drives again.
    """

    can_stand_up = True

    def __init__(self, inner: LegController, model: mujoco.MjModel, idx: RobotIndex) -> None:
        self.inner, self.model, self.idx = inner, model, idx
        self.control_dt = inner.control_dt
        self.command = BaseCommand()
        self.sequence: StandUpSequence | None = None
        self.stand_ups = 0  # sequences started
        self._arm: np.ndarray | None = None

    @property
    def cfg(self) -> Any:
        """The inner controller's config (its trained command ranges), or None."""
        return getattr(self.inner, "cfg", None)

    @property
    def recovering(self) -> bool:
        return self.sequence is not None

    @property
    def arm_override(self) -> np.ndarray | None:
        """Arm + gripper targets (7,) [rad] while standing up, else None."""
        return self._arm if self.sequence is not None else None

    def reset(self, data: mujoco.MjData) -> None:
        self.sequence = None
        self.inner.reset(data)

    def set_command(self, cmd: BaseCommand) -> None:
        self.command = cmd
        self.inner.set_command(cmd)

    def update(self, data: mujoco.MjData) -> None:
        if self.sequence is None and self.command.stand_up:
            self.sequence = StandUpSequence(self.model, self.idx, data)
            self.stand_ups += 1
        if self.sequence is None:
            self.inner.update(data)
            return
        self._arm = self.sequence.step(data, self.control_dt)
        if self.sequence.done:
            self.sequence = None
            self.inner.reset(data)
