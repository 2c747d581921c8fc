"""default_rule.py or ``daac eval`` with the shield's hold set (docs/shield.md, "Session 14").

    python benchmarks/shield_hold.py --hold-margin 0.01 rule --tenth partner --shield
    python benchmarks/shield_hold.py --hold-margin 0.01 eval turtlebot3-world --policy daac \\
        --shield --shield-actions spin-stop --d-g 1 --seed 1100001 --episodes 100 --record REC

``rule ARGS``: ``benchmarks/default_rule.py ARGS``, its own code, sets and printing;
``eval ARGS``: ``daac ARGS`` (the CLI's ``eval``). Every policy either builds behind
the shield (``make_policy(..., shield=True)``) gets ``ShieldConfig(hold_margin=H)``
instead of the default config, everything else as it is: the same measurement
with only the hold changed, without a code edit or an environment variable between
the runs. ``--hold-margin`` 0 is the shield as it is (off).
"""

from __future__ import annotations

import argparse
import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import daac.eval.factory as factory
from daac.safety import ShieldConfig

HERE = Path(__file__).resolve().parent


def with_hold(make: Callable[..., Any], hold_margin: float) -> Callable[..., Any]:
    """``make`` (``make_policy``) with ``shield=True`` read as the default config plus the hold."""
    config = ShieldConfig(hold_margin=hold_margin)

    @functools.wraps(make)
    def make_policy(*args: Any, **kw: Any) -> Any:
        if kw.get("shield") is True:
            kw["shield"] = config
        return make(*args, **kw)

    return make_policy


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold-margin", type=float, required=True, help="metres (0: off)")
    ap.add_argument("what", choices=("rule", "eval"), help="default_rule.py or daac eval")
    ap.add_argument("rest", nargs=argparse.REMAINDER, help="their own arguments")
    args = ap.parse_args(argv)
    try:
        ShieldConfig(hold_margin=args.hold_margin)
    except ValueError as e:  # one clear error for a bad value
        ap.error(str(e))
    print(f"shield hold_margin = {args.hold_margin:g} m", flush=True)
    if args.what == "rule":
        import default_rule as mod  # a sibling script, as seed_select imports goal_select

        mod.make_policy = with_hold(mod.make_policy, args.hold_margin)
        sys.argv = [str(HERE / "default_rule.py"), *args.rest]
        mod.main()
        return 0
    factory.make_policy = with_hold(factory.make_policy, args.hold_margin)  # what _cmd_eval imports
    from daac.cli import main as cli_main

    return int(cli_main(["eval", *args.rest]) or 0)


if __name__ == "__main__":
    sys.exit(main())
