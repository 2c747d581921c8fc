"""Out-of-range numbers in a hand-edited navigator.json (review 18, item 1), and goal
bearings outside [-pi, pi] given to act (item 12, at the end).

navigator.json has no checksum of its own, and the bridge builds the network's scan
from its lidar entry, so before these an edited export loaded and drove wrongly
without a word: a zero angle_increment hid every obstacle, range_min > range_max
clipped every beam to one value, k_d < 0 raised lambda with V_o, a negative c_reach
never arrived, and an action of 1e6 m/s was sent to the motors. Each is now one
DaacInputError naming navigator.json, the field and what was expected."""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from daac.compose import Composer, QDecomposition
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.setups import setup_named
from daac.runtime import Navigator
from daac.safety.navigator import ShieldedNavigator

BACKENDS = ("numpy", "onnxruntime")
Edit = Callable[[dict[str, Any]], None]


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_navigator(tmp_path_factory.mktemp("nav") / "seek", setup_named("seek"))


def _edited(folder: Path, tmp_path: Path, edit: Edit) -> Path:
    out = tmp_path / "edited"
    shutil.copytree(folder, out)
    meta = json.loads((out / "navigator.json").read_text())
    edit(meta)
    (out / "navigator.json").write_text(json.dumps(meta))  # NaN / Infinity as JSON5 tokens
    return out


def _set(path: str, value: object) -> Edit:
    """Set ``meta[a][b]...`` for ``path`` "a.b" (the last key may be new; a number indexes
    a list: "actions.0")."""
    *parents, last = path.split(".")

    def edit(meta: dict[str, Any]) -> None:
        node: Any = meta
        for key in parents:
            node = node[key]
        node[int(last) if isinstance(node, list) else last] = value

    return edit


def _both(*edits: Edit) -> Edit:
    def edit(meta: dict[str, Any]) -> None:
        for e in edits:
            e(meta)

    return edit


NAN, INF = float("nan"), float("inf")
DAAC_RULE = {"name": "daac", "k_d": 1.0, "c_t": 3.0, "d_close": 0.5, "max_exponent": 60.0}

# (edit, field, needles): the message reads "<folder>/navigator.json: <field>: ..."
OUT_OF_RANGE: list[tuple[str, Edit, str, tuple[str, ...]]] = [
    ("beams-fraction", _set("lidar.beams", 108.7), "lidar.beams", ("108.7", "a whole number > 0")),
    ("beams-zero", _set("lidar.beams", 0), "lidar.beams", ("a whole number > 0",)),
    ("beams-bool", _set("lidar.beams", True), "lidar.beams", ("True", "a number")),
    ("beams-str", _set("lidar.beams", "108"), "lidar.beams", ("'108'", "a number")),
    ("inc-zero", _set("lidar.angle_increment", 0.0), "lidar.angle_increment", ("> 0 rad",)),
    ("inc-nan", _set("lidar.angle_increment", NAN), "lidar.angle_increment", ("finite",)),
    ("inc-neg", _set("lidar.angle_increment", -0.044), "lidar.angle_increment", ("> 0 rad",)),
    ("inc-wide", _set("lidar.angle_increment", 0.06), "lidar.angle_increment", ("past pi",)),
    ("amin-100", _set("lidar.angle_min", 100.0), "lidar.angle_min", ("in [-pi, pi] rad",)),
    ("amin-inf", _set("lidar.angle_min", -INF), "lidar.angle_min", ("finite",)),
    (
        "range-inverted",
        _both(_set("lidar.range_min", 3.0), _set("lidar.range_max", 1.0)),
        "lidar.range_min",
        ("3.0 is not below lidar.range_max 1.0", "0 <= range_min < range_max"),
    ),
    ("rmin-neg", _set("lidar.range_min", -5), "lidar.range_min", ("-5", "0 <= range_min")),
    ("rmax-inf", _set("lidar.range_max", INF), "lidar.range_max", ("inf", "finite")),
    ("rmax-nan", _set("lidar.range_max", NAN), "lidar.range_max", ("finite",)),
    ("fov", _set("lidar.fov", 7.0), "lidar.fov", ("7.0", "(beams - 1) x angle_increment")),
    ("angle-max", _set("lidar.angle_max", 3.0), "lidar.angle_max", ("3.0", "angle_min + ")),
    ("lidar-list", _set("lidar", [108]), "lidar", ("lidar is [108]", "beams, angle_min")),
    ("kd-neg", _set("rule.k_d", -1), "rule.k_d", ("rule.k_d is -1", "> 0 (eq. 16)")),
    ("kd-zero", _set("rule.k_d", 0), "rule.k_d", ("> 0 (eq. 16)",)),
    ("dclose-neg", _set("rule.d_close", -1), "rule.d_close", (">= 0 m",)),
    ("maxexp-neg", _set("rule.max_exponent", -5), "rule.max_exponent", ("in (0, 700]",)),
    ("maxexp-zero", _set("rule.max_exponent", 0), "rule.max_exponent", ("in (0, 700]",)),
    ("maxexp-huge", _set("rule.max_exponent", 1000), "rule.max_exponent", ("in (0, 700]",)),
    ("lam-neg", _set("rule", {"name": "fixed", "lam": -0.5}), "rule.lam", (">= 0",)),
    (
        "qd-weight",
        _set("rule", {"name": "qd", "w_g": 1.0, "w_o": 0.5}),
        "rule.w_o",
        ("0.5", "1 for rule 'qd'", "rule 'fixed' with lam"),
    ),
    ("creach-neg", _set("task.c_reach", -1), "task.c_reach", ("-1", "> 0 m")),
    ("creach-nan", _set("task.c_reach", NAN), "task.c_reach", ("> 0 m",)),
    ("radius-zero", _set("task.robot_radius", 0), "task.robot_radius", ("> 0 m",)),
    ("task-list", _set("task", [0.3]), "task", ("task is [0.3]", "c_reach")),
    ("dt-huge", _set("dt", 1e6), "dt", ("1000000.0 s", "(0, 10]")),
    ("dt-11", _set("dt", 11), "dt", ("(0, 10]",)),
    ("dt-bool", _set("dt", True), "dt", ("(0, 10]",)),
    ("v-huge", _set("actions.0", [1e6, 0.0]), "actions[0]", ("|v| <= 10 m/s",)),
    ("w-huge", _set("actions.4", [0.1, -20.0]), "actions[4]", ("|w| <= 10 rad/s",)),
]


@pytest.mark.parametrize(
    ("edit", "field", "needles"),
    [case[1:] for case in OUT_OF_RANGE],
    ids=[case[0] for case in OUT_OF_RANGE],
)
def test_an_out_of_range_number_is_one_error(
    folder: Path, tmp_path: Path, edit: Edit, field: str, needles: tuple[str, ...]
) -> None:
    """Before, each of these loaded and ran (int() truncated 108.7, np.clip(out, 3, 1)
    read every beam as 1 m, k_d <= 0 inverted eq. 16, ...)."""
    bad = _edited(folder, tmp_path, edit)
    with pytest.raises(DaacInputError) as e:
        Navigator.load(bad, backend="numpy")
    text = str(e.value)
    assert text.startswith(f"{bad / 'navigator.json'}: {field}: "), text
    for n in needles:
        assert n in text, text


def test_keys_unlike_any_known_one_are_still_ignored(folder: Path, tmp_path: Path) -> None:
    """The format's promise (README.md): a key added later, unlike any known one, is ignored
    in lidar and task too; a whole-number float of beams (108.0) and bounds at their
    limits (dt 10 s, |w| 10 rad/s, range_min 0) are valid; and task may be absent."""

    def edit(meta: dict[str, Any]) -> None:
        meta["lidar"]["model"] = "LDS-02"
        meta["lidar"]["beams"] = 108.0
        meta["lidar"]["range_min"] = 0
        meta["task"]["notes"] = "measured in the lab"
        meta["comment"] = "mine"
        meta["dt"] = 10
        meta["actions"][4] = [0.1, -10.0]

    nav = Navigator.load(_edited(folder, tmp_path, edit), backend="numpy")
    ref = Navigator.load(folder, backend="numpy")
    assert nav.lidar.beams == 108 and type(nav.lidar.beams) is int
    assert nav.task["c_reach"] == ref.task["c_reach"] and nav.dt == 10.0
    scan = np.full(108, 1.5, np.float32)
    assert nav.act(scan, (2.0, 0.4)) == ref.act(scan, (2.0, 0.4))
    shutil.rmtree(tmp_path / "edited")
    no_task = Navigator.load(_edited(folder, tmp_path, lambda m: m.pop("task")), backend="numpy")
    assert no_task.task == {}


def test_a_fresh_export_loads_with_its_layout_unchanged(folder: Path) -> None:
    """The exporter's own numbers pass the new checks: 108 beams over 270 deg, centred."""
    nav = Navigator.load(folder, backend="numpy")
    meta = json.loads((folder / "navigator.json").read_text())
    assert nav.lidar.angle_min == pytest.approx(-math.radians(135))
    assert nav.lidar.angle_max == pytest.approx(meta["lidar"]["angle_max"], abs=1e-12)
    assert nav.lidar.angle_increment * 107 == pytest.approx(meta["lidar"]["fov"], abs=1e-12)


# -- item 12: phi_g outside [-pi, pi] -----------------------------------------------------
@pytest.mark.parametrize("phi", [10.0, 30.0, -4.0, 2 * math.pi])
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_bearing_outside_minus_pi_pi_is_one_error(folder: Path, backend: str, phi: float) -> None:
    """Before, act((2, 30)) decided on 30 rad (degrees by mistake) without a word; now act,
    act_batch, decide and the ShieldedNavigator's name the goal row and radians."""
    nav = Navigator.load(folder, backend=backend)
    shielded = ShieldedNavigator(nav)
    scan = np.full(108, 1.5)
    scans, goals = np.stack([scan, scan]), np.array([(2.0, 0.4), (2.0, phi)])
    calls: list[tuple[Callable[[], object], int]] = [
        (lambda: nav.act(scan, (2.0, phi)), 0),
        (lambda: nav.q_one(scan, (2.0, phi)), 0),
        (lambda: shielded.act(scan, (2.0, phi)), 0),
        (lambda: nav.act_batch(scans, goals), 1),
        (lambda: nav.decide(scans, goals), 1),
        (lambda: shielded.act_batch(scans, goals), 1),
    ]
    for call, row in calls:
        with pytest.raises(DaacInputError) as e:
            call()
        text = str(e.value)
        assert f"goal: goal {row} has phi_g {phi:g} rad, outside [-pi, pi]" in text, text
        assert "(expected radians; degrees?" in text, text


@pytest.mark.parametrize("backend", BACKENDS)
def test_bearings_at_plus_minus_pi_still_decide(folder: Path, backend: str) -> None:
    """pi and -pi (atan2's ends), float32's pi (9e-8 rad above) and 5e-4 rad of slack pass."""
    nav = Navigator.load(folder, backend=backend)
    scan = np.full(108, 1.5)
    for phi in (math.pi, -math.pi, float(np.float32(math.pi)), math.pi + 5e-4, 0.0):
        a = nav.act(scan, (2.0, phi))
        assert a == int(nav.act_batch(scan[None], np.array([[2.0, phi]]))[0])


class _Zeros:
    """A QModel answering zeros (the Composer's check comes before any network)."""

    def q_and_v(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros((len(obs), 5)), np.zeros(len(obs))


def test_the_torch_composer_refuses_the_same_bearings() -> None:
    """Composer shares daac.runtime.inputs with the Navigator, so it refuses them too."""
    comp = Composer(_Zeros(), _Zeros(), QDecomposition())
    with pytest.raises(DaacInputError, match=r"goal_obs: goal 0 has phi_g 30 rad, outside"):
        comp.decide(np.ones((1, 108)), [[2.0, 30.0]])
    comp.decide(np.ones((2, 108)), [[2.0, math.pi], [2.0, -math.pi]])
