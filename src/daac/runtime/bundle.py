"""The exported navigator folder: its file names, writing it atomically, reading it back.

A folder written by ``daac export`` holds::

    navigator.json      what everything means (format below; README.md spells it out)
    goal.safetensors    Goal network arrays (float32), named as in navigator.json
    avoid.safetensors   Avoidance network arrays (float32; an ensemble's members all in it)
    networks.onnx       both networks as one ONNX graph (if the onnx package was installed)
    README.md           the format, for tools that are not daac

Versions: 1 holds one network per skill; 2 adds ensembles (a ``networks.<name>``
entry with ``members``, :mod:`daac.runtime.ensemble`). ``daac export`` writes the
lowest version that describes the folder, so a version-1 reader still runs every
single-network export and refuses an ensemble by its ``format_version`` (it could
not run all members).

Torch-free: numpy, safetensors and the standard library only.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import safetensors.numpy

from daac._io import read_json
from daac.errors import DaacInputError, reject_misspelt_keys
from daac.runtime.inputs import MAX_ABS_WEIGHT, finite_number

FORMAT_NAME = "daac-navigator"
FORMAT_VERSION = 2  # the newest version this reader reads
FORMAT_VERSIONS = (1, 2)
ENSEMBLE_VERSION = 2  # the first version with ensembles (networks.<name>.members)
META_FILE = "navigator.json"
README_FILE = "README.md"
NETWORK_FILES = {"goal": "goal.safetensors", "avoid": "avoid.safetensors"}
REQUIRED_KEYS = ("format", "format_version", "rule", "actions", "dt", "lidar", "goal", "networks")
OPTIONAL_KEYS = ("d_l", "exclude_actions", "task", "source", "onnx")  # absent: their defaults
# dt is how long each action is held before the next decision; the shipped networks
# decide every 0.2 s. 10 s between decisions is far past any reactive controller (a
# robot at 0.4 m/s would drive 4 m blind), so a larger dt is a typo (ms for s, 1e6).
MAX_DT: float = 10.0  # seconds
# The bound an action's speeds must stay within. Table 1 tops out at 0.4 m/s and
# 0.3 rad/s, and the paper's Kobuki base at about 0.7 m/s and 3 rad/s; 10 m/s and
# 10 rad/s are past any indoor mobile robot, so a table beyond them was mistyped
# (mm/s for m/s, deg/s for rad/s, 1e6) and would be sent to the motors as it is.
MAX_SPEED: float = 10.0  # m/s, |v|
MAX_TURN_RATE: float = 10.0  # rad/s, |w|


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def format_version(networks: Mapping[str, Mapping[str, Any]]) -> int:
    """The lowest format version that describes these ``networks`` entries."""
    return ENSEMBLE_VERSION if any("members" in e for e in networks.values()) else 1


def write_bundle(
    out_dir: str | Path,
    meta: Mapping[str, Any],
    arrays: Mapping[str, Mapping[str, np.ndarray]],
    readme: str,
    extra: Mapping[str, bytes] | None = None,
) -> Path:
    """Write a navigator folder atomically: a reader sees the old folder or the whole new one.

    Every file goes into a temporary sibling folder, is synced, and the folder
    is renamed onto ``out_dir``. An existing ``out_dir`` is replaced only if it
    is an earlier export (holds ``navigator.json``) or empty.

    Args:
        out_dir: destination folder.
        meta: navigator.json content without the ``file``/``sha256`` entries of
            ``meta["networks"][name]``, which are filled in here.
        arrays: per network name (goal, avoid), its float32 arrays by name.
        readme: text of README.md.
        extra: more files by name (e.g. networks.onnx), written as they are.
    """
    out = Path(out_dir)
    if out.exists() and (
        not out.is_dir() or (any(out.iterdir()) and not (out / META_FILE).exists())
    ):
        raise DaacInputError(
            "exists and is not an earlier export",
            file=out,
            expected="a new folder, an empty one, or one written by `daac export`",
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    try:
        doc = json.loads(json.dumps(meta))  # a deep, JSON-only copy
        if doc.get("format_version", 0) < format_version(doc["networks"]):
            raise ValueError("an ensemble needs format_version 2 (bundle.format_version)")
        for name, tensors in arrays.items():
            raw = safetensors.numpy.save(
                {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in tensors.items()},
                metadata={"format": FORMAT_NAME},
            )
            _write_synced(tmp / NETWORK_FILES[name], raw)
            doc["networks"][name]["file"] = NETWORK_FILES[name]
            doc["networks"][name]["sha256"] = _sha256(raw)
        text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
        _write_synced(tmp / META_FILE, text.encode("utf-8"))
        _write_synced(tmp / README_FILE, readme.encode("utf-8"))
        for name, data in (extra or {}).items():
            _write_synced(tmp / name, data)
        old = None
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
            os.rmdir(old)
            os.replace(out, old)
        os.replace(tmp, out)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        with contextlib.suppress(OSError):  # make the rename durable
            fd = os.open(out.parent, os.O_RDONLY)
            os.fsync(fd)
            os.close(fd)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def read_bundle(folder: str | Path) -> tuple[dict[str, Any], dict[str, dict[str, np.ndarray]]]:
    """navigator.json and each network's arrays, checked; one DaacInputError on any problem."""
    d = Path(folder)
    meta_path = d / META_FILE
    if not d.is_dir():
        raise DaacInputError(
            "no such navigator folder", file=d, expected="a folder written by `daac export`"
        )
    if not meta_path.exists():
        raise DaacInputError(
            f"missing {META_FILE}", file=d, expected="a folder written by `daac export`"
        )
    meta = read_json(meta_path, what=META_FILE)
    reject_misspelt_keys(meta, (*REQUIRED_KEYS, *OPTIONAL_KEYS), file=meta_path)
    missing = [k for k in REQUIRED_KEYS if k not in meta]
    if missing:
        raise DaacInputError(
            f"missing key(s) {', '.join(missing)}",
            file=meta_path,
            expected="keys " + ", ".join(REQUIRED_KEYS),
        )
    if meta["format"] != FORMAT_NAME:
        raise DaacInputError(
            f"format is {meta['format']!r}", file=meta_path, field="format", expected=FORMAT_NAME
        )
    version = meta["format_version"]
    if type(version) is not int or version not in FORMAT_VERSIONS:
        newer = type(version) is int and version > FORMAT_VERSION
        raise DaacInputError(
            f"unsupported format_version {version!r}",
            file=meta_path,
            field="format_version",
            expected=" or ".join(map(str, FORMAT_VERSIONS)),
            hint="written by a newer daac: upgrade this one" if newer else None,
        )
    arrays: dict[str, dict[str, np.ndarray]] = {}
    for name in NETWORK_FILES:
        entry = meta["networks"].get(name) if isinstance(meta["networks"], dict) else None
        if not isinstance(entry, dict) or not isinstance(entry.get("file"), str):
            raise DaacInputError(
                f"no {name} network",
                file=meta_path,
                field=f"networks.{name}",
                expected='{"file": ..., "sha256": ..., "layers": [...], ...}',
            )
        if "members" in entry and version < ENSEMBLE_VERSION:
            raise DaacInputError(
                f"an ensemble (members) in a version-{version} folder",
                file=meta_path,
                field=f"networks.{name}.members",
                expected=f"format_version {ENSEMBLE_VERSION} or later for an ensemble",
            )
        _plain_name(entry["file"], f"networks.{name}.file", meta_path)
        path = d / entry["file"]
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise DaacInputError(f"cannot read: {exc.strerror}", file=path) from None
        if _sha256(raw) != entry.get("sha256"):
            raise DaacInputError(
                f"checksum does not match networks.{name}.sha256 in {META_FILE}", file=path
            )
        try:
            tensors = safetensors.numpy.load(raw)
        except Exception as exc:  # safetensors raises several types
            raise DaacInputError(f"not a valid safetensors file: {exc}", file=path) from None
        for key, arr in tensors.items():
            if arr.dtype.kind != "f":  # numpy would compute on int64 / bool weights as given
                raise DaacInputError(
                    f"array {key!r} has dtype {arr.dtype}",
                    file=path,
                    expected="float weights (float32 as exported; float16/float64 are read)",
                )
            if not np.isfinite(arr).all():
                raise DaacInputError(f"array {key!r} holds NaN or inf", file=path)
            if arr.size and float(np.abs(arr).max()) > MAX_ABS_WEIGHT:
                raise DaacInputError(
                    f"array {key!r} holds a value of size {float(np.abs(arr).max()):g}",
                    file=path,
                    expected=f"|w| <= {MAX_ABS_WEIGHT:g}; trained weights are O(1)",
                )
        arrays[name] = tensors
    _check_actions(meta["actions"], meta_path)
    onnx = meta.get("onnx")
    if onnx is not None and not (isinstance(onnx, dict) and isinstance(onnx.get("file"), str)):
        raise DaacInputError(
            f"onnx is {onnx!r}",
            file=meta_path,
            field="onnx",
            expected='{"file": "networks.onnx", "sha256": ...} or null',
        )
    if onnx is not None:
        _plain_name(onnx["file"], "onnx.file", meta_path)
        path = d / str(onnx.get("file"))
        if not path.is_file() or _sha256(path.read_bytes()) != onnx.get("sha256"):
            raise DaacInputError(
                f"missing, or its checksum does not match onnx.sha256 in {META_FILE}", file=path
            )
    dt = meta["dt"]
    if not finite_number(dt, lo_open=0.0):
        raise DaacInputError(
            "dt must be a positive number",
            file=meta_path,
            field="dt",
            expected=f"seconds in (0, {MAX_DT:g}]",
        )
    if dt > MAX_DT:
        raise DaacInputError(
            f"dt is {dt!r} s, longer than any decision period",
            file=meta_path,
            field="dt",
            expected=f"seconds in (0, {MAX_DT:g}], the time each action is held",
        )
    return meta, arrays


def _plain_name(name: str, field: str, file: Path) -> None:
    """A file named in navigator.json lies in its folder: a path out of it (``../x``, an
    absolute one) would load another export's weights, or any file, as this one's."""
    if name in ("", ".", "..") or Path(name).name != name or "\\" in name:
        raise DaacInputError(
            f"got {name!r}", file=file, field=field, expected="a file name in the export's folder"
        )


def _check_actions(actions: Any, file: Path) -> None:
    """``actions`` is a non-empty list of finite [v m/s, w rad/s] pairs within the
    :data:`MAX_SPEED` / :data:`MAX_TURN_RATE` bounds (a robot would be sent them)."""
    expected = "a non-empty list of finite [v m/s, w rad/s] pairs"
    if not isinstance(actions, list) or not actions:
        raise DaacInputError(
            f"actions is {actions!r}", file=file, field="actions", expected=expected
        )
    for i, a in enumerate(actions):
        if not (isinstance(a, list) and len(a) == 2 and all(finite_number(x) for x in a)):
            raise DaacInputError(f"is {a!r}", file=file, field=f"actions[{i}]", expected=expected)
        v, w = a
        if abs(v) > MAX_SPEED or abs(w) > MAX_TURN_RATE:
            raise DaacInputError(
                f"is {a!r}, beyond what a robot drives",
                file=file,
                field=f"actions[{i}]",
                expected=f"[v, w] with |v| <= {MAX_SPEED:g} m/s and |w| <= {MAX_TURN_RATE:g} rad/s",
            )
