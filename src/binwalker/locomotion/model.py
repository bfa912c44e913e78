"""The locomotion training model and its domain-randomised variants.

The training robot is the deployed robot with two simplifications that do not change what the
legs feel: the cabinet is one rigid box of the same size and mass (its mechanism joints only
matter when unloading), and the arm does not collide with the robot itself (random arm poses
would otherwise intersect the cabinet). Arm joints keep their PD servos and hold the pose drawn at
reset. Extra sensors give the env everything it needs from `mujoco.rollout`'s sensordata.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from binwalker.locomotion.config import LocomotionEnvConfig, Randomization
from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig, build_robot_spec
from binwalker.robot.cabinet import CABINET_POS_BASE
from binwalker.world.terrain import Heightfield, add_heightfield_geom

PAYLOAD_BODY = "payload"
UNDESIRED_SITES: tuple[str, ...] = (
    "base_touch_site",
    *(f"{leg}_thigh_touch_site" for leg in C.LEG_NAMES),
)


@dataclass
class SensorLayout:
    """Slices of the training model's sensordata vector."""

    leg_torque: slice  # 12 actuator forces [N m]
    foot_pos: slice  # 4 x 3 foot centres, world [m]
    foot_touch: slice  # 4 normal forces [N]
    undesired_touch: slice  # len(UNDESIRED_SITES) normal forces [N]


CONES = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}


def set_contact_model(option: Any, cone: str, impratio: float) -> None:
    """Friction cone and impedance ratio on `spec.option` or a compiled `model.opt`."""
    if cone not in CONES:
        raise ValueError(f"contact_cone {cone!r} unknown; expected one of {sorted(CONES)}")
    if impratio < 1.0:
        raise ValueError(f"impratio must be >= 1, got {impratio}")
    option.cone = CONES[cone]
    option.impratio = impratio


def build_training_spec(cfg: LocomotionEnvConfig, heightfield: Heightfield | None) -> mujoco.MjSpec:
    spec = build_robot_spec(
        RobotConfig(
            leg_kp=cfg.leg_kp,
            leg_kd=cfg.leg_kd,
            with_cabinet=False,
            with_camera=False,
            visual_meshes=False,
            timestep=cfg.physics_dt,
            leg_contact_timeconst=cfg.leg_contact_timeconst,
        )
    )
    trunk = spec.body(C.BASE_BODY)
    w, d, h = (float(v) for v in C.CABINET_SIZE)
    cab = trunk.add_body(name=PAYLOAD_BODY, pos=CABINET_POS_BASE.tolist())
    cab.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[d / 2, w / 2, h / 2],
        pos=[0, 0, h / 2],
        mass=C.CABINET_MASS,
        rgba=[0.1, 0.45, 0.25, 1],
    )
    # Arm geoms collide with the world only (contype 2 / conaffinity 2 against the ground).
    arm_bodies = set(C.ARM_BODY_NAMES) | {C.GRIPPER_BODY}
    for geom in spec.geoms:
        body = geom.parent
        if body.name in arm_bodies:
            geom.contype, geom.conaffinity = 2, 0
    # Touch sites: trunk and thighs (undesired contacts).
    trunk.add_site(
        name="base_touch_site", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.19, 0.085, 0.065]
    )
    for leg in C.LEG_NAMES:
        spec.body(f"{leg}_thigh").add_site(
            name=f"{leg}_thigh_touch_site",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.03, 0.03, 0.11],
            pos=[0, 0, -0.12],
        )
    for name in C.LEG_ACTUATOR_NAMES:
        spec.add_sensor(
            name=f"{name}_torque",
            type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
            objtype=mujoco.mjtObj.mjOBJ_ACTUATOR,
            objname=name,
        )
    for leg in C.LEG_NAMES:
        spec.add_sensor(
            name=f"{leg}_foot_pos",
            type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{leg}_foot_site",
        )
    for site in UNDESIRED_SITES:
        spec.add_sensor(
            name=f"{site}_touch",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=site,
        )
    # Ground: a plane, under a heightfield when there is one (the plane then catches robots
    # that walk off the grid). Low friction so that the feet's (randomised) friction rules.
    ground_kw = dict(friction=[0.2, 0.005, 0.0001], contype=3, conaffinity=3)
    if heightfield is not None:
        add_heightfield_geom(spec, heightfield, "terrain", "ground", **ground_kw)
    spec.worldbody.add_geom(
        name="ground" if heightfield is None else "ground_outside",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        **ground_kw,
    )
    set_contact_model(spec.option, cfg.contact_cone, cfg.impratio)
    spec.option.iterations = cfg.solver_iterations
    spec.option.ls_iterations = 10
    return spec


def sensor_layout(model: mujoco.MjModel) -> SensorLayout:
    def adr(name: str) -> int:
        return int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])

    t0 = adr(f"{C.LEG_ACTUATOR_NAMES[0]}_torque")
    f0 = adr(f"{C.LEG_NAMES[0]}_foot_pos")
    c0 = adr(C.FOOT_TOUCH_SENSORS[0])
    u0 = adr(f"{UNDESIRED_SITES[0]}_touch")
    return SensorLayout(
        slice(t0, t0 + 12),
        slice(f0, f0 + 12),
        slice(c0, c0 + 4),
        slice(u0, u0 + len(UNDESIRED_SITES)),
    )


@dataclass
class VariantParams:
    """What one model variant randomises (for the critic and for reports)."""

    friction: float
    added_mass: float  # payload + base mass change [kg]


def make_variants(
    model: mujoco.MjModel, rnd: Randomization, cfg: LocomotionEnvConfig, rng: np.random.Generator
) -> tuple[list[mujoco.MjModel], list[VariantParams]]:
    """Copies of `model` with randomised friction, masses, joint friction and PD gains."""
    foot_geoms = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in C.FOOT_GEOM_NAMES]
    trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, C.BASE_BODY)
    payload = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_BODY)
    leg_dofs = np.array(
        [
            model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
            for j in C.LEG_JOINT_NAMES
        ]
    )
    leg_act = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in C.LEG_ACTUATOR_NAMES]
    )
    variants, params = [], []
    for _ in range(max(1, rnd.num_model_variants)):
        m = copy.deepcopy(model)
        mu = rng.uniform(*rnd.friction)
        m.geom_friction[foot_geoms, 0] = mu
        scale = rng.uniform(*rnd.link_mass_scale, size=m.nbody)
        scale[[0, payload]] = 1.0
        m.body_mass[:] = model.body_mass * scale
        m.body_inertia[:] = model.body_inertia * scale[:, None]
        base_add = rng.uniform(*rnd.base_mass_kg)
        m.body_mass[trunk] = model.body_mass[trunk] + base_add
        m.body_inertia[trunk] *= m.body_mass[trunk] / model.body_mass[trunk]
        load = rng.uniform(*rnd.payload_kg)
        m.body_mass[payload] = model.body_mass[payload] + load
        m.body_inertia[payload] *= m.body_mass[payload] / model.body_mass[payload]
        m.dof_frictionloss[leg_dofs] = model.dof_frictionloss[leg_dofs] * rng.uniform(
            *rnd.joint_friction_scale, size=12
        )
        kp = cfg.leg_kp + rng.uniform(-rnd.kp_delta, rnd.kp_delta)
        kd = max(0.2, cfg.leg_kd + rng.uniform(-rnd.kd_delta, rnd.kd_delta))
        m.actuator_gainprm[leg_act, 0] = kp
        m.actuator_biasprm[leg_act, 1] = -kp
        m.actuator_biasprm[leg_act, 2] = -kd
        variants.append(m)
        params.append(VariantParams(mu, base_add + load))
    return variants, params
