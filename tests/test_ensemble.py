"""Ensembles of networks (daac.agents.ensemble): the mean of the members, loaded like any
checkpoint, refused with one error naming the file and the field when malformed."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import torch

from daac.agents.checkpoint import load_checkpoint
from daac.agents.ensemble import ENSEMBLE_META
from daac.agents.ensemble_write import write_ensemble
from daac.agents.pretrained import weights_path
from daac.errors import DaacInputError
from daac.eval.factory import make_policy
from daac.eval.runner import run_episodes
from daac.sim.action_sets import TABLE1

A, B = weights_path("avoid-seek"), weights_path("avoid-robust")  # same input and actions
TABLE1_LISTS = [list(a) for a in TABLE1]


@pytest.fixture
def ens(tmp_path: Path) -> Path:
    return write_ensemble(tmp_path / "ens", [A, B], "avoid")


def test_mean_of_members(ens: Path) -> None:
    net, meta = load_checkpoint(ens, expect_kind="avoid")
    a, _ = load_checkpoint(A)
    b, _ = load_checkpoint(B)
    x = torch.rand(16, 108) * 2.0
    q, v = net.q_and_v(x)
    qa, va = a.q_and_v(x)
    qb, vb = b.q_and_v(x)
    assert torch.allclose(q, (qa + qb) / 2) and torch.allclose(v, (va + vb) / 2)
    # eq. (8) again: Q - V is the mean centred advantage, so it averages to zero over actions
    assert torch.allclose((q - v[:, None]).mean(1), torch.zeros(16), atol=1e-5)
    assert meta["ensemble"]["members"] == ["m0", "m1"]
    assert meta["weights"]["sha256"] not in meta["ensemble"]["sha256"]  # its own id
    assert meta["input"] == load_checkpoint(A)[1]["input"]


def test_composed_policy_runs_on_an_ensemble(ens: Path) -> None:
    """--avoid-weights takes an ensemble folder; it drives differently from either member."""
    runs = {
        w: run_episodes(
            "cluttered", make_policy("daac", avoid_weights=w), episodes=6, seed=5, record=True
        )
        for w in (str(ens), str(A), str(B))
    }
    paths = {w: [r.trace.pose.tobytes() for r in rs] for w, rs in runs.items()}
    assert paths[str(ens)] != paths[str(A)] and paths[str(ens)] != paths[str(B)]
    again = run_episodes("cluttered", make_policy("daac", avoid_weights=str(ens)), episodes=6,
                         seed=5, record=True)  # fmt: skip
    assert [r.trace.pose.tobytes() for r in again] == paths[str(ens)]


def _edit(ens: Path, **changes: object) -> None:
    doc = json.loads((ens / ENSEMBLE_META).read_text())
    doc.update(changes)
    (ens / ENSEMBLE_META).write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("changes", "needles"),
    [
        ({"memebrs": ["m0"]}, ("memebrs", "did you mean 'members'")),
        ({"format_version": 2}, ("format_version", "expected 1")),
        ({"combine": "max"}, ("combine", "mean")),
        ({"members": []}, ("members",)),
        ({"members": ["m0", "nope"]}, ("'nope' is not a folder",)),
        ({"kind": "goal"}, ("'goal' ensemble", "kind")),
        ({"format_version": True}, ("format_version",)),
        ({"members": ["m0", "m0"]}, ("'m0' is listed twice",)),
        ({"members": ["m0", "../m1"]}, ("'../m1' is not a folder inside",)),
        ({"members": ["m0", "/tmp"]}, ("'/tmp' is not a folder inside",)),
        ({"members": ["m0", "."]}, ("'.' is an ensemble itself",)),  # no recursion
    ],
)
def test_bad_ensemble_json(ens: Path, changes: dict[str, object], needles: tuple[str, ...]) -> None:
    _edit(ens, **changes)
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(ens, expect_kind="avoid")
    text = str(e.value)
    assert ENSEMBLE_META in text
    for n in needles:
        assert n in text, text


def test_a_misspelt_kind_is_the_ensemble_files_error_not_a_members(ens: Path) -> None:
    """Before: each member was loaded as an 'avoidd' network, and the error blamed
    m0/model.json ("this is a 'avoid' checkpoint (expected avoidd)")."""
    _edit(ens, kind="avoidd")
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(ens)
    text = str(e.value)
    assert f"{ENSEMBLE_META}: kind: unknown network kind 'avoidd'" in text, text
    assert "did you mean 'avoid'?" in text and Path(str(e.value.file)).name == ENSEMBLE_META, text


def test_bad_member_named(ens: Path) -> None:
    """A member of another action table, or with broken weights: the error names that member."""
    shutil.rmtree(ens / "m1")
    shutil.copytree(weights_path("avoid-spin"), ens / "m1")
    with pytest.raises(DaacInputError, match=r"m1/model\.json: actions"):
        load_checkpoint(ens)
    shutil.rmtree(ens / "m1")
    shutil.copytree(A, ens / "m1")
    raw = bytearray((ens / "m1" / "model.safetensors").read_bytes())
    raw[-8:] = b"\x00" * 8
    (ens / "m1" / "model.safetensors").write_bytes(bytes(raw))
    with pytest.raises(DaacInputError, match=r"m1/model\.safetensors"):
        load_checkpoint(ens)


def _set_actions(member: Path, actions: object) -> None:
    meta_file = member / "model.json"
    doc = json.loads(meta_file.read_text())
    doc["actions"] = actions
    meta_file.write_text(json.dumps(doc))


@pytest.mark.parametrize("null_member", ["m0", "m1"])
def test_a_member_recording_no_table_drives_table_1(ens: Path, null_member: str) -> None:
    """``actions`` null (a checkpoint of before tables were recorded) is the env's default,
    Table 1: one with it and one with Table 1 written out drive one table, either way round."""
    assert json.loads((ens / "m0" / "model.json").read_text())["actions"] == TABLE1_LISTS
    _set_actions(ens / null_member, None)
    net, _ = load_checkpoint(ens, expect_kind="avoid")
    assert net.num_actions == 5
    load_checkpoint(ens, expect_actions=np.array(TABLE1))  # each member against the env


@pytest.mark.parametrize(
    ("m0", "m1", "own", "first"),
    [
        (None, "other", "[(0.4, 0), (0.2, 0.2), (0.2, -0.2), (0.1, 0.3), (0.1, -0.25)]",
         "[(0.4, 0), (0.2, 0.2), (0.2, -0.2), (0.1, 0.3), (0.1, -0.3)]"),
        ("other", None, "[(0.4, 0), (0.2, 0.2), (0.2, -0.2), (0.1, 0.3), (0.1, -0.3)]",
         "[(0.4, 0), (0.2, 0.2), (0.2, -0.2), (0.1, 0.3), (0.1, -0.25)]"),
    ],
    ids=["null-then-other", "other-then-null"],
)  # fmt: skip
def test_members_of_different_tables_are_one_error_naming_both(
    ens: Path, m0: str | None, m1: str | None, own: str, first: str
) -> None:
    """A table that is not Table 1 against one that records none (Table 1) is still refused:
    one error, on the second member's file, with both tables."""
    other = [list(a) for a in TABLE1[:4]] + [[0.1, -0.25]]
    _set_actions(ens / "m0", other if m0 == "other" else None)
    _set_actions(ens / "m1", other if m1 == "other" else None)
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(ens)
    text = str(e.value)
    assert "m1/model.json: actions" in text and "first member's (m0)" in text, text
    assert f"action table {own} differs from the first member's (m0) {first}" in text, text


def test_members_may_differ_in_their_reward_constants(ens: Path) -> None:
    """A newer trainer records more task constants (motion_weight); the input read is the same."""
    meta_file = ens / "m1" / "model.json"
    doc = json.loads(meta_file.read_text())
    doc["input"]["task"]["motion_weight"] = 1.0
    meta_file.write_text(json.dumps(doc))
    load_checkpoint(ens)
    doc["input"]["scan"]["beams"] = 54
    meta_file.write_text(json.dumps(doc))
    with pytest.raises(DaacInputError, match=r"m1/model\.json: input"):
        load_checkpoint(ens)


def test_an_ensemble_of_ensembles_is_refused(ens: Path) -> None:
    write_ensemble(ens / "inner", [A, B], "avoid")
    _edit(ens, members=["m0", "inner"])
    with pytest.raises(DaacInputError, match="'inner' is an ensemble itself"):
        load_checkpoint(ens)


def test_a_scan_of_the_wrong_width_is_one_clear_error(ens: Path) -> None:
    """As for a single network: the composer reads the ensemble's input width."""
    policy = make_policy("daac", avoid_weights=str(ens))
    with pytest.raises(DaacInputError, match=r"shape \(N, 108\)"):
        policy.composer.decide(np.ones((2, 54)), np.ones((2, 2)))


def test_write_refuses_an_existing_folder(ens: Path) -> None:
    with pytest.raises(DaacInputError, match="already exists"):
        write_ensemble(ens, [A, B], "avoid")


def test_cli(tmp_path: Path) -> None:
    from test_inputs_cli import DAAC, one_line_error

    def run(*a: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([*DAAC, *a], capture_output=True, text=True, cwd=tmp_path)

    ok = run("ensemble", "--out", "e", "avoid-seek", "avoid-robust")
    assert ok.returncode == 0 and (tmp_path / "e" / ENSEMBLE_META).is_file(), ok.stderr
    one_line_error(run("ensemble", "--out", "f", "avoid-seek"), "members", "two or more")
    one_line_error(run("ensemble", "--out", "g", "avoid-seek", "goal"), "members", "goal network")
    spin = run("ensemble", "--out", "h", "avoid-seek", "avoid-spin")
    one_line_error(spin, "avoid-spin/model.json", "actions")  # the user's folder, not a copy
    assert not (tmp_path / "h").exists()  # a refused ensemble leaves nothing behind
    twice = run("ensemble", "--out", "i", "avoid-seek", "avoid-seek")
    one_line_error(twice, "weights.sha256", "the same weights as")
    nested = run("ensemble", "--out", "j", "avoid-seek", "avoid-seek-ensemble")
    one_line_error(nested, "avoid-seek-ensemble", "is an ensemble (ensemble.json)")
    other_scan = run("ensemble", "--out", "k", "avoid", "avoid-seek")  # a 4 m and a 2 m lidar
    one_line_error(other_scan, "avoid-seek/model.json: input.observation_space", "(avoid)")
    assert not any((tmp_path / n).exists() for n in "ijk")
    for ref in ("e", "e/ensemble.json"):
        args = ("--policy", "daac", "--avoid-weights", ref, "--episodes", "1")
        ev = run("eval", "open-corner", *args)
        assert ev.returncode == 0, ev.stderr
