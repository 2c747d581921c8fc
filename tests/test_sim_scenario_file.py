"""Scenario YAML files: loading, every kind of bad input, and the round trip."""

from __future__ import annotations

import contextlib
import copy
import math
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from daac.errors import DaacInputError
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.scenario import ListedScenario
from daac.sim.scenario_file import dump_scenario_yaml, load_scenario_file
from daac.sim.world import Box, Circle, Polygon, Wall

DATA = Path(__file__).parent / "data" / "scenarios"
REPO = Path(__file__).resolve().parent.parent
PACKAGED_MAP = REPO / "src" / "daac" / "data" / "maps" / "turtlebot3_world" / "map.yaml"
needs_map = pytest.mark.skipif(not PACKAGED_MAP.is_file(), reason="packaged map not there yet")

BASE: dict[str, Any] = {
    "name": "base",
    "world": {
        "bounds": [-5.0, -5.0, 5.0, 5.0],
        "obstacles": [
            {"circle": {"center": [2.0, 2.0], "radius": 0.5}},
            {"box": {"center": [-2.0, 2.0], "size": [1.0, 2.0], "yaw": 0.0}},
            {"polygon": {"points": [[0.0, -3.0], [1.0, -3.0], [0.5, -2.0]]}},
            {"wall": {"from": [-4.0, -4.0], "to": [-1.0, -4.0], "thickness": 0.2}},
        ],
    },
    "episodes": [
        {"start": [0.0, 0.0, 0.0], "goals": [[3.0, 3.0], [-3.0, -1.0]]},
        {"start": [1.0, 1.0, 0.5], "goals": [[4.0, 0.0]]},
    ],
    "max_steps_per_goal": 300,
    "robot": {"radius": 0.2},
    "lidar": {"beams": 36, "fov_deg": 180.0, "range": [0.1, 3.5], "noise_std": 0.0},
}


def write(tmp_path: Path, doc: Any, name: str = "my_scenario.yaml") -> Path:
    """Write a document (a YAML string, or data to dump) and return its path."""
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc, sort_keys=False))
    return path


def _walk(doc: Any, where: tuple[Any, ...]) -> Any:
    for key in where:
        doc = doc[key]
    return doc


def setting(where: tuple[Any, ...], value: Any) -> Callable[[dict[str, Any]], None]:
    """A patch that sets BASE[where] = value."""

    def patch(doc: dict[str, Any]) -> None:
        _walk(doc, where[:-1])[where[-1]] = value

    return patch


def deleting(where: tuple[Any, ...]) -> Callable[[dict[str, Any]], None]:
    """A patch that removes BASE[where]."""

    def patch(doc: dict[str, Any]) -> None:
        del _walk(doc, where[:-1])[where[-1]]

    return patch


def renaming(where: tuple[Any, ...], new: str) -> Callable[[dict[str, Any]], None]:
    """A patch that renames the key at BASE[where] to ``new`` (a typo)."""

    def patch(doc: dict[str, Any]) -> None:
        parent = _walk(doc, where[:-1])
        parent[new] = parent.pop(where[-1])

    return patch


def patched(*patches: Callable[[dict[str, Any]], None]) -> dict[str, Any]:
    doc = copy.deepcopy(BASE)
    for p in patches:
        p(doc)
    return doc


OBS = ("world", "obstacles")

# (id, document or patch, substrings the message must contain besides the file name)
BAD: list[tuple[str, Any, list[str]]] = [
    # --- YAML and top level
    ("yaml-syntax", "name: x\nepisodes: [\n  {start: [0, 0, 0]\n", ["invalid YAML", "line"]),
    ("yaml-indent", "name: x\n episodes:\n- a\n", ["invalid YAML", "line 2", "column"]),
    ("yaml-tab", "name: x\nepisodes:\n\t- start: [0, 0, 0]\n", ["invalid YAML", "line 3"]),
    ("yaml-duplicate-key", "name: a\nname: b\nepisodes: []\n", ["duplicate key 'name'", "line 2"]),
    ("yaml-non-text-key", "name: a\n1: b\n", ["not text", "line 2"]),
    ("yaml-two-documents", "name: a\n---\nname: b\n", ["invalid YAML"]),
    ("empty-file", "", ["empty"]),
    ("only-comments", "# nothing here\n", ["empty"]),
    ("top-level-list", "- name: x\n- episodes: []\n", ["not a mapping", "a list"]),
    ("top-level-scalar", "hello\n", ["not a mapping", "text"]),
    # --- required keys and typos
    ("missing-name", patched(deleting(("name",))), ["name", "missing"]),
    ("missing-episodes", patched(deleting(("episodes",))), ["episodes", "missing"]),
    ("typo-episodes", patched(renaming(("episodes",), "episods")), ["episods", "'episodes'"]),
    ("typo-obstacles", patched(renaming((*OBS,), "obstacels")), ["world.obstacels", "'obstacles'"]),
    (
        "typo-radius",
        patched(renaming((*OBS, 0, "circle", "radius"), "raduis")),
        ["world.obstacles[0].circle.raduis", "'radius'"],
    ),
    (
        "typo-kind",
        patched(renaming((*OBS, 0, "circle"), "cirle")),
        ["world.obstacles[0].cirle", "'circle'"],
    ),
    (
        "typo-robot-radius",
        patched(renaming(("robot", "radius"), "raduis")),
        ["robot.raduis", "'radius'"],
    ),
    ("typo-fov", patched(renaming(("lidar", "fov_deg"), "fov")), ["lidar.fov", "'fov_deg'"]),
    (
        "typo-goals",
        patched(renaming(("episodes", 1, "goals"), "goal")),
        ["episodes[1].goal", "'goals'"],
    ),
    ("typo-wall-from", patched(renaming((*OBS, 3, "wall", "from"), "frm")), ["wall.frm", "'from'"]),
    ("unknown-top-key", patched(setting(("colour",), "red")), ["colour", "unknown key"]),
    # --- obstacle items
    (
        "obstacle-two-kinds",
        patched(setting((*OBS, 0, "box"), BASE[OBS[0]][OBS[1]][1]["box"])),
        ["world.obstacles[0]", "exactly one of"],
    ),
    ("obstacle-no-kind", patched(setting((*OBS, 1), {})), ["world.obstacles[1]", "exactly one of"]),
    ("obstacle-a-string", patched(setting((*OBS, 1), "circle")), ["world.obstacles[1]", "one-key"]),
    ("obstacle-null-params", patched(setting((*OBS, 1), {"box": None})), ["world.obstacles[1]"]),
    ("obstacles-not-a-list", patched(setting(OBS, {"circle": {}})), ["world.obstacles", "a list"]),
    # --- wrong types
    ("world-a-list", patched(setting(("world",), [1, 2])), ["world", "a mapping"]),
    ("robot-a-number", patched(setting(("robot",), 0.2)), ["robot", "a mapping"]),
    ("name-a-number", patched(setting(("name",), 12)), ["name", "text"]),
    ("name-empty", patched(setting(("name",), "")), ["name", "empty"]),
    ("description-a-list", patched(setting(("description",), [1])), ["description", "text"]),
    ("start-a-string", patched(setting(("episodes", 0, "start"), "0 0 0")), ["episodes[0].start"]),
    (
        "start-two-numbers",
        patched(setting(("episodes", 0, "start"), [0.0, 0.0])),
        ["episodes[0].start", "[x, y, yaw]", "has 2 items"],
    ),
    (
        "goal-three-numbers",
        patched(setting(("episodes", 0, "goals", 1), [1.0, 2.0, 3.0])),
        ["episodes[0].goals[1]", "[x, y]"],
    ),
    (
        "goal-text-number",
        patched(setting(("episodes", 1, "goals", 0, 1), "x")),
        ["episodes[1].goals[0][1]", "a number"],
    ),
    (
        "goal-quoted-number",
        patched(setting(("episodes", 1, "goals", 0, 1), "1.5")),
        ["episodes[1].goals[0][1]", "without quotes"],
    ),
    (
        "goal-a-bool",
        patched(setting(("episodes", 1, "goals", 0, 0), True)),
        ["episodes[1].goals[0][0]", "a number"],
    ),
    (
        "episodes-a-mapping",
        patched(setting(("episodes",), {"start": [0, 0, 0]})),
        ["episodes", "a list"],
    ),
    (
        "max-steps-float",
        patched(setting(("max_steps_per_goal",), 2.5)),
        ["max_steps_per_goal", "whole number"],
    ),
    (
        "max-steps-500.0",
        patched(setting(("max_steps_per_goal",), 500.0)),
        ["max_steps_per_goal", "write 500"],
    ),
    ("beams-float", patched(setting(("lidar", "beams"), 10.5)), ["lidar.beams", "whole number"]),
    ("map-a-number", patched(setting(("world", "map"), 3)), ["world.map", "text"]),
    # --- non-finite numbers
    (
        "start-yaw-huge",  # the yaw's bound is said in radians, the coordinates' in metres
        patched(setting(("episodes", 0, "start", 2), 1e9)),
        ["episodes[0].start[2]", "expected a yaw in [-1e+06, 1e+06] rad)"],
    ),
    (
        "start-x-huge",
        patched(setting(("episodes", 0, "start", 0), 1e9)),
        ["episodes[0].start[0]", "expected a number in [-1e+06, 1e+06] m)"],
    ),
    (
        "start-nan",
        patched(setting(("episodes", 0, "start", 0), math.nan)),
        ["episodes[0].start[0]", "finite"],
    ),
    (
        "radius-inf",
        patched(setting((*OBS, 0, "circle", "radius"), math.inf)),
        ["world.obstacles[0].circle.radius", "finite"],
    ),
    (
        "yaw-minus-inf",
        patched(setting((*OBS, 1, "box", "yaw"), -math.inf)),
        ["world.obstacles[1].box.yaw", "finite"],
    ),
    (
        "bounds-nan",
        patched(setting(("world", "bounds", 2), math.nan)),
        ["world.bounds[2]", "finite"],
    ),
    ("robot-dt-nan", patched(setting(("robot", "dt"), math.nan)), ["robot.dt", "finite"]),
    # --- sizes
    (
        "radius-negative",
        patched(setting((*OBS, 0, "circle", "radius"), -1.0)),
        ["world.obstacles[0].circle.radius", "> 0"],
    ),
    (
        "radius-zero",
        patched(setting((*OBS, 0, "circle", "radius"), 0)),
        ["world.obstacles[0].circle.radius", "> 0"],
    ),
    (
        "box-size-zero",
        patched(setting((*OBS, 1, "box", "size"), [0.0, 1.0])),
        ["world.obstacles[1].box.size[0]", "> 0"],
    ),
    (
        "box-size-negative",
        patched(setting((*OBS, 1, "box", "size"), [1.0, -2.0])),
        ["world.obstacles[1].box.size[1]", "> 0"],
    ),
    (
        "box-size-one-number",
        patched(setting((*OBS, 1, "box", "size"), [1.0])),
        ["world.obstacles[1].box.size", "[width, height]"],
    ),
    (
        "wall-thickness-zero",
        patched(setting((*OBS, 3, "wall", "thickness"), 0.0)),
        ["world.obstacles[3].wall.thickness", "> 0"],
    ),
    (
        "wall-zero-length",
        patched(setting((*OBS, 3, "wall", "to"), [-4.0, -4.0])),
        ["world.obstacles[3].wall", "same point"],
    ),
    (
        "polygon-two-points",
        patched(setting((*OBS, 2, "polygon", "points"), [[0, 0], [1, 0]])),
        ["world.obstacles[2].polygon.points", "at least 3"],
    ),
    (
        "polygon-collinear",
        patched(setting((*OBS, 2, "polygon", "points"), [[0, -3], [1, -3], [2, -3]])),
        ["world.obstacles[2].polygon.points", "no area"],
    ),
    (
        "polygon-bowtie",
        patched(setting((*OBS, 2, "polygon", "points"), [[0, -3], [1, -2], [1, -3], [0, -2]])),
        ["world.obstacles[2].polygon.points", "cross"],
    ),
    (
        "bounds-x-reversed",
        patched(setting(("world", "bounds"), [5.0, -5.0, -5.0, 5.0])),
        ["world.bounds", "xmin < xmax"],
    ),
    (
        "bounds-x-equal",
        patched(setting(("world", "bounds"), [1.0, -5.0, 1.0, 5.0])),
        ["world.bounds", "xmin < xmax"],
    ),
    (
        "bounds-y-reversed",
        patched(setting(("world", "bounds"), [-5.0, 5.0, 5.0, -5.0])),
        ["world.bounds", "ymin < ymax"],
    ),
    (
        "bounds-three-numbers",
        patched(setting(("world", "bounds"), [-5.0, -5.0, 5.0])),
        ["world.bounds", "[xmin, ymin, xmax, ymax]"],
    ),
    # --- episodes
    ("episodes-empty", patched(setting(("episodes",), [])), ["episodes", "at least one episode"]),
    (
        "episode-no-goals",
        patched(setting(("episodes", 1, "goals"), [])),
        ["episodes[1].goals", "at least one goal"],
    ),
    (
        "episode-missing-goals",
        patched(deleting(("episodes", 1, "goals"))),
        ["episodes[1].goals", "missing"],
    ),
    (
        "episode-missing-start",
        patched(deleting(("episodes", 0, "start"))),
        ["episodes[0].start", "missing"],
    ),
    (
        "max-steps-zero",
        patched(setting(("max_steps_per_goal",), 0)),
        ["max_steps_per_goal", ">= 1"],
    ),
    ("max-steps-negative", patched(setting(("max_steps_per_goal",), -3)), ["max_steps_per_goal"]),
    # --- robot / lidar values the configs reject
    ("robot-radius-negative", patched(setting(("robot", "radius"), -0.1)), ["robot.radius", "> 0"]),
    ("robot-dt-zero", patched(setting(("robot", "dt"), 0.0)), ["robot.dt", "> 0"]),
    ("lidar-beams-zero", patched(setting(("lidar", "beams"), 0)), ["lidar.beams", ">= 1"]),
    ("lidar-fov-too-wide", patched(setting(("lidar", "fov_deg"), 400.0)), ["lidar.fov_deg", "360"]),
    ("lidar-fov-zero", patched(setting(("lidar", "fov_deg"), 0)), ["lidar.fov_deg"]),
    ("lidar-range-reversed", patched(setting(("lidar", "range"), [4.0, 1.0])), ["lidar.range"]),
    ("lidar-range-negative", patched(setting(("lidar", "range"), [-1.0, 1.0])), ["lidar.range"]),
    ("lidar-noise-negative", patched(setting(("lidar", "noise_std"), -0.01)), ["lidar.noise_std"]),
    # --- geometry
    (
        "start-in-circle",
        patched(setting(("episodes", 1, "start"), [2.1, 2.0, 0.0])),
        ["episodes[1].start", "inside", "world.obstacles[0] (circle)"],
    ),
    (
        "start-in-polygon",
        patched(setting(("episodes", 0, "start"), [0.5, -2.5, 0.0])),
        ["episodes[0].start", "inside", "world.obstacles[2] (polygon)"],
    ),
    (
        "start-outside-bounds",
        patched(setting(("episodes", 0, "start"), [6.0, 0.0, 0.0])),
        ["episodes[0].start", "outside the world bounds"],
    ),
    (
        "start-on-bound",
        patched(setting(("episodes", 0, "start"), [5.0, 0.0, 0.0])),
        ["episodes[0].start", "outside the world bounds"],
    ),
    (
        "start-too-close",
        patched(setting(("episodes", 1, "start"), [2.0, 2.6, 0.0])),
        ["episodes[1].start", "the robot disc overlaps an obstacle"],
    ),
    (
        "start-too-close-to-bound",
        patched(setting(("episodes", 1, "start"), [4.9, 0.0, 0.0])),
        ["episodes[1].start", "the robot disc overlaps an obstacle"],
    ),
    (
        "goal-in-box",
        patched(setting(("episodes", 0, "goals", 1), [-2.0, 2.5])),
        ["episodes[0].goals[1]", "inside", "world.obstacles[1] (box)"],
    ),
    (
        "goal-in-wall",
        patched(setting(("episodes", 1, "goals", 0), [-2.0, -4.05])),
        ["episodes[1].goals[0]", "inside", "world.obstacles[3] (wall)"],
    ),
    (
        "goal-outside-bounds",
        patched(setting(("episodes", 1, "goals", 0), [0.0, -7.0])),
        ["episodes[1].goals[0]", "outside the world bounds"],
    ),
]


@pytest.mark.parametrize(
    ("doc", "needles"), [(d, n) for _, d, n in BAD], ids=[i for i, _, _ in BAD]
)
def test_bad_file_raises_one_input_error(tmp_path: Path, doc: Any, needles: list[str]) -> None:
    path = write(tmp_path, doc)
    with pytest.raises(DaacInputError) as info:
        load_scenario_file(path)
    msg = str(info.value)
    assert type(info.value) is DaacInputError
    assert msg.startswith(str(path)), msg
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"


def test_base_document_is_valid(tmp_path: Path) -> None:
    scen = load_scenario_file(write(tmp_path, BASE))
    assert scen.num_episodes == 2


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(DaacInputError, match=r"nope\.yaml: scenario file not found"):
        load_scenario_file(tmp_path / "nope.yaml")
    with pytest.raises(DaacInputError, match="not a file"):
        load_scenario_file(tmp_path)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.yaml"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(DaacInputError, match=r"latin1\.yaml: cannot read"):
        load_scenario_file(path)


def test_missing_map_names_field_and_resolved_path(tmp_path: Path) -> None:
    doc = patched(setting(("world", "map"), "../maps/nowhere/map.yaml"))
    (tmp_path / "scen").mkdir()
    path = write(tmp_path / "scen", doc)
    with pytest.raises(DaacInputError) as info:
        load_scenario_file(path)
    msg = str(info.value)
    assert str(path) in msg and "world.map" in msg
    assert str((tmp_path / "maps" / "nowhere" / "map.yaml").resolve()) in msg


def test_a_folder_as_map_image_and_an_image_as_map_say_so(tmp_path: Path) -> None:
    """Before: a folder as ``image:`` read "not found", an image given as ``world.map``
    "not UTF-8 text" (nothing about images)."""
    (tmp_path / "pics").mkdir()
    (tmp_path / "map.yaml").write_text(
        "image: pics\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    path = write(tmp_path, patched(setting(("world", "map"), "map.yaml")))
    with pytest.raises(DaacInputError, match=r"image: map image .*pics' is a folder, not an image"):
        load_scenario_file(path)
    (tmp_path / "map.pgm").write_bytes(b"P5\n2 2\n255\n\xff\x00\xfe\x80")
    path = write(tmp_path, patched(setting(("world", "map"), "map.pgm")))
    with pytest.raises(DaacInputError, match=r"looks like an image .*image: key"):
        load_scenario_file(path)


def test_bad_map_file_is_wrapped(tmp_path: Path) -> None:
    (tmp_path / "map.yaml").write_text("image: map.pgm\nresolution: -1\n")
    path = write(tmp_path, patched(setting(("world", "map"), "map.yaml")))
    with pytest.raises(DaacInputError) as info:
        load_scenario_file(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: world.map: cannot load the map")
    assert "map.yaml" in msg


def test_several_problems_are_counted(tmp_path: Path) -> None:
    doc = patched(
        setting(("max_steps_per_goal",), 0), setting(("episodes", 0, "start"), [0.0, math.nan])
    )
    with pytest.raises(DaacInputError, match="1 more problem"):
        load_scenario_file(write(tmp_path, doc))


def test_exponent_without_dot_is_a_number(tmp_path: Path) -> None:
    text = yaml.safe_dump(BASE, sort_keys=False).replace("noise_std: 0.0", "noise_std: 1e-3")
    assert "1e-3" in text
    assert load_scenario_file(write(tmp_path, text)).lidar.noise_std == pytest.approx(1e-3)


def test_valid_file_geometry() -> None:
    path = DATA / "all_kinds.yaml"
    scen = load_scenario_file(path)
    assert isinstance(scen, ListedScenario)
    assert scen.name == "all-kinds"
    assert scen.source == str(path)
    world = scen.world
    assert world.bounds == (-5.0, -5.0, 5.0, 5.0)
    assert world.grid is None and scen.grid is None
    circle, box, poly, wall = world.obstacles
    assert circle == Circle((2.0, 2.0), 0.5)
    assert isinstance(box, Box) and box.size == (2.0, 1.0)
    assert isinstance(poly, Polygon) and poly.points == ((0.0, -3.0), (1.0, -3.0), (0.5, -2.0))
    assert isinstance(wall, Wall) and wall.thickness == 0.2
    np.testing.assert_allclose(world.circles, [[2.0, 2.0, 0.5]])
    # segments: box (4 edges), polygon (3), wall (4), bounds (4), in that order
    segs = world.segments
    assert segs.shape == (15, 4)
    # box: 2 x 1 at (3, -3) turned 90 degrees counter-clockwise
    box_corners = [(3.5, -4.0), (3.5, -2.0), (2.5, -2.0), (2.5, -4.0)]
    box_edges = [(*box_corners[k], *box_corners[(k + 1) % 4]) for k in range(4)]
    np.testing.assert_allclose(segs[0:4], box_edges, atol=1e-12)
    np.testing.assert_allclose(
        segs[4:7], [(0, -3, 1, -3), (1, -3, 0.5, -2), (0.5, -2, 0, -3)], atol=1e-12
    )
    wall_corners = [(-4.0, -4.1), (-1.0, -4.1), (-1.0, -3.9), (-4.0, -3.9)]
    wall_edges = [(*wall_corners[k], *wall_corners[(k + 1) % 4]) for k in range(4)]
    np.testing.assert_allclose(segs[7:11], wall_edges, atol=1e-12)
    np.testing.assert_allclose(
        segs[11:15], [(-5, -5, 5, -5), (5, -5, 5, 5), (5, 5, -5, 5), (-5, 5, -5, -5)]
    )
    # episodes share the one World
    assert scen.num_episodes == 2
    assert all(ep.world is world for ep in scen.episodes)
    assert scen.episodes[0].start == (0.0, 0.0, 0.0)
    assert scen.episodes[0].goals == ((3.0, 3.0), (-3.0, -1.0))
    assert scen.episodes[1].goals == ((2.6, 2.0),)  # close to the circle is fine for a goal
    assert scen.max_goals == 2
    assert scen.max_steps_per_goal == 300
    assert scen.bounds_hint == (-5.0, -5.0, 5.0, 5.0)
    assert scen.robot == RobotConfig(radius=0.2)
    assert scen.lidar == LidarConfig(
        beams=36, fov=math.pi, range_min=0.1, range_max=3.5, noise_std=0.0
    )


def test_minimal_file_defaults(tmp_path: Path) -> None:
    doc = {"name": "bare", "episodes": [{"start": [0, 0, 0], "goals": [[1, 1]]}]}
    scen = load_scenario_file(write(tmp_path, doc))
    assert scen.world.obstacles == () and scen.world.bounds is None and scen.grid is None
    assert scen.max_steps_per_goal == 500
    assert scen.robot == RobotConfig() and scen.lidar == LidarConfig()
    assert scen.max_goals == 1
    x0, y0, x1, y1 = scen.world.extent()
    assert scen.bounds_hint == (x0 - 0.5, y0 - 0.5, x1 + 0.5, y1 + 0.5)


def test_bounds_hint_without_bounds_frames_world_and_episodes(tmp_path: Path) -> None:
    doc = patched(deleting(("world", "bounds")), setting(("episodes", 1, "goals", 0), [9.0, 0.0]))
    scen = load_scenario_file(write(tmp_path, doc))
    x0, y0, _, y1 = scen.world.extent()
    assert scen.bounds_hint == (x0 - 0.5, y0 - 0.5, 9.5, y1 + 0.5)


@needs_map
def test_packaged_map_loads_relative_to_file() -> None:
    scen = load_scenario_file(DATA / "turtlebot3_world.yaml")
    assert scen.grid is not None and scen.world.grid is scen.grid
    assert all(ep.world is scen.world for ep in scen.episodes)
    assert scen.grid.shape == (384, 384)
    assert scen.world.obstacles == (Circle((1.5, 1.5), 0.1),)
    # a map frames its free part (the arena), not the unknown border around it
    x0, y0, x1, y1 = scen.grid.free_extent()
    assert scen.bounds_hint == pytest.approx((x0 - 0.5, y0 - 0.5, x1 + 0.5, y1 + 0.5))
    assert x1 - x0 < 0.5 * (scen.grid.extent()[2] - scen.grid.extent()[0])


@needs_map
@pytest.mark.parametrize(
    ("where", "point", "needle"),
    [
        ("start", [0.0, 0.0, 0.0], "occupied or unknown cell"),  # the centre pillar
        ("start", [-9.0, -9.0, 0.0], "occupied or unknown cell"),  # unknown space
        ("goal", [1.1, 1.1], "occupied or unknown cell"),
        ("start", [-2.0, -1.25, 0.0], "robot disc overlaps"),
        ("goal", [50.0, 50.0], "is outside the map image (world.map covers [-10"),
        ("start", [-40.0, 0.0, 0.0], "is outside the map image"),
    ],
)
def test_map_obstacles_reject_starts_and_goals(
    tmp_path: Path, where: str, point: list[float], needle: str
) -> None:
    doc = {
        "name": "tb3",
        "world": {"map": str(PACKAGED_MAP)},  # an absolute path works too
        "episodes": [{"start": [-2.0, -0.5, 0.0], "goals": [[2.0, 0.5]]}],
    }
    if where == "start":
        doc["episodes"][0]["start"] = point
    else:
        doc["episodes"][0]["goals"].append(point)
    field = "episodes[0].start" if where == "start" else "episodes[0].goals[1]"
    with pytest.raises(DaacInputError, match=r"my_scenario\.yaml") as info:
        load_scenario_file(write(tmp_path, doc))
    assert field in str(info.value) and needle in str(info.value)


def test_a_point_off_a_rotated_map_image_is_refused_though_in_its_bounding_box(
    tmp_path: Path,
) -> None:
    """A 2 x 2 m free map turned 45 degrees is a diamond; (1.2, 0.3) is in its axis-aligned
    box but off the image, where the grid reads free: it used to be accepted."""
    from _maps import write_map

    path = write_map(tmp_path, ["." * 20] * 20, 0.1, [0.0, 0.0, math.pi / 4])
    doc = {
        "name": "diamond",
        "world": {"map": str(path)},
        "episodes": [{"start": [0.0, 1.4, 0.0], "goals": [[0.0, 2.2]]}],
    }
    assert len(load_scenario_file(write(tmp_path, doc)).episodes) == 1  # on the image: fine
    doc["episodes"][0]["goals"] = [[1.2, 0.3]]
    with pytest.raises(DaacInputError) as info:
        load_scenario_file(write(tmp_path, doc))
    text = str(info.value)
    assert "episodes[0].goals[0]" in text and "is outside the map image" in text, text
    assert "turned by its yaw 0.785398 rad within [-1.41" in text, text


@pytest.mark.parametrize(
    ("goals", "field", "after"),
    [
        ([[0.1, 0.2]], "episodes[0].goals[0]", "the start"),  # a success at once, SPL 0
        ([[3.0, 3.0], [3.2, 3.1]], "episodes[0].goals[1]", "goals[0]"),
    ],
)
def test_a_goal_within_reach_of_the_start_or_the_goal_before_is_refused(
    tmp_path: Path, goals: list[list[float]], field: str, after: str
) -> None:
    doc = {"name": "near", "episodes": [{"start": [0.0, 0.0, 0.0], "goals": goals}]}
    with pytest.raises(DaacInputError) as info:
        load_scenario_file(write(tmp_path, doc))
    text = str(info.value)
    assert f"{field}: is " in text and f"m from {after}, within the reach distance 0.3 m" in text
    doc["episodes"][0]["goals"] = [[0.31, 0.0]]  # just beyond it: an episode to drive
    assert load_scenario_file(write(tmp_path, doc)).episodes[0].goals == ((0.31, 0.0),)


def _same(a: ListedScenario, b: ListedScenario) -> None:
    assert a.name == b.name
    assert a.world == b.world
    assert (a.grid is None) == (b.grid is None)
    if a.grid is not None and b.grid is not None:
        np.testing.assert_array_equal(a.grid.occupied, b.grid.occupied)
        assert a.grid.origin == b.grid.origin
    assert [(e.start, e.goals) for e in a.episodes] == [(e.start, e.goals) for e in b.episodes]
    assert a.max_steps_per_goal == b.max_steps_per_goal
    assert a.max_goals == b.max_goals
    assert a.bounds_hint == pytest.approx(b.bounds_hint)
    assert a.robot == b.robot
    assert a.lidar.fov == pytest.approx(b.lidar.fov, abs=1e-15)
    assert a.lidar.beams == b.lidar.beams and a.lidar.noise_std == b.lidar.noise_std
    assert (a.lidar.range_min, a.lidar.range_max) == (b.lidar.range_min, b.lidar.range_max)


def test_round_trip(tmp_path: Path) -> None:
    first = load_scenario_file(DATA / "all_kinds.yaml")
    text = dump_scenario_yaml(first)
    assert "- circle: {center: [2.0, 2.0], radius: 0.5}" in text
    assert "wall: {from: [-4.0, -4.0], to: [-1.0, -4.0], thickness: 0.2}" in text
    assert "fov_deg: 180.0" in text
    second = load_scenario_file(write(tmp_path, text))
    _same(first, second)
    assert dump_scenario_yaml(second) == text


def test_round_trip_defaults_are_left_out(tmp_path: Path) -> None:
    doc = {"name": "bare", "episodes": [{"start": [0, 0, 0], "goals": [[1, 1]]}]}
    text = dump_scenario_yaml(load_scenario_file(write(tmp_path, doc)))
    assert yaml.safe_load(text) == {
        "name": "bare",
        "episodes": [{"start": [0.0, 0.0, 0.0], "goals": [[1.0, 1.0]]}],
        "max_steps_per_goal": 500,
    }


@needs_map
def test_round_trip_with_map(tmp_path: Path) -> None:
    first = load_scenario_file(DATA / "turtlebot3_world.yaml")
    text = dump_scenario_yaml(first)
    assert "map: ../../../src/daac/data/maps/turtlebot3_world/map.yaml" in text  # as given
    # written next to the original it loads as is
    beside = DATA / "_round_trip_tmp.yaml"
    try:
        beside.write_text(text)
        _same(first, load_scenario_file(beside))
    finally:
        beside.unlink(missing_ok=True)
    # written elsewhere, base_dir rewrites the map path relative to the new folder
    moved = dump_scenario_yaml(first, base_dir=tmp_path)
    _same(first, load_scenario_file(write(tmp_path, moved)))


@needs_map
def test_round_trip_copied_map(tmp_path: Path) -> None:
    maps = tmp_path / "maps" / "tb3"
    shutil.copytree(PACKAGED_MAP.parent, maps)
    (tmp_path / "scenarios").mkdir()
    doc = {
        "name": "copied",
        "world": {"map": "../maps/tb3/map.yaml"},
        "episodes": [{"start": [-2.0, -0.5, 0.0], "goals": [[2.0, 0.5]]}],
    }
    first = load_scenario_file(write(tmp_path / "scenarios", doc))
    text = dump_scenario_yaml(first)
    assert "map: ../maps/tb3/map.yaml" in text
    _same(first, load_scenario_file(write(tmp_path / "scenarios", text, "again.yaml")))


def test_dump_refuses_what_the_format_cannot_hold() -> None:
    scen = load_scenario_file(DATA / "all_kinds.yaml")
    scen.robot = RobotConfig(radius=0.2, actions=((0.1, 0.0),))
    with pytest.raises(ValueError, match="action table"):
        dump_scenario_yaml(scen)


# --- fuzz: whatever a file holds, the loader returns a scenario or raises DaacInputError

_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
)
_values = st.recursive(
    _scalars,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(
            st.sampled_from(["circle", "start", "x", "radius", "goals"]), inner, max_size=3
        )
    ),
    max_leaves=8,
)


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


_ALL_PATHS = _paths(BASE)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(edits=st.lists(st.tuples(st.sampled_from(_ALL_PATHS), _values), min_size=1, max_size=3))
def test_fuzzed_files_never_leak_other_errors(edits: list[tuple[tuple[Any, ...], Any]]) -> None:
    doc = copy.deepcopy(BASE)
    for where, value in edits:
        with contextlib.suppress(KeyError, IndexError, TypeError):  # parent was replaced
            _walk(doc, where[:-1])[where[-1]] = value
    with tempfile.TemporaryDirectory() as tmp:
        path = write(Path(tmp), doc)
        try:
            load_scenario_file(path)
        except DaacInputError as e:
            assert type(e) is DaacInputError
            assert str(e).startswith(str(path))
