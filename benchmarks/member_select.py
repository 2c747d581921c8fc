"""Session 8's member selection (docs/TRAINING.md, "members chosen by what they add"):
greedy forward selection of Avoidance networks for an ensemble, on the tuning sets.

    python benchmarks/member_select.py s0=avoid-seek s1=runs/seek-seed1/model ... \\
        --out DIR [--max 5] [--min-gain 0.005] [--jobs 2]

Each ``NAME=WEIGHTS`` is a candidate (a shipped name or a model folder). Starting from
no member, each step adds the candidate whose addition gives DAAC (the ``seek``
setup's constants, unshielded) the highest pooled success over session 7's second
sets (``SECOND_SETS``, 620 episodes); additions within ``--min-gain`` of the best go
to fewer pooled collisions, then to the candidate listed first
(``daac.eval.validation.next_member``). It stops when the best addition gains less than
``--min-gain`` over the current ensemble, or at ``--max`` members. Every evaluated
ensemble is printed; the chosen one is written to ``DIR/chosen`` (``ensemble.json`` +
members) and its member names to ``DIR/chosen.json``.
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from daac._io import atomic_open
from daac.agents.ensemble_write import write_ensemble
from daac.agents.pretrained import resolve_weights
from daac.errors import DaacInputError
from daac.eval.factory import make_policy, setup_named
from daac.eval.validation import SECOND_SETS, next_member, pooled, validate


def _score(weights: list[str], work: Path, tag: str) -> tuple[float, float]:
    """Pooled (success, collision) of DAAC with the mean of ``weights`` on the second sets."""
    folder = write_ensemble(work / tag, weights, "avoid")
    setup = replace(setup_named("seek"), avoid_weights=str(folder))
    return pooled(validate(make_policy("daac", setup=setup), tuple(SECOND_SETS), SECOND_SETS))


def select(
    candidates: dict[str, str], work: Path, max_members: int, min_gain: float, jobs: int = 1
) -> list[str]:
    """The greedy forward selection of the module docstring; the chosen candidate names."""
    chosen: list[str] = []
    current = (0.0, 1.0)
    while len(chosen) < max_members:
        left = [n for n in candidates if n not in chosen]
        sets = [[*chosen, n] for n in left]
        with ProcessPoolExecutor(jobs) as pool:
            scores = pool.map(
                _score,
                [[candidates[n] for n in names] for names in sets],
                [work] * len(sets),
                ["+".join(names) for names in sets],
            )
            trials = {}
            for name, names, score in zip(left, sets, scores, strict=True):
                trials[name] = score
                print(f"| {' + '.join(names)} | {score[0]:.1%} | {score[1]:.1%} |", flush=True)
        add = next_member(trials, current[0] if chosen else None, min_gain)
        if add is None:
            print(f"stop: the best addition gains less than {min_gain:.1%}")
            break
        chosen.append(add)
        current = trials[add]
        print(f"step {len(chosen)}: {' + '.join(chosen)} ({current[0]:.1%} / {current[1]:.1%})")
    return chosen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("candidates", nargs="+", help="NAME=WEIGHTS, each a candidate member")
    ap.add_argument("--out", type=Path, required=True, help="work folder; DIR/chosen at the end")
    ap.add_argument("--max", type=int, default=5, help="at most this many members")
    ap.add_argument("--min-gain", type=float, default=0.005, help="smallest gain worth a member")
    ap.add_argument("--jobs", type=int, default=1, help="ensembles evaluated at once")
    args = ap.parse_args()
    if args.max < 1 or args.jobs < 1 or args.min_gain < 0:
        ap.error("--max and --jobs must be >= 1 and --min-gain >= 0")
    candidates = {}
    for item in args.candidates:
        name, sep, weights = item.partition("=")
        if not sep or not name or not weights:
            ap.error(f"candidate {item!r}: expected NAME=WEIGHTS")
        try:
            candidates[name] = str(resolve_weights(weights, kind="avoid"))
        except DaacInputError as e:
            ap.error(f"candidate {name}: {e}")
    print("| members | pooled success | pooled collision |\n|---|---|---|")
    chosen = select(candidates, args.out / "trials", args.max, args.min_gain, args.jobs)
    write_ensemble(args.out / "chosen", [candidates[n] for n in chosen], "avoid")
    with atomic_open(args.out / "chosen.json", "w") as f:
        json.dump({"members": chosen, "weights": [candidates[n] for n in chosen]}, f, indent=1)
    print(f"chosen: {' + '.join(chosen)} -> {args.out / 'chosen'}")


if __name__ == "__main__":
    main()
