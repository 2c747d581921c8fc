"""Print why DAAC crashed: every collision of recorded traces, classified (daac.eval.crashes).

    daac eval cluttered --policy daac --seed 100000 --episodes 200 --record rec/cluttered
    python benchmarks/crash_breakdown.py rec/cluttered [rec/turtlebot3-world ...]

For each folder of ``.npz`` traces: episodes, collisions, then the collisions
by geometry x controller (lambda), with the median time from "danger seen"
(nearest return under 0.5 m) to the crash, the median of the crashes' median
lambda over that time, how many had danger in view from the first scan, and how
many crashed within the policy's D_g of the goal (where eq. 15 sets lambda = 0).
One markdown table over all the folders, then (``--by-geometry``) one row per
geometry pooled over them.
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from daac.eval.crashes import CONTROLLERS, GEOMETRIES, Crash, classify
from daac.eval.trace import load_trace


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="folders of recorded traces (daac eval --record)")
    ap.add_argument("--list", action="store_true", help="also print every crash")
    ap.add_argument("--by-geometry", action="store_true", help="also pool by geometry")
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
                    f" {c.lam:.2g}, median {c.lam_median:.2g}), danger seen {c.ttc_s:.1f} s"
                    f" before{' (from the start)' if c.from_start else ''}, goal"
                    f" {c.goal_m:.2f} m{' (within D_g)' if c.near_goal else ''},"
                    f" overrides {c.overrides}"
                )
    head = ["suite", "episodes", "collisions", *GEOMETRIES]
    head += ["lambda: goal / mixed / avoid", "median s from danger seen", "median lambda"]
    head += ["danger from the start", "within D_g of the goal"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for name, crashes in table.items():
        geo = [sum(c.geometry == g for c in crashes) for g in GEOMETRIES]
        print(f"| {name} | {totals[name]} | {len(crashes)} | " + " | ".join(map(str, geo))
              + f" | {_tail(crashes)} |")  # fmt: skip
    if args.by_geometry:
        pooled = [c for crashes in table.values() for c in crashes]
        print()
        print("| geometry | collisions | lambda: goal / mixed / avoid | median s from danger seen"
              " | median lambda | danger from the start | within D_g of the goal |")  # fmt: skip
        print("|" + "---|" * 7)
        for g in GEOMETRIES:
            these = [c for c in pooled if c.geometry == g]
            print(f"| {g} | {len(these)} | {_tail(these)} |")


def _tail(crashes: list[Crash]) -> str:
    """The controller counts, medians and counts that end a row of the table."""
    ctl = [sum(c.controller == k for c in crashes) for k in CONTROLLERS]
    med = statistics.median(c.ttc_s for c in crashes) if crashes else float("nan")
    lam = statistics.median(c.lam_median for c in crashes) if crashes else float("nan")
    start = sum(c.from_start for c in crashes)
    near = sum(c.near_goal for c in crashes)
    return f"{' / '.join(map(str, ctl))} | {med:.1f} | {lam:.3g} | {start} | {near}"


if __name__ == "__main__":
    main()
