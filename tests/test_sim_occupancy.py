"""Occupancy grids: ROS map loading semantics, geometry and input errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from PIL import Image

from daac.errors import DaacInputError
from daac.sim.occupancy import OccupancyGrid, builtin_map_path, load_ros_map

BASE = {
    "image": "map.pgm",
    "resolution": 0.5,
    "origin": [0.0, 0.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}


def write_pgm(path: Path, pixels: list[list[int]]) -> None:
    """A binary (P5) 8-bit PGM; ``pixels`` top row first, as images store them."""
    a = np.asarray(pixels, dtype=np.uint8)
    path.write_bytes(b"P5\n%d %d\n255\n" % (a.shape[1], a.shape[0]) + a.tobytes())


def write_yaml(path: Path, meta: dict) -> Path:
    """A map YAML with one ``key: value`` per line (values in YAML flow style)."""
    lines = []
    for k, v in meta.items():
        text = "[" + ", ".join(str(x) for x in v) + "]" if isinstance(v, list) else str(v)
        lines.append(f"{k}: {text}")
    path.write_text("\n".join(lines) + "\n")
    return path


def load(tmp_path: Path, pixels: list[list[int]], **overrides: object) -> OccupancyGrid:
    """Write ``pixels`` as map.pgm with BASE metadata (plus overrides) and load it."""
    write_pgm(tmp_path / "map.pgm", pixels)
    return load_ros_map(write_yaml(tmp_path / "map.yaml", {**BASE, **overrides}))


def load_png(tmp_path: Path, pixels: list[list[tuple[int, ...]]], **overrides: object):
    """Write RGB or RGBA ``pixels`` (top row first) as map.png and load it."""
    a = np.asarray(pixels, dtype=np.uint8)
    Image.fromarray(a, mode="RGBA" if a.shape[2] == 4 else "RGB").save(tmp_path / "map.png")
    meta = {**BASE, "image": "map.png", **overrides}
    return load_ros_map(write_yaml(tmp_path / "map.yaml", meta))


# --- the packaged TurtleBot3 map ------------------------------------------------------


def test_turtlebot3_world_loads_with_its_metadata() -> None:
    path = builtin_map_path("turtlebot3_world")
    assert path.name == "map.yaml" and path.is_file()
    assert (path.parent / "ATTRIBUTION.md").is_file()
    grid = load_ros_map(path)
    assert grid.occupied.shape == (384, 384)
    assert grid.resolution == pytest.approx(0.05)
    assert grid.origin == (-10.0, -10.0, 0.0)
    assert grid.source == str(path)
    assert grid.extent() == pytest.approx((-10.0, -10.0, 9.2, 9.2))


def test_turtlebot3_world_cells_match_the_pgm_pixels() -> None:
    path = builtin_map_path("turtlebot3_world")
    pixels = np.asarray(Image.open(path.parent / "map.pgm"))
    assert set(np.unique(pixels)) == {0, 205, 254}
    grid = load_ros_map(path)
    # 254 is free; 0 (occupied) and 205 (unknown) are obstacles; image rows are flipped.
    np.testing.assert_array_equal(grid.occupied, np.flipud(pixels != 254))
    # the robot's usual spawn point is free; the centre pillar and outside the arena are not
    assert grid.occupied_at(np.array([[-2.0, -0.5], [0.0, 0.0], [-3.0, 0.0]])).tolist() == [
        False,
        True,
        True,
    ]


def test_unknown_builtin_map_is_an_input_error() -> None:
    with pytest.raises(DaacInputError, match="turtlebot3_world") as e:
        builtin_map_path("turtlebot3")
    assert "did you mean" in str(e.value)


# --- pixel semantics --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("negate", "free_thresh", "expected"),
    [
        # pixels: 254, 0, 205 (map_saver unknown), 255
        (0, 0.196, [False, True, True, False]),
        (0, 0.2, [False, True, False, False]),  # p(205) = 50/255 = 0.196 < 0.2: free
        (1, 0.196, [True, False, True, True]),  # negate: black is free, white occupied
    ],
)
def test_trinary_thresholds_and_negate(
    tmp_path: Path, negate: int, free_thresh: float, expected: list[bool]
) -> None:
    grid = load(tmp_path, [[254, 0, 205, 255]], negate=negate, free_thresh=free_thresh)
    assert grid.occupied[0].tolist() == expected


def test_mode_defaults_to_trinary_and_accepts_it_explicitly(tmp_path: Path) -> None:
    a = load(tmp_path, [[254, 0, 205]])
    b = load(tmp_path, [[254, 0, 205]], mode="trinary")
    np.testing.assert_array_equal(a.occupied, b.occupied)


def test_negate_accepts_yaml_booleans(tmp_path: Path) -> None:
    assert load(tmp_path, [[254, 0]], negate="true").occupied[0].tolist() == [True, False]


def test_scale_mode_in_between_values_are_obstacles(tmp_path: Path) -> None:
    # p: 254 -> 0.004 free, 128 -> 0.50 (scaled 0..100, not free), 0 -> 1.0 occupied
    grid = load(tmp_path, [[254, 128, 0]], mode="scale")
    assert grid.occupied[0].tolist() == [False, True, True]
    negated = load(tmp_path, [[254, 128, 0]], mode="scale", negate=1)
    assert negated.occupied[0].tolist() == [True, True, False]


def test_scale_mode_any_transparency_is_unknown(tmp_path: Path) -> None:
    white = [(255, 255, 255, 255), (255, 255, 255, 254), (255, 255, 255, 0)]
    grid = load_png(tmp_path, [white], mode="scale")
    assert grid.occupied[0].tolist() == [False, True, True]


def test_trinary_mode_averages_opacity_in_like_map_io(tmp_path: Path) -> None:
    # white, fully transparent: shade (3*255 + 0)/4 = 191.25 -> p = 0.25
    pixels = [[(255, 255, 255, 255), (255, 255, 255, 0)]]
    assert load_png(tmp_path, pixels).occupied[0].tolist() == [False, True]
    assert load_png(tmp_path, pixels, free_thresh=0.3).occupied[0].tolist() == [False, False]


def test_colour_pixels_use_the_mean_of_rgb(tmp_path: Path) -> None:
    # mean(255, 0, 255) = 170 -> p = 0.333 < 0.35 free (luminance would give p = 0.59);
    # mean(0, 0, 255) = 85 -> p = 0.667 not free; a red-channel-only reading would differ.
    pixels = [[(255, 0, 255), (0, 0, 255), (0, 255, 255)]]
    grid = load_png(tmp_path, pixels, free_thresh=0.35)
    assert grid.occupied[0].tolist() == [False, True, False]


@pytest.mark.parametrize("negate", [0, 1])
def test_raw_mode_values_are_occupancy_percent(tmp_path: Path, negate: int) -> None:
    # free below free_thresh (19.6 %), otherwise occupied/uncertain; > 100 unknown.
    # Nav2 ignores negate in raw mode, so both rows agree.
    grid = load(tmp_path, [[0, 19, 20, 50, 100, 101, 255]], mode="raw", negate=negate)
    assert grid.occupied[0].tolist() == [False, False, True, True, True, True, True]


def test_ascii_pgm_and_absolute_image_path(tmp_path: Path) -> None:
    image = tmp_path / "sub" / "ascii.pgm"
    image.parent.mkdir()
    image.write_text("P2\n# comment\n3 1\n255\n254 0 205\n")
    grid = load_ros_map(write_yaml(tmp_path / "map.yaml", {**BASE, "image": str(image)}))
    assert grid.occupied[0].tolist() == [False, True, True]
    relative = load_ros_map(write_yaml(tmp_path / "rel.yaml", {**BASE, "image": "sub/ascii.pgm"}))
    np.testing.assert_array_equal(relative.occupied, grid.occupied)


def test_16_bit_pgm_is_scaled_to_8_bit(tmp_path: Path) -> None:
    a = np.array([[65535, 0]], dtype=">u2")
    (tmp_path / "map.pgm").write_bytes(b"P5\n2 1\n65535\n" + a.tobytes())
    grid = load_ros_map(write_yaml(tmp_path / "map.yaml", BASE))
    assert grid.occupied[0].tolist() == [False, True]


# --- geometry ---------------------------------------------------------------------------


def test_top_left_image_pixel_is_at_the_highest_y(tmp_path: Path) -> None:
    pixels = [[254] * 4 for _ in range(3)]
    pixels[0][0] = 0  # top-left of the image
    grid = load(tmp_path, pixels, origin=[1.0, 2.0, 0.0])
    assert grid.occupied.shape == (3, 4)
    assert np.argwhere(grid.occupied).tolist() == [[2, 0]]  # last row = highest y
    assert grid.extent() == pytest.approx((1.0, 2.0, 3.0, 3.5))
    # centre of that cell: x = 1 + 0.25, y = 2 + 2.5*0.5; the bottom-left cell is free
    assert grid.occupied_at(np.array([[1.25, 3.25], [1.25, 2.25]])).tolist() == [True, False]


def test_occupied_at_cell_edges_and_outside() -> None:
    occ = np.array([[True, False], [False, False]])
    grid = OccupancyGrid(occ, resolution=1.0, origin=(0.0, 0.0, 0.0))
    pts = np.array([[0.0, 0.0], [0.999, 0.999], [1.0, 0.5], [-0.001, 0.5], [5.0, 5.0]])
    assert grid.occupied_at(pts).tolist() == [True, True, False, False, False]
    assert grid.occupied_at(np.array([[np.nan, 0.0], [np.inf, 0.0]])).tolist() == [False, False]
    assert grid.occupied_at(np.zeros((0, 2))).shape == (0,)


def test_origin_yaw_rotates_the_grid(tmp_path: Path) -> None:
    pixels = [[254, 254, 254], [254, 254, 0]]  # bottom-right of the image -> cell [0, 2]
    grid = load(tmp_path, pixels, origin=[1.0, 2.0, math.pi / 2])
    assert np.argwhere(grid.occupied).tolist() == [[0, 2]]
    # cell [0, 2] centre in the grid frame is (1.25, 0.25); rotated 90 deg: (-0.25, 1.25)
    assert grid.occupied_at(np.array([[0.75, 3.25], [0.75, 2.25], [2.25, 2.25]])).tolist() == [
        True,
        False,
        False,
    ]
    assert grid.extent() == pytest.approx((0.0, 2.0, 1.0, 3.5))
    assert grid.kernel_arrays()[1] == pytest.approx([0.5, 1.0, 2.0, 0.0, 1.0], abs=1e-12)


grids = st.builds(
    OccupancyGrid,
    arrays(np.bool_, st.tuples(st.integers(1, 8), st.integers(1, 8))),
    st.floats(0.05, 2.0),
    st.tuples(st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi)),
)


@settings(max_examples=60, deadline=None)
@given(grid=grids, clearance=st.integers(0, 3))
def test_free_points_keep_clearance_from_every_obstacle_cell(
    grid: OccupancyGrid, clearance: int
) -> None:
    pts = grid.free_points(clearance)
    # brute force: free cells whose Chebyshev distance to every occupied cell is > clearance
    h, w = grid.occupied.shape
    occ_cells = np.argwhere(grid.occupied)
    expected = []
    for i in range(h):
        for j in range(w):
            d = np.abs(occ_cells - [i, j]).max(axis=1) if len(occ_cells) else np.array([np.inf])
            if d.min() > clearance:
                expected.append((i, j))
    assert pts.shape == (len(expected), 2)
    assert not grid.occupied_at(pts).any()
    if expected:
        # map the points back to cells: they are the expected cells' centres
        cells = np.array(expected)
        centres = (cells[:, ::-1] + 0.5) * grid.resolution
        c, s = math.cos(grid.origin[2]), math.sin(grid.origin[2])
        world = centres @ np.array([[c, s], [-s, c]]) + grid.origin[:2]
        np.testing.assert_allclose(pts, world, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(grid=grids)
def test_occupied_cell_centres_are_occupied_and_inside_the_extent(grid: OccupancyGrid) -> None:
    boxes = grid.cell_boxes()
    centres = np.column_stack([(boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2])
    c, s = math.cos(grid.origin[2]), math.sin(grid.origin[2])
    world = centres @ np.array([[c, s], [-s, c]]) + grid.origin[:2]
    assert grid.occupied_at(world).all()
    xmin, ymin, xmax, ymax = grid.extent()
    all_pts = np.vstack([world, grid.free_points()])
    assert (all_pts[:, 0] > xmin).all() and (all_pts[:, 0] < xmax).all()
    assert (all_pts[:, 1] > ymin).all() and (all_pts[:, 1] < ymax).all()


def test_free_points_clearance_around_one_cell() -> None:
    occ = np.zeros((7, 7), dtype=bool)
    occ[3, 3] = True
    grid = OccupancyGrid(occ, resolution=1.0, origin=(10.0, 20.0, 0.0))
    assert [len(grid.free_points(c)) for c in range(4)] == [48, 40, 24, 0]
    assert grid.free_points(2)[0].tolist() == [10.5, 20.5]
    with pytest.raises(ValueError):
        grid.free_points(-1)


def test_cell_boxes_are_in_the_grid_frame() -> None:
    occ = np.array([[False, True], [True, False], [False, False]])
    grid = OccupancyGrid(occ, resolution=0.5, origin=(3.0, 4.0, 1.0))
    np.testing.assert_allclose(grid.cell_boxes(), [[0.5, 0.0, 1.0, 0.5], [0.0, 0.5, 0.5, 1.0]])
    empty = OccupancyGrid(np.zeros((2, 2), dtype=bool), resolution=1.0)
    assert empty.cell_boxes().shape == (0, 4)


def test_kernel_arrays_are_cached_read_only_uint8() -> None:
    occ = np.array([[True, False, True], [False, False, True]])
    grid = OccupancyGrid(occ, resolution=0.1, origin=(-1.0, 2.0, 0.0))
    kocc, meta = grid.kernel_arrays()
    assert kocc.dtype == np.uint8 and kocc.flags.c_contiguous and not kocc.flags.writeable
    np.testing.assert_array_equal(kocc, occ.astype(np.uint8))
    assert meta.dtype == np.float64
    np.testing.assert_allclose(meta, [0.1, -1.0, 2.0, 1.0, 0.0])
    again = grid.kernel_arrays()
    assert again[0] is kocc and again[1] is meta


def test_grid_is_frozen_and_does_not_alias_the_input() -> None:
    occ = np.zeros((2, 3), dtype=np.uint8)
    grid = OccupancyGrid(occ, resolution=1)
    assert grid.occupied.dtype == bool and not grid.occupied.flags.writeable
    assert isinstance(grid.resolution, float)
    occ[0, 0] = 1  # the caller's array stays writable and separate
    assert not grid.occupied[0, 0]
    with pytest.raises(ValueError):
        grid.occupied[0, 0] = True
    with pytest.raises(dataclasses.FrozenInstanceError):
        grid.resolution = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"occupied": np.zeros(3, dtype=bool)}, "occupied"),
        ({"occupied": np.zeros((0, 3), dtype=bool)}, "occupied"),
        ({"resolution": 0.0}, "resolution"),
        ({"resolution": math.nan}, "resolution"),
        ({"origin": (0.0, 0.0)}, "origin"),
    ],
)
def test_grid_constructor_rejects_bad_values(kwargs: dict, field: str) -> None:
    args = {"occupied": np.zeros((2, 2), dtype=bool), "resolution": 1.0, **kwargs}
    with pytest.raises(DaacInputError, match=field):
        OccupancyGrid(**args)


# --- input errors -----------------------------------------------------------------------


def expect_error(yaml_path: Path, *fragments: str) -> DaacInputError:
    """Load ``yaml_path``, expect a DaacInputError naming the file and ``fragments``."""
    with pytest.raises(DaacInputError) as e:
        load_ros_map(yaml_path)
    msg = str(e.value)
    assert yaml_path.name in msg, msg
    for fragment in fragments:
        assert fragment in msg, msg
    leaked = e.value.__cause__ or (None if e.value.__suppress_context__ else e.value.__context__)
    assert leaked is None, f"raw traceback leaked: {leaked!r}"
    return e.value


def test_missing_yaml_file(tmp_path: Path) -> None:
    expect_error(tmp_path / "nowhere.yaml", "not found")


def test_yaml_path_is_a_directory(tmp_path: Path) -> None:
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(DaacInputError, match="directory"):
        load_ros_map(tmp_path / "dir.yaml")


@pytest.mark.parametrize("text", ["- image\n- map.pgm\n", "just text\n", ""])
def test_yaml_that_is_not_a_mapping(tmp_path: Path, text: str) -> None:
    (tmp_path / "map.yaml").write_text(text)
    expect_error(tmp_path / "map.yaml", "mapping")


def test_yaml_syntax_error(tmp_path: Path) -> None:
    (tmp_path / "map.yaml").write_text("image: map.pgm\norigin: [0, 0\n")
    expect_error(tmp_path / "map.yaml", "invalid YAML", "line")


@pytest.mark.parametrize("key", list(BASE))
def test_missing_required_key(tmp_path: Path, key: str) -> None:
    write_pgm(tmp_path / "map.pgm", [[254]])
    meta = {k: v for k, v in BASE.items() if k != key}
    expect_error(write_yaml(tmp_path / "map.yaml", meta), key, "missing")


def test_unknown_key_suggests_the_right_one(tmp_path: Path) -> None:
    write_pgm(tmp_path / "map.pgm", [[254]])
    meta = {k: v for k, v in BASE.items() if k != "resolution"}
    meta["resolutoin"] = 0.05
    err = expect_error(write_yaml(tmp_path / "map.yaml", meta), "resolutoin", "unknown key")
    assert "did you mean 'resolution'" in str(err)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("resolution", 0),
        ("resolution", -0.05),
        ("resolution", "fine"),
        ("resolution", "true"),
        ("resolution", ".inf"),
        ("occupied_thresh", 1.5),
        ("free_thresh", -0.1),
        ("free_thresh", "low"),
        ("free_thresh", 0.65),  # == occupied_thresh
        ("free_thresh", 0.9),  # > occupied_thresh
        ("mode", "scales"),
        ("mode", "Trinary"),
        ("origin", [0, 0]),
        ("origin", [0, 0, 0, 0]),
        ("origin", [0, 0, "north"]),
        ("origin", "here"),
        ("negate", 2),
        ("negate", "maybe"),
        ("image", "''"),
        ("image", 42),
    ],
)
def test_bad_values(tmp_path: Path, field: str, value: object) -> None:
    write_pgm(tmp_path / "map.pgm", [[254]])
    expect_error(write_yaml(tmp_path / "map.yaml", {**BASE, field: value}), field)


def test_bad_mode_suggests_the_right_one(tmp_path: Path) -> None:
    write_pgm(tmp_path / "map.pgm", [[254]])
    err = expect_error(write_yaml(tmp_path / "map.yaml", {**BASE, "mode": "scales"}), "mode")
    assert "did you mean 'scale'" in str(err)


def test_missing_map_image_names_yaml_field_and_resolved_path(tmp_path: Path) -> None:
    yaml_path = write_yaml(tmp_path / "floor.yaml", {**BASE, "image": "floor.pgm"})
    expect_error(yaml_path, "image", str(tmp_path / "floor.pgm"), "not found")


def test_unreadable_map_image(tmp_path: Path) -> None:
    (tmp_path / "map.pgm").write_bytes(b"this is not an image")
    expect_error(write_yaml(tmp_path / "map.yaml", BASE), "image", "cannot read")


def test_truncated_map_image(tmp_path: Path) -> None:
    (tmp_path / "map.pgm").write_bytes(b"P5\n4 4\n255\n\x00\x00")
    expect_error(write_yaml(tmp_path / "map.yaml", BASE), "image", "cannot read")
