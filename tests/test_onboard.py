"""The deployed robot's own state knowledge in the loop: the policy observing the estimator
(`estimation.onboard.Onboard`) instead of the simulator's truth."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binwalker.errors import UserError
from binwalker.estimation.onboard import Onboard, check_state_source
from binwalker.locomotion.interface import BaseCommand
from binwalker.locomotion.policy import shipped_policy_available
from binwalker.robot import constants as C

needs_policy = pytest.mark.skipif(not shipped_policy_available(), reason="no shipped policy")


def test_state_source_names_are_checked() -> None:
    assert check_state_source("truth") == "truth"
    with pytest.raises(UserError, match="estimator, truth"):
        check_state_source("gps")


@pytest.fixture(scope="module")
def scene():
    from binwalker.estimation.episode import deployment_scene
    from binwalker.locomotion.evaluate import EvalConfig

    return deployment_scene(EvalConfig(), load=False)


def _stand(scene, data: mujoco.MjData) -> None:
    mujoco.mj_resetData(scene.model, data)
    data.qpos[scene.index.base_qpos[:3]] = (0.3, -0.2, 0.42)
    yaw = 0.7
    data.qpos[scene.index.base_qpos[3:]] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    data.qpos[scene.index.leg_qpos] = C.LEG_DEFAULT_Q
    data.qpos[scene.index.arm_qpos] = C.ARM_REST_Q
    mujoco.mj_forward(scene.model, data)


def test_onboard_starts_at_the_true_pose_and_reads_before_it_steps(scene) -> None:
    data = mujoco.MjData(scene.model)
    onboard = Onboard(scene.model, seed=1)
    with pytest.raises(RuntimeError, match="start"):
        onboard.policy_inputs()
    _stand(scene, data)
    onboard.start(data)
    p, R = onboard.pose()
    assert np.allclose(p, (0.3, -0.2, 0.42))
    assert np.isclose(np.arctan2(R[1, 0], R[0, 0]), 0.7)
    lin, ang, grav, q_rel, qd = onboard.policy_inputs()
    assert lin.shape == ang.shape == grav.shape == (1, 3)
    assert q_rel.shape == qd.shape == (1, 12)
    assert np.allclose(grav, (0.0, 0.0, -1.0))
    assert np.abs(q_rel).max() < 1e-3  # encoders quantised at the default pose


def _walk_on_the_estimate(scene, seconds: float, fault=None):
    """The shipped policy walking on its own estimate (vx 0.4, wz 0.2) for `seconds`;
    `fault(onboard)` is applied after the start. Returns (base vx in the base frame per
    control step, the onboard state, the data, the start position)."""
    from binwalker.locomotion.policy import LocomotionPolicy

    model, idx = scene.model, scene.index
    data = mujoco.MjData(model)
    policy = LocomotionPolicy(model, idx)
    onboard = Onboard(model, seed=3)
    policy.state = onboard
    _stand(scene, data)
    policy.reset(data)
    onboard.start(data)
    if fault is not None:
        fault(onboard)
    policy.set_command(BaseCommand(vx=0.4, wz=0.2))
    decim = round(policy.control_dt / model.opt.timestep)
    p0 = data.qpos[idx.base_qpos[:3]].copy()
    vx = []
    for _ in range(int(seconds / policy.control_dt)):
        policy.update(data)
        for _ in range(decim):
            mujoco.mj_step(model, data)
            onboard.step(data)
        R = data.xmat[idx.base_body].reshape(3, 3)
        vx.append((R.T @ data.qvel[idx.base_qvel[:3]])[0])
    return np.array(vx), onboard, data, p0


@needs_policy
def test_policy_walking_on_the_estimate_tracks_and_the_odometry_follows(scene) -> None:
    vx, onboard, data, p0 = _walk_on_the_estimate(scene, 4.0)
    idx = scene.index
    assert onboard.updates == 2000  # every physics step of 4 s at 500 Hz
    assert data.qpos[idx.base_qpos[2]] > 0.3  # standing
    assert abs(np.mean(vx[100:]) - 0.4) < 0.1  # tracks the command on its estimated speed
    p_est, _ = onboard.pose()
    p = data.qpos[idx.base_qpos[:3]]
    walked = np.linalg.norm((p - p0)[:2])
    assert walked > 1.0
    assert np.linalg.norm((p_est - p)[:2]) < 0.05 * walked
    assert abs(p_est[2] - p[2]) < 0.015  # the height from the stance feet, not integrated


@needs_policy
def test_an_imu_dropout_of_02s_under_the_policy_neither_fells_nor_derails_it(scene) -> None:
    vx, _, data, _ = _walk_on_the_estimate(
        scene, 4.0, fault=lambda ob: ob.sensors.drop_imu(2.0, 0.2)
    )
    assert data.qpos[scene.index.base_qpos[2]] > 0.3  # still walking upright
    assert abs(np.mean(vx[150:]) - 0.4) < 0.1  # and tracking after the samples return


@needs_policy
def test_a_slipping_foot_under_the_policy_neither_fells_nor_derails_it(scene) -> None:
    model = scene.model
    foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, C.FOOT_GEOM_NAMES[0])
    saved, saved_priority = model.geom_friction[foot].copy(), model.geom_priority[foot]
    model.geom_friction[foot] = (0.05, 0.005, 0.0001)  # front-left foot on ice
    model.geom_priority[foot] = 2
    try:
        _, onboard, data, p0 = _walk_on_the_estimate(scene, 3.0)
    finally:
        model.geom_friction[foot], model.geom_priority[foot] = saved, saved_priority
    p = data.qpos[scene.index.base_qpos[:3]]
    p_est, _ = onboard.pose()
    assert p[2] > 0.3
    assert np.linalg.norm((p_est - p)[:2]) < 0.1 * max(np.linalg.norm((p - p0)[:2]), 0.5)


def test_a_mission_run_on_the_estimator_reports_how_far_its_belief_was() -> None:
    from binwalker.locomotion.interface import StandingLegs
    from binwalker.mission import scenario as scn
    from binwalker.mission.adapters import Subsystems
    from binwalker.mission.run import RunOptions, run_scenario
    from binwalker.world.scene import build_scene

    sc = scn.builtin("demo_picnic")
    scene = build_scene(sc.scene)
    subs = Subsystems(
        StandingLegs(scene.model, scene.index),
        False,
        "cannot walk",
        None,
        "-",
        None,
        None,
        "no perception",
    )
    rep = run_scenario(sc, RunOptions(subsystems=subs, state="estimator"))
    assert rep["state"] == "estimator"
    est = rep["estimation"]
    assert set(est) == {
        "position_error_m_final",
        "position_error_m_max",
        "yaw_error_deg_final",
        "distance_walked_m",
        "tag_fixes",
        "tag_rejected",
    }
    # standing still: the odometry stays where the operator put the robot
    assert 0.0 <= est["position_error_m_final"] <= est["position_error_m_max"] < 0.02
    assert abs(est["yaw_error_deg_final"]) < 1.0
    truth = run_scenario(sc, RunOptions(subsystems=subs, state="truth"))
    assert truth["estimation"] is None and truth["state"] == "truth"


def test_the_runtime_loop_gives_the_mission_the_state_sources_pose() -> None:
    from binwalker.locomotion.interface import StandingLegs
    from binwalker.mission import scenario as scn
    from binwalker.runtime.loop import RuntimeLoop
    from binwalker.world.scene import build_scene

    scene = build_scene(scn.builtin("demo_picnic").scene)
    data = mujoco.MjData(scene.model)
    scene.reset(data)

    class Shifted:
        steps = 0

        def step(self, data: mujoco.MjData) -> None:
            self.steps += 1

        def pose(self) -> tuple[np.ndarray, np.ndarray]:
            return np.array([1.0, 2.0, 0.4]), np.eye(3)

        def take_shift(self) -> np.ndarray | None:  # the map moved once, on the first tick
            return np.eye(3) * 2.0 if self.steps <= 10 else None

    class Idle:
        wants_perception = False
        finished = False

        def tick(self, proprio):
            from binwalker.runtime.loop import Actuation

            self.seen = proprio
            return Actuation(BaseCommand(), None, None)

        def shift_map(self, D: np.ndarray) -> None:
            self.shifts = [*getattr(self, "shifts", []), D]

    state, brain = Shifted(), Idle()
    loop = RuntimeLoop(
        scene.model, data, scene.index, StandingLegs(scene.model, scene.index), brain, state=state
    )
    loop.control_tick()
    assert state.steps == loop.control_decimation
    assert np.allclose(brain.seen.p_world, (1.0, 2.0, 0.4)) and brain.seen.yaw == 0.0
    loop.control_tick()  # the map's move reaches the mission once
    assert len(brain.shifts) == 1 and brain.shifts[0][0, 0] == 2.0
