"""Safe checkpoints: safetensors weights + JSON metadata, written atomically, loaded strictly.

A model checkpoint is a directory holding

* ``model.safetensors``: every parameter and buffer (including the input
  scaling ``obs_offset`` / ``obs_scale``), float32;
* ``model.json``: format version, kind, network spec, input spec, action
  table, training config, metrics and the SHA-256 of the weights file (so a
  half-replaced pair is detected); keys it does not know are ignored unless
  spelt like a known one (:data:`OPTIONAL_META_KEYS`).

Nothing is ever unpickled: no ``torch.load``, no ``pickle``. Every problem
found on loading raises one :class:`daac.errors.DaacInputError` naming the
file and the problem.

Training-state checkpoints (for resume) use the same primitives; see
:func:`save_training_state`.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import safetensors.numpy
import safetensors.torch
import torch

from daac._io import atomic_write_bytes as atomic_write_bytes
from daac._io import atomic_write_json as atomic_write_json
from daac._io import read_input_bytes as _read_bytes
from daac._io import read_json as read_json
from daac._json_safe import json_safe
from daac.agents.action_table import check_action_table
from daac.agents.ensemble import ENSEMBLE_META, combine_members, member_paths
from daac.agents.network_fit import check_env_id
from daac.agents.networks import DuelingNet, build_network
from daac.errors import DaacInputError, reject_misspelt_keys
from daac.runtime.inputs import MAX_ABS_WEIGHT as MAX_ABS_WEIGHT

FORMAT_VERSION = 1
MODEL_WEIGHTS = "model.safetensors"
MODEL_META = "model.json"
REQUIRED_META_KEYS: tuple[str, ...] = (
    "format_version",
    "kind",
    "network",
    "weights",
    "input",
    "actions",
    "config",
    "metrics",
)
OPTIONAL_META_KEYS: tuple[str, ...] = ("versions", "git_commit")  # what training adds
"""Other top-level keys are ignored (``save_checkpoint`` stores a caller's extra ones), but
one spelt like an absent known key is refused: ``metircs`` must not pass for ``metrics``."""
STATE_META = "state.json"
STATE_FORMAT_VERSION = 1


# -- atomic writes: daac._io (re-exported here for the trainer) ---------------------------


def sha256_bytes(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


# -- reading helpers -------------------------------------------------------------------------


def _parse_safetensors_torch(raw: bytes, path: Path) -> dict[str, torch.Tensor]:
    try:
        return safetensors.torch.load(raw)
    except Exception as exc:  # safetensors raises SafetensorError and others
        raise DaacInputError(f"not a valid safetensors file: {exc}", file=path) from None


def _parse_safetensors_numpy(raw: bytes, path: Path) -> dict[str, np.ndarray]:
    try:
        return safetensors.numpy.load(raw)
    except Exception as exc:
        raise DaacInputError(f"not a valid safetensors file: {exc}", file=path) from None


def _shape(t: torch.Tensor | tuple[int, ...]) -> str:
    dims = tuple(t.shape) if isinstance(t, torch.Tensor) else tuple(t)
    return "(" + ", ".join(str(d) for d in dims) + ")"


def _check_tensor(
    name: str, got: torch.Tensor, shape: tuple[int, ...], dtype: torch.dtype, file: Path, whose: str
) -> None:
    """One DaacInputError naming ``file`` and tensor ``name`` unless ``got`` has ``shape`` (as
    ``whose`` needs it: " but its parameter"), ``dtype`` and, if floating, only finite values;
    shared by the model checkpoint and the optimizer state."""
    if tuple(got.shape) != shape:
        raise DaacInputError(
            f"tensor {name!r} has shape {_shape(got)}{whose} needs {_shape(shape)}",
            file=file,
        )
    if got.dtype != dtype:
        raise DaacInputError(
            f"tensor {name!r} has dtype {got.dtype}", file=file, expected=str(dtype)
        )
    if got.is_floating_point() and not bool(torch.isfinite(got).all()):
        raise DaacInputError(f"tensor {name!r} holds NaN or infinite values", file=file)


def check_tensors(
    expected: Mapping[str, torch.Tensor], found: Mapping[str, torch.Tensor], path: Path
) -> None:
    """Names, shapes, dtypes, finiteness and size (:data:`MAX_ABS_WEIGHT`) of ``found``.

    Raises:
        DaacInputError: naming ``path``, the tensor and both shapes on a mismatch.
    """
    missing = [k for k in expected if k not in found]
    extra = [k for k in found if k not in expected]
    if missing:
        raise DaacInputError(
            f"tensor {missing[0]!r} is missing"
            + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""),
            file=path,
            expected=f"the tensors of the network spec: {', '.join(expected)}",
        )
    if extra:
        raise DaacInputError(
            f"unexpected tensor {extra[0]!r}"
            + (f" (and {len(extra) - 1} more)" if len(extra) > 1 else ""),
            file=path,
            expected=f"only the tensors of the network spec: {', '.join(expected)}",
        )
    for name, want in expected.items():
        got = found[name]
        _check_tensor(
            name, got, tuple(want.shape), want.dtype, path, " in the file but the network spec"
        )
        if got.is_floating_point() and bool((got.abs() > MAX_ABS_WEIGHT).any()):
            raise DaacInputError(
                f"tensor {name!r} holds a value of size {float(got.abs().max()):g}",
                file=path,
                expected=f"|w| <= {MAX_ABS_WEIGHT:g}; trained weights are O(1)",
            )


# -- model checkpoints -----------------------------------------------------------------------


def model_tensors(model: torch.nn.Module) -> dict[str, torch.Tensor]:
    """Parameters and persistent buffers as detached, contiguous CPU tensors."""
    return {k: v.detach().cpu().contiguous().clone() for k, v in model.state_dict().items()}


def save_checkpoint(
    path_dir: str | Path, model: DuelingNet, meta: Mapping[str, Any] | None = None
) -> Path:
    """Write ``model.safetensors`` then ``model.json`` into ``path_dir``, each atomically.

    ``meta`` may carry ``input`` (beams, fov, range clip, scaling, ...),
    ``actions`` (the (v, w) table), ``config`` and ``metrics``; missing ones are
    stored as null. ``format_version``, ``kind``, ``network`` and ``weights``
    are filled in from the model. Returns the directory.
    """
    path_dir = Path(path_dir)
    path_dir.mkdir(parents=True, exist_ok=True)
    raw = safetensors.torch.save(model_tensors(model), metadata={"format": "pt"})
    atomic_write_bytes(path_dir / MODEL_WEIGHTS, raw)
    doc: dict[str, Any] = {
        "format_version": FORMAT_VERSION,
        "kind": model.kind,
        "network": model.spec,
        "weights": {"file": MODEL_WEIGHTS, "sha256": sha256_bytes(raw)},
    }
    user = dict(meta or {})
    for key in ("input", "actions", "config", "metrics"):
        doc[key] = json_safe(user.pop(key, None))
    for key in ("format_version", "kind", "network", "weights"):
        user.pop(key, None)
    doc.update(json_safe(user))
    atomic_write_json(path_dir / MODEL_META, doc)
    return path_dir


def _resolve_checkpoint_dir(path: str | Path) -> Path:
    p = Path(path)
    if p.is_dir():
        return p
    if p.name in (MODEL_META, MODEL_WEIGHTS) or p.suffix in (".json", ".safetensors"):
        if not p.parent.is_dir():
            raise DaacInputError("no such checkpoint directory", file=p.parent)
        return p.parent
    raise DaacInputError(
        "no such checkpoint directory or file",
        file=p,
        expected=f"a directory holding {MODEL_META} and {MODEL_WEIGHTS}",
    )


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value)


def _check_input_and_actions(meta: Mapping[str, Any], spec: Mapping[str, Any], path: Path) -> None:
    """``input`` is an object (or null) whose ``env_id`` is one the network reads and whose
    scan fields are numbers; ``actions`` is null or one finite (v, w) pair per output
    (as many as ``network.num_actions``)."""
    inp = meta.get("input")
    if inp is not None and not isinstance(inp, Mapping):
        raise DaacInputError(f"got {inp!r}", file=path, field="input", expected="an object or null")
    check_env_id((inp or {}).get("env_id"), spec.get("kind"), path)
    scan = (inp or {}).get("scan")
    if scan is not None:
        if not isinstance(scan, Mapping):
            raise DaacInputError("is not an object", file=path, field="input.scan")
        for key in ("beams", "fov", "range_min", "range_max", "range_clip", "noise_std"):
            value = scan.get(key)
            if value is not None and not _number(value):
                raise DaacInputError(
                    f"got {value!r}", file=path, field=f"input.scan.{key}", expected="a number"
                )
        _check_scan_ranges(scan, path)
    robot = (inp or {}).get("robot")
    if robot is not None:
        if not isinstance(robot, Mapping):
            raise DaacInputError("is not an object", file=path, field="input.robot")
        for key in ("radius", "dt"):
            value = robot.get(key)
            if value is not None and not (_number(value) and value > 0):
                raise DaacInputError(
                    f"got {value!r}", file=path, field=f"input.robot.{key}", expected="a number > 0"
                )
    actions = meta.get("actions")
    if actions is None:
        return
    # a robot's (v, w) table, or plain action indices for envs without one (CartPole)
    ok = isinstance(actions, list) and all(
        _number(a) or (isinstance(a, list) and len(a) == 2 and all(_number(x) for x in a))
        for a in actions
    )
    if not ok:
        raise DaacInputError(
            "is not a list of [v, w] pairs (or action numbers)",
            file=path,
            field="actions",
            expected="[[v, w], ...]",
        )
    count = spec.get("num_actions")
    if isinstance(count, int) and not isinstance(count, bool) and len(actions) != count:
        # the network picks an index < num_actions: a shorter table has no motion for the
        # last ones, a longer one rows the network never picks; both are a damaged pair
        raise DaacInputError(
            f"the action table has {len(actions)} rows but network.num_actions is {count}"
            " (and the weights output that many Q-values)",
            file=path,
            field="actions",
            expected=f"one [v, w] pair per network output: {count}",
        )


def _check_scan_ranges(scan: Mapping[str, Any], path: Path) -> None:
    """The lidar a network was trained on is one a robot can have: eval and export build
    the scenario's lidar from these numbers, whose own error (``lidar.fov: got -1.0``)
    named neither model.json nor the field, and a beam count of 107.5 exported as 107."""
    tau = 2 * math.pi
    checks = (
        ("beams", lambda v: float(v).is_integer() and 1 <= v <= 4096, "a whole number 1..4096"),
        ("fov", lambda v: 0 < v <= tau + 1e-9, "in (0, 2*pi] rad"),
        ("range_min", lambda v: v >= 0, ">= 0 m"),
        ("range_max", lambda v: v > 0, "> 0 m"),
        ("range_clip", lambda v: v > 0, "> 0 m"),
        ("noise_std", lambda v: v >= 0, ">= 0 m"),
    )
    for key, ok, expected in checks:
        value = scan.get(key)
        if value is not None and not ok(value):
            raise DaacInputError(
                f"got {value!r}", file=path, field=f"input.scan.{key}", expected=expected
            )
    lo, hi = scan.get("range_min"), scan.get("range_max")
    if lo is not None and hi is not None and not lo < hi:
        raise DaacInputError(
            f"range_min {lo!r} is not below range_max {hi!r}",
            file=path,
            field="input.scan",
            expected="0 <= range_min < range_max (metres)",
        )


def load_checkpoint(
    path_dir_or_file: str | Path,
    *,
    expect_kind: str | None = None,
    expect_actions: Any = None,
) -> tuple[DuelingNet, dict[str, Any]]:
    """Load and validate a model checkpoint; returns ``(model in eval mode, meta)``.

    ``path_dir_or_file`` is the checkpoint directory or either file in it; a
    directory holding ``ensemble.json`` loads as the mean of its members
    (:mod:`daac.agents.ensemble`), each member checked as below.
    ``expect_kind`` ("goal", "avoid", "nav", "mlp") rejects other kinds;
    ``expect_actions`` ((K, 2) (v, w) table of the env it will drive) rejects
    a checkpoint trained on another action table
    (:func:`daac.agents.action_table.check_action_table`).

    Raises:
        DaacInputError: naming the file and the problem (missing files, bad
            JSON, missing or misspelt keys, wrong format version or kind, unparsable
            safetensors, ``weights.file`` other than ``model.safetensors``,
            checksum mismatch, an ``actions`` table of another length than
            ``network.num_actions``, an ``input.scan`` no lidar has, tensor
            names/shapes/dtypes that do not match the spec, non-finite weights or
            |w| > MAX_ABS_WEIGHT).
    """
    d = _resolve_checkpoint_dir(path_dir_or_file)
    if (d / ENSEMBLE_META).is_file():  # several checkpoints answered as one
        file = d / ENSEMBLE_META
        kind, combine, paths = member_paths(read_json(file, what=f"ensemble {ENSEMBLE_META}"), file)
        if expect_kind is not None and kind != expect_kind:
            raise DaacInputError(
                f"this is a {kind!r} ensemble", file=file, field="kind", expected=expect_kind
            )
        loaded = [
            load_checkpoint(p, expect_kind=kind, expect_actions=expect_actions) for p in paths
        ]
        return combine_members(loaded, paths, file, combine)
    meta_path, weights_path = d / MODEL_META, d / MODEL_WEIGHTS
    meta = read_json(meta_path, what=f"checkpoint metadata {MODEL_META}")
    reject_misspelt_keys(meta, (*REQUIRED_META_KEYS, *OPTIONAL_META_KEYS), file=meta_path)
    missing = [k for k in REQUIRED_META_KEYS if k not in meta]
    if missing:
        raise DaacInputError(
            f"missing key(s) {', '.join(repr(k) for k in missing)}",
            file=meta_path,
            expected="keys " + ", ".join(REQUIRED_META_KEYS),
        )
    version = meta["format_version"]
    if type(version) is not int or version != FORMAT_VERSION:  # true and 1.0 == 1 in Python
        newer = type(version) is int and version > FORMAT_VERSION
        raise DaacInputError(
            f"unsupported format_version {version!r}"
            + (" (written by a newer daac)" if newer else ""),
            file=meta_path,
            field="format_version",
            expected=str(FORMAT_VERSION),
        )
    spec = meta["network"]
    if not isinstance(spec, dict):
        raise DaacInputError("network spec is not an object", file=meta_path, field="network")
    kind = meta["kind"]
    if spec.get("kind") != kind:
        raise DaacInputError(
            f"kind {kind!r} disagrees with network.kind {spec.get('kind')!r}",
            file=meta_path,
            field="kind",
        )
    if expect_kind is not None and kind != expect_kind:
        raise DaacInputError(
            f"this is a {kind!r} checkpoint", file=meta_path, field="kind", expected=expect_kind
        )
    _check_input_and_actions(meta, spec, meta_path)  # before the env's table: a damaged
    if expect_actions is not None:  # one is this file's fault, not the env's
        check_action_table(meta, expect_actions, meta_path)
    weights = meta["weights"]
    if not isinstance(weights, dict) or not isinstance(weights.get("sha256"), str):
        raise DaacInputError(
            "weights entry lacks a sha256",
            file=meta_path,
            field="weights",
            expected='{"file": ..., "sha256": ...}',
        )
    if weights.get("file") != MODEL_WEIGHTS:  # never a path to open: the pair is one folder
        raise DaacInputError(
            f"got {weights.get('file')!r}",
            file=meta_path,
            field="weights.file",
            expected=f"{MODEL_WEIGHTS!r}, the weights file beside {MODEL_META}",
        )
    raw = _read_bytes(weights_path, f"checkpoint weights {MODEL_WEIGHTS}")
    tensors = _parse_safetensors_torch(raw, weights_path)
    if sha256_bytes(raw) != weights["sha256"]:
        raise DaacInputError(
            f"checksum does not match weights.sha256 in {meta_path.name} "
            "(the two files come from different saves)",
            file=weights_path,
        )
    try:
        model = build_network(spec)
    except DaacInputError as exc:
        raise DaacInputError(
            exc.problem, file=meta_path, field=exc.field, expected=exc.expected, hint=exc.hint
        ) from None
    check_tensors(model.state_dict(), tensors, weights_path)
    model.load_state_dict(tensors, strict=True)
    for name in ("obs_offset", "obs_scale"):
        if spec.get(name) is not None and not torch.equal(
            getattr(model, name), torch.tensor(spec[name], dtype=torch.float32)
        ):
            raise DaacInputError(
                f"tensor {name!r} disagrees with network.{name} in {meta_path.name}",
                file=weights_path,
            )
    model.eval()
    return model, meta


# -- optimizer state <-> safetensors + JSON -------------------------------------------------


def flatten_optimizer_state(
    state: Mapping[str, Any], prefix: str = "optim"
) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """``optimizer.state_dict()`` -> (tensors named ``prefix.<param>.<key>``, JSON part)."""
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, dict[str, Any]] = {}
    for pid, pstate in state["state"].items():
        for key, value in pstate.items():
            if isinstance(value, torch.Tensor):
                tensors[f"{prefix}.{pid}.{key}"] = value.detach().cpu().contiguous().clone()
            else:
                scalars.setdefault(str(pid), {})[key] = json_safe(value)
    groups = json_safe([dict(g) for g in state["param_groups"]])
    return tensors, {"param_groups": groups, "scalars": scalars, "ids": list(state["state"])}


def unflatten_optimizer_state(
    tensors: Mapping[str, torch.Tensor], doc: Mapping[str, Any], prefix: str = "optim"
) -> dict[str, Any]:
    """Inverse of :func:`flatten_optimizer_state`."""
    state: dict[int, dict[str, Any]] = {int(pid): {} for pid in doc["ids"]}
    for name, value in tensors.items():
        if not name.startswith(prefix + "."):
            continue
        pid, key = name[len(prefix) + 1 :].split(".", 1)
        state[int(pid)][key] = value.clone()
    for pid, extra in doc["scalars"].items():
        state[int(pid)].update(extra)
    groups = []
    for g in doc["param_groups"]:
        g = dict(g)
        if isinstance(g.get("betas"), list):
            g["betas"] = tuple(g["betas"])
        groups.append(g)
    return {"state": state, "param_groups": groups}


# -- training state (resume) -----------------------------------------------------------------


def restore_module(
    module: torch.nn.Module, tensors: Mapping[str, torch.Tensor], prefix: str, file: Path
) -> None:
    """Load ``prefix.*`` of a training state into ``module``, checked like a checkpoint's
    weights (:func:`check_tensors`): torch's load_state_dict casts an int64 or bool tensor
    into the float weights without a word and reports a missing one as a torch traceback.

    Raises:
        DaacInputError: naming ``file`` (the tensors file) and the tensor
            (``model.value.0.weight``).
    """
    head = prefix + "."
    expected = {head + k: v for k, v in module.state_dict().items()}
    check_tensors(expected, {k: v for k, v in tensors.items() if k.startswith(head)}, file)
    found = {k[len(head) :]: v for k, v in tensors.items() if k.startswith(head)}
    module.load_state_dict(found, strict=True)


def restore_optimizer(
    optimizer: torch.optim.Optimizer,
    tensors: Mapping[str, torch.Tensor],
    doc: Any,
    file: Path,
    meta_file: Path,
) -> None:
    """Load a training state's optimizer part into ``optimizer``, each tensor checked first.

    torch's ``Optimizer.load_state_dict`` checks nothing of the per-parameter state: an
    Adam moment of another shape than its parameter crashed the process at the first
    update (SIGSEGV, or the kernel's SIGKILL), an int64 one was used as is, and a
    parameter whose state is missing silently restarted its moments. Every parameter
    with state must have it all: the same keys as the others, float tensors, the moments
    of its parameter's shape and a 0-d ``step``.

    Raises:
        DaacInputError: naming ``file`` (the tensors) and the tensor (``optim.9.exp_avg``),
            or ``meta_file`` (state.json) and its ``optimizer`` entry.
    """
    if not isinstance(doc, Mapping) or not all(
        isinstance(doc.get(k), list | dict) for k in ("ids", "scalars", "param_groups")
    ):
        raise DaacInputError(
            "is not the optimizer state a run saved",
            file=meta_file,
            field="optimizer",
            expected='{"ids": [...], "scalars": {...}, "param_groups": [...]}',
        )
    try:
        state = unflatten_optimizer_state(tensors, doc)
    except (KeyError, ValueError, TypeError, AttributeError) as exc:
        raise DaacInputError(
            f"does not fit the optimizer tensors: {exc!r}", file=meta_file, field="optimizer"
        ) from None
    params = [p for group in optimizer.param_groups for p in group["params"]]
    per_param = state["state"]
    if per_param and sorted(per_param) != list(range(len(params))):
        raise DaacInputError(
            f"optimizer state for parameters {sorted(per_param)}",
            file=meta_file,
            field="optimizer.ids",
            expected=f"none or all of this run's {len(params)} parameters, 0..{len(params) - 1}",
        )
    keys = {k for s in per_param.values() for k in s if isinstance(s[k], torch.Tensor)}
    for pid, pstate in per_param.items():
        param = params[pid]
        for key in sorted(keys):
            name = f"optim.{pid}.{key}"
            value = pstate.get(key)
            if not isinstance(value, torch.Tensor):
                raise DaacInputError(
                    f"tensor {name!r} is missing",
                    file=file,
                    expected=f"the optimizer's {', '.join(sorted(keys))} of every parameter",
                )
            want = () if key == "step" else tuple(param.shape)
            _check_tensor(name, value, want, torch.float32, file, " but its parameter")
    try:
        optimizer.load_state_dict(state)
    except (ValueError, KeyError, TypeError) as exc:  # param_groups of another size
        raise DaacInputError(
            f"does not fit this run's optimizer: {exc}", file=meta_file, field="optimizer"
        ) from None


def save_training_state(
    state_dir: str | Path,
    *,
    tag: str,
    tensors: Mapping[str, torch.Tensor],
    arrays: Mapping[str, np.ndarray],
    meta: Mapping[str, Any],
) -> Path:
    """Write a training state: ``tensors-<tag>.safetensors``, ``arrays-<tag>.safetensors``
    and then ``state.json`` (the commit point, naming both files with their SHA-256).

    Files of older tags are deleted only after ``state.json`` is replaced, so a
    kill at any moment leaves a complete, consistent state on disk.
    """
    state_dir = Path(state_dir)
    state_dir.mkdir(parents=True, exist_ok=True)
    t_name, a_name = f"tensors-{tag}.safetensors", f"arrays-{tag}.safetensors"
    t_raw = safetensors.torch.save({k: v.contiguous() for k, v in tensors.items()})
    a_raw = safetensors.numpy.save({k: np.ascontiguousarray(v) for k, v in arrays.items()})
    atomic_write_bytes(state_dir / t_name, t_raw)
    atomic_write_bytes(state_dir / a_name, a_raw)
    doc = {
        "format_version": STATE_FORMAT_VERSION,
        "tensors": {"file": t_name, "sha256": sha256_bytes(t_raw)},
        "arrays": {"file": a_name, "sha256": sha256_bytes(a_raw)},
        **json_safe(dict(meta)),
    }
    atomic_write_json(state_dir / STATE_META, doc)
    for old in state_dir.glob("*.safetensors"):
        if old.name not in (t_name, a_name):
            with contextlib.suppress(OSError):
                old.unlink()
    return state_dir


def load_training_state(
    state_dir: str | Path,
) -> tuple[dict[str, torch.Tensor], dict[str, np.ndarray], dict[str, Any]]:
    """Read what :func:`save_training_state` wrote; returns (tensors, arrays, meta).

    Raises:
        DaacInputError: naming the file on a missing/corrupt/mismatched file.
    """
    state_dir = Path(state_dir)
    meta_path = state_dir / STATE_META
    meta = read_json(meta_path, what="training state")
    for key in ("format_version", "tensors", "arrays"):
        if key not in meta:
            raise DaacInputError(f"missing key {key!r}", file=meta_path)
    version = meta["format_version"]
    if type(version) is not int or version != STATE_FORMAT_VERSION:  # true == 1 in Python
        newer = type(version) is int and version > STATE_FORMAT_VERSION
        raise DaacInputError(
            f"unsupported format_version {version!r}"
            + (" (written by a newer daac)" if newer else ""),
            file=meta_path,
            field="format_version",
            expected=str(STATE_FORMAT_VERSION),
        )
    loaded: list[Any] = []
    for key, parse in (("tensors", _parse_safetensors_torch), ("arrays", _parse_safetensors_numpy)):
        entry = meta[key]
        if not (
            isinstance(entry, dict)
            and isinstance(entry.get("file"), str)
            and isinstance(entry.get("sha256"), str)
            and Path(entry["file"]).name == entry["file"]
        ):
            raise DaacInputError(
                f"got {entry!r}",
                file=meta_path,
                field=key,
                expected='{"file": NAME in this folder, "sha256": HEX}',
                hint="the training state is damaged; start a new run",
            )
        path = state_dir / str(entry.get("file"))
        raw = _read_bytes(path, f"training state {key}")
        if sha256_bytes(raw) != entry.get("sha256"):
            raise DaacInputError(f"checksum does not match {STATE_META}", file=path)
        loaded.append(parse(raw, path))
    return loaded[0], loaded[1], meta
