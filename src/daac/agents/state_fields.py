"""Reading the JSON half of a training state (``state/state.json``) back, field by field.

Both trainers (DQN, PQN) save their counters, RNG state and reset seed in
``state.json``. A resume reads them through these helpers, so a hand-edited
or damaged file (a counter missing, a string, a negative or fractional
number, an RNG state of the wrong shape) is one :class:`DaacInputError`
naming the file, the field and what was expected -- never a KeyError, and
never a silently truncated ``int("5")`` / ``int(2.5)``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from daac.errors import DaacInputError

_MISSING = object()


def _bad(file: Path, field: str, value: Any, expected: str) -> DaacInputError:
    if value is _MISSING:
        got = "missing"
    else:  # as the file writes it ("5", true, null), cut short
        text = json.dumps(value, default=repr)
        got = f"got {text if len(text) <= 60 else text[:57] + '...'}"
    return DaacInputError(got, file=file, field=field, expected=expected)


def section(
    meta: Mapping[str, Any], key: str, file: Path, *, prefix: str = ""
) -> Mapping[str, Any]:
    """``meta[key]`` as a JSON object (e.g. ``counters``)."""
    value = meta.get(key, _MISSING)
    if not isinstance(value, Mapping):
        raise _bad(file, prefix + key, value, "a JSON object")
    return value


def whole(doc: Mapping[str, Any], key: str, file: Path, *, prefix: str = "") -> int:
    """``doc[key]`` as a whole number >= 0 (a JSON integer: not "5", 2.5, true or -3)."""
    value = doc.get(key, _MISSING)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise _bad(file, prefix + key, value, "a whole number >= 0")
    return value


def wholes(doc: Mapping[str, Any], keys: Iterable[str], file: Path, prefix: str) -> dict[str, int]:
    """:func:`whole` for each of ``keys``."""
    return {k: whole(doc, k, file, prefix=prefix) for k in keys}


def real(
    doc: Mapping[str, Any],
    key: str,
    file: Path,
    *,
    prefix: str = "",
    lo: float | None = None,
    null_is_nan: bool = False,
) -> float:
    """``doc[key]`` as a finite real number (>= ``lo``).

    ``null_is_nan``: null reads as NaN, for a sum the trainer may have saved
    non-finite (strict JSON writes NaN as null).
    """
    value = doc.get(key, _MISSING)
    if value is None and null_is_nan:
        return math.nan
    ok = (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and (lo is None or value >= lo)
    )
    if not ok:
        what = "a finite number" + (f" >= {lo:g}" if lo is not None else "")
        raise _bad(file, prefix + key, value, what + (" (or null)" if null_is_nan else ""))
    return float(value)


def reals(
    doc: Mapping[str, Any], key: str, file: Path, *, prefix: str = "", null: float = math.nan
) -> dict[str, float]:
    """``doc[key]`` as a JSON object of finite numbers (null reads as ``null``); absent: {}."""
    if doc.get(key) is None:
        return {}
    obj = section(doc, key, file, prefix=prefix)
    where = f"{prefix}{key}."
    return {k: null if v is None else real(obj, k, file, prefix=where) for k, v in obj.items()}


def strings(doc: Mapping[str, Any], key: str, file: Path, *, prefix: str = "") -> list[str]:
    """``doc[key]`` as a list of strings; an absent key is an empty list."""
    value = doc.get(key, [])
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise _bad(file, prefix + key, value, "a list of strings")
    return value


def restore_rng(rng: np.random.Generator, state: Any, file: Path, field: str = "numpy_rng") -> None:
    """Put ``rng`` back in the saved bit-generator ``state``."""
    expected = f"the {type(rng.bit_generator).__name__} state a run saved"
    if not isinstance(state, Mapping):
        raise _bad(file, field, state, expected)
    try:
        rng.bit_generator.state = dict(state)
    except (TypeError, ValueError, KeyError, OverflowError):
        raise _bad(file, field, state, expected) from None


def misfit(exc: BaseException | str, file: Path) -> DaacInputError:
    """The error for a training state that does not fit this run (shapes, missing parts)."""
    what = f"missing entry {exc}" if isinstance(exc, KeyError) else str(exc)
    return DaacInputError(f"training state does not fit this run: {what}", file=file)
