"""daac.bridge: the robot-side inputs a user or a driver sets, refused with one clear error.

A lidar's heading, the share of invalid beams, the bridge's timeouts and c_reach, the
clock's times, goals and odometry poses: each NaN, inf or out-of-range value here once
passed and made the robot blind, turned its watchdog off or dropped its goal.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from daac.bridge import NavBridge, ScanAdapter, layout_scan
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import setup_named
from daac.runtime import LidarLayout, Navigator

LAYOUT = LidarLayout(108, -math.radians(135), math.radians(270 / 107), 0.06, 2.0)


@pytest.fixture(scope="module")
def nav(tmp_path_factory: pytest.TempPathFactory) -> Navigator:
    folder = tmp_path_factory.mktemp("nav") / "seek"
    return Navigator.load(export_navigator(folder, setup_named("seek")), backend="numpy")


@pytest.mark.parametrize("yaw", [math.nan, math.inf, -math.inf])
def test_a_non_finite_lidar_yaw_is_refused_not_read_as_free_space(yaw: float) -> None:
    """Before, every beam read d_l (2 m): the obstacle 0.5 m ahead was gone."""
    with pytest.raises(DaacInputError, match=r"^lidar_yaw: .*finite number of radians"):
        ScanAdapter(LAYOUT, yaw_offset=yaw)


def test_a_lidar_yaw_in_degrees_is_refused_with_its_radians() -> None:
    """Before, 180 was taken as 180 rad: the obstacle moved some 50 degrees aside."""
    with pytest.raises(DaacInputError) as err:
        ScanAdapter(LAYOUT, yaw_offset=180.0)
    assert err.value.field == "lidar_yaw"
    assert str(err.value) == (
        "lidar_yaw: 180 rad is outside [-2 pi, 2 pi] (expected radians; degrees? 180 deg is"
        " 3.1416 rad (pi: a lidar facing backwards))"
    )
    for ok in (6.2832, -2 * math.pi, 3):  # a rounded 2 pi; an int, as rosparam may give
        assert ScanAdapter(LAYOUT, yaw_offset=ok).yaw_offset == float(ok)


@pytest.mark.parametrize("bad", [math.nan, math.inf, 1.0, 5.0, -0.1, "0.25", True, None])
def test_max_invalid_outside_0_1_is_refused(bad: object) -> None:
    """Before, NaN or 5 took a scan with 100 of its 108 beams NaN, the gaps filled in."""
    with pytest.raises(DaacInputError, match=r"^max_invalid: .*expected a share in \[0, 1\)"):
        ScanAdapter(LAYOUT, max_invalid=bad)  # type: ignore[arg-type]


def test_max_invalid_0_refuses_any_beam_without_a_reading() -> None:
    """0 is in the range: the strictest setting, not a mistake."""
    ranges = np.full(108, 1.5)
    ok = SimpleNamespace(**layout_scan(LAYOUT, ranges))
    assert (ScanAdapter(LAYOUT, max_invalid=0).convert(ok) == 1.5).all()
    ranges[3] = math.nan
    with pytest.raises(DaacInputError, match="at most 0% of the beams"):
        ScanAdapter(LAYOUT, max_invalid=0).convert(SimpleNamespace(**layout_scan(LAYOUT, ranges)))


def test_the_bridge_passes_lidar_yaw_and_max_invalid_to_its_adapter(nav: Navigator) -> None:
    with pytest.raises(DaacInputError, match=r"^lidar_yaw: "):
        NavBridge(nav, yaw_offset=math.nan)  # type: ignore[arg-type]
    with pytest.raises(DaacInputError, match=r"^max_invalid: "):
        NavBridge(nav, max_invalid=math.nan)  # type: ignore[arg-type]
