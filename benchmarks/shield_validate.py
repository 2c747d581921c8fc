"""Choose the shield's margin and lead on validation episodes only (docs/shield.md).

    python benchmarks/shield_validate.py [--policy daac] [--margins 0.02 0.04] \
        [--leads 1 2 4] [--episodes 200] [--out shield-validation.json]

Runs POLICY + shield for every (margin, lead) on validation suites only --
200 ``cluttered`` and 200 ``cluttered-dense`` rooms from seed 200000, 50
``turtlebot3-world`` pairs from seed 200001 and 50 ``bookstore`` pairs from
seed 200004 (the benchmark uses 100000 and 0) -- prints one markdown row per
pair and applies the rule declared in docs/shield.md before the runs:

1. the fewest collisions summed over the suites, counting as equal every pair
   within ``SLACK`` = 2 collisions of the fewest (one run's noise);
2. among them, the most successes summed over the suites;
3. ties: the smaller margin, then the shorter lead.

The first shield's margin (and its horizon, now tier 3's) were chosen by the
rule of docs/shield.md "The first shield" (git history of this file).

Session 3, the scan as points or as a polyline (``ShieldConfig.polyline``):

    python benchmarks/shield_validate.py --margins 0.02 --leads 8 --models points polyline \
        --fresh 400

runs both at the default margin and lead on the same episodes, plus 400
cluttered-dense rooms no diagnosis read, and applies the
rule declared in docs/shield.md before the runs (:func:`choose_model`): the
polyline becomes the default only if it has at least ``SLACK`` + 1 fewer
collisions summed over the suites and at most ``SUCCESS_SLACK`` of the
episodes fewer successes. Then how far a closed shadow edge reaches:

    python benchmarks/shield_validate.py --margins 0.02 --leads 8 --models polyline \
        --shadows 0.5 1 2 --fresh 400

(:func:`choose_shadow`, the rule declared in docs/shield.md). Session 4, which
allowed action replaces a forbidden pick (``ShieldConfig.rank`` / ``nearest``):

    python benchmarks/shield_validate.py --margins 0.02 --leads 8 --models polyline \
        --shadows 0.25 --choices fused goal nearest goal+nearest

runs on the six sets of the timeout diagnosis (``SESSION4``: the five of
``daac.eval.validation`` plus cluttered-dense 200) and 200 cluttered-dense rooms
no diagnosis read (``FRESH4``), and applies :func:`choose_choice`. The amended
rule (docs/shield.md; the machine had no CPU for the first) runs
``--choices goal nearest --sets4 three-goals turtlebot3-world bookstore``.
Session 5 runs the same choices behind the recovery shield (``--shield-actions
spin-stop``) on all six ``SESSION4`` sets (docs/shield.md, "Session 5").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from daac.eval.factory import make_policy
from daac.eval.metrics import summarize
from daac.eval.runner import frozen_episodes, run_episodes
from daac.safety import ShieldConfig
from daac.safety.shield import SHIELD_MARGIN

SUITES = (
    ("cluttered", 200_000, None),
    ("cluttered-dense", 200_000, None),
    ("turtlebot3-world", 200_001, 50),
    ("bookstore", 200_004, 50),
)
# session 4: (name, scenario, seed, episodes), the timeout diagnosis's sets (docs/shield.md)
SESSION4 = (
    ("three-goals", "three-goals", 200_002, 10),
    ("bookstore", "bookstore", 200_004, 50),
    ("turtlebot3-world", "turtlebot3-world", 200_001, 50),
    ("open-corner", "open-corner", 200_003, 10),
    ("cluttered", "cluttered", 200_000, 100),
    ("cluttered-dense", "cluttered-dense", 200_000, 200),
)
FRESH4 = (1000, 200)  # cluttered-dense rooms 1000-1199 at seed 200000: read by no diagnosis
CHOICES = {  # --choices: (ShieldConfig.rank, ShieldConfig.nearest)
    "fused": ("fused", False),
    "goal": ("goal", False),
    "nearest": ("fused", True),
    "goal+nearest": ("goal", True),
}
SUCCESS_GAIN = 7  # session 4: a candidate needs this many more successes (> 1% of 620)
SLACK = 2  # collisions: pairs this close to the fewest count as equal
FRESH_FROM = 600  # session 3's diagnosis read cluttered-dense rooms 0-599 at seed 200000
SUCCESS_SLACK = 0.02  # session 3: the polyline may lose at most this share of successes


def choose(rows: list[dict]) -> dict:
    """The rule of the module docstring, applied to rows of {margin, lead, suites}."""

    def total(r: dict, key: str) -> int:
        return sum(s[key] for s in r["suites"].values())

    fewest = min(total(r, "collisions") for r in rows)
    keep = [r for r in rows if total(r, "collisions") <= fewest + SLACK]
    return max(keep, key=lambda r: (total(r, "successes"), -r["margin"], -r["lead"]))


def choose_model(rows: list[dict]) -> str:
    """Session 3's rule (docs/shield.md): "polyline" only if it beats "points" beyond the noise."""

    def total(model: str, key: str) -> int:
        (row,) = [r for r in rows if r["model"] == model]
        return sum(s[key] for s in row["suites"].values())

    episodes = sum(s["episodes"] for s in rows[0]["suites"].values())
    fewer = total("points", "collisions") - total("polyline", "collisions")
    lost = total("points", "successes") - total("polyline", "successes")
    return "polyline" if fewer >= SLACK + 1 and lost <= SUCCESS_SLACK * episodes else "points"


def choose_shadow(rows: list[dict]) -> dict:
    """Session 3's shadow rule (docs/shield.md): the fewest collisions, within ``SLACK`` equal;
    among them the most successes; ties: the longer shadow."""

    def total(r: dict, key: str) -> int:
        return sum(s[key] for s in r["suites"].values())

    fewest = min(total(r, "collisions") for r in rows)
    keep = [r for r in rows if total(r, "collisions") <= fewest + SLACK]
    return max(keep, key=lambda r: (total(r, "successes"), r["shadow"]))


def choose_choice(rows: list[dict]) -> str:
    """Session 4's rule (docs/shield.md): a candidate replaces "fused" only with at most
    ``SLACK`` more collisions and at least ``SUCCESS_GAIN`` more successes; among those the
    most successes, then fewer collisions, then the simpler (the order of ``CHOICES``)."""

    def total(r: dict, key: str) -> int:
        return sum(s[key] for s in r["suites"].values())

    (base,) = [r for r in rows if r["choice"] == "fused"]
    ok = [
        r
        for r in rows
        if r["choice"] != "fused"
        and total(r, "collisions") <= total(base, "collisions") + SLACK
        and total(r, "successes") >= total(base, "successes") + SUCCESS_GAIN
    ]
    if not ok:
        return "fused"
    order = list(CHOICES)
    best = max(
        ok,
        key=lambda r: (total(r, "successes"), -total(r, "collisions"), -order.index(r["choice"])),
    )
    return str(best["choice"])


def choose_margin(rows: list[dict], base_margin: float) -> float:
    """Session 5's margin rule behind the recovery shield (docs/shield.md): session 4's
    thresholds against ``base_margin``'s row; among those that pass the most successes, then
    fewer collisions, then the smaller margin."""

    def total(r: dict, key: str) -> int:
        return sum(s[key] for s in r["suites"].values())

    (base,) = [r for r in rows if r["margin"] == base_margin]
    ok = [
        r
        for r in rows
        if r is not base
        and total(r, "collisions") <= total(base, "collisions") + SLACK
        and total(r, "successes") >= total(base, "successes") + SUCCESS_GAIN
    ]
    if not ok:
        return base_margin
    best = max(ok, key=lambda r: (total(r, "successes"), -total(r, "collisions"), -r["margin"]))
    return float(best["margin"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="daac")
    ap.add_argument("--margins", type=float, nargs="+", default=[0.02, 0.04])
    ap.add_argument("--leads", type=float, nargs="+", default=[1.0, 2.0, 4.0])
    ap.add_argument(
        "--models",
        nargs="+",
        default=["points"],
        choices=["points", "polyline"],
        help="the scan as points and/or as a polyline (ShieldConfig.polyline)",
    )
    ap.add_argument("--episodes", type=int, default=200, help="generated rooms per suite")
    ap.add_argument(
        "--shadows",
        type=float,
        nargs="+",
        default=[float("inf")],
        help="session 3: metres a closed shadow edge reaches (polyline)",
    )
    ap.add_argument(
        "--fresh",
        type=int,
        default=0,
        help="session 3: also N cluttered-dense rooms at seed 200000 drawn after"
        " the 600 the diagnosis read (episodes 600 .. 600 + N - 1)",
    )
    ap.add_argument(
        "--choices",
        nargs="+",
        choices=list(CHOICES),
        help="session 4: which allowed action replaces a forbidden pick (ShieldConfig.rank /"
        " nearest); runs on the SESSION4 sets plus the FRESH4 rooms",
    )
    ap.add_argument(
        "--sets4",
        nargs="+",
        choices=[n for n, _, _, _ in SESSION4],
        help="session 4, amended rule: only these SESSION4 sets, and no FRESH4 rooms",
    )
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument(
        "--shield-actions",
        help="session 5: an action set whose extra actions the shield may run (spin-stop)",
    )
    ap.add_argument("--out", default="shield-validation.json")
    args = ap.parse_args()
    if args.choices and len(args.margins) > 1 and len(args.choices) > 1:
        ap.error("compare several --margins at one --choices, or several choices at one margin")
    suites = [
        (name, frozen_episodes(name, reps or args.episodes, seed), seed)
        for name, seed, reps in SUITES
    ]
    if args.fresh:  # rooms no diagnosis has read
        drawn = frozen_episodes("cluttered-dense", FRESH_FROM + args.fresh, 200_000)
        fresh = dataclasses.replace(drawn, episodes=drawn.episodes[FRESH_FROM:])
        suites.append(("cluttered-dense fresh", fresh, 200_000))
    if args.choices:
        suites4 = [
            (name, frozen_episodes(sc, n, seed), seed, n)
            for name, sc, seed, n in SESSION4
            if not args.sets4 or name in args.sets4
        ]
        if not args.sets4:
            start, n = FRESH4
            drawn = frozen_episodes("cluttered-dense", start + n, 200_000)
            fresh = dataclasses.replace(drawn, episodes=drawn.episodes[start:])
            suites4.append(("cluttered-dense fresh", fresh, 200_000, n))
        suites = [(name, sc, seed) for name, sc, seed, _ in suites4]
        counts = {name: n for name, _, _, n in suites4}
    else:
        counts = {}
    rows = []
    head = " | ".join(f"{n} succ / coll" for n, _, _ in suites)
    print(f"| scan | margin m | lead s | {head} |")
    print("|---|---|---|" + "---|" * len(suites))
    grid = [
        (mo, ma, le, sh, ch)
        for mo in args.models
        for ma in args.margins
        for le in args.leads
        for sh in (args.shadows if mo == "polyline" else [float("inf")])
        for ch in (args.choices or ["fused"])
    ]
    for model, margin, lead, shadow, choice in grid:
        rank, nearest = CHOICES[choice]
        cfg = ShieldConfig(
            margin=margin,
            lead=lead,
            polyline=model == "polyline",
            shadow=shadow,
            rank=rank,
            nearest=nearest,
        )
        policy = make_policy(args.policy, shield=cfg, shield_actions=args.shield_actions)
        row = {"model": model, "margin": margin, "lead": lead, "shadow": shadow, "suites": {}}
        row["choice"] = choice
        for name, sc, seed in suites:
            res = run_episodes(sc, policy, seed=seed, batch=args.batch, episodes=counts.get(name))
            s = summarize(res)
            row["suites"][name] = {
                "episodes": len(res),
                "success_rate": s["success_rate"],
                "collision_rate": s["collision_rate"],
                "successes": sum(r.success for r in res),
                "collisions": sum(r.outcome == "collision" for r in res),
                "override_rate": s["override_rate"],
            }
        rows.append(row)
        cells = " | ".join(
            f"{v['success_rate']:.1%} / {v['collision_rate']:.1%}" for v in row["suites"].values()
        )
        name = model if model == "points" else f"polyline, shadow {shadow:g} m"
        if args.choices:
            name += f", {choice}"
        print(f"| {name} | {margin:g} | {lead:g} | {cells} |", flush=True)
    if args.choices:

        def total(r: dict, key: str) -> int:
            return sum(s[key] for s in r["suites"].values())

        for r in rows:
            print(f"{r['choice']}, margin {r['margin']:g} m: collisions"
                  f" {total(r, 'collisions')}, successes {total(r, 'successes')}")  # fmt: skip
        if len(args.margins) > 1:  # session 5: margins at one choice, against the default's
            margin = choose_margin(rows, SHIELD_MARGIN)
            print(f"\nchosen by session 5's margin rule: {margin:g} m")
            out = {"rows": rows, "chosen_margin": margin}
        else:
            pick = choose_choice(rows) if "fused" in args.choices else "(no fused row)"
            print(f"\nchosen by session 4's rule: {pick}")
            out = {"rows": rows, "chosen_choice": pick}
    elif len(args.shadows) > 1:
        best = choose_shadow([r for r in rows if r["model"] == "polyline"])
        print(f"\nchosen by session 3's shadow rule: shadow {best['shadow']:g} m")
        out = {"rows": rows, "chosen_shadow": best}
    elif len(args.models) == 2 and len(rows) == 2:
        pick = choose_model(rows)
        print(f"\nchosen by session 3's rule: the scan as {pick}")
        out = {"rows": rows, "chosen_model": pick}
    else:
        best = choose([r for r in rows if r["model"] == args.models[0]])
        print(f"\nchosen by the rule: margin {best['margin']:g} m, lead {best['lead']:g} s")
        out = {"rows": rows, "chosen": best}
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
