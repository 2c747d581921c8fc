"""``daac train`` configs from a preset or a resumed run, plus --config / --set overrides.

* ``--config FILE``: a YAML mapping of DQNConfig fields (read by the package's one
  strict YAML reader, so a syntax error names the file, line and column).
* ``--set KEY=VALUE``: one field; ``KEY`` may be dotted (``network.value=[64]``,
  ``env_kwargs.crash_range=0.2``) to set one entry of a mapping field, keeping
  the rest of it. VALUE is YAML (``[64]``, ``{kind: avoid}``, ``1e-3``).
* ``--resume``: the base is the run's saved ``config.json`` (budget included);
  only what is given on the command line changes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from daac._yaml import parse_yaml, read_yaml_mapping
from daac.errors import DaacInputError


def parse_sets(items: Sequence[str]) -> list[tuple[list[str], Any]]:
    """``KEY=VALUE`` strings as (key path, parsed YAML value) pairs."""
    out = []
    for item in items:
        key, eq, raw = item.partition("=")
        path = [k.strip() for k in key.split(".")]
        if not eq or not all(path):
            raise DaacInputError(
                f"'{item}' is not KEY=VALUE", field="--set", expected="e.g. learning_rate=1e-3"
            )
        out.append((path, parse_yaml(raw, field=f"--set {key.strip()}")))
    return out


def _merge(base: Any, path: list[str], value: Any, where: str) -> Any:
    """``base`` with ``value`` set at ``path`` (mappings copied, never changed in place)."""
    if not path:
        return value
    if base is None:
        base = {}
    if not isinstance(base, Mapping):
        raise DaacInputError(
            f"{where} is not a mapping, so it has no key '{path[0]}'",
            field="--set",
            expected=f"{where}=VALUE",
        )
    new = dict(base)
    new[path[0]] = _merge(base.get(path[0]), path[1:], value, f"{where}.{path[0]}")
    return new


def config_overrides(
    base: Mapping[str, Any], config_file: str | None, sets: Sequence[str]
) -> dict[str, Any]:
    """Top-level DQNConfig fields to change: --config's, then each --set's (dotted keys merge
    into ``base``'s mapping of that field)."""
    overrides: dict[str, Any] = {}
    if config_file:
        overrides.update(
            read_yaml_mapping(
                config_file, what="config file", expected="a mapping of DQNConfig fields"
            )
        )
    for path, value in parse_sets(sets):
        top = path[0]
        current = overrides.get(top, base.get(top))
        overrides[top] = _merge(current, path[1:], value, top) if len(path) > 1 else value
    for key, value in overrides.items():
        _finite(value, str(key), config_file)
    return overrides


def _finite(value: Any, where: str, file: str | None) -> None:
    """No NaN or infinity anywhere in a config value (no config field means one)."""
    if isinstance(value, float) and not math.isfinite(value):
        raise DaacInputError(
            f"{value!r} is not a finite number", file=file, field=where, expected="a finite number"
        )
    if isinstance(value, Mapping):
        for k, v in value.items():
            _finite(v, f"{where}.{k}", file)
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _finite(v, f"{where}[{i}]", file)


def saved_run_config(run_dir: Path) -> dict[str, Any]:
    """The ``config`` a run saved in ``run_dir/config.json`` (for --resume)."""
    from daac.agents.checkpoint import read_json

    path = run_dir / "config.json"
    saved = read_json(path, what="run config")
    config = saved.get("config")
    if not isinstance(config, dict):
        raise DaacInputError(
            "holds no 'config' mapping", file=path, expected="config.json written by daac train"
        )
    return config
