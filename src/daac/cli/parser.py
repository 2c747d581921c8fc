"""The ``daac`` argument parser: every subcommand, its options, their help and defaults."""

from __future__ import annotations

import argparse
import math
import re
from typing import Any, NoReturn

from daac import argtypes as A
from daac.cli.commands import (
    _cmd_bench,
    _cmd_demo,
    _cmd_ensemble,
    _cmd_eval,
    _cmd_export,
    _cmd_plot,
    _cmd_render,
    _cmd_sweep,
    _cmd_train,
)
from daac.errors import did_you_mean
from daac.eval.setups import BENCH_ROWS, DEFAULT_SETUP, POLICY_NAMES, SETUPS

SKILLS = ("goal", "avoid", "e2e")  # what `daac train` trains: the two skills and the baseline


def _clip_distance(text: str) -> float:
    """--d-l: a distance in metres, or 'none' (infinity: no clipping)."""
    if text.lower() == "none":
        return math.inf
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a distance or 'none'") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0 m, got {value}")
    return value


BATCH_HELP = (
    "robots stepped together; with lidar noise on, the results depend on it (the batch's"
    " slots draw their noise from one stream in turn)"
)
WEIGHTS_HELP = "a shipped name, a model folder (model.json + model.safetensors) or a training run"


def _weights_args(p: argparse.ArgumentParser) -> None:
    """--goal-weights / --avoid-weights: the user's own networks for composed policies."""
    p.add_argument(
        "--goal-weights",
        metavar="NAME|DIR",
        help=f"Goal network of composed policies: {WEIGHTS_HELP} folder (default: goal)",
    )
    p.add_argument(
        "--avoid-weights",
        metavar="NAME|DIR",
        help=_Lazy(_avoid_weights_help),  # type: ignore[arg-type]
    )


def _avoid_weights_help() -> str:
    from daac.agents.pretrained import SHIPPED

    names = " | ".join(name for name, kind in SHIPPED.items() if kind == "avoid")
    return (
        f"Avoidance network of composed policies: {names}, a model folder or a training run"
        " folder (default: the setup's)"
    )


class _Lazy:
    """Help text computed only when help is shown (its choices live in modules that are
    slow to import, and ``daac CMD ...`` must not pay for them)."""

    def __init__(self, make: Any) -> None:
        self.make = make

    def __str__(self) -> str:
        return str(self.make())

    def strip(self) -> str:  # argparse asks before formatting
        return str(self).strip()


def _preset_help() -> str:
    from daac.agents.launch import DEFAULT_PRESETS, preset_names

    defaults = ", ".join(f"{k} {v}" for k, v in DEFAULT_PRESETS.items())
    return "one of " + ", ".join(preset_names()) + f" (default: {defaults})"


def _suites_help() -> str:
    from daac.bench import EXTRA_SUITES, SUITES

    return " ".join(SUITES) + " (default: these), or " + " ".join(EXTRA_SUITES)


class _Given(argparse.Action):
    """Store the value and note that it was given (``args.given``), for an option whose
    default is a value (``--setup``) but which is refused where it would do nothing."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        setattr(namespace, self.dest, values)
        namespace.given = {*getattr(namespace, "given", ()), self.dest}


class _Help(argparse.HelpFormatter):
    """Help that shows each option's default (unless None/False or the help already says)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = str(action.help or "")
        if (
            action.option_strings
            and action.default not in (None, False, argparse.SUPPRESS)
            and "default" not in text
        ):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    """argparse with daac's one-line errors: ``daac: error: --seed: ... (see daac eval -h)``."""

    def error(self, message: str) -> NoReturn:
        message = (
            message.replace("argument ", "", 1) if message.startswith("argument ") else message
        )
        choice = _INVALID_CHOICE.search(message)  # a typo of a subcommand or a choices option
        if choice is not None:
            options = re.findall(r"'([^']*)'", choice["options"]) or choice["options"].split(", ")
            hint = did_you_mean(choice["value"], options)
            message += f"; {hint}" if hint else ""
        self.exit(2, f"daac: error: {message} (see {self.prog} --help)\n")


_INVALID_CHOICE = re.compile(r"invalid choice: '(?P<value>[^']*)' \(choose from (?P<options>.*)\)")
"""argparse's words for a value not among an option's choices (Python 3.11-3.13)."""


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="daac",
        description="The daac command line: demo, train, eval, bench, render, plot, export,"
        " ensemble, sweep.",
        formatter_class=_Help,
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    t = sub.add_parser(
        "train", formatter_class=_Help, help="train a skill (goal, avoid) or the e2e baseline"
    )
    t.add_argument("skill", choices=SKILLS)
    t.add_argument("--preset", help=_Lazy(_preset_help))  # type: ignore[arg-type]
    t.add_argument("--config", help="YAML file of DQNConfig fields laid over the preset")
    t.add_argument("--set", action="append", metavar="KEY=VALUE", help="override one field")
    t.add_argument("--seed", type=A.SEED, help="run seed (default: the preset's)")
    t.add_argument(
        "--episodes",
        type=A.COUNT,
        help="total training episodes (DQN presets paper_*, fast_*; the pqn_* presets"
        " stop at their bar or at max_env_steps: --set max_env_steps=N)",
    )
    t.add_argument("--run-dir", help="output folder (default runs/SKILL-PRESET-seedS)")
    t.add_argument("--resume", action="store_true", help="continue a killed run in --run-dir")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument("--no-plot", action="store_true", help="skip the learning-curve picture")
    t.set_defaults(func=_cmd_train)

    d = sub.add_parser(
        "demo", formatter_class=_Help, help="the main job: DAAC drives the paper's scenarios"
    )
    d.add_argument("--out", default="demo-out", help="output folder (default demo-out/)")
    d.add_argument("--seed", type=A.SEED, default=0, help="seed of the episodes")
    d.add_argument("--weights", help="folder with goal/ and avoid/ checkpoints (default: shipped)")
    d.add_argument("--no-gif", action="store_true", help="skip the animation")
    _weights_args(d)
    d.set_defaults(func=_cmd_demo)

    e = sub.add_parser(
        "eval", formatter_class=_Help, help="run a policy on a scenario; metrics and JSON"
    )
    e.add_argument("scenario", help="built-in name or scenario YAML path")
    e.add_argument(
        "--policy",
        required=True,
        help=" | ".join(POLICY_NAMES)
        + " | MODULE:CALLABLE (your own Policy, see docs/composition.md)",
    )
    e.add_argument("--weights", help="folder with goal/, avoid/, e2e/ checkpoints")
    e.add_argument("--episodes", type=A.COUNT, help="runs (listed: repeats; generated: draws)")
    e.add_argument("--seed", type=A.SEED, default=0, help="seed of the noise and the draws")
    e.add_argument(
        "--batch",
        type=A.COUNT,
        default=64,
        help=BATCH_HELP + "; with --noise 0 a deterministic policy's do not",
    )
    e.add_argument("--json", help="write {summary, episodes} here")
    e.add_argument("--record", metavar="DIR", help="save each episode's trace (.npz) here")
    e.add_argument("--noise", type=A.real(0, 1), help="lidar noise std override, metres")
    setups = " | ".join(f"{n} (default)" if n == DEFAULT_SETUP else n for n in SETUPS)
    e.add_argument(
        "--setup",
        default=DEFAULT_SETUP,
        action=_Given,
        help=f"avoidance network + DAAC constants of composed policies: {setups}"
        " (daac.eval.setups.SETUPS)",
    )
    _weights_args(e)
    e.add_argument(
        "--k-d",
        type=A.real(0, lo_open=True),
        help="k_D of eq. (16) for daac (default: the setup's)",
    )
    e.add_argument(
        "--c-t",
        type=A.real(),
        help="c_T of eq. (16) for daac, with or without --planner (default: the setup's)",
    )
    e.add_argument(
        "--planner-c-t",
        type=A.real(),
        help="c_T of eq. (16) for daac behind --planner (default: the setup's planner_c_t,"
        " else its c_T)",
    )
    e.add_argument(
        "--d-g", type=A.real(0), help="D_g of eq. (15) for daac, metres (default: setup's)"
    )
    e.add_argument(
        "--d-l",
        type=_clip_distance,
        default=None,
        help="eq. (18): clip the Avoidance network's scan to this (metres; 'none' = raw scan;"
        " default: the setup's)",
    )
    e.add_argument(
        "--lam", type=A.LAM, help=f"lambda >= 0 of --policy fixed (default: {A.LAM_DEFAULT})"
    )
    e.add_argument("--shield", action="store_true", help="check every action (daac.safety)")
    e.add_argument(
        "--shield-actions",
        help="with --shield: an action set extending the policy's whose extra actions only the"
        " shield may run (recovery; e.g. spin-stop behind a Table 1 policy)",
    )
    e.add_argument(
        "--action-set", help="the robot's action set: table1 | spin-stop (default: the setup's)"
    )
    e.add_argument(
        "--planner",
        choices=("astar",),
        help="plan on the scenario's map (A*, inflated by the robot radius) and feed the"
        " policy the path's waypoints (scenarios with a map only)",
    )
    e.add_argument(
        "--planner-mark-scan",
        action="store_true",
        help="with --planner: mark each scan's returns in the robot's own costmap for the"
        " episode (an obstacle layer, so obstacles the map lacks enter its plans)",
    )
    e.add_argument(
        "--planner-rotate-to-path",
        type=A.real(0, math.pi),
        default=None,
        metavar="RAD",
        help="with --planner: on a new path whose carrot bears more than this, ask for an"
        " in-place turn toward it (run by --shield-actions spin-stop; 0 = never; default:"
        " pi/4, Nav2's rotation shim)",
    )
    e.add_argument(
        "--planner-rotate-inside-turn",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="with --planner: ask for that turn also while the carrot lies inside the"
        " sharpest forward turn's circle (default: on)",
    )
    e.set_defaults(func=_cmd_eval)

    b = sub.add_parser(
        "bench", formatter_class=_Help, help="every policy on every suite: one comparison table"
    )
    b.add_argument("--out", default="bench-out", help="output folder (results.md, .json, .csv)")
    b.add_argument(
        "--policies",
        nargs="+",
        help="table rows: a policy name, daac-paper / qd-paper for the paper setup, ROW+planner"
        f" for ROW behind the A* planner (map suites only; default: {' '.join(BENCH_ROWS)})",
    )
    b.add_argument("--suites", nargs="+", help=_Lazy(_suites_help))  # type: ignore[arg-type]
    b.add_argument("--weights", help="folder with goal/, avoid/, e2e/ checkpoints")
    b.add_argument("--batch", type=A.COUNT, default=64, help=BATCH_HELP)
    _weights_args(b)
    b.add_argument("--shield", action="store_true", help="add a +shield row for every policy")
    b.add_argument(
        "--shield-actions",
        help="with --shield: the added rows' shield may also run this set's extra actions"
        " (ROW+shield-spin-stop: recovery behind a Table 1 policy)",
    )
    b.add_argument("--quiet", action="store_true", help="no progress output")
    b.set_defaults(func=_cmd_bench)

    r = sub.add_parser(
        "render",
        formatter_class=_Help,
        help="pictures / GIFs of recorded episodes (no re-simulation)",
    )
    r.add_argument("traces", nargs="+", help=".npz traces (overlaid in one picture)")
    r.add_argument("--out", default="render-out", help="output folder")
    r.add_argument("--gif", action="store_true", help="also write an animation per trace")
    r.add_argument("--fps", type=A.integer(1, 100), default=10, help="frames a second")
    r.add_argument(
        "--color",
        help="trace array to colour by ('none' = plain; default: lam, where a trace has it)",
    )
    r.add_argument("--no-timeline", action="store_true", help="skip the timeline pictures")
    r.set_defaults(func=_cmd_render)

    x = sub.add_parser(
        "export",
        formatter_class=_Help,
        help="write a composed policy as a torch-free navigator folder",
    )
    x.add_argument("--out", required=True, help="folder to write (daac.runtime.Navigator.load)")
    x.add_argument("--setup", default=DEFAULT_SETUP, help=f"avoid net + constants: {setups}")
    x.add_argument("--rule", default="daac", help="daac | qd | goal | avoid | fixed")
    x.add_argument(
        "--lam", type=A.LAM, help=f"lambda >= 0 of --rule fixed (default: {A.LAM_DEFAULT})"
    )
    x.add_argument(
        "--planner-c-t",
        type=A.real(),
        metavar="C",
        help="--rule daac: c_T of eq. (16) on a followed path, rule.planner_c_t (default:"
        " the setup's planner_c_t; null: its c_T)",
    )
    _weights_args(x)
    x.add_argument("--weights", help="folder the shipped names are looked up in")
    x.set_defaults(func=_cmd_export)

    en = sub.add_parser(
        "ensemble",
        formatter_class=_Help,
        help="combine trained networks of one kind into one: the mean (or min) of their Q and V",
    )
    en.add_argument("--out", required=True, help="new folder (use it as --avoid-weights OUT)")
    en.add_argument(
        "--combine",
        choices=("mean", "min"),
        default="mean",
        help="how the members answer: their mean Q and V, or the lowest member's (pessimistic)",
    )
    en.add_argument(
        "--kind", choices=("goal", "avoid"), help="network kind (default avoid; --sweep: its skill)"
    )
    en.add_argument("members", nargs="*", help=f"two or more: {WEIGHTS_HELP}")
    en.add_argument(
        "--sweep", metavar="DIR", help="instead of members: the done trials of this `daac sweep`"
    )
    en.add_argument("--label", help="--sweep: the grid combination (sweep.md's row label)")
    en.add_argument(
        "--passed", action="store_true", help="--sweep: only trials that stopped at their bar"
    )
    en.add_argument(
        "--min-success",
        type=A.real(0, 1),
        metavar="RATE",
        help="--sweep: only trials whose eval success rate is at least RATE",
    )
    en.set_defaults(func=_cmd_ensemble)

    sw = sub.add_parser(
        "sweep", formatter_class=_Help, help="train seeds x constants on Ray Tune (docs/SWEEP.md)"
    )
    sw.add_argument("spec", help="sweep spec YAML (skill, preset, seeds, grid, set, eval)")
    sw.add_argument("--out", help="output folder (default sweeps/SPEC-NAME); rerun to resume")
    sw.add_argument("--address", help="join this Ray cluster (default: start Ray locally)")
    sw.add_argument("--quiet", action="store_true", help="no Ray Tune progress output")
    sw.set_defaults(func=_cmd_sweep)

    pl = sub.add_parser(
        "plot",
        formatter_class=_Help,
        help="learning curves (Figs. 6, 7) of training runs; several: mean and 95%% band",
    )
    pl.add_argument("what", choices=("curves",))
    pl.add_argument("runs", nargs="+", help="run folders")
    pl.add_argument("--out", help="output PNG (one run; several: default curves.png)")
    pl.add_argument(
        "--each", action="store_true", help="several runs: one curve.png per run, no band"
    )
    pl.add_argument(
        "--x",
        choices=("episode", "env_steps", "wall_time"),
        default="episode",
        help="x axis of the band over several runs",
    )
    pl.add_argument("--window", type=A.COUNT, default=10, help="moving-average window (paper: 10)")
    pl.set_defaults(func=_cmd_plot)
    return p
