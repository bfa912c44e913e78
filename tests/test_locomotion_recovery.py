"""Standing up after a fall: the robot lying on a side (as it fell in the hard suite) rolls onto
its belly with the arm, stands up and the policy holds it upright."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from binwalker.locomotion.interface import BaseCommand
from binwalker.locomotion.policy import LocomotionPolicy, shipped_policy_available
from binwalker.locomotion.recovery import PHASES, RecoveringLegs, StandUpSequence, base_roll
from binwalker.manipulation.sim import apply_arm_targets
from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig
from binwalker.world.scene import SceneConfig, build_scene

pytestmark = pytest.mark.skipif(not shipped_policy_available(), reason="no shipped policy")


def _lying(roll: float):
    """A scene with the robot dropped onto a side (`roll` [rad]) and settled there 1.5 s."""
    scene = build_scene(SceneConfig(station=None, robot_cfg=RobotConfig(visual_meshes=False)))
    m, d, idx = scene.model, mujoco.MjData(scene.model), scene.index
    scene.reset(d)
    base = idx.base_qpos
    d.qpos[base[:3]] = [0.0, 0.0, 0.3]
    d.qpos[base[3:7]] = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
    d.ctrl[idx.leg_ctrl] = C.LEG_DEFAULT_Q
    mujoco.mj_forward(m, d)
    for _ in range(750):
        apply_arm_targets(m, d, idx, np.append(C.ARM_REST_Q, 0.0))
        mujoco.mj_step(m, d)
    return scene, m, d, idx


def _tilt(d: mujoco.MjData) -> float:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, d.qpos[3:7])
    return math.acos(max(-1.0, min(1.0, R[8])))


def _step(legs, m, d, idx, seconds: float, cmd: BaseCommand) -> None:
    decim = round(legs.control_dt / m.opt.timestep)
    for _ in range(round(seconds / legs.control_dt)):
        legs.set_command(cmd)
        legs.update(d)
        arm = legs.arm_override
        apply_arm_targets(m, d, idx, arm if arm is not None else np.append(C.ARM_REST_Q, 0.0))
        for _ in range(decim):
            mujoco.mj_step(m, d)


@pytest.mark.parametrize("roll", [1.6, -1.2])
def test_a_robot_on_its_side_stands_up_and_the_policy_holds_it(roll: float) -> None:
    scene, m, d, idx = _lying(roll)
    assert _tilt(d) > 0.9, "the robot should be lying down before the test"
    legs = RecoveringLegs(LocomotionPolicy(m, idx), m, idx)
    _step(legs, m, d, idx, 0.1, BaseCommand(stand_up=True))
    assert legs.recovering and legs.stand_ups == 1
    _step(legs, m, d, idx, sum(p.duration for p in PHASES), BaseCommand())
    assert not legs.recovering  # the sequence ran to its end without being asked again
    _step(legs, m, d, idx, 2.0, BaseCommand())  # the policy stands
    height = d.qpos[2] - scene.ground_height(d.qpos[0], d.qpos[1])
    assert _tilt(d) < 0.2 and height > 0.3, (_tilt(d), height)
    assert legs.stand_ups == 1


def test_on_its_belly_it_only_stands_up() -> None:
    _, m, d, idx = _lying(0.0)
    d.qpos[idx.base_qpos[2]] = 0.12  # as low as after a fall on the belly
    d.qpos[idx.leg_qpos] = np.array([0.0, 1.3, -2.6] * 4)
    mujoco.mj_forward(m, d)
    assert abs(base_roll(d, idx)) < 0.1
    seq = StandUpSequence(m, idx, d)
    assert [p.name for p in seq.phases] == ["fold", "crouch", "rise"]
    on_side = _lying(1.6)
    assert StandUpSequence(on_side[1], on_side[3], on_side[2]).phases == PHASES
