"""Bad input to an exported navigator (docs/ROBOT.md, section 2): a hand-edited
navigator.json, a damaged networks.onnx, and act() given what no lidar or odometry
gives. Each is one DaacInputError naming the file and the field, never a numpy or
onnxruntime traceback, and never a decision made on it without a word."""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.setups import setup_named
from daac.runtime import Navigator
from daac.safety.navigator import ShieldedNavigator

BACKENDS = ("numpy", "onnxruntime")


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_navigator(tmp_path_factory.mktemp("nav") / "seek", setup_named("seek"))


def _edited(folder: Path, tmp_path: Path, edit: Callable[[dict[str, Any]], None]) -> Path:
    out = tmp_path / "edited"
    shutil.copytree(folder, out)
    meta = json.loads((out / "navigator.json").read_text())
    edit(meta)
    (out / "navigator.json").write_text(json.dumps(meta))
    return out


def _rename(path: tuple[str, ...], new: str) -> Callable[[dict[str, Any]], None]:
    def edit(meta: dict[str, Any]) -> None:
        for key in path[:-1]:
            meta = meta[key]
        meta[new] = meta.pop(path[-1])

    return edit


@pytest.mark.parametrize(
    ("path", "typo", "field", "best"),
    [
        (("d_l",), "d_L", "d_L", "d_l"),  # would drive on the raw scan, eq. (18) dropped
        (("d_l",), "D_L", "D_L", "d_l"),  # another case: unlike d_l to difflib, still its typo
        (("exclude_actions",), "exclude_action", "exclude_action", "exclude_actions"),
        (("rule", "planner_c_t"), "planner_ct", "rule.planner_ct", "planner_c_t"),
        (("rule", "max_exponent"), "max_exp", "rule.max_exp", "max_exponent"),
        (("rule", "k_d"), "kd", "rule.kd", "k_d"),  # before: "rule.k_d is None"
        (("dt",), "dt_s", "dt_s", "dt"),  # before: "missing key(s) dt", no nearest key
        (("lidar", "range_max"), "range_mx", "lidar.range_mx", "range_max"),  # before: "lidar
        # entry is incomplete ('range_max')"
        (("lidar", "fov"), "fow", "lidar.fow", "fov"),  # before: ignored, the fov unchecked
        (("lidar", "angle_max"), "Angle_Max", "lidar.Angle_Max", "angle_max"),
        (("task", "c_reach"), "c_rech", "task.c_rech", "c_reach"),  # before: ignored, the
        # bridge's 0.3 m default
        (("task", "robot_radius"), "robot_raduis", "task.robot_raduis", "robot_radius"),
    ],
)
def test_a_misspelt_key_names_the_nearest_one(
    folder: Path, tmp_path: Path, path: tuple[str, ...], typo: str, field: str, best: str
) -> None:
    bad = _edited(folder, tmp_path, _rename(path, typo))
    for backend in BACKENDS:
        with pytest.raises(DaacInputError) as e:
            Navigator.load(bad, backend=backend)
        text = str(e.value)
        assert f"navigator.json: {field}: unknown key '{typo}'" in text, text
        assert f"did you mean '{best}'?" in text, text


@pytest.mark.parametrize(("key", "typo"), [("k_d", "kd"), ("c_t", "C-T"), ("d_l", "D_L")])
def test_a_key_spelt_again_beside_itself_is_refused(
    folder: Path, tmp_path: Path, key: str, typo: str
) -> None:
    """``rule.kd: 5`` beside ``rule.k_d: 1`` was dropped while k_d 1 held, without a word."""

    def edit(meta: dict[str, Any]) -> None:
        where = meta if key == "d_l" else meta["rule"]
        where[typo] = 5.0

    with pytest.raises(DaacInputError) as e:
        Navigator.load(_edited(folder, tmp_path, edit), backend="numpy")
    assert f"unknown key '{typo}'" in str(e.value) and f"did you mean '{key}'?" in str(e.value)


def test_keys_it_does_not_know_are_still_ignored(folder: Path, tmp_path: Path) -> None:
    """The format's promise (README.md): a key added later, unlike any known one, is ignored,
    also where optional keys are absent (an older export), so that the misspelling check
    has absent names to compare it with."""

    def edit(meta: dict[str, Any]) -> None:
        meta.pop("task")
        meta["rule"].pop("planner_c_t")
        meta["comment"] = "mine"
        meta["rule"]["origin"] = "session 15"

    nav = Navigator.load(_edited(folder, tmp_path, edit), backend="numpy")
    ref = Navigator.load(folder, backend="numpy")
    scan = np.full(108, 1.5, np.float32)
    assert nav.act(scan, (2.0, 0.4)) == ref.act(scan, (2.0, 0.4))


def _set(key: str, value: object) -> Callable[[dict[str, Any]], None]:
    return lambda meta: meta.__setitem__(key, value)


def _in(path: tuple[str | int, ...], value: object) -> Callable[[dict[str, Any]], None]:
    """Set ``meta[path[0]][path[1]]...`` to ``value``."""

    def edit(meta: dict[str, Any]) -> None:
        where: Any = meta
        for key in path[:-1]:
            where = where[key]
        where[path[-1]] = value

    return edit


@pytest.mark.parametrize(
    ("edit", "needles"),
    [
        (_set("actions", "table1"), ("actions: actions is 'table1'", "[v m/s, w rad/s]")),
        (_set("actions", [[0.4, 0.0], [float("nan"), 0.2]]), ("actions[1]: is [nan, 0.2]",)),
        (_set("actions", [[0.4, 0.0, 1.0]]), ("actions[0]: is [0.4, 0.0, 1.0]",)),
        (_set("actions", []), ("actions: actions is []",)),
        (_set("onnx", "networks.onnx"), ("onnx: onnx is 'networks.onnx'", "or null")),
        (_set("exclude_actions", [9]), ("exclude_actions: exclude_actions is [9]", "below 5")),
        (_set("d_l", True), ("d_l: d_l is True", "> 0 or null")),  # bool is an int: a 1 m clip
        # session 19: each of these loaded, and drove as the arrays said, not as declared
        (_set("exclude_actions", [1, 1]), ("exclude_actions is [1, 1]", "distinct")),
        (_in(("networks", "goal", "file"), "../seek/goal.safetensors"),
         ("networks.goal.file: got '../seek/goal.safetensors'", "in the export's folder")),
        (_in(("networks", "avoid", "file"), "/etc/passwd"), ("networks.avoid.file: got '/etc",)),
        (_in(("onnx", "file"), "../networks.onnx"), ("onnx.file: got '../networks.onnx'",)),
        (_in(("networks", "goal", "kind"), "avoid"), ("networks.goal.kind: kind is 'avoid'",)),
        (_in(("networks", "avoid", "num_actions"), 6),
         ("networks.avoid.num_actions: num_actions is 6, its head computes 5",)),
        (_in(("goal", "units"), ["m", "deg"]), ("goal.units: units is ['m', 'deg']", "'rad'")),
        (_in(("goal", "fields"), ["phi_g", "d_g"]), ("goal.fields: fields is ['phi_g', 'd_g']",)),
        (_in(("networks", "avoid", "layers", 1, "stride"), 0),  # divided by zero
         ("networks.avoid.layers[1].stride: got 0", "a whole number in 1..108")),
        (_in(("networks", "avoid", "layers", 1, "padding"), 10**9),  # allocated 37 GiB
         ("networks.avoid.layers[1].padding: got 1000000000", "0..108")),
        (_in(("networks", "avoid", "layers", 1, "stride"), "2"), ("layers[1].stride: got '2'",)),
        (_in(("networks", "avoid", "layers", 1, "padding"), 2.5), ("layers[1].padding: got 2.5",)),
    ],
)  # fmt: skip
def test_a_malformed_entry_is_one_error(
    folder: Path, tmp_path: Path, edit: Callable[[dict[str, Any]], None], needles: tuple[str, ...]
) -> None:
    bad = _edited(folder, tmp_path, edit)
    with pytest.raises(DaacInputError) as e:
        Navigator.load(bad, backend="numpy")
    text = str(e.value)
    assert "navigator.json: " in text, text
    for n in needles:
        assert n in text, text


def test_a_damaged_onnx_graph_with_its_checksum_is_one_error(folder: Path, tmp_path: Path) -> None:
    """The checksum guards against a half-copied file; one rewritten with its checksum (or
    written by a broken tool) still gets onnxruntime's complaint as daac's one error."""
    junk = b"not an onnx graph"

    def edit(meta: dict[str, Any]) -> None:
        meta["onnx"]["sha256"] = hashlib.sha256(junk).hexdigest()

    bad = _edited(folder, tmp_path, edit)
    (bad / "networks.onnx").write_bytes(junk)
    with pytest.raises(DaacInputError, match=r"networks\.onnx: onnxruntime cannot load it"):
        Navigator.load(bad, backend="onnxruntime")
    Navigator.load(bad, backend="numpy")  # the numpy backend does not read it


@pytest.mark.parametrize("backend", ["onnxruntime", "auto"])
def test_an_onnx_graph_that_computes_other_networks_than_the_json_is_refused(
    folder: Path, tmp_path: Path, backend: str
) -> None:
    """navigator.json edited after export (a relu taken out of the Goal trunk): numpy
    follows the file, the checksummed graph does not; the two backends drove differently
    and nothing said so. Now the graph is run against the file's networks at load."""

    def edit(meta: dict[str, Any]) -> None:
        layers = meta["networks"]["goal"]["layers"]
        layers.remove({"op": "relu"})

    bad = _edited(folder, tmp_path, edit)
    with pytest.raises(DaacInputError) as e:
        Navigator.load(bad, backend=backend)
    text = str(e.value)
    assert "networks.onnx: its Q_g differs from navigator.json's networks by" in text, text
    assert "re-export, or backend='numpy'" in text, text
    assert Navigator.load(bad, backend="numpy").backend == "numpy"  # it runs the file's nets
    assert Navigator.load(folder, backend=backend).backend == "onnxruntime"  # as exported


def test_velocity_takes_an_action_index_only(folder: Path) -> None:
    """int() turned 1.7 into action 1 and True into 1; None and NaN were Python errors."""
    nav = Navigator.load(folder, backend="numpy")
    assert nav.velocity(np.int64(2)) == nav.velocity(2)
    for bad in (None, float("nan"), 1.7, "2", True, 5, -1):
        with pytest.raises(DaacInputError, match=r"^action: action .* \(expected a whole"):
            nav.velocity(bad)  # type: ignore[arg-type]


def test_huge_finite_ranges_are_not_called_nan_and_goals_keep_one_shape(folder: Path) -> None:
    """3e38 m is a finite float32 range (clipped at d_l like any far one): a float32 sum
    overflowed and called it "NaN or inf". A (2, 1) goal was taken by act, refused by
    decide: both refuse it now."""
    nav = Navigator.load(folder, backend="numpy")
    far = np.full(108, 3e38, np.float32)
    assert nav.act(far, (2.0, 0.4)) == nav.act(np.full(108, 3.5), (2.0, 0.4))
    assert nav.decide(far, (2.0, 0.4)).action[0] == nav.act(far, (2.0, 0.4))
    for call in (nav.act, nav.decide):
        with pytest.raises(DaacInputError, match=r"goals of shape \(2, 1\)"):
            call(SCAN, np.array([[2.0], [0.3]]))


SCAN = np.full(108, 1.5)


def _with(i: int, value: float) -> np.ndarray:
    scan = SCAN.copy()
    scan[i] = value
    return scan


@pytest.mark.parametrize(
    ("scan", "goal", "needles"),
    [
        (_with(7, -0.5), (2.0, 0.4), ("scan: scan 0 beam 7 reads -0.5 m", "ranges >= 0 m")),
        (SCAN, (-1.0, 0.4), ("goal: goal 0 has d_g -1 m", "d_g >= 0 m")),
        (SCAN, "2.0, 0.4", ("goal: goal is not real numbers",)),
        (SCAN, {"d_g": 2.0, "phi_g": 0.4}, ("goal: goal is not real numbers",)),
        (SCAN, np.array([2.0 + 1j, 0.4]), ("goal: goal is not real numbers (complex values)",)),
        (SCAN, [np.complex64(2 + 1j), 0.4], ("goal: goal is not real numbers (complex",)),
        (" ".join(["1.5"] * 108), (2.0, 0.4), ("scan: scan is not real numbers",)),
        (["1.5"] * 108, (2.0, 0.4), ("scan: scan is not real numbers (strings)",)),
        (np.ones(108, bool), (2.0, 0.4), ("scan: scan is not real numbers (booleans)",)),
        (None, (2.0, 0.4), ("scan: scan is not real numbers (objects)",)),
        (_with(3, 1e300), (2.0, 0.4), ("scan: scan holds 1e+300, beyond float32's range",)),
        (SCAN, (1e300, 0.4), ("goal: goal holds 1e+300, beyond float32's range",)),
    ],
    ids=["negative-range", "negative-d_g", "goal-str", "goal-dict", "goal-complex",
         "goal-complex-list", "scan-str", "scan-str-list", "scan-bool", "scan-none",
         "scan-1e300", "goal-1e300"],
)  # fmt: skip
@pytest.mark.parametrize("backend", BACKENDS)
def test_act_on_what_no_sensor_gives_is_one_error(
    folder: Path, backend: str, scan: Any, goal: Any, needles: tuple[str, ...]
) -> None:
    """Navigator.act / act_batch and the ShieldedNavigator's: before, a negative range or d_g
    was driven on, a string or a dict raised numpy's ValueError / TypeError, a complex goal
    lost its imaginary part with a warning, and None an IndexError."""
    nav = Navigator.load(folder, backend=backend)
    shielded = ShieldedNavigator(nav)
    calls: list[Callable[[], object]] = [
        lambda: nav.act(scan, goal),
        lambda: shielded.act(scan, goal),
    ]
    # as a batch of two robots (stacking beside a float scan would hide a bool or str one)
    if isinstance(scan, np.ndarray) and scan.dtype.kind == "f" and isinstance(goal, tuple):
        scans, goals = np.stack([SCAN, scan]), np.array([(2.0, 0.4), goal])
        calls += [lambda: nav.act_batch(scans, goals), lambda: shielded.act_batch(scans, goals)]
    for call in calls:
        with pytest.raises(DaacInputError) as e:
            call()
        text = (
            str(e.value).replace("scan 1 beam", "scan 0 beam").replace("goal 1 has", "goal 0 has")
        )
        for n in needles:
            assert n in text, text


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_batch_of_booleans_or_strings_is_one_error(folder: Path, backend: str) -> None:
    nav = Navigator.load(folder, backend=backend)
    goals = np.array([(2.0, 0.4), (1.0, 0.0)])
    bad = ((np.ones((2, 108), bool), "booleans"), (np.full((2, 108), "1.5"), "strings"))
    for scans, kind in bad:
        for call in (nav.act_batch, ShieldedNavigator(nav).act_batch):
            with pytest.raises(DaacInputError, match=f"scan is not real numbers \\({kind}\\)"):
                call(scans, goals)


def test_valid_scans_and_goals_decide_as_before(folder: Path) -> None:
    """Zero ranges and d_g = 0 are valid (a beam on the disc's edge, a robot on its goal);
    lists, ints, float32, a (1, beams) scan and ranges past the lidar's 3.5 m still work,
    both paths agree; inf (a ROS LaserScan's no-return) is still refused, pointing to the
    bridge that maps it."""
    nav = Navigator.load(folder, backend="numpy")
    far = np.full(108, 10.0)  # past range_max: clipped at d_l like any far range (eq. 18)
    assert nav.act(far, (2.0, 0.4)) == nav.act(np.full(108, 3.5, np.float32), (2.0, 0.4))
    with pytest.raises(DaacInputError, match=r"daac\.bridge\.ScanAdapter"):
        nav.act(np.full(108, np.inf), (2.0, 0.4))
    scan = np.linspace(0.0, 3.5, 108)
    for goal in ((0.0, 0.3), (2.0, -1.0), [3, 0]):
        a = nav.act(scan, goal)
        assert a == nav.act(list(scan), goal) == nav.act(scan[None], goal)
        assert a == nav.act(scan.astype(np.float32), goal)
        assert a == int(nav.act_batch(scan[None], np.asarray(goal, float)[None])[0])
