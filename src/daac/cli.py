"""The ``daac`` command line: demo, train, eval, bench, render, plot.

Every subcommand imports what it needs lazily (``daac --help`` stays fast).
Bad input (a scenario, a checkpoint, an option) prints one line naming the
file, the field and what was expected, and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from daac.errors import DaacInputError

POLICIES = ("daac", "qd", "goal", "avoid", "e2e", "dwa")


def _cmd_train(args: argparse.Namespace) -> int:
    import json

    from daac.agents.config import PRESETS, config_from_dict
    from daac.agents.dqn import train

    preset = args.preset or f"fast_{args.skill}"
    overrides: dict[str, object] = {}
    if args.config:
        import yaml

        path = Path(args.config)
        if not path.is_file():
            raise DaacInputError("file not found", file=path)
        data = yaml.safe_load(path.read_text()) or {}
        if not isinstance(data, dict):
            raise DaacInputError("not a mapping of config keys", file=path)
        overrides.update(data)
    for item in args.set or []:
        key, _, raw = item.partition("=")
        if not _:
            raise DaacInputError(f"'{item}' is not KEY=VALUE", field="--set")
        import yaml

        overrides[key.strip()] = yaml.safe_load(raw)
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.episodes is not None:
        overrides["total_episodes"] = args.episodes
    config = config_from_dict(overrides, base=preset, file=args.config)
    want = {
        "goal": "daac/GoalReaching-v0",
        "avoid": "daac/ObstacleAvoidance-v0",
        "e2e": "daac/Navigation-v0",
    }[args.skill]
    if config.env_id != want:
        raise DaacInputError(
            f"preset '{preset}' trains {config.env_id}, not the {args.skill} skill",
            field="--preset",
            expected=", ".join(sorted(PRESETS)),
        )
    run_dir = Path(args.run_dir or f"runs/{args.skill}-{preset}-seed{config.seed}")
    result = train(config, run_dir, resume=args.resume, progress=not args.quiet)
    print(json.dumps(result.to_dict(), indent=2))
    if not args.no_plot:
        from daac.viz.curves import plot_curves

        out = run_dir / "curve.png"
        plot_curves(run_dir, out)
        print(f"learning curve: {out}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from daac.viz.curves import plot_curves

    for run in args.runs:
        out = Path(args.out) if args.out and len(args.runs) == 1 else Path(run) / "curve.png"
        plot_curves(run, out, window=args.window)
        print(out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="daac", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    t = sub.add_parser("train", help="train a skill (goal, avoid) or the e2e baseline")
    t.add_argument("skill", choices=("goal", "avoid", "e2e"))
    t.add_argument("--preset", help="fast_goal, fast_avoid, paper_goal, paper_avoid, ...")
    t.add_argument("--config", help="YAML file of DQNConfig fields laid over the preset")
    t.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one field")
    t.add_argument("--seed", type=int)
    t.add_argument("--episodes", type=int, help="total training episodes")
    t.add_argument("--run-dir", help="output folder (default runs/SKILL-PRESET-seedS)")
    t.add_argument("--resume", action="store_true", help="continue a killed run in --run-dir")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument("--no-plot", action="store_true", help="skip the learning-curve picture")
    t.set_defaults(func=_cmd_train)

    pl = sub.add_parser("plot", help="plot learning curves (Figs. 6, 7) of training runs")
    pl.add_argument("what", choices=("curves",))
    pl.add_argument("runs", nargs="+", help="run folders")
    pl.add_argument("--out", help="output PNG (one run)")
    pl.add_argument("--window", type=int, default=10, help="moving-average window (paper: 10)")
    pl.set_defaults(func=_cmd_plot)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``daac`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DaacInputError as e:
        print(f"daac: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("daac: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
