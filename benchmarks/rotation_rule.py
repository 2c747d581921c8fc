"""Session 23's rotation shim test (docs/TRAINING.md, "Session 23"; daac.eval.rotation_rule).

    python benchmarks/rotation_rule.py --tune      # the variants on the planner sets
    python benchmarks/rotation_rule.py VARIANT     # the verdict: VARIANT against off
    python benchmarks/rotation_rule.py --second VARIANT  # rule 2: VARIANT against path45

DAAC (the default setup) behind the A* planner and the recovery shield
(``daac+planner+shield-spin-stop``), with each variant of ``ROTATION_VARIANTS``.
``--tune`` runs them all on session 10's planner sets (tuning data) and prints the one
``pick_threshold`` takes (the highest pooled success; within 1 point the fewer
collisions, then the variant listed first). ``VARIANT`` runs it and the shim off on
``ROTATION_SETS`` (600 new episodes) and prints ``ROTATION_RULE``'s verdict; with
``--second``, against ``path45`` (the shipped default) on ``SECOND_ROTATION_SETS``
(session 23's rule 2, the same rule). Each row:
success / collision per set, then pooled. ``--episodes N`` caps every set (a smoke run).
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from daac.eval.factory import make_policy
from daac.eval.rotation_rule import (
    ROTATION_RULE,
    ROTATION_SETS,
    ROTATION_VARIANTS,
    SECOND_ROTATION_SETS,
)
from daac.eval.validation import PLANNER_SETS, ValidationSet, pick_threshold, pooled, validate


def _capped(table: dict[str, ValidationSet], cap: int | None) -> dict[str, ValidationSet]:
    if cap is None:
        return table
    return {k: dataclasses.replace(v, episodes=min(v.episodes, cap)) for k, v in table.items()}


def run(variants: list[str], table: dict[str, ValidationSet]) -> dict[str, dict[str, Any]]:
    """Each variant on every set of ``table``, printed as a markdown row; their summaries."""
    cols = " | ".join(f"{k} ({v.episodes}, seed {v.seed})" for k, v in table.items())
    print(f"| rotation shim | {cols} | pooled success / collision |")
    print("|---" * (2 + len(table)) + "|")
    out = {}
    for name in variants:
        policy = make_policy(
            "daac", planner="astar", planner_config=ROTATION_VARIANTS[name], shield=True,
            shield_actions="spin-stop",
        )  # fmt: skip
        out[name] = summaries = validate(policy, table, table)
        cells = [f"{s['success_rate']:.1%} / {s['collision_rate']:.1%}" for s in summaries.values()]
        s, c = pooled(summaries)
        print(f"| {name} | {' | '.join(cells)} | {s:.1%} / {c:.1%} |", flush=True)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("variant", nargs="?", choices=[v for v in ROTATION_VARIANTS if v != "off"])
    ap.add_argument("--tune", action="store_true", help="every variant on the planner sets")
    ap.add_argument("--second", action="store_true", help="rule 2: against path45, new sets")
    ap.add_argument("--episodes", type=int, default=None, help="cap each set (smoke runs)")
    args = ap.parse_args(argv)
    if args.tune == (args.variant is not None):
        ap.error("give --tune or one VARIANT")
    if args.tune:
        out = run(list(ROTATION_VARIANTS), _capped(PLANNER_SETS, args.episodes))
        print(f"pick_threshold takes: {pick_threshold({k: pooled(v) for k, v in out.items()})}")
        return
    base, sets = ("path45", SECOND_ROTATION_SETS) if args.second else ("off", ROTATION_SETS)
    if args.variant == base:
        ap.error(f"{base} is what VARIANT is judged against")
    out = run([base, args.variant], _capped(sets, args.episodes))
    ships = ROTATION_RULE.verdict(out[base], out[args.variant])
    print(f"verdict: {args.variant} {'ships on by default' if ships else 'does not ship'}")


if __name__ == "__main__":
    main()
