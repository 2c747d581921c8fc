"""``combine: min`` (docs/TRAINING.md "Session 14"): the ensemble answers as its most
pessimistic member, in torch and in the exported navigator on both backends."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from _policies import random_obs
from daac.agents.checkpoint import load_checkpoint
from daac.agents.ensemble import ENSEMBLE_META
from daac.agents.ensemble_write import write_ensemble
from daac.agents.pretrained import weights_path
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import make_policy, setup_named
from daac.runtime import Navigator
from daac.runtime.ensemble import MeanNet

A, B = weights_path("avoid-seek"), weights_path("avoid-robust")  # same input and actions
C = weights_path("avoid-seek-ensemble") / "m2"  # a third seed of avoid-seek's recipe


@pytest.fixture(scope="module")
def folders(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("ensmin")
    out = {c: write_ensemble(base / c, [A, B, C], "avoid", c) for c in ("mean", "min")}
    out["nav"] = export_navigator(
        base / "nav", setup_named("seek"), avoid_weights=str(out["min"]), onnx="require"
    )
    return out


def test_min_is_each_actions_lowest_member_q_and_the_lowest_v(folders: dict[str, Path]) -> None:
    net, meta = load_checkpoint(folders["min"], expect_kind="avoid")
    mean, mean_meta = load_checkpoint(folders["mean"], expect_kind="avoid")
    a, _ = load_checkpoint(A)
    b, _ = load_checkpoint(B)
    c, _ = load_checkpoint(C)
    x = torch.rand(64, 108) * 2.0
    q, v = net.q_and_v(x)
    (qa, va), (qb, vb), (qc, vc) = a.q_and_v(x), b.q_and_v(x), c.q_and_v(x)
    assert torch.equal(q, torch.minimum(torch.minimum(qa, qb), qc))
    assert torch.equal(v, torch.minimum(torch.minimum(va, vb), vc))
    # the members disagree, so the test can fail: the min is below the mean somewhere
    qm, vm = mean.q_and_v(x)
    assert bool((v < vm - 0.1).any()) and bool((q <= qm + 1e-6).all())
    assert json.loads((folders["min"] / ENSEMBLE_META).read_text())["combine"] == "min"
    assert meta["ensemble"]["combine"] == "min" and mean_meta["ensemble"]["combine"] == "mean"
    assert meta["weights"]["sha256"] != mean_meta["weights"]["sha256"]  # not one id for both


def test_a_composed_policy_on_min_drives_differently_from_mean(folders: dict[str, Path]) -> None:
    scan, goal = random_obs(2000, seed=4)
    got = {
        c: make_policy("daac", setup="seek", avoid_weights=str(folders[c])).composer.decide(  # type: ignore[attr-defined]
            scan, goal
        )
        for c in ("mean", "min")
    }
    assert np.mean(got["min"].lam >= got["mean"].lam - 1e-9) == 1.0  # a lower V_o: more lambda
    assert np.any(got["min"].action != got["mean"].action)


@pytest.mark.parametrize("backend", ["numpy", "onnxruntime"])
def test_the_export_decides_as_the_torch_min_ensemble(
    folders: dict[str, Path], backend: str
) -> None:
    nav = Navigator.load(folders["nav"], backend=backend)
    assert isinstance(nav.avoid_net, MeanNet) and nav.avoid_net.combine == "min"
    assert nav.avoid_net.fused is not None  # one stream, its head a min over members
    assert nav.summary() == f"daac, {backend}, avoid: min of 3 networks"
    composer = make_policy("daac", setup="seek", avoid_weights=str(folders["min"])).composer  # type: ignore[attr-defined]
    scan, goal = random_obs(2000, seed=5)
    want, got = composer.decide(scan, goal), nav.decide(scan, goal)
    np.testing.assert_allclose(got.v_o, want.v_o, atol=1e-4, rtol=1e-5)
    np.testing.assert_allclose(got.q_o, want.q_o, atol=1e-4, rtol=1e-5)
    assert np.mean(got.action == want.action) >= 0.999
    doc = json.loads((folders["nav"] / "navigator.json").read_text())
    assert doc["networks"]["avoid"]["combine"] == "min"


def test_an_unknown_combine_rule_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DaacInputError, match=r"combine.*mean or min"):
        write_ensemble(tmp_path / "e", [A, B], "avoid", "max")
    assert not (tmp_path / "e").exists()


def test_cli_combine_min(tmp_path: Path) -> None:
    from test_inputs_cli import DAAC

    out = tmp_path / "e"
    cmd = [*DAAC, "ensemble", "--combine", "min", "--out", str(out), str(A), str(B)]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert "ensemble (min) of 2 networks" in done.stdout
    assert json.loads((out / ENSEMBLE_META).read_text())["combine"] == "min"


def test_the_fused_min_is_the_member_by_member_min(folders: dict[str, Path]) -> None:
    """numpy's one-stream path (the members' heads, then their minimum) against the
    members run one by one, at batch 1 (the robot's) and 64."""
    net = Navigator.load(folders["nav"], backend="numpy").avoid_net
    assert isinstance(net, MeanNet) and net.fused is not None
    scan, _ = random_obs(64, seed=8)
    for x in (scan[:1], scan):
        (q, v), (q1, v1) = net.q_and_v(x), net.q_and_v_members(x)
        np.testing.assert_allclose(q, q1, atol=1e-5, rtol=1e-5)
        np.testing.assert_allclose(v, v1, atol=1e-5, rtol=1e-5)
    mean = Navigator.load(export_navigator(
        folders["nav"].parent / "nav-mean", setup_named("seek"),
        avoid_weights=str(folders["mean"]),
    ), backend="numpy").avoid_net  # fmt: skip
    assert float(np.abs(mean.q_and_v(scan)[1] - net.q_and_v(scan)[1]).max()) > 0.1


def test_partner_min_is_the_partners_networks_by_their_minimum() -> None:
    """Session 14's verdict as shipped (the default in sessions 14-15): `partner-min` has
    `partner`'s constants, and its folder holds `avoid-partner-ensemble`'s members byte for
    byte with combine: min."""
    from daac.eval.setups import PARTNER_D_G, PARTNER_MIN_C_T

    new, old = setup_named("partner-min"), setup_named("partner")
    assert new.avoid_weights == "avoid-partner-min" and new.c_t == PARTNER_MIN_C_T == 3.0
    assert (new.k_d, new.d_l, new.d_close) == (old.k_d, old.d_l, old.d_close)
    assert new.d_close == PARTNER_D_G and new.planner_c_t is None
    folder, mean = weights_path("avoid-partner-min"), weights_path("avoid-partner-ensemble")
    doc = json.loads((folder / ENSEMBLE_META).read_text())
    assert doc["combine"] == "min" and doc["members"] == ["m0", "m1", "m2", "m3"]
    for m in doc["members"]:
        for f in ("model.json", "model.safetensors"):
            assert (folder / m / f).read_bytes() == (mean / m / f).read_bytes()
    net, meta = load_checkpoint(folder, expect_kind="avoid")
    assert net.combine == "min" and meta["ensemble"]["combine"] == "min"


@pytest.mark.parametrize("backend", ["numpy", "onnxruntime"])
def test_daac_export_of_partner_min_answers_by_the_minimum(tmp_path: Path, backend: str) -> None:
    from daac.cli import main

    assert main(["export", "--out", str(tmp_path / "nav"), "--setup", "partner-min"]) == 0
    doc = json.loads((tmp_path / "nav" / "navigator.json").read_text())
    assert doc["networks"]["avoid"]["combine"] == "min"
    nav = Navigator.load(tmp_path / "nav", backend=backend)
    assert nav.summary().startswith(f"daac, {backend}, avoid: min of 4 networks")
