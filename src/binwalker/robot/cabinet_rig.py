"""A test rig for the cabinet: the real cabinet on a body driven in x, y, z by stiff servos.

Used by the tests and by `binwalker eval cabinet`, which measures the mechanism: basket and door
angles at a 114 mm handle lift, closing time after release, a bottle kept inside while shaken,
and the bottle discharged when the handle is lifted.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from binwalker.robot import constants as C
from binwalker.robot.cabinet import add_cabinet
from binwalker.robot.z1 import add_position_actuator
from binwalker.world.litter import add_litter

CARRIER_Z = 0.40  # cabinet bottom height above the ground, as on the standing robot [m]


def build_rig(with_bottle: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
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


def joint_q(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> float:
    return float(data.qpos[model.jnt_qposadr[model.joint(name).id]])


def push_handle(model: mujoco.MjModel, data: mujoco.MjData, lift: float) -> None:
    """Drive the handle towards `lift` [m] with a PD force on it, as the gripper would."""
    body = model.body("cabinet_handle_body").id
    q = joint_q(model, data, C.CABINET_HANDLE_JOINT)
    qd = data.qvel[model.jnt_dofadr[model.joint(C.CABINET_HANDLE_JOINT).id]]
    data.xfrc_applied[body, 2] = 3000.0 * (lift - q) - 60.0 * qd


def inside_cabinet(model: mujoco.MjModel, data: mujoco.MjData, point: np.ndarray) -> bool:
    site = model.site(C.CABINET_INSIDE_SITE).id
    local = data.site_xmat[site].reshape(3, 3).T @ (point - data.site_xpos[site])
    return bool(np.all(np.abs(local) <= model.site_size[site] + 1e-3))


def measure_cabinet() -> dict[str, Any]:
    """Run the mechanism checks and return the measured figures."""
    model, data = build_rig(with_bottle=False)
    for _ in range(1500):
        push_handle(model, data, C.HANDLE_LIFT)
        mujoco.mj_step(model, data)
    lift = joint_q(model, data, C.CABINET_HANDLE_JOINT)
    basket = np.rad2deg(joint_q(model, data, C.CABINET_BASKET_JOINT))
    door = np.rad2deg(joint_q(model, data, C.CABINET_DOOR_JOINT))
    data.xfrc_applied[:] = 0.0
    closed_at = None
    for k in range(1500):
        mujoco.mj_step(model, data)
        if closed_at is None and np.rad2deg(joint_q(model, data, C.CABINET_DOOR_JOINT)) < 1.0:
            closed_at = (k + 1) * model.opt.timestep
    model, data = build_rig(with_bottle=True)
    bottle = model.body("bottle").id
    for _ in range(500):
        mujoco.mj_step(model, data)
    ax, ay = model.actuator("carrier_x").id, model.actuator("carrier_y").id
    stayed = inside_cabinet(model, data, data.xpos[bottle])
    for k in range(2000):
        t = k * model.opt.timestep
        data.ctrl[ax] = 0.1 * np.sin(2 * np.pi * 1.5 * t)
        data.ctrl[ay] = 0.1 * np.sin(2 * np.pi * 1.5 * t + 1.0)
        mujoco.mj_step(model, data)
        stayed = stayed and inside_cabinet(model, data, data.xpos[bottle])
    data.ctrl[:] = 0.0
    for _ in range(2000):
        push_handle(model, data, C.HANDLE_LIFT)
        mujoco.mj_step(model, data)
    return {
        "handle_lift_mm": round(1000 * lift, 2),
        "basket_deg": round(basket, 2),
        "door_deg": round(door, 2),
        "basket_deg_per_114mm": round(basket * C.HANDLE_LIFT / lift, 2),
        "door_deg_per_114mm": round(door * C.HANDLE_LIFT / lift, 2),
        "door_closed_after_release_s": closed_at,
        "bottle_inside_while_shaken_4s_pm0p1m": stayed,
        "bottle_z_after_opening_m": round(float(data.xpos[bottle, 2]), 3),
        "bottle_out_after_opening": not inside_cabinet(model, data, data.xpos[bottle]),
    }
