"""Each reward term on hand-made states: exact values, shapes and signs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from binwalker.locomotion import gait, rewards
from binwalker.locomotion.config import default_reward_weights


def _state(n: int = 2) -> rewards.RewardState:
    z3 = np.zeros((n, 3))
    z12 = np.zeros((n, 12))
    z4 = np.zeros((n, 4))
    return rewards.RewardState(
        lin_vel_b=z3.copy(),
        ang_vel_b=z3.copy(),
        cmd=np.zeros((n, 5)),
        height=np.full(n, 0.35),
        height_des=np.full(n, 0.35),
        pitch=np.zeros(n),
        roll=np.zeros(n),
        terrain_pitch=np.zeros(n),
        tau=z12.copy(),
        qd=z12.copy(),
        qdd=z12.copy(),
        q_des=z12.copy(),
        q_des_prev=z12.copy(),
        q_des_prev2=z12.copy(),
        contact=z4.copy(),
        contact_des=z4.copy(),
        swing=z4.copy(),
        foot_height=z4.copy(),
        foot_height_des=z4.copy(),
        feet_xy_h=np.zeros((n, 4, 2)),
        feet_xy_ref=np.zeros((4, 2)),
        undesired_contacts=np.zeros(n),
    )


def test_linear_velocity_tracking() -> None:
    s = _state()
    s.cmd[:, 0] = 0.5
    s.lin_vel_b[0, 0] = 0.5  # perfect
    s.lin_vel_b[1, :2] = (0.0, 0.3)  # error (0.5, 0.3)
    r = rewards.base_linear_velocity(s)
    assert r.shape == (2,)
    assert r[0] == pytest.approx(1.0)
    assert r[1] == pytest.approx(np.exp(-(0.25 + 0.09) / 0.25))
    p = rewards.base_linear_velocity_precise(s)
    assert p[0] == pytest.approx(1.0) and p[1] == pytest.approx(np.exp(-0.34 / 0.01))


def test_angular_velocity_terms() -> None:
    s = _state()
    s.cmd[:, 2] = 0.4
    s.ang_vel_b[0] = (0.1, -0.2, 0.4)
    s.ang_vel_b[1] = (0.0, 0.0, 0.0)
    r = rewards.base_angular_velocity(s)
    assert r[0] == pytest.approx(-(0.01 + 0.04))
    assert r[1] == pytest.approx(-0.16)
    y = rewards.yaw_rate_tracking(s)
    assert y[0] == pytest.approx(1.0) and y[1] == pytest.approx(np.exp(-0.16 / 0.25))
    yp = rewards.yaw_rate_precise(s)
    assert yp[0] == pytest.approx(1.0) and yp[1] == pytest.approx(np.exp(-0.16 / 0.02))


def test_orientation_height_and_pitch_follow_commands_and_terrain() -> None:
    s = _state()
    s.cmd[:, 4] = 0.2
    s.terrain_pitch[:] = 0.1
    s.pitch[:] = (0.3, 0.0)
    s.roll[:] = (0.0, 0.1)
    o = rewards.base_orientation(s)
    assert o[0] == pytest.approx(0.0)
    assert o[1] == pytest.approx(-(0.3**2) - 0.01)
    s.height[:] = (0.35, 0.25)
    h = rewards.base_height(s)
    assert h[0] == pytest.approx(1.0) and h[1] == pytest.approx(np.exp(-0.01 / 0.01))
    assert rewards.base_height_precise(s)[1] < h[1]
    assert rewards.base_pitch_precise(s)[0] == pytest.approx(1.0)
    assert rewards.base_pitch_tracking(s)[0] == pytest.approx(1.0)
    # 0.3 rad short of the 0.3 rad target: the precise kernel is flat, the wide one is not
    assert rewards.base_pitch_precise(s)[1] < 1e-10
    assert rewards.base_pitch_tracking(s)[1] == pytest.approx(np.exp(-0.09 / 0.04))


def test_effort_terms() -> None:
    s = _state()
    s.tau[0, :] = 2.0
    s.qd[0, :] = -3.0
    s.qdd[1, 0] = 10.0
    assert rewards.joint_torques(s)[0] == pytest.approx(-48.0)
    assert rewards.joint_energy(s)[0] == pytest.approx(-72.0)
    assert rewards.joint_acceleration(s)[1] == pytest.approx(-100.0)
    assert rewards.joint_torques(s)[1] == 0.0


def test_action_rate_and_smoothness_use_targets() -> None:
    s = _state()
    s.q_des[0, 0], s.q_des_prev[0, 0], s.q_des_prev2[0, 0] = 0.3, 0.2, 0.0
    assert rewards.action_rate(s)[0] == pytest.approx(-0.01)
    assert rewards.action_smoothness(s)[0] == pytest.approx(-((0.3 - 0.4 + 0.0) ** 2))
    s.q_des[1], s.q_des_prev[1], s.q_des_prev2[1] = 0.1, 0.1, 0.1  # constant: no penalty
    assert rewards.action_rate(s)[1] == 0.0 and rewards.action_smoothness(s)[1] == 0.0


def test_contacts_clearance_and_feet_to_hips() -> None:
    s = _state()
    s.contact_des[0] = (1, 0, 0, 1)
    s.contact[0] = (1, 1, 0, 0)
    assert rewards.feet_contact_suggestion(s)[0] == pytest.approx(-2.0)
    s.swing[0] = (0, 1, 1, 0)
    s.foot_height_des[0] = (0, 0.05, 0.05, 0)
    s.foot_height[0] = (0, 0.05, 0.0, 0)
    clr = rewards.feet_height_clearance(s)
    assert clr[0] == pytest.approx(1.0 + np.exp(-0.0025 / 0.01))
    assert clr[1] == 0.0  # no swing feet
    tight = rewards.feet_height_clearance_precise(s)
    assert tight[0] == pytest.approx(1.0 + np.exp(-0.0025 / 0.001)) and tight[1] == 0.0
    assert tight[0] < clr[0]  # a 5 cm shortfall costs far more under the 3 cm kernel
    s.swing[1] = s.swing[0]
    s.foot_height_des[1], s.foot_height[1] = s.foot_height_des[0], s.foot_height[0]
    s.cmd[:, 0] = (-0.3, 0.3)  # the same feet, walking backward then forward
    back = rewards.feet_height_clearance_backward(s)
    assert back[0] == pytest.approx(tight[0]) and back[1] == 0.0
    s.cmd[0, 0] = rewards.BACKWARD_VX  # the threshold itself is not backward
    assert rewards.feet_height_clearance_backward(s)[0] == 0.0
    s.swing[1] = 0
    s.feet_xy_ref = np.array([[0, 0.08], [0, -0.08], [0, 0.08], [0, -0.08]])
    s.feet_xy_h[1] = s.feet_xy_ref
    s.feet_xy_h[1, 0, 0] = 0.1
    assert rewards.feet_to_hips(s)[1] == pytest.approx(-0.01)
    s.undesired_contacts[:] = (0, 3)
    assert list(rewards.undesired_contact(s)) == [0.0, -3.0]


def test_termination_penalises_only_the_fall_step() -> None:
    s = _state(3)
    assert list(rewards.termination(s)) == [0.0, 0.0, 0.0]  # no termination flags given
    s.terminated = np.array([False, True, False])
    assert list(rewards.termination(s)) == [0.0, -1.0, 0.0]
    total, _ = rewards.compute_rewards(s, {"termination": 1000.0}, dt=0.02)
    assert list(total) == pytest.approx([0.0, -20.0, 0.0])
    assert default_reward_weights()["termination"] == 0.0  # Table I has no such term


def test_compute_rewards_weights_dt_and_unknown_terms() -> None:
    s = _state(3)
    total, parts = rewards.compute_rewards(s, default_reward_weights(), dt=0.02)
    assert total.shape == (3,) and np.isfinite(total).all()
    assert set(parts) == {k for k, w in default_reward_weights().items() if w}
    assert parts["base_height"][0] == pytest.approx(0.02 * default_reward_weights()["base_height"])
    with pytest.raises(KeyError, match="unknown reward terms"):
        rewards.compute_rewards(s, {"not_a_term": 1.0}, dt=0.02)


def test_gait_clock_is_a_trot_with_duty_factor() -> None:
    cfg = gait.GaitConfig()
    t = np.linspace(0, 1 / cfg.step_frequency, 1000, endpoint=False)
    ph = gait.leg_phases(t, cfg)
    moving = np.ones(len(t), bool)
    c = gait.desired_contact(ph, moving, cfg)
    assert c.shape == (1000, 4)
    np.testing.assert_allclose(c.mean(axis=0), cfg.duty_factor, atol=0.01)
    np.testing.assert_array_equal(c[:, 0], c[:, 3])  # FL with RR
    np.testing.assert_array_equal(c[:, 1], c[:, 2])  # FR with RL
    assert (gait.desired_contact(ph, ~moving, cfg) == 1).all()
    h = gait.swing_height_reference(ph, moving, cfg)
    assert h.max() == pytest.approx(cfg.swing_height, rel=0.01)
    assert (h[c == 1] == 0).all()
    assert (gait.clock_features(ph, ~moving) == 0).all()


def _random_state(n: int, rng: np.random.Generator) -> rewards.RewardState:
    s = _state(n)
    for f in dataclasses.fields(s):
        v = getattr(s, f.name)
        if isinstance(v, np.ndarray):
            setattr(s, f.name, rng.normal(0.0, 0.5, v.shape))
    s.contact = (rng.random((n, 4)) < 0.5).astype(float)
    s.swing, s.terminated = 1.0 - s.contact, rng.random(n) < 0.2
    s.undesired_contacts = rng.integers(0, 3, n).astype(float)
    s.cmd[0, 0] = -0.5  # one robot walking backward
    return s


def test_every_term_is_one_code_for_numpy_and_torch() -> None:
    torch = pytest.importorskip("torch")
    s = _random_state(16, np.random.default_rng(4))
    t = rewards.RewardState(
        **{f.name: torch.from_numpy(np.asarray(getattr(s, f.name))) for f in dataclasses.fields(s)}
    )
    for name, term in rewards.REWARD_TERMS.items():
        a, b = term(s), term(t)
        assert isinstance(a, np.ndarray) and isinstance(b, torch.Tensor), name
        assert np.allclose(b.numpy(), a, rtol=1e-12, atol=1e-12), name
        assert np.ptp(a) > 0 or name in {"termination", "undesired_contact"}, name
    weights = {name: 1.0 for name in rewards.REWARD_TERMS}
    total_np, _ = rewards.compute_rewards(s, weights, 0.02)
    total_t, parts_t = rewards.compute_rewards(t, weights, 0.02)
    assert total_t.dtype == torch.float32 and set(parts_t) == set(weights)
    assert np.allclose(total_t.numpy(), total_np, atol=1e-6)
