"""The assembled robot model agrees with the constants module and the facts table."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binwalker.robot import constants as C
from binwalker.robot.index import RobotIndex
from binwalker.robot.inspect import robot_facts
from binwalker.robot.stand import StandController, leg_fk, leg_ik, stance_leg_q
from binwalker.robot.z1 import TOOL_POS_LINK6, Z1_TABLE_MASS


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, i: int) -> str:
    return mujoco.mj_id2name(model, obj, i)


def test_names_and_order_match_constants(robot_model: mujoco.MjModel) -> None:
    m = robot_model
    hinge_names = [m.joint(i).name for i in range(m.njnt) if m.jnt_type[i] != 0]
    assert hinge_names[:12] == list(C.LEG_JOINT_NAMES)
    assert hinge_names[12:18] == list(C.ARM_JOINT_NAMES)
    assert hinge_names[18] == C.GRIPPER_JOINT
    actuators = [m.actuator(i).name for i in range(m.nu)]
    assert actuators == [*C.LEG_ACTUATOR_NAMES, *C.ARM_ACTUATOR_NAMES, C.GRIPPER_ACTUATOR]
    for site in (C.TOOL_SITE, C.JAW_SITE, C.IMU_SITE, C.CABINET_HANDLE_SITE, C.CABINET_INSIDE_SITE):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site) >= 0, site
    for sensor in C.FOOT_TOUCH_SENSORS:
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, sensor) >= 0, sensor
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, C.CAMERA_NAME) >= 0


def test_limits_and_servos_match_constants(robot_model: mujoco.MjModel) -> None:
    m = robot_model
    idx = RobotIndex.from_model(m)
    arm_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in C.ARM_JOINT_NAMES]
    np.testing.assert_allclose(m.jnt_range[arm_ids, 0], C.ARM_Q_LOWER)
    np.testing.assert_allclose(m.jnt_range[arm_ids, 1], C.ARM_Q_UPPER)
    leg_ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in C.LEG_JOINT_NAMES]
    calf = leg_ids[2::3]
    np.testing.assert_allclose(m.jnt_range[calf, 0], C.LEG_Q_LOWER[2::3], atol=1e-5)
    np.testing.assert_allclose(m.actuator_forcerange[idx.leg_ctrl, 1], C.LEG_TORQUE_LIMIT)
    np.testing.assert_allclose(m.actuator_forcerange[idx.arm_ctrl, 1], C.ARM_TORQUE_LIMIT)
    # Position servos: gain kp, bias -kp q - kd qdot.
    kp = m.actuator_gainprm[idx.leg_ctrl, 0]
    np.testing.assert_allclose(m.actuator_biasprm[idx.leg_ctrl, 1], -kp)


def test_masses_within_five_percent_of_facts() -> None:
    facts = robot_facts()
    masses = facts["mass_kg"]
    assert masses["aliengo"] == pytest.approx(C.ALIENGO_MASS, rel=0.05)
    assert masses["z1"] == pytest.approx(Z1_TABLE_MASS, rel=0.05)
    assert masses["cabinet"] == pytest.approx(C.CABINET_MASS, rel=0.05)
    assert facts["cabinet_mm"] == [310.0, 360.0, 445.5]
    assert facts["camera"]["width"] == 640 and facts["camera"]["height"] == 480
    assert facts["camera"]["fy"] == pytest.approx(615.0, rel=0.02)


def _rot(axis: str, q: float) -> np.ndarray:
    c, s = np.cos(q), np.sin(q)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _table_fk(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tool point and link06 rotation in the link00 frame from the facts table's chain."""
    chain = [
        ((0, 0, 0.0585), "z"),
        ((0, 0, 0.045), "y"),
        ((-0.35, 0, 0), "y"),
        ((0.218, 0, 0.057), "y"),
        ((0.07, 0, 0), "z"),
        ((0.0492, 0, 0), "x"),
    ]
    p, R = np.zeros(3), np.eye(3)
    for (offset, axis), qi in zip(chain, q, strict=True):
        p = p + R @ np.array(offset)
        R = R @ _rot(axis, qi)
    return p + R @ np.array(TOOL_POS_LINK6), R


@pytest.mark.parametrize(
    "q",
    [
        np.zeros(6),
        C.ARM_REST_Q,
        np.array([0.5, 1.2, -1.0, 0.3, -0.4, 0.7]),
        np.array([-1.0, 2.0, -2.5, -1.2, 1.0, -2.0]),
    ],
)
def test_z1_forward_kinematics_matches_table(robot_model: mujoco.MjModel, q: np.ndarray) -> None:
    m = robot_model
    d = mujoco.MjData(m)
    idx = RobotIndex.from_model(m)
    d.qpos[idx.arm_qpos] = q
    mujoco.mj_kinematics(m, d)
    b0 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link00")
    R0, p0 = d.xmat[b0].reshape(3, 3), d.xpos[b0]
    tool = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, C.TOOL_SITE)]
    b6 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link06")
    p_ref, R_ref = _table_fk(q)
    np.testing.assert_allclose(R0.T @ (tool - p0), p_ref, atol=1e-9)
    np.testing.assert_allclose(R0.T @ d.xmat[b6].reshape(3, 3), R_ref, atol=1e-9)


def test_leg_ik_inverts_fk() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = np.array([rng.uniform(-0.5, 0.5), rng.uniform(0.2, 1.4), rng.uniform(-2.5, -0.9)])
        lateral = rng.choice([0.083, -0.083])
        np.testing.assert_allclose(leg_ik(leg_fk(q, lateral), lateral), q, atol=1e-9)
    with pytest.raises(ValueError, match="out of reach"):
        leg_ik(np.array([0.0, 0.083, -0.6]), 0.083)


def test_default_pose_stands_still_for_five_seconds(robot_model: mujoco.MjModel) -> None:
    m = robot_model
    d = mujoco.MjData(m)
    idx = RobotIndex.from_model(m)
    ctrl = StandController(m, idx)
    idx.set_standing(m, d, z=ctrl.height)
    d.qpos[idx.leg_qpos] = ctrl.q_legs
    np.testing.assert_allclose(ctrl.q_legs, stance_leg_q(ctrl.height, 0.0))
    settle = int(0.5 / m.opt.timestep)
    start = None
    for k in range(int(5.5 / m.opt.timestep)):
        ctrl.update(d)
        mujoco.mj_step(m, d)
        if k == settle:
            start = d.qpos[:3].copy()
    assert start is not None
    drift = np.linalg.norm(d.qpos[:3] - start)
    assert drift < 0.02, f"base drifted {drift * 100:.2f} cm in 5 s"
    assert abs(d.qpos[2] - ctrl.height) < 0.03


def _standing_foot_contacts(leg_contact_timeconst: float) -> list[tuple[float, float, float]]:
    """(time constant, friction, depth [m]) of each foot-ground contact after 1 s standing."""
    from binwalker.robot.assembly import RobotConfig
    from binwalker.world.scene import SceneConfig, build_scene

    robot = RobotConfig(visual_meshes=False, leg_contact_timeconst=leg_contact_timeconst)
    scene = build_scene(SceneConfig(terrain="flat", station=None, robot_cfg=robot))
    m, idx = scene.model, scene.index
    d = mujoco.MjData(m)
    ctrl = StandController(m, idx)
    idx.set_standing(m, d, z=ctrl.height)
    d.qpos[idx.leg_qpos] = ctrl.q_legs
    for _ in range(int(1.0 / m.opt.timestep)):
        ctrl.update(d)
        mujoco.mj_step(m, d)
    feet = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in C.FOOT_GEOM_NAMES}
    return [
        (float(c.solref[0]), float(c.friction[0]), -float(c.dist))
        for c in d.contact[: d.ncon]
        if c.geom1 in feet or c.geom2 in feet
    ]


def test_leg_contact_time_constant_rules_the_foot_contacts_and_stiffens_the_ground() -> None:
    default = _standing_foot_contacts(0.02)
    stiff = _standing_foot_contacts(0.01)
    assert len(default) == len(stiff) == 4
    # The legs' value rules (not the mean with the ground's 0.02), friction stays the ground's 1.
    assert {round(tc, 6) for tc, _, _ in stiff} == {0.01}
    assert {round(tc, 6) for tc, _, _ in default} == {0.02}
    assert {mu for _, mu, _ in stiff + default} == {1.0}
    sink_default = np.mean([depth for _, _, depth in default])
    sink_stiff = np.mean([depth for _, _, depth in stiff])
    assert sink_default > 0.004, f"feet sink {sink_default * 1000:.1f} mm at 0.02 s"
    assert sink_stiff < 0.5 * sink_default, (sink_stiff, sink_default)
    # the deployed robot's feet stand on the stiffer contacts: a few mm, as rubber on hard ground
    from binwalker.robot.assembly import RobotConfig

    deployed = _standing_foot_contacts(RobotConfig().leg_contact_timeconst)
    assert np.mean([depth for _, _, depth in deployed]) < 0.005


def test_mujocos_leg_contact_time_constant_leaves_the_contacts_as_mujoco_has_them() -> None:
    import mujoco

    from binwalker.robot.assembly import RobotConfig, build_robot_spec

    def legs(tc: float) -> tuple[np.ndarray, np.ndarray]:
        m = build_robot_spec(RobotConfig(leg_contact_timeconst=tc)).compile()
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in m.geom_bodyid]
        sel = np.array([n.split("_")[0] in ("FL", "FR", "RL", "RR") for n in names])
        sel &= (m.geom_contype | m.geom_conaffinity) > 0
        return m.geom_priority[sel], m.geom_solref[sel]

    prio, solref = legs(0.02)
    assert len(prio) >= 16 and not prio.any()  # priority would hand litter contacts condim 3
    np.testing.assert_array_equal(solref, np.tile([0.02, 1.0], (len(prio), 1)))
    prio, solref = legs(0.01)
    assert (prio == 1).all() and (solref[:, 0] == 0.01).all()


def test_leg_contact_time_constant_below_two_physics_steps_is_refused() -> None:
    from binwalker.robot.assembly import RobotConfig, build_robot_spec

    with pytest.raises(ValueError, match=r"leg_contact_timeconst 0\.003 s: expected at least"):
        build_robot_spec(RobotConfig(leg_contact_timeconst=0.003))
