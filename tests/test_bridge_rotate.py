"""The bridge's rotation shim (NavBridge(rotate_to_path=...)): a new path far off the
heading is turned to in place first, by the shield's in-place turn, as in the simulator."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from daac.bridge import NavBridge, layout_scan
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.setups import DEFAULT_SETUP, setup_named
from daac.planning import PlannerConfig
from daac.ros.shielded import bridge_shield
from daac.runtime import Navigator

EAST = [(0.0, 0.0), (6.0, 0.0)]


@pytest.fixture(scope="module")
def nav(tmp_path_factory: pytest.TempPathFactory) -> Navigator:
    folder = tmp_path_factory.mktemp("nav") / "default"
    return Navigator.load(export_navigator(folder, setup_named(DEFAULT_SETUP), onnx=False))


def at(bridge: NavBridge, x: float, y: float, yaw: float, now: float) -> None:
    lay = bridge.nav.lidar
    bridge.on_scan(SimpleNamespace(**layout_scan(lay, np.full(lay.beams, lay.range_max))), now)
    bridge.on_odom(x, y, yaw, now)


def drive_from(bridge: NavBridge, yaw: float, steps: int) -> list[tuple[float, float]]:
    """(v, w) of ``steps`` decisions on EAST from (0.5, 0) heading ``yaw``, the heading
    following each command's w (the robot stays put: v is read, not driven)."""
    assert bridge.on_path(EAST, "odom", "odom").event["event"] == "path accepted"
    out = []
    for k in range(steps):
        now = 0.2 * k
        at(bridge, 0.5, 0.0, yaw, now)
        cmd = bridge.decide(now)
        out.append((cmd.v, cmd.w))
        yaw += cmd.w * bridge.nav.dt
    return out


def test_the_bridge_shares_the_planners_threshold_and_refuses_bad_ones(nav: Navigator) -> None:
    assert NavBridge(nav).rotate_to_path == PlannerConfig().rotate_to_path == math.pi / 4
    for bad in (-0.1, 4.0, math.nan, True, "0.7", None):
        with pytest.raises(DaacInputError, match="rotate_to_path"):
            NavBridge(nav, rotate_to_path=bad)  # type: ignore[arg-type]
    assert NavBridge(nav).rotate_inside_turn is PlannerConfig().rotate_inside_turn is True
    for bad in (1, "true", None):
        with pytest.raises(DaacInputError, match="rotate_inside_turn"):
            NavBridge(nav, rotate_inside_turn=bad)  # type: ignore[arg-type]


def test_a_path_behind_is_turned_to_in_place_then_followed(nav: Navigator) -> None:
    bridge = NavBridge(nav, shield=bridge_shield(nav, True, "spin-stop"))
    cmds = drive_from(bridge, math.radians(150.0), 40)
    spins = [i for i, (v, w) in enumerate(cmds) if v == 0.0 and w != 0.0]
    assert spins[0] == 0 and all(w < 0.0 for _, w in cmds[: len(spins)])  # right: the nearer way
    assert spins == list(range(len(spins)))  # one turn, then never again on this path
    # 150 degrees at 0.6 rad/s x 0.2 s a decision: ~20 turns, stopping within one of them
    assert 18 <= len(spins) <= 23
    assert cmds[len(spins)][0] > 0.0  # then DAAC drives


def test_without_in_place_turns_or_with_the_shim_off_daac_drives_at_once(nav: Navigator) -> None:
    for bridge in (
        NavBridge(nav),
        NavBridge(nav, shield=bridge_shield(nav, True)),  # Table 1 only: it cannot turn in place
        NavBridge(nav, shield=bridge_shield(nav, True, "spin-stop"), rotate_to_path=0.0),
    ):
        v, _ = drive_from(bridge, math.radians(150.0), 1)[0]
        assert v > 0.0


def test_a_path_within_the_threshold_is_not_turned_to(nav: Navigator) -> None:
    bridge = NavBridge(nav, shield=bridge_shield(nav, True, "spin-stop"))
    v, _ = drive_from(bridge, math.radians(30.0), 1)[0]
    assert v > 0.0


def test_a_path_end_beside_the_robot_is_turned_to_in_place(nav: Navigator) -> None:
    """Past the projection onto EAST's end, the end lies 0.3 m ahead and 0.45 m to the
    left: inside the 0.33 m circle of Table 1's sharpest left turn."""
    cmds = {}
    for inside in (True, False):
        bridge = NavBridge(
            nav, shield=bridge_shield(nav, True, "spin-stop"), rotate_inside_turn=inside
        )
        bridge.on_path(EAST, "odom", "odom")
        at(bridge, 5.0, 0.0, 0.0, 0.0)
        assert bridge.decide(0.0).v > 0.0  # on the path, facing along it: DAAC drives
        at(bridge, 5.7, -0.45, 0.0, 0.2)
        cmds[inside] = bridge.decide(0.2)
    assert cmds[True].v == 0.0 and cmds[True].w > 0.0  # the in-place turn, to the left
    assert cmds[False].v > 0.0
