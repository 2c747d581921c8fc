"""The one JSON-safe converter: what every result, checkpoint and state file is made of."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from daac._json_safe import json_safe


def test_numpy_paths_tuples_and_non_finite_become_strict_json() -> None:
    doc = {
        1: np.float32(0.5),
        "arr": np.arange(3, dtype=np.int64),
        "nested": ({"p": Path("/tmp/x")}, [np.bool_(True), math.inf, -math.inf, math.nan]),
        "grid": np.array([[1.5, np.nan]]),
    }
    out = json_safe(doc)
    assert out == {
        "1": 0.5,
        "arr": [0, 1, 2],
        "nested": [{"p": "/tmp/x"}, [True, None, None, None]],
        "grid": [[1.5, None]],
    }
    assert json.loads(json.dumps(out, allow_nan=False)) == out
    assert type(out["arr"][0]) is int and type(out["1"]) is float
