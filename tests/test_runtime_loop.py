"""The runtime loop: rates on simulated time, data flow into the actuators, standing robot."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binwalker.locomotion.interface import BaseCommand, StandingLegs
from binwalker.mission.interfaces import CameraFrame, ItemEstimate, Proprio
from binwalker.robot import constants as C
from binwalker.runtime.loop import Actuation, RuntimeLoop, proprio_from_data
from binwalker.world.scene import SceneConfig, build_scene


class CountingBrain:
    """Records every call; wants perception only during the first second."""

    def __init__(self, q_arm: np.ndarray) -> None:
        self.ticks: list[float] = []
        self.frames: list[float] = []
        self.q_arm = q_arm

    @property
    def wants_perception(self) -> bool:
        return not self.ticks or self.ticks[-1] < 1.0

    @property
    def finished(self) -> bool:
        return False

    def on_detections(self, proprio: Proprio, frame: CameraFrame, dets: list[ItemEstimate]) -> None:
        assert abs(proprio.t - frame.t) < 1e-9
        self.frames.append(frame.t)

    def tick(self, proprio: Proprio) -> Actuation:
        self.ticks.append(proprio.t)
        return Actuation(BaseCommand(height=-0.03), self.q_arm, C.GRIPPER_Q_OPEN)


class FakeCamera:
    def __init__(self) -> None:
        self.calls = 0

    def capture(self, data: mujoco.MjData, t: float) -> CameraFrame:
        self.calls += 1
        return CameraFrame(t, np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.float32))


class TwoStreamCamera(FakeCamera):
    """A perception stream and a tag stream of another size, as `D435Camera` has."""

    def __init__(self) -> None:
        super().__init__()
        self.tag_calls = 0

    def capture_tags(self, data: mujoco.MjData, t: float) -> CameraFrame:
        self.tag_calls += 1
        return CameraFrame(t, np.zeros((8, 8, 3), np.uint8), np.zeros((8, 8), np.float32))


class LookingState:
    """A state source that wants a tag frame during the second half of each second."""

    def __init__(self) -> None:
        self.seen: list[tuple[float, tuple[int, ...]]] = []

    def step(self, data: mujoco.MjData) -> None:
        pass

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array([0.0, 0.0, 0.4]), np.eye(3)

    def wants_frame(self, t: float) -> bool:
        return t % 1.0 >= 0.5

    def observe_frame(self, frame: CameraFrame) -> int:
        self.seen.append((frame.t, frame.rgb.shape))
        return 0


class NoPerception:
    def reset(self) -> None:
        pass

    def process(self, frame: CameraFrame) -> list[ItemEstimate]:
        return []


@pytest.fixture(scope="module")
def scene():
    return build_scene(SceneConfig(station=None))


def test_rates_and_one_way_flow_on_sim_time(scene) -> None:
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    legs = StandingLegs(scene.model, scene.index)
    q_arm = C.ARM_REST_Q + np.array([0.2, 0.0, 0.0, 0.0, 0.0, 0.0])
    brain = CountingBrain(q_arm)
    cam = FakeCamera()
    loop = RuntimeLoop(
        scene.model, data, scene.index, legs, brain, cam, NoPerception(), camera_period_s=0.08
    )
    assert scene.model.opt.timestep == pytest.approx(0.002)
    stats = loop.run(2.0)
    assert loop.t == pytest.approx(2.0)
    assert stats.physics_steps == 1000  # 500 Hz
    assert stats.control_ticks == 100 and len(brain.ticks) == 100  # 50 Hz
    assert np.allclose(np.diff(brain.ticks), 0.02)
    # 12.5 Hz while the brain wants detections (first second only)
    assert cam.calls == len(brain.frames) == 13
    assert np.allclose(np.diff(brain.frames), 0.08)
    assert loop.camera_hz == pytest.approx(12.5) and loop.control_hz == pytest.approx(50.0)
    # the actuation reached the servos, and the robot stands at the commanded height
    assert np.allclose(data.ctrl[scene.index.arm_ctrl], q_arm)
    assert data.ctrl[scene.index.gripper_ctrl] == pytest.approx(C.GRIPPER_Q_OPEN)
    assert np.abs(data.qpos[scene.index.arm_qpos] - q_arm).max() < 0.05
    pr = proprio_from_data(data, scene.index)
    assert pr.tilt < 0.05
    assert pr.p_world[2] == pytest.approx(C.NOMINAL_BASE_HEIGHT - 0.0125 - 0.03, abs=0.01)


def test_tag_frames_come_from_the_tag_stream_when_the_state_source_looks(scene) -> None:
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    legs = StandingLegs(scene.model, scene.index)
    brain, cam, state = CountingBrain(C.ARM_REST_Q.copy()), TwoStreamCamera(), LookingState()
    loop = RuntimeLoop(
        scene.model, data, scene.index, legs, brain, cam, NoPerception(), 0.08, state=state
    )
    loop.run(2.0)
    # perception frames (first second) and tag frames (t mod 1 >= 0.5) each from their stream
    assert cam.calls == len(brain.frames) == 13
    assert cam.tag_calls == len(state.seen) == 12
    assert all(shape == (8, 8, 3) and t % 1.0 >= 0.5 for t, shape in state.seen)
    assert loop.stats.camera_frames == 25


def test_proprio_frames_round_trip(scene) -> None:
    data = mujoco.MjData(scene.model)
    scene.index.set_standing(scene.model, data, x=1.0, y=-2.0, yaw=0.7)
    pr = proprio_from_data(data, scene.index)
    assert pr.yaw == pytest.approx(0.7) and pr.tilt == pytest.approx(0.0, abs=1e-9)
    p = np.array([0.6, 0.1, -0.3])
    assert np.allclose(pr.world_to_base(pr.base_to_world(p)), p)
    ahead = pr.base_to_world(np.array([1.0, 0.0, 0.0]))
    assert np.allclose(ahead[:2] - pr.p_world[:2], [np.cos(0.7), np.sin(0.7)])


def test_an_unstable_simulation_stops_the_loop_and_says_why(scene) -> None:
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    legs = StandingLegs(scene.model, scene.index)
    loop = RuntimeLoop(scene.model, data, scene.index, legs, CountingBrain(C.ARM_REST_Q.copy()))
    loop.run(0.2)
    assert loop.unstable is None and loop.t == pytest.approx(0.2)
    data.qvel[0] = np.nan  # a state gone bad: MuJoCo warns and resets it
    loop.run(1.0)
    assert loop.unstable is not None and "simulation unstable at t = 0.20 s" in loop.unstable
    assert "mjWARN_BADQ" in loop.unstable
    assert loop.t < 0.3  # the loop stopped at the first bad step, not at t_end
