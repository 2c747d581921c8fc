"""The seed rule for the single-seed shipped skills (docs/TRAINING.md, "The single-seed
shipped skills, four seeds each"), applied to seed 0 and its new seeds.

    python benchmarks/seed_select.py KIND SEED0 SEED1 SEED2 SEED3 [--json OUT]

KIND is ``avoid`` (also ``avoid-margin``), ``avoid-spin``, ``e2e``, ``goal`` or
``goal-spin``; each SEED is a shipped name, a model folder or a ``daac train`` run
folder, seed 0 (the shipped network) first. Every network is scored by the declared
``daac eval`` command of its kind (run in-process through the CLI, so the figures are
the command's), on validation episodes only. Prints each score, the mean +- std and 95%
Student-t interval over the seeds, the pick among the new seeds and whether it passes
the rule's first condition (the skill margin); the second (the composed default rule,
``benchmarks/default_rule.py``) is asked only for a pick that passes the first.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from goal_select import figures
from goal_select import key as goal_key  # the Goal order: one place for its ratio and key

from daac._io import atomic_open
from daac.agents.pretrained import resolve_weights
from daac.cli import main as daac
from daac.stats import mean_interval

MARGIN = 0.05  # the skill margin of the rule: 5 points
TIE = 0.01  # avoid skills: within one point of the best, the faster


@dataclass(frozen=True)
class Kind:
    """How one kind of skill is scored: its eval command and its sort key."""

    argv: Callable[[str, Path], list[str]]
    goal: bool = False
    speed_tie: bool = True  # Avoidance skills: within TIE of the best, the faster


def _avoid(setup: str | None, d_l: str) -> Callable[[str, Path], list[str]]:
    def argv(w: str, tmp: Path) -> list[str]:
        extra = ["--setup", setup] if setup else []
        return ["eval", "avoid-training", "--policy", "avoid", *extra, "--avoid-weights", w,
                "--d-l", d_l, "--episodes", "300", "--seed", "200000"]  # fmt: skip

    return argv


def _e2e(w: str, tmp: Path) -> list[str]:
    weights: list[str] = []
    if w != "e2e":  # not the shipped network: a --weights folder holding e2e/
        folder = tmp / f"w{len(list(tmp.iterdir()))}"
        folder.mkdir()
        (folder / "e2e").symlink_to(resolve_weights(w, kind="nav").resolve())
        weights = ["--weights", str(folder)]
    return ["eval", "cluttered", "--policy", "e2e", *weights,
            "--episodes", "200", "--seed", "200000"]  # fmt: skip


def _goal(setup: str | None) -> Callable[[str, Path], list[str]]:
    def argv(w: str, tmp: Path) -> list[str]:
        extra = ["--setup", setup] if setup else []
        return ["eval", "goal-training", "--policy", "goal", *extra, "--goal-weights", w,
                "--episodes", "1000", "--seed", "200000"]  # fmt: skip

    return argv


KINDS: dict[str, Kind] = {
    "avoid": Kind(_avoid(None, "none")),
    "avoid-margin": Kind(_avoid(None, "none")),
    "avoid-spin": Kind(_avoid("spin", "2")),
    "e2e": Kind(_e2e, speed_tie=False),
    "goal": Kind(_goal(None), goal=True),
    "goal-spin": Kind(_goal("spin"), goal=True),
}


def score(kind: Kind, w: str, tmp: Path) -> dict[str, Any]:
    """Run the kind's eval command on one network; its rate, speed and path ratio."""
    out = tmp / f"eval{len(list(tmp.iterdir()))}.json"
    argv = [*kind.argv(w, tmp), "--json", str(out)]
    if daac(argv) != 0:
        raise SystemExit(f"seed_select: `daac {' '.join(argv)}` failed")
    s = json.loads(out.read_text())["summary"]
    row = {
        "weights": w,
        "command": "daac " + " ".join(argv),
        "rate": s["success_rate"],
        "rate_ci": s["success_ci"],
        "mean_speed": s["mean_speed"],
    }
    if kind.goal:  # only goal episodes have a path ratio
        row["path_ratio"] = figures(out)[1]
    return row


def pick(kind: Kind, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The rule's pick among the new seeds (``rows`` in seed order)."""
    if kind.goal:  # the Goal order: success, then path / straight, then the lower seed
        return min(rows, key=lambda r: goal_key(r["rate"], r["path_ratio"], rows.index(r)))
    best = max(r["rate"] for r in rows)
    if not kind.speed_tie:  # e2e: the best success, then the lower seed
        return next(r for r in rows if r["rate"] == best)
    close = [r for r in rows if r["rate"] >= best - TIE - 1e-12]
    return max(close, key=lambda r: r["mean_speed"])  # max keeps the first (lower) seed on ties


def passes_margin(kind: Kind, chosen: dict[str, Any], seed0: dict[str, Any]) -> bool:
    """Condition (1): 5 points above seed 0, or for Goal networks ranked above it."""
    if kind.goal:  # seed 0 ranks first on a tie (seed -1, as goal_select.py does)
        return goal_key(chosen["rate"], chosen["path_ratio"], 0) < goal_key(
            seed0["rate"], seed0["path_ratio"], -1
        )
    return chosen["rate"] >= seed0["rate"] + MARGIN - 1e-12


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=sorted(KINDS))
    ap.add_argument("weights", nargs="+", help="seed 0 (shipped) first, then the new seeds")
    ap.add_argument("--json", type=Path, help="write every figure here")
    args = ap.parse_args()
    kind = KINDS[args.kind]
    with tempfile.TemporaryDirectory() as t:
        rows = [score(kind, w, Path(t)) for w in args.weights]
    keys = ("rate", "mean_speed", "path_ratio") if kind.goal else ("rate", "mean_speed")
    print("\n| seed | network | rate (95% Wilson) | mean speed (m/s) | path / straight |")
    print("|---|---|---|---|---|")
    for i, r in enumerate(rows):
        lo, hi = r["rate_ci"]
        ratio = f"{r['path_ratio']:.3f}" if kind.goal else "-"
        print(f"| {i} | {r['weights']} | {r['rate']:.1%} ({lo:.1%}-{hi:.1%}) |"
              f" {r['mean_speed']:.3f} | {ratio} |")  # fmt: skip
    out: dict[str, Any] = {"kind": args.kind, "rows": rows}
    for key in keys:
        m, s, lo, hi = mean_interval([r[key] for r in rows])
        out[f"over_seeds_{key}"] = {"mean": m, "std": s, "ci": [lo, hi]}
        print(f"over {len(rows)} seeds, {key}: {m:.4g} +- {s:.3g} (95% interval {lo:.4g}-{hi:.4g})")
    if len(rows) > 1:
        chosen = pick(kind, rows[1:])
        ok = passes_margin(kind, chosen, rows[0])
        out |= {"chosen": chosen["weights"], "passes_skill_margin": ok}
        print(f"pick among the new seeds: {chosen['weights']} ({chosen['rate']:.1%});"
              f" skill margin over seed 0: {'passed' if ok else 'not passed'}"
              + ("" if ok else " -> seed 0 stays"))  # fmt: skip
    if args.json:
        with atomic_open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
