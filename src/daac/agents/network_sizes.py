"""Size checks of a network spec, before anything is allocated: a spec is user input
(a config's ``network``, a checkpoint's model.json), so a width of 10**9 or a scale of NaN
is one clear error, not a MemoryError or a network of NaNs."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from daac.errors import DaacInputError

#: Largest layer width, channel count, kernel, beam count or action count a spec may ask for
#: (the paper's networks use 5 to 864); checked before anything is allocated.
MAX_UNITS = 4096
_FLOAT_KEYS = ("obs_offset", "obs_scale")


def check_sizes(spec: Mapping[str, Any]) -> None:
    """Every size in ``spec`` is a whole number in [1, MAX_UNITS]; the input scaling is finite."""

    def walk(value: Any, where: str) -> None:
        if isinstance(value, list | tuple):
            for i, v in enumerate(value):
                walk(v, f"{where}[{i}]")
        elif isinstance(value, bool) or not isinstance(value, int):
            raise DaacInputError(f"got {value!r}", field=where, expected="a whole number")
        elif not 1 <= value <= MAX_UNITS:
            raise DaacInputError(
                f"{value} is out of range", field=where, expected=f"a size in 1..{MAX_UNITS}"
            )

    for key, value in spec.items():
        if key == "layer_norm":
            if not isinstance(value, bool):
                raise DaacInputError(f"got {value!r}", field="network.layer_norm", expected="bool")
        elif key in _FLOAT_KEYS:
            if value is None:
                continue
            items = value if isinstance(value, list | tuple) else [value]
            ok = 0 < len(items) <= MAX_UNITS and all(
                isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
                for v in items
            )
            if not ok:
                raise DaacInputError(
                    "is not a list of finite numbers", field=f"network.{key}", expected="numbers"
                )
        elif value is not None:
            walk(value, f"network.{key}")
