"""Scenes build from their config; the onboard camera sees the ground and litter ahead."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from binwalker.robot import constants as C
from binwalker.robot.assembly import RobotConfig
from binwalker.robot.camera import R_MJCAM_TO_OPTICAL
from binwalker.runtime.render import Views, decimated_copy
from binwalker.world.litter import LITTER, LITTER_TYPES, litter_ground_truth
from binwalker.world.scene import (
    LitterPlacement,
    Obstacle,
    Pose2D,
    SceneConfig,
    build_scene,
    picnic_config,
)

FAST = RobotConfig(visual_meshes=False)


def test_picnic_scene_has_benches_station_and_bottles() -> None:
    scene = build_scene(picnic_config(seed=3))
    m = scene.model
    tables = [m.body(i).name for i in range(m.nbody) if m.body(i).name.startswith("picnic_table")]
    assert len(tables) >= 3
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "station") >= 0
    assert len(scene.litter_names) == 3


def test_bad_scene_config_names_the_problem() -> None:
    with pytest.raises(ValueError, match="terrain 'lava' unknown"):
        SceneConfig(terrain="lava")
    with pytest.raises(ValueError, match="litter type 'tyre' unknown"):
        SceneConfig(litter=(LitterPlacement("tyre", 1, 0),))
    with pytest.raises(ValueError, match="obstacle type"):
        SceneConfig(obstacles=(Obstacle("tree", 1, 0),))


def test_rough_scene_is_rough_and_seeded() -> None:
    a = build_scene(SceneConfig(terrain="rough", seed=5, robot_cfg=FAST, station=None))
    b = build_scene(SceneConfig(terrain="rough", seed=5, robot_cfg=FAST, station=None))
    assert a.heightfield is not None and b.heightfield is not None
    np.testing.assert_array_equal(a.heightfield.heights, b.heightfield.heights)
    h = a.heightfield.heights
    assert h.max() - h.min() > 0.05  # bumps, ramps, steps
    grad = np.abs(np.diff(h, axis=1)) / a.heightfield.resolution
    assert grad.max() > 0.25  # slopes / step edges present
    # Robot start disc is flat.
    xs = np.linspace(-0.4, 0.4, 9)
    heights = a.heightfield.height_at(xs, xs)
    assert np.ptp(heights) < 0.005


def test_rough_ground_is_level_round_the_station_and_unchanged_elsewhere() -> None:
    """hard_08's station stood on a ramp (0.23 m of relief under its unloading poses); the
    station's pad levels it, and the ground away from the pad is the pad-less ground."""
    from binwalker.mission import scenario as scn
    from binwalker.world.scene import ground_heightfield
    from binwalker.world.terrain import make_rough

    sc = scn.builtin("hard/hard_08")
    st = sc.scene.station
    assert st is not None
    bare = make_rough(sc.scene.seed, sc.scene.rough)
    hf = ground_heightfield(sc.scene)
    assert hf is not None
    n = hf.heights.shape[0]
    X, Y = np.meshgrid(*(2 * [np.linspace(-hf.size / 2, hf.size / 2, n)]))
    r = np.hypot(X - st.x, Y - st.y)
    assert np.ptp(bare.heights[r < sc.scene.rough.pad_radius]) > 0.15
    assert np.ptp(hf.heights[r < sc.scene.rough.pad_radius]) < 1e-9
    far = r > 4.0
    np.testing.assert_allclose(hf.heights[far], bare.heights[far], rtol=0, atol=1e-12)
    assert np.ptp(hf.heights[far]) > 0.1  # the rest keeps its ramps and steps
    scene = build_scene(replace(sc.scene, litter=(), obstacles=()))
    assert scene.ground_height(st.x, st.y) == pytest.approx(float(hf.height_at(st.x, st.y)))
    # a pad beyond the ground's square levels nothing (and leaves no NaN)
    off = make_rough(sc.scene.seed, sc.scene.rough, pads=((hf.size, 0.0),))
    np.testing.assert_array_equal(off.heights, bare.heights)


def test_step_rings_climb_and_descend_every_metre() -> None:
    from binwalker.world.terrain import RoughTerrainConfig, make_rough

    hf = make_rough(0, RoughTerrainConfig(size=10.0, step_height=0.03, step_rings=True))
    r = np.array([0.5, 1.5, 2.5, 3.5])
    for angle in (0.0, 1.0, 2.5):
        h = hf.height_at(r * np.cos(angle), r * np.sin(angle))
        np.testing.assert_allclose(h, [0.0, 0.03, 0.0, 0.03], atol=1e-9)


@pytest.mark.parametrize("kind", LITTER_TYPES)
def test_litter_rests_where_placed_with_true_size_and_mass(kind: str) -> None:
    yaw = 0.7
    scene = build_scene(
        SceneConfig(station=None, robot_cfg=FAST, litter=(LitterPlacement(kind, 1.5, 0.5, yaw),))
    )
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    name = scene.litter_names[0]
    assert m.body(name).mass[0] == pytest.approx(LITTER[kind].mass)
    for _ in range(500):
        mujoco.mj_step(m, d)
    gt = litter_ground_truth(m, d, name, kind)
    assert np.linalg.norm(gt.pos_world[:2] - [1.5, 0.5]) < 0.02
    assert gt.pos_world[2] == pytest.approx(LITTER[kind].rest_height, abs=0.006)
    if LITTER[kind].has_axis:
        expected = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        assert abs(gt.axis_world @ expected) > 0.99
    else:
        assert gt.axis_world is None


def test_camera_sees_ground_from_035_to_15_m_ahead() -> None:
    scene = build_scene(SceneConfig(station=None, robot_cfg=FAST))
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    cam = m.camera(C.CAMERA_NAME).id
    p_cam = d.cam_xpos[cam]
    R_opt = d.cam_xmat[cam].reshape(3, 3) @ R_MJCAM_TO_OPTICAL  # optical -> world
    intr = FAST.camera
    for ahead in (0.35, 0.8, 1.5):
        point = np.array([p_cam[0] + ahead, 0.0, 0.0])
        p = R_opt.T @ (point - p_cam)
        u, v = intr.fx * p[0] / p[2] + intr.cx, intr.fy * p[1] / p[2] + intr.cy
        assert p[2] > 0 and 0 <= u < intr.width and 0 <= v < intr.height, (ahead, u, v)


def test_bottle_08m_ahead_covers_over_200_pixels() -> None:
    scene = build_scene(
        SceneConfig(
            station=None,
            robot_cfg=FAST,
            robot=Pose2D(0, 0, 0),
            litter=(LitterPlacement("bottle_500ml", 0.3 + 0.8, 0.0, 1.2),),
        )
    )
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    views = Views(m, 640, 480)
    try:
        seg = views.onboard_segmentation(d)
        depth = views.onboard_depth(d)
    finally:
        views.close()
    bottle_geoms = [
        i for i in range(m.ngeom) if m.geom_bodyid[i] == m.body(scene.litter_names[0]).id
    ]
    pixels = int(np.isin(seg, bottle_geoms).sum())
    assert pixels > 200, f"bottle covers {pixels} px"
    assert depth.shape == (480, 640) and np.isfinite(depth).all()


@pytest.mark.parametrize("kind", ["bottle_500ml", "can_330ml"])
def test_a_kicked_bottle_stops_rolling(kind: str) -> None:
    """A round item pushed at 0.8 m/s across its axis (a foot kicked it) comes to rest
    within about a metre, as on grass; without rolling friction it rolled on for metres."""
    scene = build_scene(
        SceneConfig(station=None, robot_cfg=FAST, litter=(LitterPlacement(kind, 1.5, 0.5, 0.0),))
    )
    m, d = scene.model, mujoco.MjData(scene.model)
    scene.reset(d)
    for _ in range(200):
        mujoco.mj_step(m, d)
    name = scene.litter_names[0]
    jnt = m.body(name).jntadr[0]
    qv = m.jnt_dofadr[jnt]
    d.qvel[qv : qv + 3] = [0.0, 0.8, 0.0]  # pushed across its axis: friction sets it rolling
    p0 = litter_ground_truth(m, d, name, kind).pos_world.copy()
    for _ in range(int(3.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    p1 = litter_ground_truth(m, d, name, kind).pos_world
    assert 0.05 < np.linalg.norm(p1[:2] - p0[:2]) < 1.0
    assert np.linalg.norm(d.qvel[qv : qv + 3]) < 0.02


def test_the_video_model_draws_the_robot_with_far_fewer_triangles() -> None:
    scene = build_scene(SceneConfig())
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    mujoco.mj_forward(scene.model, data)
    drawn = decimated_copy(scene.model)
    assert drawn.mesh_facenum.sum() < 0.1 * scene.model.mesh_facenum.sum()
    assert (drawn.nbody, drawn.ngeom, drawn.nq) == (
        scene.model.nbody,
        scene.model.ngeom,
        scene.model.nq,
    )
    assert np.array_equal(scene.model.mesh_facenum, build_scene(SceneConfig()).model.mesh_facenum)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = 1.5, 135.0, -28.0
    cam.lookat[:] = data.qpos[:3]
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[2] = 1  # the robot's visual meshes only
    masks = []
    for model in (scene.model, drawn):
        with mujoco.Renderer(model, 240, 320) as r:
            r.enable_segmentation_rendering()
            r.update_scene(data, camera=cam, scene_option=opt)
            masks.append(r.render()[..., 0] >= 0)
    full, simple = masks
    assert full.sum() > 2000  # the robot fills a good part of the view
    assert (full ^ simple).sum() < 0.1 * full.sum()  # and the simplified one nearly the same
