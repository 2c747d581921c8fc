"""The composed half of the `robust` rule (docs/TRAINING.md, "A skill for composed robots
on real maps"): DAAC with each setup on the composed *validation* episodes.

    python benchmarks/robust_validate.py seek robust

Suites (never the benchmark's seeds): 100 `cluttered` rooms of seed 200000, 50
`turtlebot3-world` pairs of seed 200001, 50 `bookstore` pairs of seed 200004,
episode k drawn from ``default_rng([seed, k])`` as ``daac eval SUITE --policy daac
--setup S --episodes N --seed SEED`` draws it. Prints success / collision per suite
and the mean success over the three suites (each suite weighs the same, as in
benchmarks/ablate_compose.py). The rule declared for `robust` asked the second setup's
mean success to be higher than the first's; the default was then decided with the fixed
validation rooms as well (docs/TRAINING.md, "Default: kept at `seek`").
"""

from __future__ import annotations

import argparse

from daac.eval.factory import make_policy
from daac.eval.validation import VALIDATION_SETS, mean_success, validate

SETS = ("cluttered", "turtlebot3-world", "bookstore")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("setups", nargs="+", help="setup names (daac.eval.setups.SETUPS)")
    args = ap.parse_args()
    sets = {n: VALIDATION_SETS[n] for n in SETS}
    cols = " | ".join(
        f"{n} ({v.episodes}, seed {v.seed}) success / collision" for n, v in sets.items()
    )
    print(f"| setup | {cols} | mean success | pooled success |")
    print("|---" * (3 + len(sets)) + "|")
    means = {}
    for name in args.setups:
        summaries = validate(make_policy("daac", setup=name), SETS)
        cells = [f"{s['success_rate']:.0%} / {s['collision_rate']:.0%}" for s in summaries.values()]
        wins = sum(round(s["success_rate"] * sets[n].episodes) for n, s in summaries.items())
        total = sum(v.episodes for v in sets.values())
        means[name] = mean_success(summaries)
        row = f"| {name} | {' | '.join(cells)} | {means[name]:.1%} | {wins / total:.1%} |"
        print(row, flush=True)
    if len(args.setups) >= 2:
        a, b = args.setups[:2]
        verdict = "passes" if means[b] > means[a] else "does NOT pass"
        print(
            f"\n{b} {verdict} this three-suite rule ({means[b]:.1%} vs {a} {means[a]:.1%});"
            " it did not decide the default alone (docs/TRAINING.md, 'Default: kept at seek')"
        )


if __name__ == "__main__":
    main()
