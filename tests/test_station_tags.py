"""Localising on the station's tags in the deployed loop: the view poses, the locator's
order, a frame from the D435 fixing a drifted odometry, a hidden tag giving no fix, and the
state machine refusing to unload without a fresh fix."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from binwalker.mission import scenario as scn
from binwalker.mission.controller import map_from_scene
from binwalker.mission.state_machine import Facts, State, next_state
from binwalker.mission.station_tags import StationLocator, tag_views
from binwalker.perception.tags import TAG_FRAME_SIZE
from binwalker.world.fiducials import STATION_TAG_IDS
from binwalker.world.scene import Pose2D, build_scene


class FreeGrid:
    def __init__(self, blocked=lambda x, y: False) -> None:
        self.blocked = blocked

    def is_free(self, x: float, y: float) -> bool:
        return not self.blocked(x, y)


STATION = Pose2D(6.0, -2.2, 0.0)


def _tags():
    return map_from_scene((), STATION, Pose2D()).tags


def test_a_view_faces_each_tag_from_its_distance_the_approach_end_first() -> None:
    tags = _tags()
    # unloading on the +y side heading +x: the robot walks towards the -x wall (tag 0)
    views = tag_views(tags, FreeGrid(), 1.3, Pose2D(6.0, -1.7, 0.0))
    assert views[0].tag_id == 0 and len(views) == len(STATION_TAG_IDS)
    for v in views:
        T = tags[v.tag_id]
        to_tag = T[:2, 3] - (v.pose.x, v.pose.y)
        assert np.linalg.norm(to_tag) == pytest.approx(1.3)
        heading = np.array([math.cos(v.pose.yaw), math.sin(v.pose.yaw)])
        assert np.dot(heading, to_tag / np.linalg.norm(to_tag)) == pytest.approx(1.0)
    # heading -x: the +x wall's tag (1) comes first; a blocked view is left out
    views = tag_views(tags, FreeGrid(lambda x, y: x > 7.0), 1.3, Pose2D(6.0, -1.7, math.pi))
    assert 1 not in [v.tag_id for v in views]


def test_the_locator_moves_to_the_next_view_after_its_look_and_runs_out() -> None:
    loc = StationLocator(look_s=4.0)
    views = tag_views(_tags(), FreeGrid(), 1.3)
    assert loc.start(views[:2]) is views[0] and not loc.exhausted
    assert loc.at_view(10.0) is views[0] and loc.at_view(13.9) is views[0]
    assert loc.at_view(14.1) is views[1]
    assert loc.at_view(20.0) is views[1] and loc.at_view(24.5) is None
    assert loc.exhausted
    assert StationLocator(4.0).start([]) is None


def test_no_unloading_without_a_fresh_tag_fix() -> None:
    S = State
    near = Facts(at_station=True, needs_station_fix=True, station_localised=False)
    assert next_state(S.WALK_TO_STATION, near).target == S.LOCATE_STATION
    fixed = Facts(at_station=True, station_localised=True)
    assert next_state(S.WALK_TO_STATION, fixed).target == S.BOX_REACHING
    assert next_state(S.LOCATE_STATION, fixed).target == S.WALK_TO_STATION
    blind = Facts(station_localised=False, tag_search_failed=True)
    tr = next_state(S.LOCATE_STATION, blind)
    assert tr.target == S.ABORTED and "blind" in tr.note
    assert next_state(S.LOCATE_STATION, Facts(station_localised=False)) is None


@pytest.fixture(scope="module")
def picnic():
    sc = scn.builtin("demo_picnic")
    return sc, build_scene(sc.scene)


def _localiser_in_front_of_tag(picnic, distance: float, drift=(0.0, 0.0)):
    from binwalker.mission.onboard_state import make_state
    from binwalker.mission.perception_adapter import D435Camera

    sc, scene = picnic
    world = map_from_scene(sc.scene.obstacles, sc.scene.station, sc.scene.robot)
    view = next(v for v in tag_views(world.tags, FreeGrid(), distance) if v.tag_id == 0)
    data = mujoco.MjData(scene.model)
    scene.reset(data)
    data.qpos[scene.index.base_qpos[:3]] = (view.pose.x, view.pose.y, 0.42)
    yaw = view.pose.yaw
    data.qpos[scene.index.base_qpos[3:]] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    mujoco.mj_forward(scene.model, data)
    camera = D435Camera(scene, 320, 240, 0, False)
    loc = make_state(scene, data, None, "estimator", 0, world.tags, camera)
    loc.onboard.estimator.p[0] += drift[0]  # the odometry has drifted this far
    loc.onboard.estimator.p[1] += drift[1]
    return scene, data, camera, loc


def _look(data, camera, loc, frames: int) -> int:
    fixes = 0
    for k in range(frames):
        data.time = 0.08 * (k + 1)
        loc.localiser.advance(data.time)
        frame = camera.capture_tags(data, data.time)  # the mission's tag frames
        assert frame.rgb.shape[:2] == TAG_FRAME_SIZE[::-1]
        fixes += loc.observe_frame(frame)
    loc.localiser.advance(data.time + 2.0)
    return fixes


def test_a_station_tag_in_view_fixes_a_drifted_odometry(picnic) -> None:
    scene, data, camera, loc = _localiser_in_front_of_tag(picnic, 1.3, drift=(0.12, -0.08))
    assert 0 in loc.tags_in_view() and loc.fix_walk_m() is None
    assert _look(data, camera, loc, 6) >= 3
    p, _ = loc.pose()
    p_true = data.qpos[scene.index.base_qpos[:3]]
    # 0.14 m of drift corrected to the tag's accuracy
    assert np.linalg.norm((p - p_true)[:2]) < 0.03
    assert loc.fix_walk_m() == pytest.approx(0.0, abs=1e-6) and loc.caught_up()


def test_a_hidden_tag_gives_no_fix(picnic) -> None:
    scene, data, camera, loc = _localiser_in_front_of_tag(picnic, 1.3)
    model = scene.model
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tag36h11_0")
    saved = model.geom_rgba[geom].copy()
    model.geom_rgba[geom, 3] = 0.0  # covered: nothing printed to see
    try:
        assert _look(data, camera, loc, 4) == 0
    finally:
        model.geom_rgba[geom] = saved
    assert loc.tag_fixes == 0 and loc.fix_walk_m() is None


def test_a_blocked_view_moves_closer_or_aside_still_facing_the_tag() -> None:
    tags = _tags()
    T0 = tags[0]  # on the -x wall at x = 5.65, facing -x
    views = tag_views(tags, FreeGrid(lambda x, y: x < 4.45), 1.3)
    v = next(v for v in views if v.tag_id == 0)
    assert v.pose.x >= 4.45 and 0.9 <= T0[0, 3] - v.pose.x < 1.3
    to_tag = T0[:2, 3] - (v.pose.x, v.pose.y)
    assert math.atan2(to_tag[1], to_tag[0]) == pytest.approx(v.pose.yaw)


def test_a_fix_moves_what_the_robot_holds_with_the_map_so_it_stays_put_in_odometry(picnic):
    from binwalker.estimation.localisation import apply, shift_axis, shift_point

    _, data, camera, loc = _localiser_in_front_of_tag(picnic, 1.0, drift=(0.1, 0.05))
    assert loc.take_shift() is None  # nothing moved yet
    p_odom, a_odom = np.array([7.0, -1.0, 0.03]), np.array([1.0, 0.0, 0.0])
    held, _ = apply(loc.localiser.applied, p_odom, np.eye(3))  # a track, as believed in the map
    _look(data, camera, loc, 6)
    D = loc.take_shift()
    assert D is not None and loc.take_shift() is None
    now, R_now = apply(loc.localiser.applied, p_odom, np.eye(3))
    assert np.allclose(shift_point(D, held), now, atol=1e-9)
    assert np.allclose(shift_axis(D, a_odom), R_now @ a_odom, atol=1e-9)
    assert np.linalg.norm((now - held)[:2]) > 0.05  # the fix did move the map
