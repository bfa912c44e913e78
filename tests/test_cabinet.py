"""The cabinet mechanism: handle, basket and door coupled; litter stays in, falls out when open."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binwalker.robot import constants as C
from binwalker.robot.cabinet_rig import (
    build_rig,
    inside_cabinet,
    joint_q,
    measure_cabinet,
    push_handle,
)


def test_handle_lift_opens_basket_and_door_and_gravity_resets() -> None:
    model, data = build_rig(with_bottle=False)
    for _ in range(1500):
        push_handle(model, data, C.HANDLE_LIFT)
        mujoco.mj_step(model, data)
    lift = joint_q(model, data, C.CABINET_HANDLE_JOINT)
    assert lift == pytest.approx(C.HANDLE_LIFT, abs=0.004)
    basket = np.rad2deg(joint_q(model, data, C.CABINET_BASKET_JOINT))
    door = np.rad2deg(joint_q(model, data, C.CABINET_DOOR_JOINT))
    # Angles follow the handle; at exactly 114 mm they are 26 and 48 deg.
    assert basket * C.HANDLE_LIFT / lift == pytest.approx(26.0, abs=1.0)
    assert door * C.HANDLE_LIFT / lift == pytest.approx(48.0, abs=1.0)
    data.xfrc_applied[:] = 0.0
    closed_at = None
    for k in range(1000):  # 2 s
        mujoco.mj_step(model, data)
        if closed_at is None and np.rad2deg(joint_q(model, data, C.CABINET_DOOR_JOINT)) < 1.0:
            closed_at = k * model.opt.timestep
    assert closed_at is not None, "door did not close within 2 s of release"
    assert np.rad2deg(joint_q(model, data, C.CABINET_DOOR_JOINT)) < 1.0


def test_bottle_stays_inside_while_shaken_and_falls_out_when_opened() -> None:
    model, data = build_rig(with_bottle=True)
    bottle = model.body("bottle").id
    for _ in range(500):  # drop in and settle
        mujoco.mj_step(model, data)
    assert inside_cabinet(model, data, data.xpos[bottle])
    ax, ay = model.actuator("carrier_x").id, model.actuator("carrier_y").id
    for k in range(2000):  # 4 s of +-0.1 m shaking at 1.5 Hz in x and y
        t = k * model.opt.timestep
        data.ctrl[ax] = 0.1 * np.sin(2 * np.pi * 1.5 * t)
        data.ctrl[ay] = 0.1 * np.sin(2 * np.pi * 1.5 * t + 1.0)
        mujoco.mj_step(model, data)
        assert inside_cabinet(model, data, data.xpos[bottle]), f"bottle left at t={t:.2f} s"
    data.ctrl[:] = 0.0
    for _ in range(2000):  # handle up for 4 s
        push_handle(model, data, C.HANDLE_LIFT)
        mujoco.mj_step(model, data)
    assert not inside_cabinet(model, data, data.xpos[bottle])
    assert data.xpos[bottle, 2] < 0.08, f"bottle at z={data.xpos[bottle, 2]:.3f}, not on ground"


def test_measurement_reports_the_same_mechanism() -> None:
    m = measure_cabinet()
    assert m["basket_deg_per_114mm"] == pytest.approx(26.0, abs=1.0)
    assert m["door_deg_per_114mm"] == pytest.approx(48.0, abs=1.0)
    assert m["door_closed_after_release_s"] is not None
    assert m["door_closed_after_release_s"] <= 2.0
    assert m["bottle_inside_while_shaken_4s_pm0p1m"] and m["bottle_out_after_opening"]


@pytest.mark.parametrize("part", ["cabinet_door_body", "cabinet_basket_body"])
def test_the_cabinet_mechanism_never_collides_with_the_legs(part: str) -> None:
    """The rear-right hip used to rub the door plate in right turns (the policy then turned
    right at a tenth of the commanded rate), and the basket floor, which turns inside the outer
    body where no leg can reach, stopped both rear hips at 0.24 rad of abduction (the robot then
    rolled over): door and basket clear the hips and thighs over the hips' whole range."""
    from binwalker.robot.assembly import RobotConfig, build_robot_spec

    m = build_robot_spec(RobotConfig(visual_meshes=False)).compile()
    d = mujoco.MjData(m)
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, part)
    legs = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in C.HIP_BODY_NAMES}
    legs |= {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in C.THIGH_BODY_NAMES}
    for joint in ("RR_hip_joint", "RL_hip_joint"):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
        for q in np.linspace(*m.jnt_range[jid], 25):
            d.qpos[:] = m.qpos0
            d.qpos[m.jnt_qposadr[jid]] = q
            mujoco.mj_forward(m, d)
            for i in range(d.ncon):
                c = d.contact[i]
                pair = {int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])}
                assert not (body in pair and pair & legs), (
                    f"{part} touches a leg at {joint} {q:.2f}"
                )
    sigs = set(int(s) for s in m.exclude_signature)
    for b in legs:
        assert ((min(body, b) << 16) + max(body, b)) in sigs


def test_litter_in_the_basket_never_collides_with_a_hip() -> None:
    """Outward abduction turns a rear hip up into the cabinet's rear corner (a simplification
    of the real mounting); litter lying there was struck by the hip in locomotion episodes. The
    item overlaps the hip capsule here, and still no contact between them is made."""
    from binwalker.robot.assembly import RobotConfig, build_robot_spec
    from binwalker.world.litter import add_litter

    spec = build_robot_spec(RobotConfig(visual_meshes=False))
    add_litter(spec, "can_330ml", "can", 0.0, 0.0, 0.0, ground_z=2.0)
    m = spec.compile()
    d = mujoco.MjData(m)
    hip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "RR_hip")
    can = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "can")
    hip_geom = next(g for g in range(m.ngeom) if m.geom_bodyid[g] == hip and m.geom_contype[g])
    can_geom = next(g for g in range(m.ngeom) if m.geom_bodyid[g] == can)
    jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "RR_hip_joint")
    d.qpos[:] = m.qpos0
    d.qpos[m.jnt_qposadr[jid]] = -0.5  # outward for a right leg: the capsule rises
    mujoco.mj_forward(m, d)
    free = m.jnt_qposadr[m.body_jntadr[can]]
    d.qpos[free : free + 3] = d.geom_xpos[hip_geom] + [0.0, 0.0, 0.05]
    mujoco.mj_forward(m, d)
    fromto = np.zeros(6)
    assert mujoco.mj_geomDistance(m, d, hip_geom, can_geom, 0.1, fromto) < 0.0  # overlapping
    for i in range(d.ncon):
        pair = {int(m.geom_bodyid[d.contact[i].geom1]), int(m.geom_bodyid[d.contact[i].geom2])}
        assert pair != {hip, can}, "the can touches the rear-right hip"
