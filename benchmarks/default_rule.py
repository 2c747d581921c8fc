"""The default-setup rule (docs/TRAINING.md, "Default: kept at `seek`"): DAAC with each
setup on the five validation sets, and whether a challenger replaces the default.

    python benchmarks/default_rule.py seek spin [robust ...] [seek:RUN/model ...]

The first setup is the current default; each further setup is a challenger. Sets
(``daac.eval.validation.VALIDATION_SETS``, never the benchmark's seeds): 100
`cluttered` rooms of seed 200000, 50 `turtlebot3-world` pairs of seed 200001, 10
`three-goals` and 10 `open-corner` runs with lidar-noise seeds 200002 / 200003, 50
`bookstore` pairs of seed 200004. Prints success / collision per set, the mean
success (each set weighs the same) and the verdict of the declared rule: a challenger
wins only with a mean success at least 5 points above the default's. ``SETUP:WEIGHTS``
is that setup with another Avoidance network (a shipped name or a model/run folder),
e.g. ``seek:runs/seek-seed3/model`` for a new seed of the default's skill;
``SETUP:goal=W`` swaps its Goal network instead (``avoid=W`` is the long form of the first).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

from daac.eval.factory import make_policy, setup_named
from daac.eval.validation import DEFAULT_RULE, VALIDATION_SETS, mean_success, validate


def _setup(name: str) -> Any:
    """``seek`` -> the named setup; ``seek:W`` / ``seek:avoid=W`` -> it with Avoidance
    network ``W``; ``seek:goal=W`` -> it with Goal network ``W``."""
    if ":" not in name:
        return name
    base, weights = name.split(":", 1)
    field, sep, value = weights.partition("=")
    if sep and field in ("avoid", "goal"):
        return replace(setup_named(base), **{f"{field}_weights": value})
    return replace(setup_named(base), avoid_weights=weights)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("setups", nargs="+", help="the default setup first, then challengers")
    args = ap.parse_args()
    sets = DEFAULT_RULE.sets
    cols = " | ".join(
        f"{n} ({VALIDATION_SETS[n].episodes}, seed {VALIDATION_SETS[n].seed})" for n in sets
    )
    print(f"| setup | {cols} | mean success |")
    print("|---" * (2 + len(sets)) + "|")
    means = {}
    for name in args.setups:
        summaries = validate(make_policy("daac", setup=_setup(name)), sets)
        cells = [f"{s['success_rate']:.0%} / {s['collision_rate']:.0%}" for s in summaries.values()]
        means[name] = mean_success(summaries)
        print(f"| {name} | {' | '.join(cells)} | {means[name]:.1%} |", flush=True)
    default, *challengers = args.setups
    for name in challengers:
        wins = DEFAULT_RULE.verdict(means[default], means[name])
        print(
            f"{name}: {means[name]:.1%} vs {default} {means[default]:.1%}:"
            f" {'replaces' if wins else 'does not replace'} the default"
            f" (needs +{DEFAULT_RULE.margin:.0%})"
        )


if __name__ == "__main__":
    main()
