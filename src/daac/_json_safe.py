"""The one converter to plain JSON data, for every JSON file the package writes.

Results (``daac eval --json``, the bench's results.json), checkpoint metadata
and training state all go through :func:`json_safe`, so each file holds only
what strict JSON can hold.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def json_safe(x: Any) -> Any:
    """``x`` as plain JSON data, recursively.

    Mappings become dicts with text keys; lists, tuples and numpy arrays become
    lists; numpy scalars become Python numbers; paths become text; NaN and
    infinities become None (strict JSON has no NaN).
    """
    if isinstance(x, Mapping):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
