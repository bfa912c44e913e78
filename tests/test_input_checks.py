"""Input files and layouts are checked before anything is built: strict YAML, site checks."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from binwalker import strict_yaml
from binwalker.mission import scenario as scn
from binwalker.mission.planning import Footprint
from binwalker.mission.site_checks import SITE_EXTENT_M, check_site, rectangles_overlap
from scenario_data import good_scenario

GOOD = good_scenario()


def test_exponent_numbers_are_numbers_and_strings_stay_strings() -> None:
    data = strict_yaml.load_text("a: 1e6\nb: -2E-3\nc: 10\nd: 1.5\ne: '1e6'\nf: 3.0e+2\n")
    assert data == {"a": 1e6, "b": -2e-3, "c": 10, "d": 1.5, "e": "1e6", "f": 300.0}
    assert isinstance(data["c"], int)


def test_a_scenario_with_exponent_coordinates_loads(tmp_path: Path) -> None:
    text = yaml.safe_dump(GOOD).replace("x: 1.0", "x: 1e0")
    path = tmp_path / "s.yaml"
    path.write_text(text)
    assert scn.load(path).scene.litter[0].x == 1.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (
            "seed: 1\nseed: 2\n",
            r"line 2, column 1: .*duplicate key 'seed' \(first given on line 1\)",
        ),
        ("robot: {x: 1, x: 2}\n", "duplicate key 'x'"),
        ("seed: [1,\n", "not valid YAML"),
    ],
)
def test_bad_yaml_names_the_file_and_the_line(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(scn.ScenarioError, match=match) as err:
        scn.load(path)
    assert str(path) in str(err.value) and "<unicode string>" not in str(err.value)


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (b"\x00\x01\x02binary", "a binary file"),
        ("name: caf\xe9".encode("latin-1"), "not UTF-8"),
    ],
)
def test_binary_and_non_utf8_files_are_refused(tmp_path: Path, payload: bytes, match: str) -> None:
    path = tmp_path / "x.yaml"
    path.write_bytes(payload)
    with pytest.raises(scn.ScenarioError, match=match):
        scn.load(path)


def test_a_directory_and_a_long_string_are_refused_briefly(tmp_path: Path) -> None:
    with pytest.raises(scn.ScenarioError, match="is a directory"):
        scn.load(tmp_path)
    path = tmp_path / "prose.yaml"
    path.write_text("just some words " * 200)
    with pytest.raises(scn.ScenarioError) as err:
        scn.load(path)
    assert len(str(err.value)) < 400  # the file's contents are not repeated back


def _edited(edit) -> dict:
    data = copy.deepcopy(GOOD)
    edit(data)
    return data


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda d: d["litter"][0].update(x=300.0), r"`litter\[0\]`.*from the origin"),
        (lambda d: d["obstacles"][0].update(x=1e6), r"`obstacles\[0\]`.*expected within 100 m"),
        (lambda d: d["litter"][0].update(x=25.0), "the site spans .* in x"),
        (lambda d: d.update(station={"x": 0.3, "y": 0.0}), "`robot`.*overlaps `station`"),
        (lambda d: d["obstacles"][0].update(x=0.0, y=0.3), r"`robot`.*overlaps `obstacles\[0\]`"),
        (lambda d: d["litter"][0].update(x=0.1, y=0.0), "under the robot's start pose"),
        (lambda d: d["litter"][0].update(x=2.65, y=2.13), "inside a leg or board"),
        (lambda d: d["litter"][0].update(x=4.0, y=-2.0), "inside the station box"),
        (
            lambda d: d["litter"].append({"type": "can_330ml", "x": 1.02, "y": 0.2}),
            r"within 0.06 m of `litter\[0\]`",
        ),
        (lambda d: d.update(time_limit_s=1e9), r"seconds in \(0, 3600\]"),
    ],
)
def test_impossible_layouts_are_refused_naming_the_field(edit, match: str) -> None:
    with pytest.raises(scn.ScenarioError, match=match):
        scn.parse(_edited(edit), source="x.yaml")


def test_questionable_layouts_run_with_warnings() -> None:
    under = scn.parse(_edited(lambda d: d["litter"][0].update(x=2.0, y=2.0)))
    assert any("under `obstacles[0]`" in w for w in under.warnings)
    far = scn.parse(_edited(lambda d: d["litter"][0].update(x=-6.0, y=0.0)))
    assert any("lies outside the area" in w for w in far.warnings)
    assert scn.parse(GOOD).warnings == ()


def test_every_shipped_scenario_passes_the_site_checks() -> None:
    for suite in scn.SUITES:
        for sc in scn.suite(suite):
            assert check_site(sc.scene).errors == ()
            assert sc.warnings == (), sc.name
    assert SITE_EXTENT_M >= 10.0  # the shipped sites span up to about 9 m


def test_rectangle_overlap_is_the_separating_axis_test() -> None:
    a = Footprint(0.0, 0.0, 0.0, 1.0, 0.5)
    assert rectangles_overlap(a, Footprint(1.9, 0.0, 0.0, 1.0, 0.5))
    assert not rectangles_overlap(a, Footprint(2.1, 0.0, 0.0, 1.0, 0.5))
    # rotated by 45 deg, its corner reaches 0.5 * sqrt(2) = 0.707 m beyond its centre
    assert rectangles_overlap(a, Footprint(1.6, 0.0, 0.785398, 0.5, 0.5))
    assert not rectangles_overlap(a, Footprint(1.8, 0.0, 0.785398, 0.5, 0.5))


def test_only_checkpoints_this_machine_trained_are_unpickled(tmp_path: Path) -> None:
    from binwalker.perception import checkpoints as ck

    foreign = tmp_path / "downloaded.pt"
    foreign.write_bytes(b"not ours")
    with pytest.raises(ck.UntrustedCheckpointError, match="refusing to load") as err:
        ck.check_trusted(foreign, "--init-weights")
    assert "--init-weights" in str(err.value) and "--trust-checkpoint" in str(err.value)
    model_yaml = tmp_path / "m.yaml"  # a model definition is not a pickle
    model_yaml.write_text("nc: 4\n")
    assert ck.check_trusted(model_yaml, "--init-weights") == model_yaml
    ck.trust_checkpoint(foreign)
    assert ck.check_trusted(foreign, "--init-weights") == foreign
    foreign.write_bytes(b"changed after it was trusted")
    with pytest.raises(ck.UntrustedCheckpointError):
        ck.check_trusted(foreign, "--init-weights")


def test_planner_allocations_are_capped_before_they_are_made(monkeypatch) -> None:
    from binwalker.mission import behaviours
    from binwalker.mission.behaviours import Coverage, ViewPlanner
    from binwalker.mission.planning import build_grid

    with pytest.raises(ValueError, match="the site is too large"):
        build_grid([], (-1000.0, 1000.0, -1000.0, 1000.0))  # 1.6e9 cells: refused, not built
    grid = build_grid([], (-1.0, 5.0, -3.0, 3.0), inflation=0.55)
    cov = Coverage((-0.5, 4.5, -2.5, 2.5), [])
    monkeypatch.setattr(behaviours, "MAX_VIEW_MASK_BYTES", 1e5)
    with pytest.raises(ValueError, match="GB of view masks"):
        ViewPlanner(cov, grid)
