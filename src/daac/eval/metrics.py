"""Summary metrics of a set of episodes, and the ``daac eval --json`` file.

The JSON file has the shape (docs/cli.md, "daac eval --json")::

    {"summary": {"episodes": ..., "success_rate": ..., ...},
     "episodes": [{"scenario": ..., "index": ..., "outcome": ..., ...}, ...]}

Rates are fractions in [0, 1]; lengths metres; speeds m/s; times ms. An
empty result list summarises to ``episodes = 0`` and null metrics.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from daac._io import atomic_open
from daac._json_safe import json_safe
from daac.eval.runner import EpisodeResult
from daac.stats import wilson

SUMMARY_KEYS: tuple[str, ...] = (
    "episodes",
    "success_rate",
    "collision_rate",
    "timeout_rate",
    "spl",
    "mean_path_length",
    "mean_steps",
    "mean_decision_ms",
    "mean_min_clearance",
    "mean_speed",
    "goal_rate",
    "mean_return",
    "override_rate",
)
CI_KEYS: tuple[str, ...] = ("success_ci", "collision_ci", "timeout_ci")
"""95% Wilson intervals ``[lo, hi]`` of the three outcome rates (``daac.stats``)."""
EPISODE_KEYS: tuple[str, ...] = (
    "scenario",
    "index",
    "outcome",
    "goals_reached",
    "steps",
    "path_length",
    "spl",
)


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Aggregate metrics of ``results``.

    Keys: ``episodes``; ``success_rate`` / ``collision_rate`` / ``timeout_rate``
    (fractions, summing to 1); ``spl`` (mean SPL); ``mean_path_length`` (m);
    ``mean_steps``; ``mean_decision_ms`` (policy wall time per robot decision,
    ms); ``mean_min_clearance`` (m); ``mean_speed`` (m/s); ``goal_rate``
    (goals reached / goals given); ``mean_return``; ``override_rate`` (the
    fraction of decisions a safety shield replaced: 0 without one);
    ``success_ci`` / ``collision_ci`` / ``timeout_ci``: 95% Wilson intervals
    ``[lo, hi]`` of the rates.
    """
    n = len(results)
    if n == 0:
        empty: dict[str, Any] = {k: (0 if k == "episodes" else math.nan) for k in SUMMARY_KEYS}
        return empty | {k: [math.nan, math.nan] for k in CI_KEYS}

    def mean(key: str) -> float:
        return float(np.mean([getattr(r, key) for r in results]))

    outcomes = [r.outcome for r in results]
    goals = sum(r.num_goals for r in results)
    return {
        "episodes": n,
        "success_rate": outcomes.count("success") / n,
        "collision_rate": outcomes.count("collision") / n,
        "timeout_rate": outcomes.count("timeout") / n,
        "spl": mean("spl"),
        "mean_path_length": mean("path_length"),
        "mean_steps": mean("steps"),
        "mean_decision_ms": mean("decision_ms"),
        "mean_min_clearance": mean("min_clearance"),
        "mean_speed": mean("mean_speed"),
        "goal_rate": sum(r.goals_reached for r in results) / goals if goals else math.nan,
        "mean_return": mean("episode_return"),
        "override_rate": sum(r.overrides for r in results) / max(1, sum(r.steps for r in results)),
        **{
            f"{o}_ci": list(wilson(outcomes.count(o), n))
            for o in ("success", "collision", "timeout")
        },
    }


def format_rate(x: float, ci: Sequence[float] | None = None) -> str:
    """A rate as every daac output prints it: ``90%``, or ``90% (83-95)`` with its 95%
    Wilson interval; ``-`` when there were no episodes."""
    if not np.isfinite(x):
        return "-"
    if ci is None or not all(v is not None and np.isfinite(v) for v in ci):
        return f"{100 * x:.0f}%"
    return f"{100 * x:.0f}% ({100 * ci[0]:.0f}-{100 * ci[1]:.0f})"


def summary_lines(summary: dict[str, Any], note: str | None = None) -> str:
    """The summary as indented ``key value`` lines: rates as :func:`format_rate` prints them
    (with their intervals), other numbers to 4 significant digits."""
    keys = [k for k in summary if k not in CI_KEYS]
    width = max(len(k) for k in keys)
    lines = []
    for k in keys:
        v = summary[k]
        if k.endswith("_rate") and isinstance(v, float):
            text = format_rate(v, summary.get(k.replace("_rate", "_ci")))
        else:
            text = f"{v:.4g}" if isinstance(v, float) else str(v)
        lines.append(f"  {k:{width}s} {text}")
    if note:
        lines.append(f"  ({note})")
    return "\n".join(lines)


def results_document(
    results: Sequence[EpisodeResult],
    summary: dict[str, Any] | None = None,
    provenance: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """``{"summary": ..., "episodes": [...]}`` as plain JSON-able data (no traces), with
    ``provenance`` (:mod:`daac.eval.provenance`) when given."""
    summary = summarize(results) if summary is None else summary
    doc: dict[str, Any] = {"summary": summary, "episodes": [r.to_dict() for r in results]}
    if provenance is not None:
        doc["provenance"] = provenance
    return json_safe(doc)


def write_json(
    path: str | Path,
    results: Sequence[EpisodeResult],
    summary: dict[str, Any] | None = None,
    provenance: dict[str, Any] | None = None,
) -> Path:
    """Write the eval JSON file atomically (temp file in the same folder, then os.replace)."""
    doc = results_document(results, summary, provenance)
    path = Path(path)
    with atomic_open(path, "w") as fh:
        json.dump(doc, fh, indent=2, allow_nan=False)
        fh.write("\n")
    return path
