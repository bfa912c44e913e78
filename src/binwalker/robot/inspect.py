"""Model facts of the assembled robot (what `binwalker inspect` prints)."""

from __future__ import annotations

from typing import Any

import mujoco

from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig, build_robot_spec
from binwalker.robot.camera import CameraIntrinsics


def _subtree_mass(model: mujoco.MjModel, body_name: str) -> float:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
    return float(model.body_subtreemass[bid]) if bid >= 0 else 0.0


def robot_facts(cfg: RobotConfig | None = None) -> dict[str, Any]:
    """Masses [kg], sizes, joint names (model order) and camera intrinsics [px]."""
    cfg = cfg or RobotConfig()
    model = build_robot_spec(cfg).compile()
    total = _subtree_mass(model, C.BASE_BODY)
    z1 = _subtree_mass(model, "link00")
    cabinet = _subtree_mass(model, C.CABINET_BODY)
    camera = _subtree_mass(model, C.CAMERA_BODY)
    joints = [
        model.joint(i).name
        for i in range(model.njnt)
        if model.jnt_type[i] != mujoco.mjtJoint.mjJNT_FREE
    ]
    intr: CameraIntrinsics = cfg.camera
    return {
        "mass_total_kg": round(total, 4),
        "mass_kg": {
            "aliengo": round(total - z1 - cabinet - camera, 4),
            "z1": round(z1, 4),
            "cabinet": round(cabinet, 4),
            "camera": round(camera, 4),
        },
        "nq": int(model.nq),
        "nv": int(model.nv),
        "nu": int(model.nu),
        "joints": joints,
        "actuators": [model.actuator(i).name for i in range(model.nu)],
        "camera": {
            "width": intr.width,
            "height": intr.height,
            "fx": intr.fx,
            "fy": intr.fy,
            "cx": intr.cx,
            "cy": intr.cy,
        },
        "cabinet_mm": [round(1000 * float(v), 1) for v in C.CABINET_SIZE],
        "timestep_s": float(model.opt.timestep),
    }
