"""The deployed robot's own knowledge of its state: sensors read and the estimator updated
every physics step (500 Hz), for the policy and the mission.

`Onboard.step(data)` runs after each `mj_step`: `ProprioceptiveSensors.read` then
`StateEstimator.update`. The policy reads `policy_inputs()` (base velocity, rate and gravity
direction from the estimate, leg joints from the encoders), the mission reads `estimate`
(pose and heading by integration: the odometry frame, which coincides with the map frame at
`start`, where the operator places the robot at its known start pose).

`truth` ("truth" state source) keeps the simulator's values for comparison: `Onboard` is then
not built at all (the policy and the mission read `data` as before).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import mujoco
import numpy as np

from binwalker.errors import UserError
from binwalker.estimation import attitude as att
from binwalker.estimation.config import EstimatorConfig
from binwalker.estimation.estimator import BaseEstimate, StateEstimator
from binwalker.estimation.sensors import ProprioceptiveSensors, SensorConfig, SensorFrame
from binwalker.robot import constants as C

HEIGHT_TAU_S = 0.05  # low-pass of the kinematic base height [s]
# where the policy and the mission take the robot's state from
STATE_SOURCES = ("estimator", "truth")


def check_state_source(state: str) -> str:
    """`state` if it names a state source, else UserError naming the choices."""
    if state not in STATE_SOURCES:
        raise UserError(f"state {state!r}: expected one of {', '.join(STATE_SOURCES)}")
    return state


class Onboard:
    """Sensors plus estimator of one robot in one MuJoCo model (a model built by
    `robot.assembly`, holding the IMU, encoder and foot-touch sensors).

    seed: the sensors' noise stream. `start(data)` before the first step, with the robot where
    the episode or mission begins."""

    def __init__(
        self,
        model: mujoco.MjModel,
        sensor_cfg: SensorConfig | None = None,
        estimator_cfg: EstimatorConfig | None = None,
        seed: int | list[int] | None = 0,
        ground_z: Callable[[float, float], float] | None = None,
    ) -> None:
        self.model = model
        self.ground_z = ground_z  # the prior map's ground height [m] at (x, y); None: 0
        self.dt = float(model.opt.timestep)
        self.sensors = ProprioceptiveSensors(model, sensor_cfg, seed=None)
        self.estimator = StateEstimator(model, estimator_cfg)
        self.seed = seed
        self.frame: SensorFrame | None = None
        self.estimate: BaseEstimate | None = None
        self.height: float | None = None  # the base above its stance feet [m]
        self.updates = 0

    def start(self, data: mujoco.MjData, seed: int | list[int] | None = None) -> None:
        """Begin at the robot's current pose in `data` (its known start pose: position and
        heading; roll and pitch start level and are found by the accelerometer). The sensors
        start a new noise stream (`seed`, else the constructor's)."""
        self.sensors.reset(float(data.time), self.seed if seed is None else seed)
        mujoco.mj_forward(self.model, data)  # sensordata of the current state
        truth = self.sensors.truth(data)
        w, x, y, z = truth["quat"]
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        self.estimator.reset(yaw, truth["p"], t=float(data.time))
        self.frame = self.sensors.read(data, advance=False)  # the readings of the start state
        self.estimate = None
        self.height = None
        self.updates = 0

    def step(self, data: mujoco.MjData) -> BaseEstimate:
        """Read the sensors after an `mj_step` and update the estimate."""
        self.frame = self.sensors.read(data)
        self.estimate = self.estimator.update(self.frame, self.dt)
        self.updates += 1
        self._update_height(self.estimate)
        return self.estimate

    def _update_height(self, est: BaseEstimate) -> None:
        """The base's height above the ground under its stance feet: minus the mean height of
        the fused feet's contact points along the world's up (the leg kinematics at the
        encoder angles), low-passed over `HEIGHT_TAU_S`; held through flight phases."""
        used = [k for k, u in enumerate(est.feet_used) if u]
        if not used:
            return
        up = est.R_world_base[2, :]  # world z in the base frame
        pts = self.estimator.kin.points
        h = -sum(up[0] * pts[k][0] + up[1] * pts[k][1] + up[2] * pts[k][2] for k in used)
        h /= len(used)
        a = min(1.0, self.dt / HEIGHT_TAU_S)
        self.height = h if self.height is None else self.height + a * (h - self.height)

    def policy_inputs(self) -> tuple[np.ndarray, ...]:
        """The policy's proprioceptive inputs, each (1, n): base linear velocity [m/s] and
        angular rate [rad/s] in the base frame and the gravity direction in the base frame
        (from the estimate; zero velocity and the level attitude before the first update),
        leg joint angles minus the default pose [rad] and joint velocities [rad/s] (encoders)."""
        if self.frame is None:
            raise RuntimeError("Onboard.start(data) must run before the policy reads it")
        est = self.estimate
        if est is None:
            lin, ang = np.zeros(3), np.zeros(3)
            R = self.estimator_rotation()
        else:
            lin, ang, R = est.v_base, est.omega, est.R_world_base
        grav = -R[2, :]  # R^T (0, 0, -1)
        q_rel = self.frame.q - C.LEG_DEFAULT_Q
        return lin[None], ang[None], grav[None], q_rel[None], self.frame.qd[None]

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The estimated base position (3,) [m] and rotation (3, 3), world from base, in the
        odometry frame (the map frame at `start`). Its height is the map's ground under the
        base plus the base's height above its stance feet (leg kinematics): integrating the
        vertical velocity drifts by centimetres a minute, the feet do not."""
        p = np.array(self.estimator.p, float)
        if self.height is not None:
            gz = 0.0 if self.ground_z is None else float(self.ground_z(float(p[0]), float(p[1])))
            p[2] = gz + self.height
        return p, self.estimator_rotation()

    def estimator_rotation(self) -> np.ndarray:
        """The estimator's current rotation matrix, world from base (3, 3)."""
        return np.array(att.quat_to_matrix(self.estimator.q))
