"""The runtime loop on simulated time, wired as the paper's block scheme (Fig. 2).

Rates (all derived from the model timestep, no wall clock, no threads):

- physics: `mj_step` every `model.opt.timestep` (0.002 s = 500 Hz); legs, arm and gripper are
  MuJoCo position actuators, i.e. PD servos evaluated inside the physics step; after each
  step the robot's sensors are read and its state estimator updated (`state`, 500 Hz);
- leg controller and mission: every `legs.control_dt` (0.02 s = 50 Hz); the mission's output
  (velocity + height/pitch command, arm and gripper joint targets) is applied right before the
  leg controller's `update`;
- camera + perception: every `camera_period_s` (default 0.08 s = 12.5 Hz) while the mission
  wants detections; IK runs on demand inside the mission;
- observers (scoring, video): each at its own period.

Data flow is one way: camera -> perception -> mission -> (IK, primitives, velocity commands) ->
leg controller + arm PD -> physics.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from binwalker.locomotion.interface import BaseCommand, LegController
from binwalker.mission.interfaces import Camera, CameraFrame, ItemEstimate, Perceiver, Proprio
from binwalker.robot.index import RobotIndex

# MuJoCo's warnings of a state gone bad (it resets the state after them)
UNSTABLE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


@dataclass(frozen=True)
class Actuation:
    """The mission's output for one control period.

    base: velocity and pose command for the leg controller; q_arm (6,) arm joint targets [rad]
    and q_gripper [rad] for the position servos (None: keep the previous targets).
    """

    base: BaseCommand = field(default_factory=BaseCommand)
    q_arm: np.ndarray | None = None
    q_gripper: float | None = None


class Brain(Protocol):
    """The mission as the loop drives it."""

    @property
    def wants_perception(self) -> bool: ...

    @property
    def finished(self) -> bool: ...

    def on_detections(
        self, proprio: Proprio, frame: CameraFrame, detections: list[ItemEstimate]
    ) -> None: ...

    def tick(self, proprio: Proprio) -> Actuation: ...


# Writes arm (6) + gripper targets (7,) [rad] into data.ctrl (e.g. with gravity compensation).
ArmServo = Callable[[mujoco.MjModel, mujoco.MjData, RobotIndex, np.ndarray], None]


@dataclass
class Observer:
    """A callback `fn(t, data, loop)` run every `period_s` of simulated time [s]."""

    period_s: float
    fn: Callable[[float, mujoco.MjData, RuntimeLoop], None]
    next_t: float = 0.0


@dataclass
class LoopStats:
    """Counts and wall time [s] per block (for the report and the rate tests)."""

    physics_steps: int = 0
    control_ticks: int = 0
    camera_frames: int = 0
    wall_s: dict[str, float] = field(
        default_factory=lambda: {
            "physics": 0.0,
            "legs": 0.0,
            "mission": 0.0,
            "camera": 0.0,
            "perception": 0.0,
            "tags": 0.0,
            "observers": 0.0,
        }
    )


def proprio_from_data(
    data: mujoco.MjData, idx: RobotIndex, ground_z: Callable[[float, float], float] | None = None
) -> Proprio:
    """The simulator's truth as the mission's state: base pose and arm/gripper joints."""
    p = data.qpos[idx.base_qpos[:3]].copy()
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, data.qpos[idx.base_qpos[3:]])
    return proprio_at(float(data.time), p, R.reshape(3, 3), data, idx, ground_z)


def proprio_at(
    t: float,
    p: np.ndarray,
    R: np.ndarray,
    data: mujoco.MjData,
    idx: RobotIndex,
    ground_z: Callable[[float, float], float] | None = None,
    fix_walk_m: float | None = 0.0,
) -> Proprio:
    """The mission's state with the base at position `p` (3,) [m] and rotation `R` (3, 3)
    (world from base): the robot's estimate, or the truth; arm and gripper angles from the
    joints' encoders (read from `data`: the arm's encoders are exact to the servos' needs);
    the ground height under the base from `ground_z` (0 when None); `fix_walk_m` as
    `Proprio.fix_walk_m`."""
    yaw = math.atan2(R[1, 0], R[0, 0])
    pitch = math.asin(float(np.clip(-R[2, 0], -1.0, 1.0)))
    tilt = math.acos(float(np.clip(R[2, 2], -1.0, 1.0)))
    q_arm = data.qpos[idx.arm_qpos].copy() if idx.arm_qpos is not None else np.zeros(6)
    q_grip = float(data.qpos[idx.gripper_qpos]) if idx.gripper_qpos is not None else 0.0
    gz = 0.0 if ground_z is None else float(ground_z(float(p[0]), float(p[1])))
    return Proprio(
        t=t,
        p_world=np.asarray(p, float).copy(),
        yaw=yaw,
        pitch=pitch,
        tilt=tilt,
        q_arm=q_arm,
        q_gripper=q_grip,
        R_world_base=np.asarray(R, float).copy(),
        ground_z=gz,
        fix_walk_m=fix_walk_m,
    )


class StateSource(Protocol):
    """The robot's own state knowledge, updated after every physics step
    (`estimation.onboard.Onboard`, or `estimation.tag_localiser.TagLocaliser`): `pose()` ->
    (position (3,) [m], rotation (3, 3) world from base) in the map frame. A source that
    looks at the camera (`TagLocaliser`) also has `wants_frame(t) -> bool`,
    `observe_frame(frame)`, `fix_walk_m() -> float | None` (`Proprio.fix_walk_m`) and
    `take_shift() -> (3, 3) | None`: the move of the map frame since the last tick, handed to
    the mission's and perception's `shift_map(D)` (their tracks stay put in odometry)."""

    def step(self, data: mujoco.MjData) -> object: ...

    def pose(self) -> tuple[np.ndarray, np.ndarray]: ...


class RuntimeLoop:
    """Steps one scene under a leg controller and a mission (`Brain`) on simulated time."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        idx: RobotIndex,
        legs: LegController,
        brain: Brain,
        camera: Camera | None = None,
        perceiver: Perceiver | None = None,
        camera_period_s: float = 0.08,
        observers: tuple[Observer, ...] = (),
        ground_z: Callable[[float, float], float] | None = None,
        arm_servo: ArmServo | None = None,
        state: StateSource | None = None,
    ) -> None:
        self.model, self.data, self.idx = model, data, idx
        self.state = state  # None: the mission reads the simulator's truth
        self.arm_servo = arm_servo
        self.legs, self.brain = legs, brain
        self.camera, self.perceiver = camera, perceiver
        dt = float(model.opt.timestep)
        self.physics_dt = dt
        self.control_decimation = max(1, int(round(legs.control_dt / dt)))
        self.camera_decimation = max(1, int(round(camera_period_s / dt)))
        if self.camera_decimation % self.control_decimation:
            # keep camera ticks on control ticks so a frame's detections reach the same tick
            self.camera_decimation = self.control_decimation * max(
                1, round(self.camera_decimation / self.control_decimation)
            )
        self.observers = list(observers)
        self.ground_z = ground_z
        self.stats = LoopStats()
        self.last_frame: CameraFrame | None = None
        self.last_detections: list[ItemEstimate] = []
        self.last_actuation = Actuation()
        self._step = 0
        self.unstable: str | None = None  # why the physics went unstable, once it has
        self._warnings0 = [data.warning[w].number for w in UNSTABLE_WARNINGS]

    @property
    def t(self) -> float:
        return float(self.data.time)

    @property
    def control_hz(self) -> float:
        return 1.0 / (self.control_decimation * self.physics_dt)

    @property
    def camera_hz(self) -> float:
        return 1.0 / (self.camera_decimation * self.physics_dt)

    def proprio(self) -> Proprio:
        """The mission's view of the robot: the state source's pose, else the truth."""
        if self.state is None:
            return proprio_from_data(self.data, self.idx, self.ground_z)
        p, R = self.state.pose()
        fix = getattr(self.state, "fix_walk_m", None)
        walk = None if fix is None else fix()
        return proprio_at(self.t, p, R, self.data, self.idx, self.ground_z, walk)

    def _clock(self, key: str, t0: float) -> float:
        now = time.perf_counter()
        self.stats.wall_s[key] += now - t0
        return now

    def control_tick(self) -> None:
        """One 50 Hz period: (camera -> perception -> mission) -> legs + arm -> physics steps."""
        data, idx = self.data, self.idx
        t0 = time.perf_counter()
        due = self._step % self.camera_decimation == 0 and self.camera is not None
        perceive = due and self.perceiver is not None and self.brain.wants_perception
        wants_frame = getattr(self.state, "wants_frame", None)
        look = due and wants_frame is not None and wants_frame(self.t)
        if look:  # fiducial tags in view: fix the pose before perception uses it
            capture_tags = getattr(self.camera, "capture_tags", self.camera.capture)
            tag_frame = capture_tags(data, self.t)
            t0 = self._clock("camera", t0)
            self.stats.camera_frames += 1
            self.state.observe_frame(tag_frame)  # type: ignore[union-attr]
            t0 = self._clock("tags", t0)
        if perceive:
            proprio = self.proprio()
            frame = self.camera.capture(data, self.t)
            t0 = self._clock("camera", t0)
            self.stats.camera_frames += 1
            detections = self.perceiver.process(frame)
            t0 = self._clock("perception", t0)
            self.brain.on_detections(proprio, frame, detections)
            self.last_frame, self.last_detections = frame, detections
        act = self.brain.tick(self.proprio())
        self.last_actuation = act
        t0 = self._clock("mission", t0)
        self.legs.set_command(act.base)
        self.legs.update(data)
        q_arm, q_gripper = act.q_arm, act.q_gripper
        override = getattr(self.legs, "arm_override", None)  # standing up: it needs the arm
        if override is not None:
            q_arm, q_gripper = override[:6], float(override[6])
        if self.arm_servo is not None and q_arm is not None and q_gripper is not None:
            self.arm_servo(self.model, data, idx, np.append(q_arm, q_gripper))
        else:
            if q_arm is not None and idx.arm_ctrl is not None:
                data.ctrl[idx.arm_ctrl] = q_arm
            if q_gripper is not None and idx.gripper_ctrl is not None:
                data.ctrl[idx.gripper_ctrl] = q_gripper
        t0 = self._clock("legs", t0)
        t_before = float(data.time)
        for _ in range(self.control_decimation):
            mujoco.mj_step(self.model, data)
            if self.state is not None:
                self.state.step(data)
        self._check_stable(t_before)
        self._step += self.control_decimation
        self.stats.physics_steps += self.control_decimation
        self.stats.control_ticks += 1
        take_shift = getattr(self.state, "take_shift", None)
        shift = None if take_shift is None else take_shift()
        if shift is not None:  # a tag fix moved the map: what is held in odometry moves with it
            for part in (self.brain, self.perceiver):
                move = getattr(part, "shift_map", None)
                if move is not None:
                    move(shift)
        t0 = self._clock("physics", t0)
        for ob in self.observers:
            if self.t + 1e-9 >= ob.next_t:
                ob.fn(self.t, data, self)
                ob.next_t += ob.period_s
        self._clock("observers", t0)

    def _check_stable(self, t_before: float) -> None:
        """Record why the physics went unstable, if it did in the last steps: MuJoCo's
        bad-state warnings (it then resets the state, so time runs backwards) or a non-finite
        state. The first reason is kept in `unstable`."""
        if self.unstable is not None:
            return
        data = self.data
        for w, n0 in zip(UNSTABLE_WARNINGS, self._warnings0, strict=True):
            info = data.warning[w]
            if info.number > n0:
                self.unstable = (
                    f"simulation unstable at t = {t_before:.2f} s: MuJoCo {w.name} "
                    f"(degree of freedom {info.lastinfo})"
                )
                return
        if float(data.time) < t_before:
            self.unstable = f"simulation unstable at t = {t_before:.2f} s: MuJoCo reset the state"
        elif not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()):
            self.unstable = f"simulation unstable at t = {t_before:.2f} s: non-finite state"

    def run(self, t_end: float, stop: Callable[[], bool] | None = None) -> LoopStats:
        """Run until sim time `t_end` [s], the mission finishes, `stop()` is true, or the
        physics goes unstable (`unstable` then says why)."""
        while self.t < t_end - 1e-9 and not self.brain.finished and self.unstable is None:
            if stop is not None and stop():
                break
            self.control_tick()
        return self.stats
