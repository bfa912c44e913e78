"""Simulated proprioceptive sensors of the deployed robot, read once per physics step (500 Hz).

Every reading comes from MuJoCo's own sensors in `data.sensordata` (accelerometer and gyroscope
at the trunk's `imu` site, joint-position sensors, touch sensors at the foot sites), so all of
one frame belong to the same instant: the state at the start of the last `mj_step`.

- IMU (`ImuConfig`): specific force [m/s^2] and angular rate [rad/s] in the base frame (the
  `imu` site sits at the trunk origin, axis-aligned), each with white noise and a bias that
  walks. Figures of a Bosch BMI088, a MEMS IMU of the class fitted to legged robots (noise
  densities from its datasheet, BST-BMI088-DS001: gyro 0.014 deg/s/sqrt(Hz), accelerometer
  175 ug/sqrt(Hz); gyro bias stability 2 deg/h, Bosch's product figure). Modelling choices
  (not datasheet figures): the gyro bias walks by its bias stability in an hour; the
  accelerometer bias walks at 1e-4 m/s^2/sqrt(s); the turn-on biases are the residuals of the
  start-up calibration, the gyro's that of a 2 s average standing still (noise density /
  sqrt(2 s)), the accelerometer's 2 mg (after a multi-position calibration; uncalibrated MEMS
  offsets are ~10x that).
- Joint encoders (`EncoderConfig`): positions quantised to 2^16 counts per joint revolution
  (an assumption: no public figure for the Aliengo's motors), velocities by finite differences
  of the quantised positions over one step, as the robot's low-level loop computes them.
- Foot contact (`ContactConfig`): the foot-site normal force [N] plus white noise, contact when it
  exceeds a threshold (20 N; noise 3 N: assumptions, the robot's weight on two feet is ~160 N).

Faults for tests and evaluation: `ProprioceptiveSensors.drop_imu(t0, duration)` makes the IMU
deliver no samples in that window (`SensorFrame.imu_ok` False, gyro and accel NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from binwalker.robot import constants as C

G0 = 9.80665  # standard gravity [m/s^2]
DEG = math.pi / 180.0


@dataclass(frozen=True)
class ImuConfig:
    """Continuous-time IMU error figures (SI units; see the module docstring for sources)."""

    gyro_noise_density: float = 0.014 * DEG  # [rad/s/sqrt(Hz)]
    accel_noise_density: float = 175e-6 * G0  # [m/s^2/sqrt(Hz)]
    gyro_bias_walk: float = 2.0 / 3600.0 * DEG / 60.0  # [rad/s/sqrt(s)]: 2 deg/h in 1 h
    accel_bias_walk: float = 1e-4  # [m/s^2/sqrt(s)]
    gyro_bias_init: float = 0.014 * DEG / math.sqrt(2.0)  # [rad/s] std per axis
    accel_bias_init: float = 2e-3 * G0  # [m/s^2] std per axis


@dataclass(frozen=True)
class EncoderConfig:
    counts_per_rev: int = 2**16  # joint-side counts per revolution

    @property
    def quantum(self) -> float:
        """One count [rad]."""
        return 2.0 * math.pi / self.counts_per_rev


@dataclass(frozen=True)
class ContactConfig:
    force_noise: float = 3.0  # [N] white noise std on each foot force
    threshold: float = 20.0  # [N] contact when the measured force exceeds this


@dataclass(frozen=True)
class SensorConfig:
    imu: ImuConfig = field(default_factory=ImuConfig)
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)


@dataclass
class SensorFrame:
    """One physics step's readings. gyro (3,) [rad/s], accel (3,) [m/s^2] specific force, both
    in the base frame (NaN when `imu_ok` is False); q, qd (12,) leg joint positions [rad] and
    velocities [rad/s] in policy order; force (4,) measured foot forces [N]; contact (4,) bool;
    t [s] the time the readings belong to."""

    t: float
    gyro: np.ndarray
    accel: np.ndarray
    imu_ok: bool
    q: np.ndarray
    qd: np.ndarray
    force: np.ndarray
    contact: np.ndarray


def bias_walk(bias: np.ndarray, density: float, dt: float, noise: np.ndarray) -> np.ndarray:
    """One step of a bias random walk: b + density * sqrt(dt) * n, n ~ N(0, I) given."""
    return bias + density * math.sqrt(dt) * noise


def quantise(q: np.ndarray, quantum: float) -> np.ndarray:
    """Encoder reading of angles `q` [rad]: the nearest multiple of `quantum` [rad]."""
    return np.round(q / quantum) * quantum


def finite_difference(q: np.ndarray, q_prev: np.ndarray | None, dt: float) -> np.ndarray:
    """Joint velocity [rad/s] from two consecutive readings `dt` [s] apart (zero at the first)."""
    if q_prev is None:
        return np.zeros_like(q)
    return (q - q_prev) / dt


def _sensor_adr(model: mujoco.MjModel, name: str) -> int:
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
    if sid < 0:
        raise KeyError(f"sensor {name!r} not in the model (built by robot.assembly?)")
    return int(model.sensor_adr[sid])


class ProprioceptiveSensors:
    """The deployed robot's IMU, joint encoders and foot contact sensors, with their errors.

    `read(data)` after every `mj_step` returns that step's `SensorFrame`; `truth(data)` the
    simulator's own values at the same instant (for evaluation only)."""

    def __init__(
        self, model: mujoco.MjModel, cfg: SensorConfig | None = None, seed: int | None = 0
    ) -> None:
        self.cfg = cfg or SensorConfig()
        self.dt = float(model.opt.timestep)
        self.rng = np.random.default_rng(seed)
        acc, gyr = _sensor_adr(model, "imu_acc"), _sensor_adr(model, "imu_gyro")
        self._acc = np.arange(acc, acc + 3)
        self._gyr = np.arange(gyr, gyr + 3)
        self._q = np.array([_sensor_adr(model, f"{j}_pos") for j in C.LEG_JOINT_NAMES])
        self._touch = np.array([_sensor_adr(model, n) for n in C.FOOT_TOUCH_SENSORS])
        pos, quat = _sensor_adr(model, "imu_pos"), _sensor_adr(model, "imu_quat")
        vel = _sensor_adr(model, "imu_linvel")
        self._pos, self._quat = np.arange(pos, pos + 3), np.arange(quat, quat + 4)
        self._vel = np.arange(vel, vel + 3)
        self._dropouts: list[tuple[float, float]] = []
        self.reset()

    def reset(self, t0: float = 0.0, seed: int | list[int] | None = None) -> None:
        """New turn-on biases, no previous encoder reading, no faults; the next frame is at
        `t0` [s]. With `seed`, the noise starts a new random stream."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        imu = self.cfg.imu
        self.gyro_bias = imu.gyro_bias_init * self.rng.standard_normal(3)
        self.accel_bias = imu.accel_bias_init * self.rng.standard_normal(3)
        self._q_prev: np.ndarray | None = None
        self.t = t0
        self._dropouts = []

    def drop_imu(self, t0: float, duration: float) -> None:
        """Fault: no IMU samples for `duration` [s] from time `t0` [s]."""
        self._dropouts.append((t0, t0 + duration))

    def _imu_ok(self, t: float) -> bool:
        return not any(a <= t < b for a, b in self._dropouts)

    def read(self, data: mujoco.MjData, advance: bool = True) -> SensorFrame:
        """The readings of the state at the start of the last `mj_step`; advances the biases
        and the clock (not when `advance` is False: a reading of the state as it stands,
        e.g. before the first step)."""
        imu, dt, s = self.cfg.imu, self.dt, data.sensordata
        n = self.rng.standard_normal(16)
        t = self.t
        self.t += dt if advance else 0.0
        ok = self._imu_ok(t)
        if ok:
            gyro = s[self._gyr] + self.gyro_bias + imu.gyro_noise_density / math.sqrt(dt) * n[0:3]
            accel = (
                s[self._acc] + self.accel_bias + imu.accel_noise_density / math.sqrt(dt) * n[3:6]
            )
        else:
            gyro = accel = np.full(3, np.nan)
        if advance:
            self.gyro_bias = bias_walk(self.gyro_bias, imu.gyro_bias_walk, dt, n[6:9])
            self.accel_bias = bias_walk(self.accel_bias, imu.accel_bias_walk, dt, n[9:12])
        q = quantise(s[self._q], self.cfg.encoder.quantum)
        qd = finite_difference(q, self._q_prev, dt)
        self._q_prev = q
        force = s[self._touch] + self.cfg.contact.force_noise * n[12:16]
        contact = force > self.cfg.contact.threshold
        return SensorFrame(t, gyro, accel, ok, q, qd, force, contact)

    def truth(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """The simulator's values at the instant of the last `read`: base position `p` [m] and
        orientation `quat` (w, x, y, z) in the world, linear velocity `v` [m/s] and angular rate
        `omega` [rad/s] in the base frame, true foot contact `contact` (4,) (any normal force)."""
        s = data.sensordata
        return {
            "p": s[self._pos].copy(),
            "quat": s[self._quat].copy(),
            "v": s[self._vel].copy(),
            "omega": s[self._gyr].copy(),
            "contact": s[self._touch] > 0.0,
        }
