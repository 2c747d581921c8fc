"""Occupancy grids: ROS map_server / Nav2 maps (YAML + image) as obstacle worlds.

A grid is a boolean array of obstacle cells placed in the world by a resolution
and an origin pose, exactly as ROS ``nav_msgs/OccupancyGrid`` places it. Unknown
cells are obstacles: a robot must not plan through space nobody has seen.

The grid frame has its origin at the lower-left corner of cell [0, 0] and is
rotated by the origin yaw; cell [i, j] (row i, column j) covers
``[j, j+1) x [i, i+1)`` times ``resolution`` in it.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from daac._yaml import read_yaml_mapping
from daac.errors import DaacInputError, did_you_mean
from daac.sim import constants as C

__all__ = ["OccupancyGrid", "builtin_map_path", "load_ros_map"]

_MAPS_DIR = Path(__file__).resolve().parent.parent / "data" / "maps"
_REQUIRED_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh")
_OPTIONAL_KEYS = ("mode",)
_MODES = ("trinary", "scale", "raw")
#: Largest map image, pixels (8192 x 8192: a 410 m square at Nav2's usual 5 cm cells). Decoding
#: takes ~40 bytes a pixel, so the cap keeps a map under ~3 GB; bigger images are refused
#: before decoding.
MAX_MAP_PIXELS = 8192 * 8192


@dataclass(frozen=True, eq=False)  # eq=False: identity equality/hash; arrays don't compare as bool
class OccupancyGrid:
    """Obstacle cells of a 2-D map placed in the world.

    Attributes:
        occupied: (H, W) bool, read-only; True = obstacle (occupied or unknown).
            Row 0 is the lowest y (the origin row), column 0 the lowest x.
        resolution: cell edge length in metres.
        origin: (x, y, yaw) of the lower-left corner of cell [0, 0], as in ROS.
        source: the file the grid was loaded from, if any.
    """

    occupied: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str | None = None

    def __post_init__(self) -> None:
        occ = np.array(self.occupied, dtype=bool)  # a private copy we may freeze
        if occ.ndim != 2 or occ.size == 0:
            raise DaacInputError(
                f"grid has shape {occ.shape}",
                file=self.source,
                field="occupied",
                expected="a non-empty 2-D array",
            )
        occ.setflags(write=False)
        res = float(self.resolution)
        if not (math.isfinite(res) and res > 0):
            raise DaacInputError(
                f"{self.resolution!r}", file=self.source, field="resolution", expected="> 0"
            )
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
            raise DaacInputError(
                f"{self.origin!r}", file=self.source, field="origin", expected="3 finite numbers"
            )
        _check_span(occ.shape, res, origin, self.source)
        object.__setattr__(self, "occupied", occ)
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", origin)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) in cells."""
        h, w = self.occupied.shape
        return (h, w)

    def _to_world(self, grid_xy: np.ndarray) -> np.ndarray:
        """Grid-frame points (M, 2) to world-frame points."""
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return grid_xy @ np.array([[c, s], [-s, c]]) + np.array([x0, y0])

    def _to_grid(self, world_xy: np.ndarray) -> np.ndarray:
        """World-frame points (M, 2) to grid-frame points (inverse of ``_to_world``)."""
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        return (world_xy - np.array([x0, y0])) @ np.array([[c, -s], [s, c]])

    def occupied_at(self, points: np.ndarray) -> np.ndarray:
        """True (M,) where a world point (M, 2) is in an obstacle cell; outside the grid is free."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        with np.errstate(invalid="ignore"):  # inf/NaN points land outside the grid
            g = self._to_grid(pts)
            j = np.floor(g[:, 0] / self.resolution)
            i = np.floor(g[:, 1] / self.resolution)
        h, w = self.shape
        inside = (i >= 0) & (i < h) & (j >= 0) & (j < w)  # NaN compares False: outside
        out = np.zeros(len(pts), dtype=bool)
        out[inside] = self.occupied[i[inside].astype(np.intp), j[inside].astype(np.intp)]
        return out

    def on_image(self, points: np.ndarray) -> np.ndarray:
        """True (M,) where a world point (M, 2) lies on the grid's image, rotated by the
        origin's yaw (the axis-aligned :meth:`extent` of a rotated map holds more)."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            g = self._to_grid(pts)
        h, w = self.shape
        size = np.array([w, h], dtype=np.float64) * self.resolution
        return np.all((g >= 0.0) & (g <= size), axis=1)  # NaN compares False: off it

    def extent(self) -> tuple[float, float, float, float]:
        """World-frame axis-aligned bounding box (xmin, ymin, xmax, ymax) of the whole grid."""
        h, w = self.shape
        r = self.resolution
        corners = self._to_world(np.array([[0.0, 0.0], [w * r, 0.0], [w * r, h * r], [0.0, h * r]]))
        (xmin, ymin), (xmax, ymax) = corners.min(axis=0), corners.max(axis=0)
        return (float(xmin), float(ymin), float(xmax), float(ymax))

    def free_extent(self, pad: float = 0.5) -> tuple[float, float, float, float]:
        """World-frame bounding box of the free cells, padded: the part worth looking at."""
        rows = np.flatnonzero((~self.occupied).any(axis=1))
        cols = np.flatnonzero((~self.occupied).any(axis=0))
        if len(rows) == 0:
            return self.extent()
        r = self.resolution
        box = (
            np.array(
                [
                    [cols[0], rows[0]],
                    [cols[-1] + 1, rows[0]],
                    [cols[-1] + 1, rows[-1] + 1],
                    [cols[0], rows[-1] + 1],
                ],
                dtype=np.float64,
            )
            * r
        )
        corners = self._to_world(box)
        (xmin, ymin), (xmax, ymax) = corners.min(axis=0), corners.max(axis=0)
        return (float(xmin) - pad, float(ymin) - pad, float(xmax) + pad, float(ymax) + pad)

    @cached_property
    def _kernel(self) -> tuple[np.ndarray, np.ndarray]:
        occ = np.ascontiguousarray(self.occupied, dtype=np.uint8)
        x0, y0, yaw = self.origin
        meta = np.array([self.resolution, x0, y0, math.cos(yaw), math.sin(yaw)], dtype=np.float64)
        occ.setflags(write=False)
        meta.setflags(write=False)
        return occ, meta

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-only arrays for the numba ray caster, computed once.

        Returns ``occ`` (H, W) C-contiguous uint8, 1 = obstacle, and ``meta``
        float64 ``[resolution, origin_x, origin_y, cos(yaw), sin(yaw)]``.
        """
        return self._kernel

    def cell_boxes(self) -> np.ndarray:
        """Obstacle cells as squares (K, 4) rows (xmin, ymin, xmax, ymax) in the GRID frame.

        With origin yaw 0, add (origin_x, origin_y) to get world coordinates.
        """
        i, j = np.nonzero(self.occupied)
        r = self.resolution
        return np.column_stack([j * r, i * r, (j + 1) * r, (i + 1) * r]).astype(np.float64)

    def free_points(self, clearance_cells: int = 0) -> np.ndarray:
        """World-frame centres (M, 2) of free cells at least ``clearance_cells`` cells
        (Chebyshev distance) from every obstacle cell, in row-major cell order.

        Space outside the grid is free, so it does not count as an obstacle here.
        """
        if isinstance(clearance_cells, bool) or not isinstance(clearance_cells, numbers.Integral):
            raise TypeError(f"clearance_cells must be an int, not {clearance_cells!r}")
        if clearance_cells < 0:
            raise ValueError(f"clearance_cells must be >= 0, not {clearance_cells}")
        blocked = _dilate(self.occupied, int(clearance_cells))
        i, j = np.nonzero(~blocked)
        centres = (np.column_stack([j, i]).astype(np.float64) + 0.5) * self.resolution
        return self._to_world(centres)


def _check_span(
    shape: tuple[int, ...], resolution: float, origin: tuple[float, ...], source: str | None
) -> None:
    """Refuse a map reaching past +-COORD_MAX metres, the bound of every world coordinate
    (a resolution of 1e308 overflowed to an infinite map; an origin of 1e308 put it
    where no start can be): names the resolution when the image's size alone is too big."""
    h, w = shape
    size = max(h, w) * resolution
    reach = math.hypot(origin[0], origin[1]) + math.hypot(h, w) * resolution
    if reach <= C.COORD_MAX:
        return
    field, value = ("resolution", f"{resolution:g}") if size > C.COORD_MAX else ("origin", "")
    value = value or "[" + ", ".join(f"{v:g}" for v in origin) + "]"
    raise DaacInputError(
        f"{value}: the {w} x {h} map reaches {reach:.3g} m from (0, 0)",
        file=source,
        field=field,
        expected=f"a map within {C.COORD_MAX:g} m of (0, 0), the bound of every world coordinate",
    )


def _dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """Binary dilation by a (2r+1) x (2r+1) square: separable running max along each axis."""
    out = mask.copy()
    for axis in (0, 1):
        grown = out.copy()
        n = out.shape[axis]
        for k in range(1, min(radius, n - 1) + 1):
            lo = [slice(None)] * 2
            hi = [slice(None)] * 2
            lo[axis], hi[axis] = slice(0, n - k), slice(k, n)
            grown[tuple(lo)] |= out[tuple(hi)]  # cell sees the obstacle k cells above it
            grown[tuple(hi)] |= out[tuple(lo)]  # ... and k cells below it
        out = grown
    return out


def builtin_map_path(name: str) -> Path:
    """The YAML path of a map shipped with daac (e.g. ``"turtlebot3_world"``)."""
    names = sorted(p.name for p in _MAPS_DIR.iterdir() if (p / "map.yaml").is_file())
    if name not in names:
        raise DaacInputError(
            f"unknown built-in map {name!r}",
            field="map",
            expected="one of " + ", ".join(names),
            hint=did_you_mean(str(name), names),
        )
    return _MAPS_DIR / name / "map.yaml"


def load_ros_map(path: str | Path) -> OccupancyGrid:
    """Load a ROS map_server / Nav2 map from its YAML file.

    Pixel semantics follow Nav2 ``map_io.cpp``: the shade is the mean of the RGB
    channels (plus alpha in trinary mode), p = (255 - shade) / 255, or shade / 255
    with ``negate``; p < free_thresh is free, p > occupied_thresh occupied, the
    rest unknown. In scale mode any transparency means unknown. In raw mode the
    rounded shade is the occupancy in percent (negate ignored, > 100 unknown) and
    a cell is free if occupancy / 100 < free_thresh. Everything not free is an
    obstacle. Bad input raises :class:`DaacInputError`.
    """
    yaml_path = Path(path)
    meta = _read_yaml(yaml_path)
    params = _check_params(meta, yaml_path)
    image_path = Path(params["image"])
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    shade, alpha = _read_image(image_path, yaml_path)
    free = _free_cells(shade, alpha, params)
    return OccupancyGrid(
        occupied=np.flipud(~free),  # images store the top row first; grids the lowest y first
        resolution=params["resolution"],
        origin=params["origin"],
        source=str(yaml_path),
    )


def _read_yaml(yaml_path: Path) -> dict[Any, Any]:
    """The YAML file's top-level mapping (the package's one strict YAML reader)."""
    return read_yaml_mapping(
        yaml_path, what="map YAML file", expected="a mapping with keys " + ", ".join(_REQUIRED_KEYS)
    )


def _number(meta: dict[Any, Any], key: str, yaml_path: Path, expected: str) -> float:
    """A finite real number (not a bool) under ``key``."""
    value = meta[key]
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise DaacInputError(
            f"{value!r} is not a finite number", file=yaml_path, field=key, expected=expected
        )
    return float(value)


def _check_params(meta: dict[Any, Any], yaml_path: Path) -> dict[str, Any]:
    """Validated map parameters: image, resolution, origin, negate, thresholds, mode."""
    known = (*_REQUIRED_KEYS, *_OPTIONAL_KEYS)
    for key in meta:
        if key not in known:
            raise DaacInputError(
                "unknown key",
                file=yaml_path,
                field=str(key),
                expected="one of " + ", ".join(known),
                hint=did_you_mean(str(key), known),
            )
    for key in _REQUIRED_KEYS:
        if key not in meta:
            raise DaacInputError("missing required key", file=yaml_path, field=key)

    image = meta["image"]
    if not isinstance(image, str) or not image.strip():
        raise DaacInputError(
            f"{image!r} is not a file name", file=yaml_path, field="image", expected="an image path"
        )

    resolution = _number(meta, "resolution", yaml_path, "metres per cell > 0")
    if resolution <= 0:
        raise DaacInputError(
            f"{resolution} is not positive", file=yaml_path, field="resolution", expected="> 0"
        )

    origin = meta["origin"]
    exp_origin = "[x, y, yaw], 3 numbers"
    if not isinstance(origin, list | tuple) or len(origin) != 3:
        raise DaacInputError(f"{origin!r}", file=yaml_path, field="origin", expected=exp_origin)
    if not all(
        isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v) for v in origin
    ):
        raise DaacInputError(
            f"{origin!r} has a non-number", file=yaml_path, field="origin", expected=exp_origin
        )

    negate = meta["negate"]
    if negate not in (0, 1) or not isinstance(negate, int):  # bools are ints: true/false ok
        raise DaacInputError(f"{negate!r}", file=yaml_path, field="negate", expected="0 or 1")

    thresh = {}
    for key in ("occupied_thresh", "free_thresh"):
        thresh[key] = _number(meta, key, yaml_path, "a probability in [0, 1]")
        if not 0.0 <= thresh[key] <= 1.0:
            raise DaacInputError(
                f"{thresh[key]} is outside [0, 1]", file=yaml_path, field=key, expected="0..1"
            )
    if thresh["free_thresh"] >= thresh["occupied_thresh"]:
        raise DaacInputError(
            f"{thresh['free_thresh']} is not below occupied_thresh {thresh['occupied_thresh']}",
            file=yaml_path,
            field="free_thresh",
            expected="free_thresh < occupied_thresh",
        )

    mode = meta.get("mode", "trinary")
    if mode not in _MODES:
        raise DaacInputError(
            f"unknown mode {mode!r}",
            file=yaml_path,
            field="mode",
            expected="one of " + ", ".join(_MODES),
            hint=did_you_mean(str(mode), _MODES),
        )

    return {
        "image": image,
        "resolution": resolution,
        "origin": tuple(float(v) for v in origin),
        "negate": bool(negate),
        "mode": mode,
        **thresh,
    }


def _read_image(image_path: Path, yaml_path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """The image as (shade, alpha): mean of RGB in 0..255 (H, W) float64, and alpha
    0..255 if the image has transparency, else None. Row 0 is the TOP of the image."""
    if image_path.is_dir():
        raise DaacInputError(
            f"map image {str(image_path.absolute())!r} is a folder, not an image",
            file=yaml_path,
            field="image",
            expected="an image file (PGM or PNG), relative to the YAML file's folder or absolute",
        )
    if not image_path.is_file():
        raise DaacInputError(
            f"map image {str(image_path.absolute())!r} not found",
            file=yaml_path,
            field="image",
            expected="a path relative to the YAML file's folder, or absolute",
        )
    try:
        with warnings.catch_warnings():
            # our own cap below replaces Pillow's DecompressionBombWarning
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            img_cm = Image.open(image_path)
        with img_cm as img:
            _check_image_size(img, image_path, yaml_path)
            img.load()
            if img.mode == "F":
                raise ValueError("floating-point images are not supported")
            if img.mode == "I" or img.mode.startswith("I;16"):
                return _sixteen_bit(np.asarray(img, dtype=np.float64)), None
            has_alpha = "A" in img.getbands() or "transparency" in img.info
            if img.mode == "L":
                return np.asarray(img, dtype=np.float64), None
            rgba = np.asarray(img.convert("RGBA" if has_alpha else "RGB"), dtype=np.float64)
    except DaacInputError:
        raise
    except (OSError, ValueError, Image.DecompressionBombError) as e:
        raise DaacInputError(
            f"cannot read map image {str(image_path.absolute())!r}: {e}",
            file=yaml_path,
            field="image",
            expected="a PGM, PNG or BMP image",
        ) from None
    return rgba[..., :3].mean(axis=2), (rgba[..., 3] if has_alpha else None)


def _sixteen_bit(pixels: np.ndarray) -> np.ndarray:
    """A 16-bit grey image's shades on the 0..255 scale. Pillow opens 32-bit integer
    images in the same mode: their values past 0..65535 would read as shades past 255
    (free, whatever they mean), so they are refused (a ValueError, named by the caller)."""
    if pixels.size and not (pixels.min() >= 0 and pixels.max() <= 65535):
        raise ValueError(
            f"pixel values {pixels.min():.0f}..{pixels.max():.0f} are not 16-bit"
            " (a 32-bit integer image?)"
        )
    return pixels / 257.0


def _check_image_size(img: Image.Image, image_path: Path, yaml_path: Path) -> None:
    """Refuse an image over MAX_MAP_PIXELS, and a binary PGM with bytes after its pixels."""
    w, h = img.size
    if w * h > MAX_MAP_PIXELS:
        raise DaacInputError(
            f"map image {str(image_path.absolute())!r} is {w} x {h} pixels, too big to load",
            file=yaml_path,
            field="image",
            expected=f"at most {MAX_MAP_PIXELS} pixels (8192 x 8192); crop or downsample it",
        )
    tiles = getattr(img, "tile", [])  # an ImageFile's decoder tiles (not in Pillow's stubs)
    tile = tiles[0] if img.format == "PPM" and len(tiles) == 1 else None
    if tile is None or tile[0] != "raw":
        return  # ASCII PGM, or not a PGM/PPM
    row = _RAW_ROW_BYTES.get(str(tile[3]))
    if row is None:
        return
    expect = int(tile[2]) + row(w) * h
    size = image_path.stat().st_size
    if size != expect:
        what = (
            f"{size - expect} bytes after its {w} x {h} pixels"
            if size > expect
            else f"truncated: {size} of its {expect} bytes"
        )
        raise DaacInputError(
            f"cannot read map image {str(image_path.absolute())!r}: {what}",
            file=yaml_path,
            field="image",
            expected="a PGM file holding exactly its header and pixels",
        )


# bytes per row of the binary PGM/PPM/PBM raw modes Pillow decodes (by raw mode)
_RAW_ROW_BYTES = {
    "L": lambda w: w,
    "I;16B": lambda w: 2 * w,
    "I;32B": lambda w: 4 * w,
    "RGB": lambda w: 3 * w,
    "RGB;16B": lambda w: 6 * w,
    "1;I": lambda w: (w + 7) // 8,
}


def _free_cells(shade: np.ndarray, alpha: np.ndarray | None, params: dict[str, Any]) -> np.ndarray:
    """Free cells (H, W) bool under the map_server semantics of ``params['mode']``."""
    mode, negate, free_thresh = params["mode"], params["negate"], params["free_thresh"]
    if mode == "raw":
        value = np.floor(shade + 0.5)  # C++ std::round for values >= 0
        return (value <= 100) & (value / 100.0 < free_thresh)
    if mode == "trinary" and alpha is not None:
        shade = (3.0 * shade + alpha) / 4.0  # map_io averages opacity in with R, G, B
    p = shade / 255.0 if negate else (255.0 - shade) / 255.0
    free = p < free_thresh
    if mode == "scale" and alpha is not None:
        free &= alpha == 255  # any transparency is unknown
    return free
