"""Scenario and map files: one YAML loader, limits checked before allocating (issue 11)."""

from __future__ import annotations

import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from daac.errors import DaacInputError
from daac.sim.occupancy import load_ros_map
from daac.sim.scenario_file import load_scenario_file

MAP = (
    "image: {image}\nresolution: {res}\norigin: [0, 0, 0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


def write_map(tmp_path: Path, image: str = "m.pgm", res: str = "0.05") -> Path:
    path = tmp_path / "m.yaml"
    path.write_text(MAP.format(image=image, res=res))
    return path


def test_map_yaml_reads_5e_2_like_scenarios_do(tmp_path: Path) -> None:
    Image.fromarray(np.full((4, 4), 254, np.uint8)).save(tmp_path / "m.pgm")
    assert load_ros_map(write_map(tmp_path, res="5e-2")).resolution == 0.05


def test_map_yaml_duplicate_key_is_refused_like_scenarios(tmp_path: Path) -> None:
    Image.fromarray(np.full((4, 4), 254, np.uint8)).save(tmp_path / "m.pgm")
    path = write_map(tmp_path)
    path.write_text(path.read_text() + "resolution: 0.1\n")
    with pytest.raises(DaacInputError, match=r"m\.yaml: .*duplicate key 'resolution'"):
        load_ros_map(path)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_extra_bytes_after_pgm_pixels_are_refused(tmp_path: Path, dtype: type) -> None:
    Image.fromarray(np.full((3, 5), 200, dtype)).save(tmp_path / "m.pgm")
    path = write_map(tmp_path)
    load_ros_map(path)  # exact file: fine
    with open(tmp_path / "m.pgm", "ab") as fh:
        fh.write(b"junk")
    with pytest.raises(DaacInputError, match=r"m\.yaml: image: .*4 bytes after its 5 x 3 pixels"):
        load_ros_map(path)


def _png_header_only(path: Path, width: int, height: int) -> None:
    """A PNG whose header claims width x height (no pixel data: it is never decoded)."""
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    crc = struct.pack(">I", zlib.crc32(chunk) & 0xFFFFFFFF)
    end = b"IEND"
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + struct.pack(">I", len(ihdr))
        + chunk
        + crc
        + struct.pack(">I", 0)
        + end
        + struct.pack(">I", zlib.crc32(end) & 0xFFFFFFFF)
    )


def test_huge_map_image_is_refused_before_decoding(tmp_path: Path) -> None:
    _png_header_only(tmp_path / "big.png", 13000, 13000)
    path = write_map(tmp_path, image="big.png")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # Pillow's raw DecompressionBombWarning must not show
        with pytest.raises(DaacInputError, match=r"13000 x 13000 pixels, too big") as e:
            load_ros_map(path)
    assert "at most" in str(e.value)


BASE = {"name": "a", "episodes": [{"start": [0, 0, 0], "goals": [[1, 0]]}]}


def scenario(tmp_path: Path, **fields: object) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**BASE, **fields}))
    return path


@pytest.mark.parametrize(
    ("fields", "field", "needle"),
    [
        ({"episodes": [{"start": [0, 0, 0], "goals": [[1e308, 0]]}]}, "episodes[0].goals[0][0]",
         "1e+308"),
        ({"max_steps_per_goal": 1e23}, "max_steps_per_goal", "whole number"),
        ({"max_steps_per_goal": 10**23}, "max_steps_per_goal", "1..100000"),
        ({"lidar": {"beams": 10**8}}, "lidar.beams", "1..4096"),
        ({"robot": {"dt": 1000}}, "robot.dt", "(0, 1] s"),
        ({"lidar": {"range": [0.1, 1e9]}}, "lidar.range", "range_max"),
        ({"lidar": {"noise_std": -1}}, "lidar.noise_std", "[0, 1] m"),
        ({"lidar": {"fov_deg": 720}}, "lidar.fov_deg", "(0, 360]"),
    ],
)  # fmt: skip
def test_huge_or_absurd_scenario_numbers(
    tmp_path: Path, fields: dict, field: str, needle: str
) -> None:
    with pytest.raises(DaacInputError) as e:
        load_scenario_file(scenario(tmp_path, **fields))
    msg = str(e.value)
    assert msg.startswith(f"{tmp_path / 's.yaml'}: {field}: "), msg
    assert needle in msg, msg
