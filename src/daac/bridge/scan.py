"""Any lidar's LaserScan to the beams the Avoidance network reads (ROS-agnostic).

A scan is anything with the fields of ``sensor_msgs/LaserScan``:
``angle_min``, ``angle_max``, ``angle_increment`` (radians, counter-clockwise,
0 = ahead of the lidar; the increment may be negative), ``range_min``,
``range_max`` and ``ranges`` (metres). The network's layout (the export's
``lidar`` entry; docs/design.md) is 108 beams, beam ``i`` at
``-135 deg + i * 270/107 deg``.

Rules (docs/ROBOT.md):

* Each network beam owns the sector of +-half its spacing around its angle
  (at least +-half the scan's increment) and reads the **closest valid
  return** in it: a denser lidar is pooled conservatively, so nothing
  between two network beams is lost; a sparser one gives each beam its
  nearest return.
* ``+inf`` (no return, REP 117) and readings above ``range_max`` read
  ``range_max`` of the scan; ``-inf`` (too close) reads ``range_min``.
* ``NaN`` and readings below ``range_min`` (drivers write 0 for "no
  measurement") are **invalid**: they are left out of the pooling. A network
  beam whose sector holds no valid reading takes the smaller of its nearest
  valid neighbours' values (unknown is treated as the nearer obstacle). If
  more than ``max_invalid`` of the network's beams have no valid reading, the
  scan is refused.
* The result is clipped to the network's ``[range_min, range_max]``.
* A scan whose angles do not reach every network beam (to within half a
  sector) is refused: one :class:`~daac.errors.DaacInputError` naming the field.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from daac.errors import DaacInputError
from daac.runtime.inputs import finite_number
from daac.runtime.navigator import LidarLayout

# |yaw_offset| beyond which a lidar's heading is refused: one turn either way, with the
# slack PHI_G_BOUND has (1e-3 rad) so that a rounded 6.2832 passes. A heading in degrees
# (180 for a lidar facing backwards) is beyond it unless it is a few degrees.
LIDAR_YAW_BOUND: float = 2.0 * math.pi + 1e-3


class LaserScanLike(Protocol):
    """The fields of sensor_msgs/LaserScan the bridge reads (ROS 1 and ROS 2 alike)."""

    angle_min: float
    angle_max: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: Sequence[float]


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2.0 * np.pi) - np.pi


class ScanAdapter:
    """Resamples scans of one lidar onto a network layout; the index tables are cached.

    Args:
        layout: the beams the network reads (``Navigator.lidar``).
        yaw_offset: the lidar's heading in the robot frame, radians (0 = facing
            ahead; pi for a lidar mounted backwards), within [-2 pi, 2 pi]
            (:data:`LIDAR_YAW_BOUND`); refused as ``lidar_yaw``, the nodes' parameter.
        max_invalid: largest share of network beams allowed to lack a valid reading,
            in [0, 1) (1 would take a scan with one valid beam).
        field: how errors name the input (e.g. the ROS topic).
    """

    def __init__(
        self,
        layout: LidarLayout,
        yaw_offset: float = 0.0,
        max_invalid: float = 0.25,
        field: str = "scan",
    ) -> None:
        self.layout = layout
        self.yaw_offset = _lidar_yaw(yaw_offset)
        if not (finite_number(max_invalid, lo=0.0) and max_invalid < 1.0):
            raise DaacInputError(
                f"{max_invalid!r}",
                field="max_invalid",
                expected="a share in [0, 1) of the network's beams (0.25: a quarter)",
            )
        self.max_invalid = float(max_invalid)
        self.field = field
        self._key: tuple[float, float, int, float] | None = None
        self._idx = np.zeros((layout.beams, 1), dtype=np.int64)
        self._mask = np.zeros((layout.beams, 1), dtype=bool)

    def _tables(self, angle_min: float, inc: float, n: int, angle_max: float) -> None:
        """Which scan readings each network beam pools (cached per scan geometry)."""
        key = (angle_min, inc, n, angle_max)
        if key == self._key:
            return
        if not (math.isfinite(angle_min) and math.isfinite(inc) and inc != 0 and n >= 1):
            raise DaacInputError(
                f"angle_min {angle_min}, angle_increment {inc}, {n} ranges",
                field=f"{self.field}.angle_increment",
                expected="finite angles, a non-zero increment and at least one range",
            )
        last = angle_min + inc * (n - 1)
        if math.isfinite(angle_max) and abs(last - angle_max) > 1.5 * abs(inc) + 1e-6:
            raise DaacInputError(
                f"{n} ranges from angle_min {angle_min:.4f} by {inc:.5f} end at {last:.4f} rad, "
                f"not at angle_max {angle_max:.4f}",
                field=f"{self.field}.ranges",
                expected="len(ranges) = (angle_max - angle_min) / angle_increment + 1",
            )
        src = angle_min + inc * np.arange(n) + self.yaw_offset  # in the robot frame
        dst = self.layout.angles
        half = 0.5 * max(abs(self.layout.angle_increment), abs(inc))
        diff = np.abs(_wrap(src[None, :] - dst[:, None]))  # (beams, n)
        nearest = diff.min(axis=1)
        if (nearest > half + 1e-6).any():
            missing = np.degrees(dst[nearest > half + 1e-6])
            span = np.degrees([src.min(), src.max()])
            raise DaacInputError(
                f"the scan covers {span[0]:.1f} .. {span[1]:.1f} deg (robot frame), so it has no "
                f"reading near {missing.min():.1f} .. {missing.max():.1f} deg",
                field=f"{self.field}.angle_min/angle_max",
                expected=(
                    f"a lidar covering {math.degrees(self.layout.angle_min):.1f} .. "
                    f"{math.degrees(self.layout.angle_max):.1f} deg, the layout the network reads"
                ),
            )
        inside = diff <= half + 1e-9
        inside[np.arange(len(dst)), diff.argmin(axis=1)] = True  # at least the nearest one
        width = int(inside.sum(axis=1).max())
        idx = np.zeros((len(dst), width), dtype=np.int64)
        mask = np.zeros((len(dst), width), dtype=bool)
        for i, row in enumerate(inside):
            cols = np.flatnonzero(row)
            idx[i, : len(cols)] = cols
            mask[i, : len(cols)] = True
        self._idx, self._mask, self._key = idx, mask, key

    def convert(self, scan: LaserScanLike) -> np.ndarray:
        """The network's ranges (beams,) float32 for one scan; DaacInputError if refused."""
        r = np.asarray(scan.ranges, dtype=np.float64)
        rmin, rmax = float(scan.range_min), float(scan.range_max)
        if not (math.isfinite(rmax) and math.isfinite(rmin) and 0 <= rmin < rmax):
            raise DaacInputError(
                f"range_min {rmin}, range_max {rmax}",
                field=f"{self.field}.range_max",
                expected="finite limits with 0 <= range_min < range_max",
            )
        self._tables(
            float(scan.angle_min), float(scan.angle_increment), len(r), float(scan.angle_max)
        )
        r = np.where(r == np.inf, rmax, r)  # REP 117: no return within range
        r = np.where(r == -np.inf, rmin, r)  # REP 117: too close to measure
        r = np.where(r > rmax, rmax, r)
        valid = np.isfinite(r) & (r >= rmin)
        vals = np.where(valid, r, np.inf)[self._idx]
        vals[~self._mask] = np.inf
        out = vals.min(axis=1)  # closest valid return in each beam's sector
        bad = ~np.isfinite(out)
        if bad.any():
            n_bad = int(bad.sum())
            if n_bad > self.max_invalid * len(out) or n_bad == len(out):
                raise DaacInputError(
                    f"{n_bad} of the network's {len(out)} beams have no valid reading "
                    "(NaN, or below range_min)",
                    field=f"{self.field}.ranges",
                    expected=f"at most {self.max_invalid:.0%} of the beams without a reading",
                )
            out = _fill_gaps(out, bad)
        lo, hi = self.layout.range_min, self.layout.range_max
        return np.clip(out, lo, hi).astype(np.float32)


def _lidar_yaw(value: object) -> float:
    """The lidar's heading ``value`` in radians, or one DaacInputError naming ``lidar_yaw``:
    NaN or inf would make every beam read free (no reading is near a NaN angle), and
    degrees would turn the scan silently."""
    if not finite_number(value):
        raise DaacInputError(
            f"{value!r}",
            field="lidar_yaw",
            expected="the lidar's heading on the robot, a finite number of radians",
        )
    if abs(value) > LIDAR_YAW_BOUND:
        raise DaacInputError(
            f"{value:g} rad is outside [-2 pi, 2 pi]",
            field="lidar_yaw",
            expected=f"radians; degrees? {value:g} deg is {math.radians(value):.4f} rad"
            " (pi: a lidar facing backwards)",
        )
    return float(value)


def _fill_gaps(out: np.ndarray, bad: np.ndarray) -> np.ndarray:
    """Each invalid beam takes the smaller of its nearest valid neighbours (either side)."""
    good = np.flatnonzero(~bad)
    pos = np.arange(len(out))
    right = np.searchsorted(good, pos)  # first valid at or after each beam
    left_v = out[good[np.clip(right - 1, 0, len(good) - 1)]]
    right_v = out[good[np.clip(right, 0, len(good) - 1)]]
    left_v = np.where(right - 1 >= 0, left_v, right_v)  # no valid beam on the left
    right_v = np.where(right < len(good), right_v, left_v)
    return np.where(bad, np.minimum(left_v, right_v), out)


def layout_scan(layout: LidarLayout, ranges: Sequence[float] | np.ndarray) -> dict[str, object]:
    """A LaserScan-like dict of the layout itself (the simulator's scan; tests)."""
    return {
        "angle_min": layout.angle_min,
        "angle_max": layout.angle_max,
        "angle_increment": layout.angle_increment,
        "range_min": layout.range_min,
        "range_max": layout.range_max,
        "ranges": list(map(float, ranges)),
    }
