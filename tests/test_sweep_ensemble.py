"""`daac ensemble --sweep DIR`: a sweep's done trials as one ensemble (no Ray needed).

The sweep folders here are made by the sweep's own trial code (`run_and_record`) on
run folders that already hold a model (copies of the shipped ensemble's members), which
a sweep takes as finished and does not retrain: sweep.json is the real one.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from daac.agents.ensemble import ENSEMBLE_META
from daac.agents.pretrained import weights_path
from daac.cli import main
from daac.sweep.records import STATUS_FILE, run_and_record, write_reports
from daac.sweep.spec import SweepSpec, parse_spec
from daac.sweep.trial import run_dir_of

SHIPPED = weights_path("avoid-seek-ensemble")  # three avoid checkpoints, m0 m1 m2


def _sweep(
    out: Path, seeds: list[int], stopped: dict[int, str], grid: dict[str, Any] | None = None
) -> SweepSpec:
    """A finished sweep of ``avoid`` trials: seed s's network is shipped member s % 3, its
    result.json says ``stopped[s]``; a seed missing from ``stopped`` is not run (pending)."""
    doc: dict[str, Any] = {"skill": "avoid", "preset": "pqn_avoid_seek", "seeds": seeds}
    if grid:
        doc["grid"] = grid
    spec = parse_spec(doc, "s.yaml")
    for i, trial in enumerate(spec.trials()):
        seed = trial["seed"]
        if seed not in stopped:
            continue
        run = run_dir_of(out, trial["key"])
        run.mkdir(parents=True)
        shutil.copytree(SHIPPED / f"m{i % 3}", run / "model")
        (run / "result.json").write_text(json.dumps({"stopped_by": stopped[seed]}))
        run_and_record(spec, out, trial)
    write_reports(spec, out)
    return spec


def _members(ens: Path) -> list[bytes]:
    doc = json.loads((ens / ENSEMBLE_META).read_text())
    return [(ens / m / "model.safetensors").read_bytes() for m in doc["members"]]


def _error(capsys: pytest.CaptureFixture[str], args: list[str], *needles: str) -> None:
    capsys.readouterr()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("daac: error: "), err
    for needle in needles:
        assert needle in err, err


def test_a_sweeps_done_trials_make_the_ensemble(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Every done trial, in the sweep's order, is a member; the same ensemble as
    `daac ensemble` on the trials' model folders; pending trials are left out."""
    out = tmp_path / "sweep"
    _sweep(out, [0, 1, 2, 3], {0: "quality", 1: "max_env_steps", 2: "quality"})
    assert main(["ensemble", "--out", str(tmp_path / "e"), "--sweep", str(out)]) == 0
    printed = capsys.readouterr().out
    assert (
        "member: preset__seed0" in printed and "left out: preset__seed3: status pending" in printed
    )
    runs = [run_dir_of(out, f"preset__seed{s}") / "model" for s in (0, 1, 2)]
    assert main(["ensemble", "--out", str(tmp_path / "by-hand"), *map(str, runs)]) == 0
    assert _members(tmp_path / "e") == _members(tmp_path / "by-hand")
    assert _members(tmp_path / "e") == [(r / "model.safetensors").read_bytes() for r in runs]
    from daac.agents.checkpoint import load_checkpoint

    _, meta = load_checkpoint(tmp_path / "e", expect_kind="avoid")
    assert len(meta["ensemble"]["members"]) == 3

    # --passed: only the trials that stopped at their quality bar
    assert main(["ensemble", "--out", str(tmp_path / "p"), "--sweep", str(out), "--passed"]) == 0
    assert "preset__seed1: stopped by max_env_steps" in capsys.readouterr().out
    assert _members(tmp_path / "p") == [_members(tmp_path / "e")[i] for i in (0, 2)]


def test_min_success_and_labels(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sweep"
    spec = _sweep(out, [0, 1, 2], dict.fromkeys([0, 1, 2], "quality"), {"lr": [0.001, 0.002]})
    base = ["ensemble", "--out", str(tmp_path / "e"), "--sweep", str(out)]
    _error(
        capsys, base, "--label", "2 grid combinations", "learning_rate=0.001", "learning_rate=0.002"
    )
    _error(
        capsys,
        [*base, "--label", "learning_rate=0.0011"],
        "--label",
        "did you mean 'learning_rate=0.001'",
    )
    _error(
        capsys,
        [*base, "--label", "learning_rate=0.001", "--min-success", "0.5"],
        "evaluated no trial",
    )
    # each trial's eval summary as a sweep with an eval would have kept it
    rates = {0: 0.9, 1: 0.4, 2: 0.95}
    for trial in spec.trials():
        status = run_dir_of(out, trial["key"]) / STATUS_FILE
        doc = json.loads(status.read_text())
        doc["eval"] = {"success_rate": rates[trial["seed"]]}
        status.write_text(json.dumps(doc))
    write_reports(spec, out)
    assert main([*base, "--label", "learning_rate=0.002", "--min-success", "0.5"]) == 0
    assert "learning_rate=0.002__seed1: eval success 0.4 < 0.5" in capsys.readouterr().out
    assert len(_members(tmp_path / "e")) == 2
    _error(
        capsys,
        [
            *base[:2],
            str(tmp_path / "f"),
            *base[3:],
            "--label",
            "learning_rate=0.001",
            "--min-success",
            "0.92",
        ],
        "1 trial(s) of 'learning_rate=0.001' left",
        "learning_rate=0.001__seed0: eval success 0.9 < 0.92",
    )
    assert not (tmp_path / "f").exists()


def test_bad_sweep_invocations_are_one_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sweep"
    _sweep(out, [0, 1], {0: "quality", 1: "quality"})
    e = ["ensemble", "--out", str(tmp_path / "e")]
    _error(capsys, [*e, "--sweep", str(out), "--kind", "goal"], "--kind", "avoid networks")
    _error(capsys, [*e, "--sweep", str(out), "avoid-seek"], "members and --sweep")
    _error(capsys, [*e, "--sweep", str(tmp_path)], "sweep.json", "no sweep records")
    _error(capsys, [*e, "avoid-seek", "avoid-robust", "--passed"], "--sweep")
    _error(capsys, e, "members", "no member")
    assert not (tmp_path / "e").exists()


def test_a_malformed_sweep_json_is_one_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """sweep.json is user input to `daac ensemble --sweep`: each way it can be wrong is one
    line naming the file and the field (it was a TypeError or AttributeError traceback)."""
    out = tmp_path / "sweep"
    _sweep(out, [0, 1], {0: "quality", 1: "quality"})
    file = out / "sweep.json"
    good = json.loads(file.read_text())
    e = ["ensemble", "--out", str(tmp_path / "e"), "--sweep", str(out)]

    def broken(doc: Any, *needles: str) -> None:
        file.write_text(json.dumps(doc))
        _error(capsys, e, str(file), *needles)

    broken([good], "not a sweep's records", "a JSON object with a trials list")
    broken({**good, "trials": {"0": 1}}, "json: trials: ", "a trials list")
    broken({**good, "trials": [good["trials"][0], 7]}, "trials[1]", "a trial record")
    bad_train = {**good["trials"][0], "train": "quality"}
    broken({**good, "trials": [bad_train]}, "trials[0].train", "an object or null")
    broken({**good, "trials": []}, "the sweep has recorded no trials yet")
    broken({**good, "spec": [1]}, "spec.skill", "goal or avoid")
    rated = [{**t, "eval": {"success_rate": "high"}} for t in good["trials"]]
    file.write_text(json.dumps({**good, "trials": rated}))
    _error(capsys, [*e, "--min-success", "0.5"], "trials[0].eval.success_rate", "a number")
    file.write_text("{not json")
    _error(capsys, e, "not a sweep's records")
    assert not (tmp_path / "e").exists()
