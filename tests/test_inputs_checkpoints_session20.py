"""Files daac wrote and is handed back, tampered with as real life does (session 20).

Each case edits a copy of a shipped checkpoint (or an exported navigator folder)
and expects one DaacInputError naming the file, the field and what was expected.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import safetensors.numpy
import safetensors.torch
import torch

from daac.agents.checkpoint import MODEL_META, load_checkpoint
from daac.agents.pretrained import weights_path
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.setups import setup_named
from daac.runtime import Navigator
from test_inputs_cli import in_process, one_line_error


def _goal_copy(tmp_path: Path, edit: Callable[[dict[str, Any]], None] | None = None) -> Path:
    """A copy of the shipped goal checkpoint, its model.json changed by ``edit``."""
    dst = tmp_path / "goal"
    shutil.copytree(weights_path("goal"), dst)
    if edit is not None:
        meta = json.loads((dst / MODEL_META).read_text())
        edit(meta)
        (dst / MODEL_META).write_text(json.dumps(meta))
    return dst


# -- an action table that disagrees with the network's action count --------------------------


@pytest.mark.parametrize("rows", [3, 6])
def test_an_action_table_of_another_length_than_the_outputs_is_refused(
    tmp_path: Path, rows: int
) -> None:
    """3 rows for 5 outputs loaded: the network picks index 4, a motion the table lacks
    (`daac export` of two such checkpoints wrote a navigator folder that does not load)."""

    def edit(meta: dict[str, Any]) -> None:
        meta["actions"] = (meta["actions"] * 2)[:rows]

    d = _goal_copy(tmp_path, edit)
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(d)
    msg = str(e.value)
    assert msg.startswith(f"{d / MODEL_META}: actions: the action table has {rows} rows"), msg
    assert "network.num_actions is 5" in msg and "(expected one [v, w] pair" in msg


def test_the_count_is_named_before_the_envs_table(tmp_path: Path) -> None:
    """With the env's table given, the damaged file is named, not 'differs from the env's'."""
    d = _goal_copy(tmp_path, lambda m: m.__setitem__("actions", m["actions"][:3]))
    with pytest.raises(DaacInputError, match=r"action table has 3 rows"):
        load_checkpoint(d, expect_actions=json.loads((d / MODEL_META).read_text())["actions"])


def test_every_shipped_checkpoint_still_loads() -> None:
    root = weights_path("goal").parent
    for meta in sorted(root.glob("*/model.json")):
        load_checkpoint(meta.parent)


# -- JSON that json.loads itself chokes on: model.json, navigator.json, state.json, ... ------

DEEP = '"x": ' + "[" * 100_000 + "]" * 100_000
HUGE = '"x": 1' + "0" * 5000


def _appended(path: Path, member: str) -> None:
    """``path``'s JSON object with one more member (raw text: json.dumps could not write it)."""
    text = path.read_text().rstrip()
    assert text.endswith("}")
    path.write_text(text[:-1] + ", " + member + "}")


@pytest.mark.parametrize(
    ("member", "needle"),
    [
        (DEEP, "JSON nested too deeply to read"),  # was RecursionError
        (HUGE, "invalid JSON: Exceeds the limit (4300 digits)"),  # was ValueError
        ('"format_version": 2', "invalid JSON: duplicate key 'format_version'"),  # 2 won
    ],
    ids=["deep", "huge-int", "duplicate"],
)
def test_json_the_parser_refuses_is_one_error_in_model_json(
    tmp_path: Path, member: str, needle: str
) -> None:
    d = _goal_copy(tmp_path)
    _appended(d / MODEL_META, member)
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(d)
    assert str(e.value).startswith(f"{d / MODEL_META}: {needle}"), str(e.value)
    assert "set_int_max_str_digits" not in str(e.value)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh `daac export` folder (paper setup)."""
    out = tmp_path_factory.mktemp("nav") / "nav"
    export_navigator(out, setup_named("paper"))
    return out


@pytest.mark.parametrize(
    ("member", "needle"),
    [(DEEP, "JSON nested too deeply"), (HUGE, "Exceeds the limit"), ('"format": "x"', "duplicate")],
    ids=["deep", "huge-int", "duplicate"],
)
def test_json_the_parser_refuses_is_one_error_in_navigator_json(
    folder: Path, tmp_path: Path, member: str, needle: str
) -> None:
    """Navigator.load read navigator.json with its own json.loads: RecursionError, ValueError."""
    d = tmp_path / "nav"
    shutil.copytree(folder, d)
    _appended(d / "navigator.json", member)
    with pytest.raises(DaacInputError) as e:
        Navigator.load(d, backend="numpy")
    assert str(e.value).startswith(f"{d / 'navigator.json'}: "), str(e.value)
    assert needle in str(e.value)


def test_a_navigator_json_that_is_a_folder_is_one_error(folder: Path, tmp_path: Path) -> None:
    d = tmp_path / "nav"
    shutil.copytree(folder, d)
    (d / "navigator.json").unlink()
    (d / "navigator.json").mkdir()
    with pytest.raises(DaacInputError, match=r"navigator\.json: cannot read navigator\.json"):
        Navigator.load(d, backend="numpy")


# -- training state (`daac train --resume`): the tensors file, re-saved with its checksum ----

DQN = ("--preset", "fast_goal", "--episodes", "3")
PQN = (
    *("--set", "max_env_steps=512", "--set", "eval_every=512", "--set", "num_envs=8"),
    *("--set", "rollout_steps=8", "--set", "eval_episodes=8"),
)
TRAINERS = {"dqn": DQN, "pqn": PQN}
MORE = {"dqn": ("--episodes", "4"), "pqn": ("--set", "max_env_steps=1024")}


def _resume(
    capsys: pytest.CaptureFixture[str], run: Path, trainer: str
) -> subprocess.CompletedProcess[str]:
    """``daac train goal --resume`` of ``run`` with ``trainer``'s tiny preset, in process."""
    args = ("train", "goal", *TRAINERS[trainer], "--run-dir", str(run), "--resume")
    return in_process(capsys, *args, *MORE[trainer], "--quiet", "--no-plot")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One finished goal run per trainer (its state/ is the resume point)."""
    from daac.cli import main

    base = tmp_path_factory.mktemp("runs")
    for name, args in TRAINERS.items():
        rc = main(["train", "goal", *args, "--run-dir", str(base / name), "--quiet", "--no-plot"])
        assert rc == 0
    return {name: base / name for name in TRAINERS}


def _retensored(
    run: Path, dst: Path, edit: Callable[[dict[str, torch.Tensor]], dict[str, torch.Tensor]]
) -> Path:
    """A copy of ``run`` whose state tensors are ``edit``-ed and saved with a fresh sha256
    (what a tool that rewrites the file does): only the contents are wrong."""
    shutil.copytree(run, dst)
    meta_file = dst / "state" / "state.json"
    meta = json.loads(meta_file.read_text())
    file = dst / "state" / meta["tensors"]["file"]
    raw = safetensors.torch.save(edit(safetensors.torch.load(file.read_bytes())))
    file.write_bytes(raw)
    meta["tensors"]["sha256"] = hashlib.sha256(raw).hexdigest()
    meta_file.write_text(json.dumps(meta))
    return dst


def _cast(prefix: str, dtype: torch.dtype) -> Callable[[dict], dict]:
    return lambda t: {k: v.to(dtype) if k.startswith(prefix) else v for k, v in t.items()}


def _drop(name: str) -> Callable[[dict], dict]:
    return lambda t: {k: v for k, v in t.items() if not k.startswith(name)}


def _cut(name: str) -> Callable[[dict], dict]:
    return lambda t: {k: v[:1] if k == name else v for k, v in t.items()}


STATE_CASES = [  # (trainer, edit, needle): before, each resumed or was torch's words
    ("dqn", _cast("model.", torch.int64), "tensor 'model.obs_offset' has dtype torch.int64"),
    ("pqn", _cast("model.", torch.int64), "tensor 'model.obs_offset' has dtype torch.int64"),
    ("dqn", _drop("model.value.0.weight"), "tensor 'model.value.0.weight' is missing"),
    ("dqn", _cut("target.value.0.bias"), "tensor 'target.value.0.bias' has shape (1)"),
    ("dqn", _drop("optim.3."), "tensor 'optim.3.exp_avg' is missing"),
    ("dqn", _cast("optim.9.exp_avg", torch.int64), "'optim.9.exp_avg' has dtype torch.int64"),
]


@pytest.mark.parametrize("trainer", TRAINERS)
def test_an_adam_moment_of_another_shape_is_one_error_not_a_crash(
    tmp_path: Path, runs: dict[str, Path], trainer: str
) -> None:
    """optim.9.exp_avg cut to (1,) from (64,): the PQN resume died of SIGSEGV (exit 139)."""
    run = _retensored(runs[trainer], tmp_path / "run", _cut("optim.9.exp_avg"))
    args = ["train", "goal", *TRAINERS[trainer], "--run-dir", str(run), "--resume"]
    res = subprocess.run(
        [sys.executable, "-m", "daac.cli", *args, *MORE[trainer], "--quiet", "--no-plot"],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    one_line_error(res, "tensor 'optim.9.exp_avg' has shape (1) but its parameter needs (64)")


def test_what_the_trainers_write_still_resumes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, runs: dict[str, Path]
) -> None:
    for trainer, run in runs.items():
        dst = tmp_path / trainer
        shutil.copytree(run, dst)
        res = _resume(capsys, dst, trainer)
        assert res.returncode == 0, res.stderr


# -- training state: the arrays file (replay, n-step windows), re-saved with its checksum ---


def _rearrayed(
    run: Path, dst: Path, edit: Callable[[dict[str, np.ndarray]], dict[str, np.ndarray]]
) -> Path:
    """A copy of ``run`` whose state arrays are ``edit``-ed and saved with a fresh sha256."""
    shutil.copytree(run, dst)
    meta_file = dst / "state" / "state.json"
    meta = json.loads(meta_file.read_text())
    file = dst / "state" / meta["arrays"]["file"]
    raw = safetensors.numpy.save(edit(safetensors.numpy.load(file.read_bytes())))
    file.write_bytes(raw)
    meta["arrays"]["sha256"] = hashlib.sha256(raw).hexdigest()
    meta_file.write_text(json.dumps(meta))
    return dst


def _set(name: str, fn: Callable[[np.ndarray], np.ndarray]) -> Callable[[dict], dict]:
    return lambda a: {**a, name: fn(a[name])}


ARRAY_CASES = [  # (trainer, edit, needle): before, numpy's words, a traceback or resumed
    ("dqn", _set("replay.obs", lambda v: v[:100]), "'replay.obs' has shape (100, 2), expected"),
    ("dqn", _set("replay.obs", lambda v: v.astype(np.int64)), "'replay.obs' has dtype int64"),
    ("dqn", _set("replay.actions", lambda v: v + 0.5), "'replay.actions' has dtype float64"),
    ("dqn", _set("replay.actions", lambda v: v + 7), "'replay.actions' holds action 11"),
    ("dqn", _set("nstep.rewards", lambda v: v * np.nan), "'nstep.rewards' holds NaN"),
    ("pqn", _set("recent", lambda v: np.zeros((2, 2))), "array 'recent' is not the 1-d float"),
]


NOT_FIT = "state.json: training state does not fit this run: "
STATE_FILE_CASES = [(t, "tensors", e, (n,)) for t, e, n in STATE_CASES] + [
    (t, "arrays", e, (NOT_FIT, n)) for t, e, n in ARRAY_CASES
]


@pytest.mark.parametrize(("trainer", "file", "edit", "needles"), STATE_FILE_CASES)
def test_a_state_tensor_or_array_of_the_wrong_kind_is_one_error(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    runs: dict[str, Path],
    trainer: str,
    file: str,
    edit: Callable[[dict], dict],
    needles: tuple[str, ...],
) -> None:
    """The tensors file's errors name it; the arrays file's say the state does not fit."""
    copy = _retensored if file == "tensors" else _rearrayed
    run = copy(runs[trainer], tmp_path / "run", edit)
    line = one_line_error(_resume(capsys, run, trainer), *needles)
    if file == "tensors":
        assert f"{run / 'state' / 'tensors-'}" in line


# -- format_version of another type: true and 1.0 compare equal to 1 in Python -------------


@pytest.mark.parametrize("version", [True, 1.0])
def test_a_model_json_format_version_of_another_type_is_refused(
    tmp_path: Path, version: object
) -> None:
    d = _goal_copy(tmp_path, lambda m: m.__setitem__("format_version", version))
    with pytest.raises(DaacInputError) as e:
        load_checkpoint(d)
    got = json.dumps(version).replace("true", "True")
    assert str(e.value) == (
        f"{d / MODEL_META}: format_version: unsupported format_version {got} (expected 1)"
    )


@pytest.mark.parametrize(
    ("version", "needle"), [(True, "True"), (2, "2 (written by a newer daac)")]
)
def test_a_state_json_format_version_of_another_type_or_newer_is_refused(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    runs: dict[str, Path],
    version: object,
    needle: str,
) -> None:
    run = tmp_path / "run"
    shutil.copytree(runs["dqn"], run)
    meta_file = run / "state" / "state.json"
    meta = json.loads(meta_file.read_text())
    meta["format_version"] = version
    meta_file.write_text(json.dumps(meta))
    res = _resume(capsys, run, "dqn")
    one_line_error(res, f"state.json: format_version: unsupported format_version {needle}")


def _without(name: str) -> Callable[[dict], dict]:
    return lambda a: {k: v for k, v in a.items() if k != name}


@pytest.mark.parametrize(
    ("file", "edit", "needle"),
    [
        ("arrays", _without("ep_return"), "array 'ep_return' is missing"),  # was a KeyError
        ("arrays", _without("action_log"), "array 'action_log' is missing"),
        ("arrays", _without("obs"), "array 'obs' is missing"),
        (
            "arrays",
            _set("ep_return", lambda v: v[:3]),
            "'ep_return' has shape (3,), expected (16,)",
        ),
        ("tensors", _drop("rng.torch"), "tensor 'rng.torch' is missing"),
        ("tensors", _cast("rng.torch", torch.float32), "tensor 'rng.torch': RNG state must be"),
    ],
    ids=["ep_return", "action_log", "obs", "ep_return-short", "rng-missing", "rng-float"],
)
def test_the_dqn_runs_own_arrays_and_torch_rng_state_are_checked_too(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    runs: dict[str, Path],
    file: str,
    edit: Callable[[dict], dict],
    needle: str,
) -> None:
    """Read outside the checked restore: a KeyError, numpy's broadcast traceback or a
    TypeError from torch."""
    copy = _retensored if file == "tensors" else _rearrayed
    run = copy(runs["dqn"], tmp_path / "run", edit)
    one_line_error(_resume(capsys, run, "dqn"), NOT_FIT, needle)


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (_drop("rng.torch"), "tensor 'rng.torch' is missing"),
        (_cast("rng.torch", torch.float32), "tensor 'rng.torch': RNG state must be"),
    ],
    ids=["rng-missing", "rng-float"],
)
def test_the_pqn_runs_torch_rng_state_is_checked_as_the_dqns(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    runs: dict[str, Path],
    edit: Callable[[dict], dict],
    needle: str,
) -> None:
    """PQN restores through the DQN's LoadedState.restore, so its RNG state gets the same
    one error."""
    run = _retensored(runs["pqn"], tmp_path / "run", edit)
    one_line_error(_resume(capsys, run, "pqn"), NOT_FIT, needle)


# -- Navigator.load: weights arrays that are not weights ----------------------------------


def _rearrayed_nav(folder: Path, dst: Path, net: str, edit: Callable[[np.ndarray], Any]) -> Path:
    """A copy of ``folder`` whose ``net`` arrays are ``edit``-ed, with a fresh sha256."""
    shutil.copytree(folder, dst)
    meta = json.loads((dst / "navigator.json").read_text())
    file = dst / meta["networks"][net]["file"]
    arrays = safetensors.numpy.load(file.read_bytes())
    raw = safetensors.numpy.save({k: edit(v) for k, v in arrays.items()})
    file.write_bytes(raw)
    meta["networks"][net]["sha256"] = hashlib.sha256(raw).hexdigest()
    (dst / "navigator.json").write_text(json.dumps(meta))
    return dst


@pytest.mark.parametrize(
    ("net", "edit", "needle"),
    [
        ("goal", lambda v: v.astype(np.int64), "has dtype int64 (expected float weights"),
        ("goal", lambda v: v.astype(bool), "has dtype bool (expected float weights"),
        ("avoid", lambda v: v.astype(np.int64), "has dtype int64 (expected float weights"),
        ("goal", lambda v: (v * 1e30).astype(np.float32), "(expected |w| <= 1e+06"),
    ],
    ids=["goal-int64", "goal-bool", "avoid-int64", "goal-1e30"],
)
def test_navigator_weights_of_another_kind_or_size_are_refused(
    folder: Path, tmp_path: Path, net: str, edit: Callable[[np.ndarray], Any], needle: str
) -> None:
    """Before, an int64 goal network loaded and decided (action 0 for every input)."""
    d = _rearrayed_nav(folder, tmp_path / "nav", net, edit)
    for backend in ("numpy", "onnxruntime"):
        with pytest.raises(DaacInputError) as e:
            Navigator.load(d, backend=backend)
        assert str(e.value).startswith(f"{d / (net + '.safetensors')}: array "), str(e.value)
        assert needle in str(e.value)


@pytest.mark.parametrize("dtype", [np.float16, np.float64])
def test_navigator_weights_in_float16_or_float64_still_load(
    folder: Path, tmp_path: Path, dtype: type
) -> None:
    d = _rearrayed_nav(folder, tmp_path / "nav", "goal", lambda v: v.astype(dtype))
    Navigator.load(d, backend="numpy")


# -- model.json input.scan: the trained lidar must be one a robot can have ----------------


@pytest.mark.parametrize(
    ("key", "value", "field", "expected"),
    [
        ("fov", -1.0, "input.scan.fov", "in (0, 2*pi] rad"),  # was lidar.fov: got -1.0
        ("fov", 100.0, "input.scan.fov", "in (0, 2*pi] rad"),
        ("range_min", 50.0, "input.scan", "0 <= range_min < range_max"),  # was lidar.range
        ("range_max", 0.0, "input.scan.range_max", "> 0 m"),
        ("beams", 107.5, "input.scan.beams", "a whole number 1..4096"),  # exported as 107
        ("noise_std", -0.1, "input.scan.noise_std", ">= 0 m"),
    ],
)
def test_a_trained_scan_no_lidar_has_is_one_error_naming_model_json(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    key: str,
    value: float,
    field: str,
    expected: str,
) -> None:
    d = tmp_path / "avoid"
    shutil.copytree(weights_path("avoid"), d)
    meta = json.loads((d / MODEL_META).read_text())
    meta["input"]["scan"][key] = value
    (d / MODEL_META).write_text(json.dumps(meta))
    args = ("export", "--out", str(tmp_path / "nav"), "--setup", "paper", "--avoid-weights")
    res = in_process(capsys, *args, str(d))
    line = one_line_error(res, f"{d / MODEL_META}: {field}: ", f"(expected {expected}")
    assert not (tmp_path / "nav").exists(), line
