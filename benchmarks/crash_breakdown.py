"""Print why DAAC crashed: every collision of recorded traces, classified (daac.eval.crashes).

    daac eval cluttered --policy daac --seed 100000 --episodes 200 --record rec/cluttered
    python benchmarks/crash_breakdown.py rec/cluttered [rec/turtlebot3-world ...]

For each folder of ``.npz`` traces: episodes, collisions, then the collisions
by geometry x controller (lambda), with the median time from "danger seen"
(nearest return under 0.5 m) to the crash. Then one markdown table over all
the folders.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from daac.eval.crashes import GEOMETRIES, Crash, classify
from daac.eval.trace import load_trace


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="folders of recorded traces (daac eval --record)")
    ap.add_argument("--list", action="store_true", help="also print every crash")
    args = ap.parse_args()
    table: dict[str, list[Crash]] = {}
    totals: dict[str, int] = {}
    for d in args.dirs:
        files = sorted(Path(d).glob("*.npz"))
        crashes = [c for f in files if (c := classify(load_trace(f))) is not None]
        table[Path(d).name] = crashes
        totals[Path(d).name] = len(files)
        if args.list:
            for c in crashes:
                print(
                    f"  {c.scenario} #{c.index}: {c.geometry}, {c.controller} (lambda"
                    f" {c.lam:.2g}), danger seen {c.ttc_s:.1f} s before,"
                    f" overrides {c.overrides}"
                )
    ctrl = ("goal", "mixed", "avoid", "n/a")
    head = ["suite", "episodes", "collisions", *GEOMETRIES]
    head += ["lambda: goal / mixed / avoid", "median s from danger seen"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name, crashes in table.items():
        geo = [sum(c.geometry == g for c in crashes) for g in GEOMETRIES]
        ctl = [sum(c.controller == k for c in crashes) for k in ctrl[:3]]
        med = statistics.median(c.ttc_s for c in crashes) if crashes else float("nan")
        print(f"| {name} | {totals[name]} | {len(crashes)} | " + " | ".join(map(str, geo))
              + f" | {' / '.join(map(str, ctl))} | {med:.1f} |")  # fmt: skip


if __name__ == "__main__":
    main()
