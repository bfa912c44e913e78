"""Tags in scenarios, scenes and the prior map: the `landmarks` key, the station's tag."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest
import yaml

from binwalker.mission import scenario as scn
from binwalker.mission.prior_map import map_from_scene
from binwalker.world.fiducials import STATION_TAG_ID, STATION_TAG_IDS, Landmark
from binwalker.world.scene import Pose2D, SceneConfig, build_scene
from scenario_data import good_scenario

LANDMARKS = [
    {"id": 5, "x": 1.0, "y": 3.0, "z": 0.25, "yaw": -1.57},
    {"id": 6, "x": 5, "y": 1, "z": 0.3},
]


def test_landmarks_parse_and_round_trip() -> None:
    sc = scn.parse(good_scenario(landmarks=LANDMARKS))
    assert sc.scene.landmarks == (
        Landmark(5, 1.0, 3.0, 0.25, -1.57),
        Landmark(6, 5.0, 1.0, 0.3, 0.0),
    )
    assert scn.parse(yaml.safe_load(scn.dump(sc))) == sc
    assert "landmarks" not in scn.parse(good_scenario()).to_dict()  # files without stay so


@pytest.mark.parametrize(
    ("edit", "field", "expected"),
    [
        (lambda ls: ls.append(dict(ls[0])), "landmarks[2].id", "no other landmark"),
        (lambda ls: ls[0].update(id=STATION_TAG_ID), "landmarks[0].id", "other than the station"),
        (lambda ls: ls[0].update(id=1.0), "landmarks[0].id", "integer tag id"),
        (lambda ls: ls[0].update(id=9999), "landmarks[0].id", "integer tag id in 0..586"),
        (lambda ls: ls[0].update(x="far"), "landmarks[0].x", "a number"),
        (lambda ls: ls[0].update(z=0.05), "landmarks[0].z", "tag centre height"),
        (lambda ls: ls[0].update(z=3.0), "landmarks[0].z", "tag centre height"),
        (lambda ls: ls[0].update(yaw=float("inf")), "landmarks[0].yaw", "finite"),
        (lambda ls: ls[0].update(x=150.0), "landmarks[0]", "within 100 m"),
        (lambda ls: ls[0].update(x=0.2, y=0.1), "landmarks[0]", "from the robot's start"),
        (lambda ls: ls[0].update(x=4.1, y=-2.0), "landmarks[0]", "from the station"),
        (lambda ls: ls[1].pop("z"), "landmarks[1].z", "missing"),
        (lambda ls: ls[1].update(colour="red"), "landmarks[1].colour", "one of the keys"),
    ],
)
def test_bad_landmarks_name_the_field(edit, field: str, expected: str) -> None:
    lms = copy.deepcopy(LANDMARKS)
    edit(lms)
    with pytest.raises(scn.ScenarioError) as err:
        scn.parse(good_scenario(landmarks=lms), source="x.yaml")
    msg = str(err.value)
    assert f"`{field}`" in msg and expected in msg, msg


def test_landmarks_must_be_a_list() -> None:
    with pytest.raises(scn.ScenarioError, match="`landmarks`: expected a list"):
        scn.parse(good_scenario(landmarks={"id": 3}))


def _geom_pose(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> np.ndarray:
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g]
    return T


def test_prior_map_tag_poses_are_where_the_scene_draws_them() -> None:
    lms = (Landmark(5, 1.0, 3.0, 0.25, 2.0), Landmark(9, -2.0, 1.0, 0.6, 0.0))
    station = Pose2D(4.0, -2.0, 0.7)
    cfg = SceneConfig(station=station, landmarks=lms)
    scene = build_scene(cfg)
    data = mujoco.MjData(scene.model)
    mujoco.mj_forward(scene.model, data)
    world = map_from_scene((), station, Pose2D(), landmarks=lms)
    assert sorted(world.tags) == [*STATION_TAG_IDS, 5, 9]
    for tag_id, T in world.tags.items():
        assert np.allclose(_geom_pose(scene.model, data, f"tag36h11_{tag_id}"), T, atol=1e-6)
    # the station's tag faces away from the box, on its local -x end
    T0 = world.tags[STATION_TAG_ID]
    assert np.allclose(T0[:3, 2], [-np.cos(0.7), -np.sin(0.7), 0.0], atol=1e-9)
    assert T0[2, 3] == pytest.approx(0.10)
    for tag_id in STATION_TAG_IDS:  # one per wall, each facing out from the box's centre
        T = world.tags[tag_id]
        out = T[:2, 3] - (4.0, -2.0)
        assert np.dot(T[:2, 2], out / np.linalg.norm(out)) == pytest.approx(1.0)
    # posts are on the map for the planner, the station stays the station
    assert len(world.footprints) == 3 and sum(world.is_station(p) for p in world.footprints) == 1
    assert min(float(p.signed_distance(1.0, 3.0)) for p in world.footprints) < 0


def test_no_station_no_tags() -> None:
    assert map_from_scene((), None, Pose2D()).tags == {}
