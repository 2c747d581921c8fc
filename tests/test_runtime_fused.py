"""The fused ensemble path (daac.runtime.fused): K members as one stream give the mean of
the members' Q and V, computed here member by member from the arrays, and torch's."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import safetensors.numpy
import torch

from _policies import random_obs
from daac.agents.checkpoint import load_checkpoint
from daac.agents.ensemble_write import write_ensemble
from daac.agents.pretrained import weights_path
from daac.eval.export import export_navigator
from daac.eval.factory import setup_named
from daac.eval.setups import Setup
from daac.runtime import Navigator
from daac.runtime.bundle import META_FILE
from daac.runtime.ensemble import MeanNet, compile_entry
from daac.runtime.fused import FusedNet
from daac.runtime.nets import DENSE_MAX, compile_network

# the shipped Avoidance architectures: Fig. 2's (5 actions), on spin-stop (8), with LayerNorm
ARCHS = {
    "plain": ("avoid-seek-ensemble", "seek"),  # its member m0
    "spin": ("avoid-spin", "spin"),
    "layer-norm": ("avoid-spin-pqn", "spin"),
}
TOL = {"atol": 1e-4, "rtol": 1e-5}  # test_runtime_ensemble's


def perturbed_ensemble(out: Path, src: Path, k: int, seed: int, noise: float = 0.1) -> Path:
    """An ensemble folder of ``k`` copies of checkpoint ``src``, each trained array plus seeded
    Gaussian noise of ``noise`` times its spread (member 0 too), so the members differ."""
    rng = np.random.default_rng(seed)
    members = []
    for i in range(k):
        m = out.parent / f".{out.name}-src{i}"
        m.mkdir(parents=True)
        arrays = safetensors.numpy.load_file(str(src / "model.safetensors"))
        for name, a in arrays.items():
            if a.dtype.kind == "f" and not name.startswith("obs_"):  # not the input scale
                spread = float(a.std()) or 1.0
                arrays[name] = (a + noise * spread * rng.standard_normal(a.shape)).astype(a.dtype)
        raw = safetensors.numpy.save(arrays)
        (m / "model.safetensors").write_bytes(raw)
        meta = json.loads((src / "model.json").read_text())
        meta["weights"]["sha256"] = hashlib.sha256(raw).hexdigest()  # the pair stays one save
        (m / "model.json").write_text(json.dumps(meta))
        members.append(m)
    return write_ensemble(out, members, "avoid")


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, int], tuple[Path, Path]]:
    """(architecture, K) -> (ensemble folder, its export with onnx)."""
    base = tmp_path_factory.mktemp("fused")
    out = {}
    for arch, (src, setup) in ARCHS.items():
        for k in (1, 2, 3, 5):
            if arch != "plain" and k not in (1, 3):
                continue
            path = weights_path(src)
            path = path / "m0" if (path / "m0").is_dir() else path
            ens = perturbed_ensemble(base / f"{arch}-{k}", path, k, seed=k)
            nav = export_navigator(
                base / f"nav-{arch}-{k}", _setup(setup), avoid_weights=str(ens), onnx="require"
            )
            out[(arch, k)] = (ens, nav)
    return out


def _setup(name: str) -> Setup:
    """A setup the runtime exports (spin's, without its turn memory: the networks are all
    these tests read)."""
    return dataclasses.replace(setup_named(name), hold_turn=False)


def _scans(n: int, seed: int) -> np.ndarray:
    """The scans of :func:`random_obs` (its first draws, so the same values as before)."""
    return random_obs(n, seed)[0]


def _read(nav_dir: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    meta = json.loads((nav_dir / META_FILE).read_text())
    arrays = safetensors.numpy.load_file(str(nav_dir / "avoid.safetensors"))
    return meta["networks"]["avoid"], arrays


def reference(
    entry: dict[str, Any], arrays: dict[str, np.ndarray], x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The members' mean Q and V, each member compiled alone from the arrays, in float64."""
    qs, vs = [], []
    for k, spec in enumerate(entry["members"]):
        q, v = compile_network(spec, arrays, f"m{k}").q_and_v(x)
        qs.append(q.astype(np.float64))
        vs.append(v.astype(np.float64))
    return np.mean(qs, axis=0), np.mean(vs, axis=0)


@pytest.mark.parametrize(
    ("arch", "k"),
    [("plain", k) for k in (1, 2, 3, 5)] + [(a, k) for a in ARCHS if a != "plain" for k in (1, 3)],
)
def test_fused_is_the_members_mean(
    folders: dict[tuple[str, int], tuple[Path, Path]], arch: str, k: int
) -> None:
    """Every shipped architecture fuses; its Q and V are the per-member mean and torch's
    EnsembleNet's, at batch 1, at the dense path's largest batch, just above it, and 300."""
    ens, nav_dir = folders[(arch, k)]
    entry, arrays = _read(nav_dir)
    net = compile_entry(entry, arrays, "avoid")
    assert isinstance(net, MeanNet) and isinstance(net.fused, FusedNet)
    assert len(net.members) == k
    torch_net, _ = load_checkpoint(ens)
    x_all = _scans(300, seed=k)
    for n in (1, DENSE_MAX, DENSE_MAX + 1, 300):
        x = x_all[:n]
        q, v = net.q_and_v(x)
        assert q.dtype == v.dtype == np.float32 and q.shape == (n, net.num_actions)
        q_ref, v_ref = reference(entry, arrays, x)
        np.testing.assert_allclose(q, q_ref, **TOL)
        np.testing.assert_allclose(v, v_ref, **TOL)
        with torch.no_grad():
            tq, tv = torch_net.q_and_v(torch.from_numpy(x))
        np.testing.assert_allclose(q, tq.numpy(), **TOL)
        np.testing.assert_allclose(v, tv.numpy(), **TOL)
        assert np.mean(q.argmax(1) == q_ref.argmax(1)) >= 0.999
    if k > 1:  # the members differ: a path reading one member (or K of one) would fail
        q0, _ = compile_network(entry["members"][0], arrays, "m0").q_and_v(x_all)
        assert np.abs(q0 - net.q_and_v(x_all)[0]).max() > 1e-2


@pytest.mark.parametrize("arch", list(ARCHS))
def test_every_array_of_every_member_counts(
    folders: dict[tuple[str, int], tuple[Path, Path]], arch: str
) -> None:
    """Changing any one array of the file changes the fused output, to the per-member
    mean of the changed arrays, at batch 1 (dense first conv) and 64 (gathered)."""
    _, nav_dir = folders[(arch, 3)]
    entry, arrays = _read(nav_dir)
    x = _scans(64, seed=11)
    base = compile_entry(entry, arrays, "avoid")
    assert isinstance(base, MeanNet) and base.fused is not None
    q_base = {n: base.q_and_v(x[:n])[0] for n in (1, 64)}
    rng = np.random.default_rng(0)
    assert len(arrays) >= 3 * 10
    for name in sorted(arrays):
        changed = dict(arrays)
        a = arrays[name]
        changed[name] = (a + 0.5 * (np.abs(a).mean() + 0.1) * rng.standard_normal(a.shape)).astype(
            a.dtype
        )
        net = compile_entry(entry, changed, "avoid")
        assert isinstance(net, MeanNet) and net.fused is not None
        for n in (1, 64):
            q, v = net.q_and_v(x[:n])
            assert np.abs(q - q_base[n]).max() > 1e-4, (name, n)
            q_ref, v_ref = reference(entry, changed, x[:n])
            np.testing.assert_allclose(q, q_ref, **TOL)
            np.testing.assert_allclose(v, v_ref, **TOL)


@pytest.mark.parametrize("backend", ["numpy", "onnxruntime"])
@pytest.mark.parametrize(("arch", "k"), [("plain", 1), ("plain", 5), ("layer-norm", 3)])
def test_the_navigator_decides_on_the_members_mean(
    folders: dict[tuple[str, int], tuple[Path, Path]], arch: str, k: int, backend: str
) -> None:
    """Both backends' V_o and Q_o (from clipped scans) are the per-member mean."""
    _, nav_dir = folders[(arch, k)]
    nav = Navigator.load(nav_dir, backend=backend)
    assert nav.backend == backend and nav.avoid_members == k
    entry, arrays = _read(nav_dir)
    scan = _scans(500, seed=5)
    goal = np.column_stack([np.linspace(0.2, 6, 500), np.linspace(-3, 3, 500)]).astype(np.float32)
    d = nav.decide(scan, goal)
    q_ref, v_ref = reference(entry, arrays, np.minimum(scan, np.float32(nav.d_l)))
    np.testing.assert_allclose(d.q_o, q_ref, **TOL)
    np.testing.assert_allclose(d.v_o, v_ref, **TOL)
    for i in range(0, 500, 50):  # the one-robot path
        assert nav.act(scan[i], goal[i]) == d.action[i]


def test_members_of_different_architectures_run_one_by_one(tmp_path: Path) -> None:
    """avoid-spin (plain) with avoid-spin-pqn (LayerNorm): no fused stream, still the mean."""
    ens = write_ensemble(
        tmp_path / "mixed", [weights_path("avoid-spin"), weights_path("avoid-spin-pqn")], "avoid"
    )
    nav_dir = export_navigator(tmp_path / "nav", _setup("spin"), avoid_weights=str(ens))
    entry, arrays = _read(nav_dir)
    net = compile_entry(entry, arrays, "avoid")
    assert isinstance(net, MeanNet) and net.fused is None
    x = _scans(100, seed=2)
    q, v = net.q_and_v(x)
    q_ref, v_ref = reference(entry, arrays, x)
    np.testing.assert_allclose(q, q_ref, **TOL)
    np.testing.assert_allclose(v, v_ref, **TOL)


@pytest.mark.parametrize("k", [1, 2, 5])
def test_an_mlp_ensemble_fuses(tmp_path: Path, k: int) -> None:
    """A linear first layer (the Goal network's shape) fuses as one product too."""
    nav_dir = export_navigator(tmp_path / "nav", setup_named("seek"), onnx=False)
    spec = json.loads((nav_dir / META_FILE).read_text())["networks"]["goal"]
    src = safetensors.numpy.load_file(str(nav_dir / "goal.safetensors"))
    rng = np.random.default_rng(k)
    arrays: dict[str, np.ndarray] = {}
    members = []
    for i in range(k):
        rename = {n: f"members.{i}.{n}" for n in src}
        for n, a in src.items():
            arrays[rename[n]] = (a + 0.1 * (a.std() + 0.1) * rng.standard_normal(a.shape)).astype(
                np.float32
            )
        member = json.loads(
            json.dumps({key: spec[key] for key in spec if key not in ("file", "sha256")})
        )
        for op in member["layers"] + member["value"] + member["advantage"]:
            for key in ("weight", "bias", "scale", "offset"):
                if key in op:
                    op[key] = rename[op[key]]
        members.append(member)
    entry = {
        "kind": "goal",
        "input_size": spec["input_size"],
        "num_actions": spec["num_actions"],
        "combine": "mean",
        "members": members,
    }
    net = compile_entry(entry, arrays, "goal")
    assert isinstance(net, MeanNet) and net.fused is not None
    x = np.column_stack([np.linspace(0, 6, 50), np.linspace(-3, 3, 50)]).astype(np.float32)
    for n in (1, 50):
        q, v = net.q_and_v(x[:n])
        q_ref, v_ref = reference(entry, arrays, x[:n])
        np.testing.assert_allclose(q, q_ref, **TOL)
        np.testing.assert_allclose(v, v_ref, **TOL)


@pytest.mark.parametrize(
    "changes",
    [
        {"value": [64], "advantage": [64]},  # narrower dueling streams
        {"convs": [[16, 3, 2, 1], [32, 3, 2, 1]]},  # another first-conv kernel
    ],
)
def test_members_of_other_widths_export_and_run_one_by_one(
    tmp_path: Path, changes: dict[str, Any]
) -> None:
    """The same layer kinds at other sizes cannot stack: the export keeps one subgraph per
    member (no ValueError) and both backends still give the members' mean."""
    from daac.agents.checkpoint import save_checkpoint
    from daac.agents.networks import build_network

    src = weights_path("avoid-seek")
    meta = json.loads((src / "model.json").read_text())
    spec = {**meta["network"], **changes}
    torch.manual_seed(1)
    other = save_checkpoint(
        tmp_path / "other",
        build_network(spec),
        {key: meta[key] for key in ("input", "actions", "config", "metrics")},
    )
    ens = write_ensemble(tmp_path / "ens", [src, other], "avoid")
    nav_dir = export_navigator(
        tmp_path / "nav", _setup("seek"), avoid_weights=str(ens), onnx="require"
    )
    entry, arrays = _read(nav_dir)
    assert compile_entry(entry, arrays, "avoid").fused is None
    scan = _scans(64, seed=4)
    goal = np.column_stack([np.linspace(0.2, 6, 64), np.linspace(-3, 3, 64)]).astype(np.float32)
    for backend in ("numpy", "onnxruntime"):
        nav = Navigator.load(nav_dir, backend=backend)
        d = nav.decide(scan, goal)
        q_ref, v_ref = reference(entry, arrays, np.minimum(scan, np.float32(nav.d_l)))
        np.testing.assert_allclose(d.q_o, q_ref, **TOL)
        np.testing.assert_allclose(d.v_o, v_ref, **TOL)


@pytest.mark.parametrize("backend", ["numpy", "onnxruntime"])
def test_an_empty_batch_decides_nothing(
    folders: dict[tuple[str, int], tuple[Path, Path]], backend: str
) -> None:
    """N = 0 robots: empty decisions on both backends, not a reshape error."""
    _, nav_dir = folders[("plain", 3)]
    nav = Navigator.load(nav_dir, backend=backend)
    d = nav.decide(np.zeros((0, 108), np.float32), np.zeros((0, 2), np.float32))
    assert d.action.shape == (0,) and d.q_o.shape == (0, nav.actions.shape[0])
    assert nav.act_batch(np.zeros((0, 108)), np.zeros((0, 2))).shape == (0,)
