"""Reward terms of the paper's Table I (plus the authors' auxiliary terms), one function each.

Every term takes a `RewardState` (batched arrays, N environments) and returns an (N,) array; the
config lists the terms with their weights (see `config.default_reward_weights`). Sign
convention: each function returns the expression of Table I as written (penalties negative);
weights are positive scales. Frames: `_b` base frame, `_h` horizontal (yaw-only) frame.

The terms are written once for any array library of the Python array API (NumPy, torch, ...
through `array_api_compat`): a `RewardState` of torch tensors on a GPU gives the same terms
as torch tensors there (`tests/test_locomotion_rewards.py` checks them against NumPy's).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from array_api_compat import array_namespace, device

from binwalker.locomotion.observation import Array


@dataclass
class RewardState:
    """Everything the reward terms read, for N environments.

    lin_vel_b, ang_vel_b: (N, 3) [m/s], [rad/s]; cmd: (N, 5) = vx, vy, wz [m/s, rad/s], height
    offset [m], pitch [rad]; height: base height above the terrain (N,) [m]; height_des (N,);
    pitch, roll, terrain_pitch: (N,) [rad]; tau, qd, qdd: (N, 12) leg torques, joint velocities
    and accelerations; q_des, q_des_prev, q_des_prev2: (N, 12) joint targets at k, k-1, k-2;
    contact: (N, 4) measured foot contact in {0, 1}; contact_des: (N, 4) suggestion;
    swing: (N, 4) 1 where the leg should swing; foot_height: (N, 4) foot height above the
    terrain [m]; foot_height_des: (N, 4); feet_xy_h: (N, 4, 2) foot minus hip in the horizontal
    frame [m]; feet_xy_ref: (4, 2) reference of that; undesired_contacts: (N,) count of base,
    hip and thigh collisions; terminated: (N,) 1 where the robot fell this step (episode ends,
    time-outs excluded).
    """

    lin_vel_b: Array
    ang_vel_b: Array
    cmd: Array
    height: Array
    height_des: Array
    pitch: Array
    roll: Array
    terrain_pitch: Array
    tau: Array
    qd: Array
    qdd: Array
    q_des: Array
    q_des_prev: Array
    q_des_prev2: Array
    contact: Array
    contact_des: Array
    swing: Array
    foot_height: Array
    foot_height_des: Array
    feet_xy_h: Array
    feet_xy_ref: Array
    undesired_contacts: Array
    terminated: Array | None = None


def base_linear_velocity(s: RewardState) -> Array:
    """exp(-|v_des - v|^2 / 0.25) on the planar velocity."""
    xp = array_namespace(s.height)
    err = xp.sum((s.cmd[:, :2] - s.lin_vel_b[:, :2]) ** 2, axis=1)
    return xp.exp(-err / 0.25)


def base_angular_velocity(s: RewardState) -> Array:
    """-(w_des - w)^2 with w_des = (0, 0, wz_cmd): yaw-rate error and roll/pitch rates."""
    xp = array_namespace(s.height)
    w_des = xp.zeros_like(s.ang_vel_b)
    w_des[:, 2] = s.cmd[:, 2]
    return -xp.sum((w_des - s.ang_vel_b) ** 2, axis=1)


def base_linear_velocity_precise(s: RewardState) -> Array:
    """exp(-|v_des - v|^2 / 0.01): sharper planar velocity tracking (0.1 m/s scale)."""
    xp = array_namespace(s.height)
    err = xp.sum((s.cmd[:, :2] - s.lin_vel_b[:, :2]) ** 2, axis=1)
    return xp.exp(-err / 0.01)


def yaw_rate_precise(s: RewardState) -> Array:
    """exp(-(wz_des - wz)^2 / 0.02): sharper yaw-rate tracking."""
    xp = array_namespace(s.height)
    return xp.exp(-((s.cmd[:, 2] - s.ang_vel_b[:, 2]) ** 2) / 0.02)


def yaw_rate_tracking(s: RewardState) -> Array:
    """exp(-(wz_des - wz)^2 / 0.25): the authors' positive yaw-tracking term."""
    xp = array_namespace(s.height)
    return xp.exp(-((s.cmd[:, 2] - s.ang_vel_b[:, 2]) ** 2) / 0.25)


def vertical_velocity(s: RewardState) -> Array:
    """-vz^2 (authors' term)."""
    return -(s.lin_vel_b[:, 2] ** 2)


def _pitch_error(s: RewardState) -> Array:
    """theta_terrain + theta_des - theta: the pitch target follows the ground plus the command."""
    return s.terrain_pitch + s.cmd[:, 4] - s.pitch


def base_orientation(s: RewardState) -> Array:
    """-(theta_terrain + theta_des - theta)^2 - roll^2."""
    return -(_pitch_error(s) ** 2) - s.roll**2


def base_height(s: RewardState) -> Array:
    """exp(-(h_des - h)^2 / 0.01), h above the terrain."""
    xp = array_namespace(s.height)
    return xp.exp(-((s.height_des - s.height) ** 2) / 0.01)


def base_height_precise(s: RewardState) -> Array:
    """exp(-(h_des - h)^2 / 0.0004): a sharper height term for centimetre tracking."""
    xp = array_namespace(s.height)
    return xp.exp(-((s.height_des - s.height) ** 2) / 0.0004)


def base_pitch_precise(s: RewardState) -> Array:
    """exp(-(theta_terrain + theta_des - theta)^2 / 0.0025): sharper pitch tracking."""
    xp = array_namespace(s.height)
    return xp.exp(-(_pitch_error(s) ** 2) / 0.0025)


def base_pitch_tracking(s: RewardState) -> Array:
    """exp(-(theta_terrain + theta_des - theta)^2 / 0.04): a wide pitch kernel, not in Table I.

    The 0.0025 kernel of `base_pitch_precise` is flat beyond ~0.1 rad of error (e^-16 at
    0.2 rad), so a policy that has stopped following the pitch command gets no gradient back
    from it; this 0.2 rad kernel still pays 37 % at 0.2 rad. Weight 0 by default.
    """
    xp = array_namespace(s.height)
    return xp.exp(-(_pitch_error(s) ** 2) / 0.04)


def joint_torques(s: RewardState) -> Array:
    """-|tau|^2."""
    xp = array_namespace(s.height)
    return -xp.sum(s.tau**2, axis=1)


def joint_acceleration(s: RewardState) -> Array:
    """-|qdd|^2."""
    xp = array_namespace(s.height)
    return -xp.sum(s.qdd**2, axis=1)


def joint_energy(s: RewardState) -> Array:
    """-|qd . tau| summed over joints as absolute mechanical power."""
    xp = array_namespace(s.height)
    return -xp.sum(xp.abs(s.qd * s.tau), axis=1)


def undesired_contact(s: RewardState) -> Array:
    """-1 for each base, hip or thigh collision."""
    xp = array_namespace(s.height)
    return -xp.astype(s.undesired_contacts, xp.float64)


def termination(s: RewardState) -> Array:
    """-1 on the step the robot falls (not part of Table I; weight 0 by default).

    The step reward is weight x dt x term, so a weight W costs a fall W x dt: W = 1000 at the
    50 Hz policy is -20, about the discounted value of 100 more steps of good tracking.
    """
    xp = array_namespace(s.height)
    if s.terminated is None:
        return xp.zeros(s.height.shape[0], dtype=xp.float64, device=device(s.height))
    return -xp.astype(s.terminated, xp.float64)


def action_rate(s: RewardState) -> Array:
    """-|q_des_k - q_des_{k-1}|^2."""
    xp = array_namespace(s.height)
    return -xp.sum((s.q_des - s.q_des_prev) ** 2, axis=1)


def action_smoothness(s: RewardState) -> Array:
    """-|q_des_k - 2 q_des_{k-1} + q_des_{k-2}|^2 (second difference)."""
    xp = array_namespace(s.height)
    return -xp.sum((s.q_des - 2.0 * s.q_des_prev + s.q_des_prev2) ** 2, axis=1)


def feet_contact_suggestion(s: RewardState) -> Array:
    """sum over feet of -|c_des - c|."""
    xp = array_namespace(s.height)
    return -xp.sum(xp.abs(s.contact_des - s.contact), axis=1)


def _swing_clearance(s: RewardState, kernel: float) -> Array:
    xp = array_namespace(s.height)
    err = (s.foot_height_des - s.foot_height) ** 2
    return xp.sum(xp.exp(-err / kernel) * s.swing, axis=1)


def feet_height_clearance(s: RewardState) -> Array:
    """sum over swing feet of exp(-(p_des_z + h_terrain - p_z)^2 / 0.01), heights above terrain."""
    return _swing_clearance(s, 0.01)


def feet_height_clearance_precise(s: RewardState) -> Array:
    """The clearance term with a 3 cm kernel, exp(-err^2 / 0.001): not in Table I.

    The paper's 0.01 kernel pays 85 % for a foot 4 cm under its reference, too little to teach
    a higher swing; step-focused stages add this term with --reward.
    """
    return _swing_clearance(s, 0.001)


BACKWARD_VX = -0.1  # [m/s] commanded forward speed below which a robot counts as walking backward


def feet_height_clearance_backward(s: RewardState) -> Array:
    """`feet_height_clearance_precise`, paid only while the command walks backward: not in Table I.

    Written for stage 7, whose backward trot shuffled (swing apex 1.5 cm against the 5 cm
    reference) where most of its falls came. Robots with commanded vx >= BACKWARD_VX get 0.
    Weight 0 by default: its one stage (`back01`, with extra backward cruising) fell more on
    every protocol (docs/benchmarks.md, Locomotion: lifted swing).
    """
    return feet_height_clearance_precise(s) * (s.cmd[:, 0] < BACKWARD_VX)


def feet_to_hips(s: RewardState) -> Array:
    """-sum over feet of |p_ref_xy - p_xy|^2 (foot minus hip, horizontal frame)."""
    xp = array_namespace(s.height)
    return -xp.sum((s.feet_xy_ref[None] - s.feet_xy_h) ** 2, axis=(1, 2))


REWARD_TERMS: dict[str, Callable[[RewardState], Array]] = {
    f.__name__: f
    for f in (
        base_linear_velocity,
        base_linear_velocity_precise,
        yaw_rate_precise,
        base_angular_velocity,
        yaw_rate_tracking,
        vertical_velocity,
        base_orientation,
        base_height,
        base_height_precise,
        base_pitch_precise,
        base_pitch_tracking,
        joint_torques,
        joint_acceleration,
        joint_energy,
        undesired_contact,
        termination,
        action_rate,
        action_smoothness,
        feet_contact_suggestion,
        feet_height_clearance,
        feet_height_clearance_precise,
        feet_height_clearance_backward,
        feet_to_hips,
    )
}


def compute_rewards(
    s: RewardState, weights: dict[str, float], dt: float
) -> tuple[Array, dict[str, Array]]:
    """Weighted sum of the listed terms times the policy step `dt` [s]; also each weighted term."""
    unknown = set(weights) - set(REWARD_TERMS)
    if unknown:
        raise KeyError(f"unknown reward terms {sorted(unknown)}; known: {sorted(REWARD_TERMS)}")
    parts = {name: (w * dt) * REWARD_TERMS[name](s) for name, w in weights.items() if w != 0.0}
    xp = array_namespace(s.height)
    if parts:
        total = xp.sum(xp.stack([xp.astype(p, xp.float64) for p in parts.values()]), axis=0)
    else:
        total = xp.zeros(s.height.shape[0], dtype=xp.float64, device=device(s.height))
    return xp.astype(total, xp.float32), parts
