"""The Unitree Z1 arm and its jaw gripper, built with MjSpec from the kinematic table.

No Z1 model can be downloaded here; the chain, joint limits, masses and inertias below are the
public table (`shared/reference/facts.md` section 2). All parent/child frames are axis-aligned at
zero joint angle. Collision geometry is cylinders and boxes only.

Gripper: a fixed lower jaw (the stator) rigid on link06 and one moving jaw hinged about link06's
y axis at 0.1 m along its x axis. `jointGripper = 0` is closed, negative opens (the moving jaw
swings towards +z of link06). The jaws therefore close along link06's z axis: to grasp an item
across its long axis, link06's y axis is aligned with the item's axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from binwalker.robot import constants as C

_ALONG_X = np.array([np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0])  # rotates a cylinder's z onto x
_ALONG_Y = np.array([np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0])  # rotates a cylinder's z onto y
_ALONG_Z = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class LinkSpec:
    """One row of the Z1 table: a child body, its joint and inertial data (SI units)."""

    name: str
    pos: tuple[float, float, float]  # child origin in the parent frame [m]
    joint: str | None
    axis: tuple[float, float, float]
    range: tuple[float, float]  # [rad]
    mass: float  # [kg]
    com: tuple[float, float, float]  # [m], in the body frame
    inertia: tuple[float, float, float]  # principal diagonal [kg m^2]
    # collision cylinders: (radius, half-length, pos, quat)
    cylinders: tuple[tuple[float, float, tuple[float, float, float], np.ndarray], ...] = ()


Z1_LINKS: tuple[LinkSpec, ...] = (
    LinkSpec(
        "link00",
        (0, 0, 0),
        None,
        (0, 0, 1),
        (0, 0),
        0.4725,
        (-0.0033, -0.0001, 0.0250),
        (5.31e-4, 4.15e-4, 3.79e-4),
        ((0.0325, 0.0255, (0, 0, 0.0255), _ALONG_Z),),
    ),
    LinkSpec(
        "link01",
        (0, 0, 0.0585),
        "joint1",
        (0, 0, 1),
        (-2.618, 2.618),
        0.6733,
        (0, -0.0003, 0.0232),
        (1.28e-3, 8.39e-4, 7.19e-4),
    ),
    LinkSpec(
        "link02",
        (0, 0, 0.045),
        "joint2",
        (0, 1, 0),
        (0.0, 2.967),
        1.1913,
        (-0.1101, 0.0024, 0.0016),
        (2.47e-2, 2.43e-2, 1.00e-3),
        (
            (0.0325, 0.051, (0, 0, 0), _ALONG_Y),
            (0.0225, 0.1175, (-0.1625, 0, 0), _ALONG_X),
            (0.0325, 0.0255, (-0.35, 0, 0), _ALONG_Y),
        ),
    ),
    LinkSpec(
        "link03",
        (-0.35, 0, 0),
        "joint3",
        (0, 1, 0),
        (-2.880, 0.0),
        0.8394,
        (0.1061, -0.0054, 0.0348),
        (9.54e-3, 9.39e-3, 5.58e-4),
        (
            (0.02, 0.058, (0.128, 0, 0.055), _ALONG_X),
            (0.0325, 0.0295, (0.2205, 0, 0.055), _ALONG_Y),
        ),
    ),
    LinkSpec(
        "link04",
        (0.218, 0, 0.057),
        "joint4",
        (0, 1, 0),
        (-1.518, 1.518),
        0.5640,
        (0.0437, 0.0036, -0.0017),
        (9.82e-4, 9.41e-4, 3.03e-4),
        ((0.0325, 0.0335, (0.072, 0, 0), _ALONG_Z),),
    ),
    LinkSpec(
        "link05",
        (0.07, 0, 0),
        "joint5",
        (0, 0, 1),
        (-1.344, 1.344),
        0.3894,
        (0.0312, 0, 0.0065),
        (5.59e-4, 5.47e-4, 1.67e-4),
    ),
    LinkSpec(
        "link06",
        (0.0492, 0, 0),
        "joint6",
        (1, 0, 0),
        (-2.793, 2.793),
        0.2888,
        (0.0242, -0.0002, -0.0014),
        (1.83e-4, 1.47e-4, 1.47e-4),
        ((0.0325, 0.0255, (0.0255, 0, 0), _ALONG_X),),
    ),
)
GRIPPER_LINK = LinkSpec(
    "gripperMover",
    (0.1, 0, 0),
    "jointGripper",
    (0, 1, 0),
    (-1.518, 0.0),
    0.2762,
    (0.0132, 0.0048, 0.0038),
    (3.59e-4, 2.71e-4, 1.72e-4),
)
Z1_TABLE_MASS = sum(link.mass for link in Z1_LINKS) + GRIPPER_LINK.mass  # 4.695 kg

# Jaw pads (boxes): the fixed jaw on link06 from x = 0.10 to 0.20 m, inner face at z = -0.016 m;
# the moving jaw's proximal bar has its inner face on the same plane when closed.
JAW_HALF = (0.05, 0.022, 0.006)  # half-sizes [m]
JAW_FACE_Z = -0.016  # inner face plane of both jaws at closure, link06 frame [m]
JAW_FRICTION = (1.2, 0.02, 0.002)  # rubber-like pads
TOOL_POS_LINK6 = (0.15, 0.0, 0.0)
MOVING_JAW_PROXIMAL = 0.08  # [m] from the hinge
MOVING_JAW_PAD = 0.04  # [m]
MOVING_JAW_BEND = 0.85  # [rad]; pad parallel to the fixed jaw at a 65 mm opening


@dataclass(frozen=True)
class ArmGains:
    """Joint-space PD gains of the arm servos (MuJoCo position actuators)."""

    kp: tuple[float, ...] = (1000.0, 1500.0, 1000.0, 1000.0, 1000.0, 1000.0)  # [N m / rad]
    kd: tuple[float, ...] = (100.0, 150.0, 100.0, 100.0, 100.0, 100.0)  # [N m s / rad]
    gripper_kp: float = 20.0
    gripper_kd: float = 1.0
    gripper_torque: float = 2.0  # [N m]; ~25 N of squeeze at 0.08 m from the hinge


def _add_link(parent: mujoco.MjsBody, link: LinkSpec, armature: float) -> mujoco.MjsBody:
    body = parent.add_body(name=link.name, pos=list(link.pos))
    body.mass = link.mass
    body.ipos = list(link.com)
    body.inertia = list(link.inertia)
    body.explicitinertial = True
    if link.joint is not None:
        body.add_joint(
            name=link.joint,
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=list(link.axis),
            range=list(link.range),
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=2.0 if link.joint == "joint2" else 1.0,
            frictionloss=1.0,
            armature=armature,
        )
    for radius, half_len, pos, quat in link.cylinders:
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[radius, half_len, 0.0],
            pos=list(pos),
            quat=list(quat),
            rgba=[0.75, 0.75, 0.78, 1.0],
            mass=0.0,
        )
    return body


def add_z1(parent: mujoco.MjsBody, pos: np.ndarray = C.ARM_MOUNT_POS_BASE) -> mujoco.MjsBody:
    """Add the Z1 arm with its gripper under `parent` at `pos` (parent frame [m]).

    Returns the link06 body (the wrist, which carries the fixed jaw and the tool site).
    Joint ranges are in radians: the spec must have `compiler.degree = False`.
    """
    body = parent
    for i, link in enumerate(Z1_LINKS):
        spec_link = link if i > 0 else LinkSpec(**{**link.__dict__, "pos": tuple(pos)})
        body = _add_link(body, spec_link, armature=0.05)
    link6 = body
    # Fixed jaw (stator), rigid on link06. Massless: link06's inertial row includes it.
    link6.add_geom(
        name="jaw_fixed",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(JAW_HALF),
        pos=[0.15, 0.0, JAW_FACE_Z - JAW_HALF[2]],
        friction=list(JAW_FRICTION),
        rgba=[0.15, 0.15, 0.15, 1.0],
        mass=0.0,
    )
    link6.add_site(name=C.TOOL_SITE, pos=list(TOOL_POS_LINK6), size=[0.008, 0, 0])
    link6.add_site(name=C.JAW_SITE, pos=[0.15, 0.0, JAW_FACE_Z], size=[0.005, 0, 0])
    mover = _add_link(link6, GRIPPER_LINK, armature=0.002)
    # Moving jaw: a straight proximal bar, then a distal pad bent towards the fixed jaw so that
    # it is parallel to it when the jaws hold a ~65 mm item (no wedge pushing the item out).
    prox_len, pad_len, bend = MOVING_JAW_PROXIMAL, MOVING_JAW_PAD, MOVING_JAW_BEND
    t = JAW_HALF[2]
    mover.add_geom(
        name="jaw_moving",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[prox_len / 2, JAW_HALF[1], t],
        pos=[prox_len / 2, 0.0, JAW_FACE_Z + t],
        friction=list(JAW_FRICTION),
        rgba=[0.15, 0.15, 0.15, 1.0],
        mass=0.0,
    )
    along = np.array([np.cos(bend), 0.0, -np.sin(bend)])
    normal = np.array([np.sin(bend), 0.0, np.cos(bend)])
    corner = np.array([prox_len, 0.0, JAW_FACE_Z])
    mover.add_geom(
        name="jaw_pad",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[pad_len / 2, JAW_HALF[1], t],
        pos=(corner + along * pad_len / 2 + normal * t).tolist(),
        quat=[np.cos(bend / 2), 0.0, np.sin(bend / 2), 0.0],
        friction=list(JAW_FRICTION),
        rgba=[0.15, 0.15, 0.15, 1.0],
        mass=0.0,
    )
    return link6


def add_arm_actuators(spec: mujoco.MjSpec, gains: ArmGains) -> None:
    """Position servos on the six arm joints and the gripper, torque-limited as the Z1."""
    for name, joint, kp, kd, tau in zip(
        C.ARM_ACTUATOR_NAMES, C.ARM_JOINT_NAMES, gains.kp, gains.kd, C.ARM_TORQUE_LIMIT, strict=True
    ):
        add_position_actuator(spec, name, joint, kp, kd, tau)
    add_position_actuator(
        spec,
        C.GRIPPER_ACTUATOR,
        C.GRIPPER_JOINT,
        gains.gripper_kp,
        gains.gripper_kd,
        gains.gripper_torque,
        ctrlrange=(C.GRIPPER_Q_LOWER, 0.3),
    )


def add_position_actuator(
    spec: mujoco.MjSpec,
    name: str,
    joint: str,
    kp: float,
    kd: float,
    torque_limit: float,
    ctrlrange: tuple[float, float] | None = None,
) -> mujoco.MjsActuator:
    """A torque-limited PD servo (MuJoCo position actuator) on `joint`: ctrl is the target [rad]."""
    act = spec.add_actuator(name=name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=kp, kv=kd)
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-torque_limit, torque_limit]
    if ctrlrange is not None:
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = list(ctrlrange)
    return act
