"""Trajectories, the six primitives reaching their keyframes in simulation, and the cabinet
keyframes' geometry (including what the committed cabinet geometry does not allow)."""

from __future__ import annotations

import numpy as np
import pytest

from binwalker.manipulation import keyframes as kf_mod
from binwalker.manipulation.primitives import (
    PRIMITIVES,
    PrimitiveRunner,
    PrimitiveSequence,
    PrimitiveUnavailableError,
    cabinet_keyframes,
    make_primitive,
)
from binwalker.manipulation.sim import apply_arm_targets, build_standing_world, robot_obs
from binwalker.manipulation.trajectory import (
    ARM_SPEED_LIMIT,
    JointTrajectory,
    Keyframe,
    min_jerk,
    min_jerk_rate,
)
from binwalker.robot import cabinet as cabinet_model
from binwalker.robot import constants as C

WHAT_IF_CABINET_X = -0.055  # [m] cabinet moved 4.3 cm back: joint1 can turn past the cabinet


def test_min_jerk_has_zero_rate_at_both_ends() -> None:
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)
    assert min_jerk_rate(0.0) == 0.0 and min_jerk_rate(1.0) == 0.0
    assert min_jerk_rate(0.5) == pytest.approx(1.875)


def test_trajectory_passes_its_keyframes_within_the_speed_limit() -> None:
    start = np.zeros(7)
    frames = (Keyframe(np.full(6, 1.0), -1.0, hold=0.2), Keyframe(np.full(6, -0.5), 0.0))
    traj = JointTrajectory(start, frames)
    assert np.all(traj.peak_speed()[:6] <= ARM_SPEED_LIMIT * 0.6 + 1e-9)
    t_end0 = traj.starts[0] + traj.durations[0]
    np.testing.assert_allclose(traj.sample(t_end0)[0], [1.0] * 6 + [-1.0], atol=1e-9)
    np.testing.assert_allclose(traj.sample(t_end0 + 0.1)[0], [1.0] * 6 + [-1.0], atol=1e-9)
    np.testing.assert_allclose(traj.sample(traj.duration + 5)[0], [-0.5] * 6 + [0.0])
    # numerically differentiated position matches the analytic velocity
    t = 0.3
    q1, v = traj.sample(t)
    q2, _ = traj.sample(t + 1e-6)
    np.testing.assert_allclose((q2 - q1) / 1e-6, v, atol=1e-4)
    with pytest.raises(ValueError, match="7 finite"):
        JointTrajectory(np.zeros(6), frames)
    with pytest.raises(ValueError, match="speed_scale"):
        JointTrajectory(start, (Keyframe(np.zeros(6), speed_scale=2.0),))


def test_unknown_primitive_is_refused() -> None:
    with pytest.raises(ValueError, match="expected one of"):
        make_primitive("dance", np.zeros(7))


def test_load_keyframe_holds_the_item_over_the_opening() -> None:
    kf = cabinet_keyframes()
    x0 = float(cabinet_model.CABINET_POS_BASE[0])
    half_x = C.CABINET_SIZE[1] / 2 - cabinet_model.WALL
    half_y = C.CABINET_SIZE[0] / 2 - cabinet_model.WALL
    top = cabinet_model.CABINET_POS_BASE[2] + C.CABINET_SIZE[2]
    p = kf.load_item_base
    assert abs(p[0] - x0) < half_x - 0.07 and abs(p[1]) < half_y - 0.07
    assert top + 0.1 < p[2] < top + 0.45


def test_committed_cabinet_blocks_joint1_and_the_handle() -> None:
    """The cabinet front is 52 mm behind joint1's axis; the Z1 shoulder housing (link02, a
    cylinder of half-length 51 mm and radius 32.5 mm) hits it beyond about 28 deg of joint1,
    so the handle (which needs joint1 ~ 2.2 rad) cannot be reached: box-reaching says why."""
    kf = cabinet_keyframes()
    if kf.box_reachable:
        pytest.skip("the cabinet geometry has changed: the handle is reachable now")
    assert "link02-ik_cabinet_front" in kf.box_problem
    with pytest.raises(PrimitiveUnavailableError, match="box-reaching"):
        make_primitive("box-reaching", np.append(C.ARM_REST_Q, 0.0))


def _run(world, names: tuple[str, ...]) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Run primitives in sequence; returns (name, commanded end, measured end) per primitive."""
    m, d, idx = world.model, world.data, world.idx
    out = []
    for name in names:
        obs = robot_obs(d, idx)
        runner = PrimitiveRunner(make_primitive(name, np.append(obs.q_arm, obs.gripper)), name)
        q = None
        while not runner.done:
            q = runner.step(m.opt.timestep)
            apply_arm_targets(m, d, idx, q)
            world.step(1)
        obs = robot_obs(d, idx)
        out.append((name, q, np.append(obs.q_arm, obs.gripper)))
    return out


def test_arm_primitives_reach_their_keyframes_in_simulation() -> None:
    world = build_standing_world()
    results = _run(world, ("open-gripper", "close-gripper", "litter-loading", "rest-pose"))
    for name, q_cmd, q_meas in results:
        err = np.max(np.abs(q_cmd[:6] - q_meas[:6]))
        assert err < 0.02, f"{name}: arm {err:.3f} rad from its last keyframe"
    (_, _, q_open), (_, _, q_closed) = results[0], results[1]
    assert q_open[6] < -1.0  # opened (target -1.2)
    assert q_closed[6] > -0.15  # closed on air
    np.testing.assert_allclose(results[3][2][:6], C.ARM_REST_Q, atol=0.02)


@pytest.fixture
def what_if_cabinet(monkeypatch: pytest.MonkeyPatch):
    pos = np.array(cabinet_model.CABINET_POS_BASE, float)
    pos[0] = WHAT_IF_CABINET_X
    monkeypatch.setattr(cabinet_model, "CABINET_POS_BASE", pos)
    kf_mod.design_keyframes.cache_clear()
    yield
    kf_mod.design_keyframes.cache_clear()


def test_unloading_opens_the_door_with_the_cabinet_moved_back(what_if_cabinet) -> None:
    """What-if geometry (cabinet 4.3 cm further back): box-reaching, close-gripper and
    box-opening lift the handle 114 mm, the door opens and a bottle falls out."""
    kf = cabinet_keyframes()
    assert kf.box_reachable, kf.box_problem
    h0 = C.NOMINAL_BASE_HEIGHT - 0.0125
    world = build_standing_world((("b", "bottle_500ml", WHAT_IF_CABINET_X, 0.0, 0.3, h0 + 0.15),))
    world.step(500)
    assert world.inside_cabinet("b")
    m, d, idx = world.model, world.data, world.idx
    obs = robot_obs(d, idx)
    seq = PrimitiveSequence(
        ("open-gripper", "box-reaching", "close-gripper", "box-opening"),
        np.append(obs.q_arm, obs.gripper),
    )
    handle = m.jnt_qposadr[m.joint(C.CABINET_HANDLE_JOINT).id]
    door = m.jnt_qposadr[m.joint(C.CABINET_DOOR_JOINT).id]
    lift = door_max = 0.0
    reached = None
    while not seq.done:
        apply_arm_targets(m, d, idx, seq.step(m.opt.timestep))
        world.step(1)
        if seq.current == "close-gripper" and reached is None:
            reached = np.abs(d.qpos[idx.arm_qpos] - kf.hook).max()
        lift, door_max = max(lift, d.qpos[handle]), max(door_max, d.qpos[door])
    assert reached is not None and reached < 0.03, f"box-reaching ended {reached} rad off"
    assert lift > C.HANDLE_LIFT - 0.005
    assert np.rad2deg(door_max) > 45.0
    assert not world.inside_cabinet("b")
    assert set(seq.names) <= set(PRIMITIVES)
