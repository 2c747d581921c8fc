"""sweep.json (one record per trial) and sweep.md (mean, std and 95% interval over seeds).

Record: ``{"trial", "config", "seed", "run_dir", "status", "train", "eval", "error",
"seconds"}``; ``status`` is ``done``, ``failed`` or ``pending``; ``train`` is the run's
result.json (final training metrics), ``eval`` the evaluation summary (or null).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from daac._io import atomic_open
from daac._json_safe import json_safe
from daac.stats import mean_interval
from daac.sweep.spec import SweepSpec, config_label

COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("eval", "success_rate", "eval success"),
    ("eval", "collision_rate", "eval collision"),
    ("eval", "mean_speed", "eval speed m/s"),
    ("eval", "mean_return", "eval return"),
    ("train", "mean_return_last100", "train return (last 100)"),
    ("train", "wall_time", "train wall s"),
)
"""(record part, key, column title) of each sweep.md column."""


def write_json(
    path: Path,
    spec: SweepSpec,
    records: Sequence[dict[str, Any]],
    extra: dict[str, Any] | None = None,
) -> Path:
    """DIR/sweep.json, atomically; ``extra`` (e.g. the session's wall time) at the top."""
    from daac.eval.provenance import provenance

    doc = {
        **(extra or {}),
        # the code that ran; each trial's record names its own seed and weights (sha256)
        "provenance": provenance({}, seed=None, noise_std=None, seeds=list(spec.seeds)),
        "spec": {
            "skill": spec.skill,
            "preset": spec.preset,
            "seeds": list(spec.seeds),
            "grid": {k: list(v) for k, v in spec.grid.items()},
            "set": spec.set,
            "eval": None if spec.eval is None else spec.eval.__dict__,
            "file": spec.file,
        },
        "trials": list(records),
    }
    with atomic_open(path, "w") as fh:
        json.dump(json_safe(doc), fh, indent=1, allow_nan=False)
        fh.write("\n")
    return path


def _cell(values: list[float]) -> str:
    m, s, lo, hi = mean_interval(values)
    if m != m:  # nan: no finished seed
        return "-"
    if len(values) == 1 or s != s:
        return f"{m:.4g}"
    return f"{m:.4g} ± {s:.2g} [{lo:.4g}, {hi:.4g}]"


def markdown(spec: SweepSpec, records: Sequence[dict[str, Any]]) -> str:
    """One row per grid combination: seeds done / failed, then mean ± std [95% t-interval]
    over the finished seeds of each metric."""
    cols = [c for c in COLUMNS if c[0] != "eval" or spec.eval is not None]
    head = ["config", "seeds done", "failed", *[c[2] for c in cols]]
    lines = [
        f"# Sweep: {spec.skill}, preset {spec.preset}, seeds {list(spec.seeds)}",
        "",
        "Cells: mean ± std [95% Student-t interval of the mean] over the finished seeds.",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for combo in spec.combos():
        label = config_label(combo)
        mine = [r for r in records if r["config"] == combo]
        done = [r for r in mine if r["status"] == "done"]
        failed = [r for r in mine if r["status"] == "failed"]
        cells = [label, f"{len(done)}/{len(mine)}", str(len(failed))]
        for part, key, _ in cols:
            vals = [float(v) for r in done if (v := (r.get(part) or {}).get(key)) is not None]
            cells.append(_cell(vals))
        lines.append("| " + " | ".join(cells) + " |")
    fails = [r for r in records if r["status"] == "failed"]
    if fails:
        lines += ["", "Failed trials:", ""]
        lines += [f"- `{r['trial']}`: {r.get('error') or 'no message'}" for r in fails]
    return "\n".join(lines) + "\n"


def write_markdown(path: Path, spec: SweepSpec, records: Sequence[dict[str, Any]]) -> Path:
    """DIR/sweep.md, atomically."""
    with atomic_open(path, "w") as fh:
        fh.write(markdown(spec, records))
    return path
