"""The declared rule for the shipped Goal network, applied to a sweep's trials.

    python benchmarks/goal_select.py SWEEP_DIR --shipped SHIPPED_EVAL.json

SWEEP_DIR is a ``daac sweep`` folder whose trials were evaluated on the validation episodes
(``eval: {scenario: goal-training, episodes: 1000, seed: 200000}``); SHIPPED_EVAL.json is
``daac eval goal-training --policy goal --episodes 1000 --seed 200000 --json ...`` of the
shipped ``goal``. Rule (docs/TRAINING.md, "Choosing the shipped Goal network over seeds",
declared before the runs): the highest success rate, then the lowest path / straight
ratio (summed path over summed start-goal distance of the successes), then the lower
seed; a candidate replaces ``goal`` only if it ranks above it. Prints every candidate,
mean and std over seeds, and the verdict.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any


def figures(eval_json: Path) -> tuple[float, float, int]:
    """(success rate, path / straight of the successes, episodes) of one eval.json."""
    doc = json.loads(eval_json.read_text())
    eps = doc["episodes"]
    ok = [e for e in eps if e["outcome"] == "success"]
    ratio = sum(e["path_length"] for e in ok) / max(sum(e["shortest"] for e in ok), 1e-9)
    return len(ok) / len(eps), ratio, len(eps)


def key(success: float, ratio: float, seed: int) -> tuple[float, float, int]:
    """Sort key of the declared order (smaller is better)."""
    return (-success, ratio, seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep", type=Path)
    ap.add_argument("--shipped", type=Path, required=True)
    args = ap.parse_args()
    trials = json.loads((args.sweep / "sweep.json").read_text())["trials"]
    rows: list[dict[str, Any]] = []
    for t in trials:
        ev = Path(t["run_dir"]) / "eval.json"
        if t["status"] != "done" or not ev.is_file():
            print(f"seed {t['seed']}: {t['status']}, skipped")
            continue
        s, r, n = figures(ev)
        rows.append({"seed": t["seed"], "success": s, "ratio": r, "n": n, "run": t["run_dir"]})
    rows.sort(key=lambda x: key(x["success"], x["ratio"], x["seed"]))
    print("| rank | seed | success | path / straight |")
    print("|---|---|---|---|")
    for i, x in enumerate(rows, 1):
        print(f"| {i} | {x['seed']} | {100 * x['success']:.1f}% | {x['ratio']:.3f} |")
    for name in ("success", "ratio"):
        vals = [x[name] for x in rows]
        sd = statistics.stdev(vals) if len(vals) > 1 else 0.0
        print(f"{name}: mean {statistics.mean(vals):.4f}, std {sd:.4f} over {len(vals)} seeds")
    s0, r0, _ = figures(args.shipped)
    print(f"shipped goal: {100 * s0:.1f}% success, path / straight {r0:.3f}")
    best = rows[0]
    if key(best["success"], best["ratio"], best["seed"]) < key(s0, r0, -1):
        print(f"verdict: seed {best['seed']} ranks above the shipped goal: ship {best['run']}")
    else:
        print(f"verdict: the best seed ({best['seed']}) does not rank above the shipped goal:")
        print("         `goal` stays")


if __name__ == "__main__":
    main()
