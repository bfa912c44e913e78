"""The cabinet mechanism: handle, basket and door coupled; litter stays in, falls out when open."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from binwalker.robot import constants as C
from binwalker.robot.cabinet import add_cabinet
from binwalker.robot.z1 import add_position_actuator
from binwalker.world.litter import add_litter

CARRIER_Z = 0.40  # cabinet bottom height above the ground, as on the standing robot [m]


def _cabinet_on_carrier(with_bottle: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The real cabinet on a body driven in x, y, z by stiff servos (a stand-in for the trunk)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    carrier = spec.worldbody.add_body(name="carrier", pos=[0, 0, CARRIER_Z])
    carrier.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.005], mass=10.0, pos=[0, 0, -0.01]
    )
    for axis, vec in (("x", [1, 0, 0]), ("y", [0, 1, 0]), ("z", [0, 0, 1])):
        carrier.add_joint(name=f"carrier_{axis}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=vec)
        add_position_actuator(spec, f"carrier_{axis}", f"carrier_{axis}", 2e4, 1e3, 1e4)
    add_cabinet(spec, carrier)
    if with_bottle:
        add_litter(spec, "bottle_500ml", "bottle", 0.0, 0.0, 0.4, ground_z=CARRIER_Z + 0.3)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _jq(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> float:
    return float(data.qpos[model.jnt_qposadr[model.joint(name).id]])


def _lift_handle(model: mujoco.MjModel, data: mujoco.MjData, lift: float) -> None:
    """Push the handle towards `lift` [m] with a PD force, as the gripper would."""
    body = model.body("cabinet_handle_body").id
    q = _jq(model, data, C.CABINET_HANDLE_JOINT)
    qd = data.qvel[model.jnt_dofadr[model.joint(C.CABINET_HANDLE_JOINT).id]]
    data.xfrc_applied[body, 2] = 3000.0 * (lift - q) - 60.0 * qd


def test_handle_lift_opens_basket_and_door_and_gravity_resets() -> None:
    model, data = _cabinet_on_carrier(with_bottle=False)
    for _ in range(1500):
        _lift_handle(model, data, C.HANDLE_LIFT)
        mujoco.mj_step(model, data)
    lift = _jq(model, data, C.CABINET_HANDLE_JOINT)
    assert lift == pytest.approx(C.HANDLE_LIFT, abs=0.004)
    basket = np.rad2deg(_jq(model, data, C.CABINET_BASKET_JOINT))
    door = np.rad2deg(_jq(model, data, C.CABINET_DOOR_JOINT))
    # Angles follow the handle; at exactly 114 mm they are 26 and 48 deg.
    assert basket * C.HANDLE_LIFT / lift == pytest.approx(26.0, abs=1.0)
    assert door * C.HANDLE_LIFT / lift == pytest.approx(48.0, abs=1.0)
    data.xfrc_applied[:] = 0.0
    closed_at = None
    for k in range(1000):  # 2 s
        mujoco.mj_step(model, data)
        if closed_at is None and np.rad2deg(_jq(model, data, C.CABINET_DOOR_JOINT)) < 1.0:
            closed_at = k * model.opt.timestep
    assert closed_at is not None, "door did not close within 2 s of release"
    assert np.rad2deg(_jq(model, data, C.CABINET_DOOR_JOINT)) < 1.0


def _inside_cabinet(model: mujoco.MjModel, data: mujoco.MjData, point: np.ndarray) -> bool:
    site = model.site(C.CABINET_INSIDE_SITE).id
    local = data.site_xmat[site].reshape(3, 3).T @ (point - data.site_xpos[site])
    return bool(np.all(np.abs(local) <= model.site_size[site] + 1e-3))


def test_bottle_stays_inside_while_shaken_and_falls_out_when_opened() -> None:
    model, data = _cabinet_on_carrier(with_bottle=True)
    bottle = model.body("bottle").id
    for _ in range(500):  # drop in and settle
        mujoco.mj_step(model, data)
    assert _inside_cabinet(model, data, data.xpos[bottle])
    ax, ay = model.actuator("carrier_x").id, model.actuator("carrier_y").id
    for k in range(2000):  # 4 s of +-0.1 m shaking at 1.5 Hz in x and y
        t = k * model.opt.timestep
        data.ctrl[ax] = 0.1 * np.sin(2 * np.pi * 1.5 * t)
        data.ctrl[ay] = 0.1 * np.sin(2 * np.pi * 1.5 * t + 1.0)
        mujoco.mj_step(model, data)
        assert _inside_cabinet(model, data, data.xpos[bottle]), f"bottle left at t={t:.2f} s"
    data.ctrl[:] = 0.0
    for _ in range(2000):  # handle up for 4 s
        _lift_handle(model, data, C.HANDLE_LIFT)
        mujoco.mj_step(model, data)
    assert not _inside_cabinet(model, data, data.xpos[bottle])
    assert data.xpos[bottle, 2] < 0.08, f"bottle at z={data.xpos[bottle, 2]:.3f}, not on ground"
