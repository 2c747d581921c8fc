"""An exported ensemble of Avoidance networks decides as the torch ensemble does, on both
backends; a folder that cannot run every member is refused with one error."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import safetensors.numpy

from _policies import random_obs
from daac.agents.ensemble_write import write_ensemble
from daac.agents.pretrained import weights_path
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import make_policy, setup_named
from daac.eval.policy import ComposedPolicy
from daac.eval.runner import run_episodes
from daac.runtime import Navigator
from daac.runtime.bundle import FORMAT_VERSIONS, META_FILE
from daac.runtime.ensemble import MeanNet
from daac.runtime.nets import CompiledNet

BACKENDS = ("numpy", "onnxruntime")
A, B = weights_path("avoid-seek"), weights_path("avoid-robust")  # same input and actions


@pytest.fixture(scope="module")
def ensembles(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Ensemble folders (2 members; 3 with B twice, so the mean is not a midpoint) and
    their exports with the seek setup."""
    base = tmp_path_factory.mktemp("ens")
    out: dict[str, Path] = {}
    for label, members in (("two", [A, B]), ("three", [A, B, B])):
        out[label] = write_ensemble(base / label, members, "avoid", repeats=True)
        out[f"nav-{label}"] = export_navigator(
            base / f"nav-{label}", setup_named("seek"), avoid_weights=str(out[label]),
            onnx="require",
        )  # fmt: skip
    out["nav-single"] = export_navigator(base / "nav-single", setup_named("seek"))
    return out


@pytest.fixture(scope="module")
def recorded(ensembles: dict[str, Path]) -> tuple[np.ndarray, np.ndarray]:
    """Observations met while the torch ensemble policy drove cluttered episodes."""
    policy = make_policy("daac", setup="seek", avoid_weights=str(ensembles["two"]))
    res = run_episodes("cluttered", policy, episodes=4, seed=7, batch=4, record=True)
    traces = [r.trace for r in res if r.trace is not None]
    scans = np.concatenate([t.scan[:-1] for t in traces]).astype(np.float32)
    return scans, np.concatenate([t.goal[:-1] for t in traces]).astype(np.float32)


def _assert_same(got: object, want: object) -> None:
    g, w = got, want
    np.testing.assert_allclose(g.v_o, w.v_o, atol=1e-4, rtol=1e-5)  # type: ignore[attr-defined]
    np.testing.assert_allclose(g.q_o, w.q_o, atol=1e-4, rtol=1e-5)  # type: ignore[attr-defined]
    np.testing.assert_allclose(g.q_g, w.q_g, atol=1e-4, rtol=1e-5)  # type: ignore[attr-defined]
    # lambda = exp(-k_D (V_o - c_T)) turns a float32 rounding of V_o into k_D times it
    np.testing.assert_allclose(g.lam, w.lam, rtol=1e-3)  # type: ignore[attr-defined]
    wq = w.q  # type: ignore[attr-defined]
    scale = np.maximum(1.0, np.abs(wq).max(axis=1, keepdims=True))
    np.testing.assert_allclose(g.q / scale, wq / scale, atol=1e-3)  # type: ignore[attr-defined]
    assert np.mean(g.action == w.action) >= 0.999  # type: ignore[attr-defined]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("label", ["two", "three"])
def test_same_decisions_as_the_torch_ensemble(
    ensembles: dict[str, Path],
    recorded: tuple[np.ndarray, np.ndarray],
    label: str,
    backend: str,
) -> None:
    nav = Navigator.load(ensembles[f"nav-{label}"], backend=backend)
    assert nav.backend == backend and isinstance(nav.avoid_net, MeanNet)
    assert nav.avoid_members == len(nav.avoid_net.members) == (2 if label == "two" else 3)
    assert nav.summary() == f"daac, {backend}, avoid: mean of {nav.avoid_members} networks"
    # the exports above are of the seek setup's constants
    composer = make_policy("daac", setup="seek", avoid_weights=str(ensembles[label])).composer  # type: ignore[attr-defined]
    rs, rg = random_obs(3000)
    for scan, goal in ((rs, rg), recorded):
        want = composer.decide(scan, goal)
        got = nav.decide(scan, goal)
        _assert_same(got, want)
        for i in range(0, len(scan), max(1, len(scan) // 20)):  # the one-robot path
            assert nav.act(scan[i], goal[i]) == got.action[i]
    assert len(recorded[0]) > 100


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_member_counts(ensembles: dict[str, Path], backend: str) -> None:
    """The ensemble's V_o is the mean of its members' (not one member's): the single
    avoid-seek export and the avoid-robust export give V_A and V_B, and the
    2-member export gives (V_A + V_B) / 2 and the 3-member one (V_A + 2 V_B) / 3."""
    scan, goal = random_obs(500, seed=3)
    v_a = Navigator.load(ensembles["nav-single"], backend=backend).decide(scan, goal).v_o
    robust = export_navigator(
        ensembles["two"].parent / "nav-robust", setup_named("seek"), avoid_weights=str(B)
    )
    v_b = Navigator.load(robust, backend=backend).decide(scan, goal).v_o
    assert np.abs(v_a - v_b).max() > 0.5  # the members disagree: the test can fail
    two = Navigator.load(ensembles["nav-two"], backend=backend).decide(scan, goal).v_o
    three = Navigator.load(ensembles["nav-three"], backend=backend).decide(scan, goal).v_o
    np.testing.assert_allclose(two, (v_a + v_b) / 2, atol=1e-4)
    np.testing.assert_allclose(three, (v_a + 2 * v_b) / 3, atol=1e-4)


def test_format(ensembles: dict[str, Path]) -> None:
    """Version 2 only for an ensemble; one file per skill; member k's arrays members.k.*."""
    single = json.loads((ensembles["nav-single"] / META_FILE).read_text())
    assert single["format_version"] == 1 and "members" not in single["networks"]["avoid"]
    nav = Navigator.load(ensembles["nav-single"], backend="numpy")
    assert nav.avoid_members == 1 and nav.summary() == "daac, numpy"
    meta = json.loads((ensembles["nav-two"] / META_FILE).read_text())
    assert meta["format_version"] == 2 and FORMAT_VERSIONS == (1, 2)
    entry = meta["networks"]["avoid"]
    assert entry["combine"] == "mean" and entry["file"] == "avoid.safetensors"
    assert (entry["input_size"], entry["num_actions"]) == (108, 5)
    assert [m["combine"] for m in entry["members"]] == ["dueling-mean"] * 2
    arrays = safetensors.numpy.load_file(str(ensembles["nav-two"] / "avoid.safetensors"))
    for k, member in enumerate(entry["members"]):
        assert member["layers"][0]["scale"] == f"members.{k}.obs_scale"
        for op in member["layers"] + member["value"] + member["advantage"]:
            for key in ("weight", "bias", "scale", "offset"):
                if key in op:
                    assert op[key].startswith(f"members.{k}.") and op[key] in arrays
    assert [m["name"] for m in meta["source"]["avoid_members"]] == ["m0", "m1"]
    readme = (ensembles["nav-two"] / "README.md").read_text()
    assert "members" in readme and "format_version" in readme


def test_a_setup_naming_an_ensemble_exports_it(ensembles: dict[str, Path], tmp_path: Path) -> None:
    """`daac export --setup S` where S's Avoidance network is an ensemble folder."""
    setup = dataclasses.replace(setup_named("seek"), avoid_weights=str(ensembles["two"]))
    nav = Navigator.load(export_navigator(tmp_path / "nav", setup), backend="numpy")
    assert isinstance(nav.avoid_net, MeanNet) and isinstance(nav.goal_net, CompiledNet)
    scan, goal = random_obs(200, seed=4)
    policy = make_policy("daac", setup=setup)
    assert isinstance(policy, ComposedPolicy)
    _assert_same(nav.decide(scan, goal), policy.composer.decide(scan, goal))


def test_cli_export(ensembles: dict[str, Path], tmp_path: Path) -> None:
    from daac.cli import main

    out = tmp_path / "nav"
    assert main(["export", "--out", str(out), "--avoid-weights", str(ensembles["two"])]) == 0
    assert isinstance(Navigator.load(out).avoid_net, MeanNet)


def _tampered(src: Path, dst: Path, edit_arrays: object = None, edit_meta: object = None) -> Path:
    """A copy of the export ``src`` with its avoid arrays and/or navigator.json changed,
    the checksum made to match (so only the change itself is wrong)."""
    shutil.copytree(src, dst)
    meta = json.loads((dst / META_FILE).read_text())
    if edit_arrays is not None:
        arrays = safetensors.numpy.load_file(str(dst / "avoid.safetensors"))
        edit_arrays(arrays)  # type: ignore[operator]
        raw = safetensors.numpy.save(arrays)
        (dst / "avoid.safetensors").write_bytes(raw)
        import hashlib

        meta["networks"]["avoid"]["sha256"] = hashlib.sha256(raw).hexdigest()
    if edit_meta is not None:
        edit_meta(meta)  # type: ignore[operator]
    (dst / META_FILE).write_text(json.dumps(meta))
    return dst


def _drop(key: str) -> object:
    return lambda arrays: arrays.pop(key)


def _shrink(key: str) -> object:
    return lambda arrays: arrays.__setitem__(key, arrays[key][..., :-1].copy())


@pytest.mark.parametrize(
    ("arrays", "meta", "needles"),
    [
        (  # a member's array missing
            _drop("members.1.conv.net.0.weight"),
            None,
            (
                "avoid.safetensors",
                "networks.avoid.members[1].layers[1].weight",
                "'members.1.conv.net.0.weight'",
                "does not hold",
            ),
        ),
        (  # a member's array of the wrong shape
            _shrink("members.1.advantage.0.weight"),
            None,
            (
                "avoid.safetensors",
                "networks.avoid.members[1].advantage[0].weight",
                "'members.1.advantage.0.weight' has shape",
            ),
        ),
        (  # a bias one short
            _shrink("members.0.value.2.bias"),
            None,
            ("avoid.safetensors", "networks.avoid.members[0].value[2].bias", "expected (1)"),
        ),
        (  # a member's input scale the wrong size
            _shrink("members.0.obs_scale"),
            None,
            ("avoid.safetensors", "networks.avoid.members[0].layers[0].scale", "expected (108)"),
        ),
        (  # an old-version folder cannot hold an ensemble
            None,
            lambda m: m.__setitem__("format_version", 1),
            ("navigator.json", "networks.avoid.members", "format_version 2"),
        ),
        (
            None,
            lambda m: m["networks"]["avoid"].__setitem__("combine", "max"),
            ("navigator.json", "networks.avoid.combine", "'max'", "mean"),
        ),
        (
            None,
            lambda m: m["networks"]["avoid"].__setitem__("members", []),
            ("navigator.json", "networks.avoid.members", "non-empty"),
        ),
        (
            None,
            lambda m: m["networks"]["avoid"]["members"][1].__setitem__("combine", "sum"),
            ("navigator.json", "networks.avoid.members[1].combine", "dueling-mean"),
        ),
        (
            None,
            lambda m: m.__setitem__("format_version", 3),
            ("navigator.json", "format_version", "expected 1 or 2", "newer daac"),
        ),
        (  # a member deleted from navigator.json: numpy would run K-1 of onnx's K networks
            None,
            lambda m: m["networks"]["avoid"]["members"].pop(1),
            ("avoid.safetensors", "networks.avoid.members", "missing from navigator.json"),
        ),
        (  # member 1 pointed at member 0's arrays: member 0 counted twice
            None,
            lambda m: m["networks"]["avoid"]["members"].__setitem__(
                1, m["networks"]["avoid"]["members"][0]
            ),
            ("networks.avoid.members[1]", "not one of its own", "members.1.*"),
        ),
        (
            None,
            lambda m: m["networks"]["avoid"].__setitem__("memebrs", []),
            ("networks.avoid.memebrs", "did you mean 'members'"),
        ),
    ],
)
def test_a_tampered_ensemble_is_one_clear_error(
    ensembles: dict[str, Path],
    tmp_path: Path,
    arrays: object,
    meta: object,
    needles: tuple[str, ...],
) -> None:
    bad = _tampered(ensembles["nav-two"], tmp_path / "bad", arrays, meta)
    for backend in BACKENDS:
        with pytest.raises(DaacInputError) as e:
            Navigator.load(bad, backend=backend)
        text = str(e.value)
        assert "\n" not in text
        for n in needles:
            assert n in text, text


def test_a_tampered_single_network_names_the_file_too(
    ensembles: dict[str, Path], tmp_path: Path
) -> None:
    """The array checks are not ensemble-only: a single network's wrong shape is caught at
    load (it used to pass a broadcastable bias, or fail in numpy without a field)."""

    def short_bias(arrays: dict[str, np.ndarray]) -> None:
        arrays["advantage.0.bias"] = arrays["advantage.0.bias"][:1].copy()  # broadcastable

    bad = _tampered(ensembles["nav-single"], tmp_path / "bad", short_bias)
    with pytest.raises(DaacInputError, match=r"avoid\.safetensors: networks\.avoid\.advantage"):
        Navigator.load(bad, backend="numpy")


@pytest.mark.parametrize("scenario", ["open-corner", "three-goals"])
def test_the_robot_bridge_drives_an_ensemble_to_every_goal(
    ensembles: dict[str, Path], scenario: str
) -> None:
    """The ROS nodes' bridge (daac.bridge, ROS-free) with the 2-member export: the
    simulated robot reaches every goal without a collision (as test_bridge.py's single one)."""
    from test_bridge import drive

    nav = Navigator.load(ensembles["nav-two"])
    robot, bridge, _ = drive(nav, scenario, seed=0, steps=1200)
    assert not robot.collided
    assert bridge.reached == len(robot.goals), (robot.pose, bridge.goals)


@pytest.mark.parametrize(
    "setup",
    ["ensemble", "partner", "partner-min", "partner-berth", "partner-berths", "partner-crops"],
)
@pytest.mark.parametrize("backend", BACKENDS)
def test_the_shipped_ensemble_setup_exports(tmp_path: Path, backend: str, setup: str) -> None:
    """`daac export --setup ensemble|partner|partner-min|partner-berth|partner-berths|
    partner-crops` (avoid-seek-ensemble, 3 members; avoid-partner-ensemble, 4;
    avoid-partner-min, 4 by their minimum; avoid-partner-berth, 3; avoid-partner-berths, 7;
    avoid-partner-crops, the default's, 4): the torch setup's decisions."""
    from daac.cli import main

    assert main(["export", "--out", str(tmp_path / "nav"), "--setup", setup]) == 0
    nav = Navigator.load(tmp_path / "nav", backend=backend)
    assert nav.meta["format_version"] == 2
    members = {"ensemble": 3, "partner": 4, "partner-min": 4, "partner-berth": 3}
    members["partner-berths"], members["partner-crops"] = 7, 4
    assert nav.avoid_members == members[setup]
    scan, goal = random_obs(1000, seed=6)
    composer = make_policy("daac", setup=setup).composer  # type: ignore[attr-defined]
    _assert_same(nav.decide(scan, goal), composer.decide(scan, goal))
