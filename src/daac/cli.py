"""The ``daac`` command line: demo, train, eval, bench, render, plot, export.

Every subcommand imports what it needs lazily (``daac --help`` stays fast).
Bad input (a scenario, a checkpoint, an option) prints one line naming the
file, the field and what was expected, and exits with status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from daac import argtypes as A
from daac.errors import DaacInputError, unknown_choice
from daac.eval.setups import BENCH_ROWS, DEFAULT_SETUP, POLICY_NAMES, SETUPS

if TYPE_CHECKING:
    from daac.eval.setups import Setup

SKILLS = ("goal", "avoid", "e2e")  # what `daac train` trains: the two skills and the baseline


def _cmd_demo(args: argparse.Namespace) -> int:
    from daac.demo import run_demo

    run_demo(
        args.out,
        seed=args.seed,
        gif=not args.no_gif,
        weights_dir=args.weights,
        goal_weights=args.goal_weights,
        avoid_weights=args.avoid_weights,
    )
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from daac._io import check_output_path, ensure_dir, safe_name
    from daac.eval.factory import COMPOSED, load_user_policy, make_policy
    from daac.eval.metrics import summarize, summary_lines, write_json
    from daac.eval.runner import run_episodes
    from daac.eval.trace import save_trace
    from daac.sim.action_sets import action_table
    from daac.sim.builtin import load_scenario

    if args.json:
        check_output_path(args.json)
    if args.record:
        ensure_dir(args.record, "--record folder")
    scenario = load_scenario(args.scenario)
    if args.planner is not None:
        from daac.eval.planned import require_map

        require_map(scenario, args.planner)
    setup = _setup_from_args(args)
    acts = args.action_set or (setup.action_set if args.policy in COMPOSED else None)
    if acts is not None:  # the robot drives with this action set
        robot = dataclasses.replace(
            scenario.robot, actions=action_table(acts, field="--action-set")
        )
        scenario = dataclasses.replace(scenario, robot=robot)
    policy = (
        load_user_policy(args.policy)
        if ":" in args.policy
        else make_policy(
            args.policy,
            weights_dir=args.weights,
            robot=scenario.robot,
            lidar=scenario.lidar,
            setup=setup,
            lam=args.lam,
            planner=args.planner,
            shield=args.shield,
            goal_weights=args.goal_weights,
        )
    )
    results = run_episodes(
        scenario,
        policy,
        episodes=args.episodes,
        seed=args.seed,
        batch=args.batch,
        record=args.record is not None,
        noise_std=args.noise,
    )
    summary = summarize(results)
    if args.json:
        from daac.eval.provenance import provenance

        where = {"scenario": args.scenario, "episodes": args.episodes, "batch": args.batch}
        noise = args.noise if args.noise is not None else scenario.lidar.noise_std
        prov = provenance(policy, seed=args.seed, noise_std=noise, setup=args.setup, **where)
        write_json(args.json, results, summary, prov)
    if args.record:
        for r in results:
            name = f"{safe_name(r.scenario)}__{safe_name(r.policy)}__{r.index:04d}.npz"
            save_trace(r, Path(args.record) / name)
    print(f"{policy.name} on {scenario.name}:")
    print(summary_lines(summary, note=_success_note(scenario)))
    return 0


def _success_note(scenario: Any) -> str | None:
    """What success means when it isn't 'every goal reached'."""
    if getattr(scenario, "max_goals", 1) < 1:
        return "success = survived to the step cap without a collision (no goals)"
    return None


def _setup_from_args(args: argparse.Namespace) -> Setup:
    """--setup, with any of --avoid-weights / --k-d / --c-t / --d-l / --d-g laid over it."""
    from daac.eval.setups import setup_named

    over = {
        "avoid_weights": args.avoid_weights,
        "k_d": args.k_d,
        "c_t": args.c_t,
        "d_close": args.d_g,
    }
    changes: dict[str, Any] = {k: v for k, v in over.items() if v is not None}
    if args.d_l is not None:
        changes["d_l"] = None if math.isinf(args.d_l) else args.d_l
    return dataclasses.replace(setup_named(args.setup), **changes)


def _cmd_bench(args: argparse.Namespace) -> int:
    from daac.bench import SUITES, run_bench
    from daac.eval.factory import policy_for_row

    names = args.policies or list(BENCH_ROWS)
    if args.shield:  # every row also behind the shield
        names += [f"{n}+shield" for n in names if not n.endswith("+shield")]
        names = list(dict.fromkeys(names))
    mine = {"goal_weights": args.goal_weights, "avoid_weights": args.avoid_weights}
    policies = {n: policy_for_row(n, weights_dir=args.weights, **mine) for n in names}
    for k in args.suites or []:
        if k not in SUITES:
            raise unknown_choice("suite", k, SUITES, field="--suites")
    suites = SUITES if not args.suites else {k: SUITES[k] for k in args.suites}
    run_bench(policies, args.out, suites=suites, batch=args.batch, progress=not args.quiet)
    print((Path(args.out) / "results.md").read_text())
    print(f"results in {Path(args.out).resolve()}/")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from daac.eval.trace import load_trace
    from daac.viz.animation import save_gif
    from daac.viz.timeline import plot_timeline
    from daac.viz.trajectories import plot_trajectories

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    traces = []
    for p in args.traces:
        if not Path(p).is_file():
            raise DaacInputError(
                "no such recorded episode",
                file=p,
                expected="a .npz written by `daac eval --record` or `daac demo`",
            )
        traces.append(load_trace(p))
    stem = Path(args.traces[0]).stem
    color = None if args.color == "none" else args.color
    written = [plot_trajectories(traces, out / f"{stem}-trajectory.png", color_by=color)]
    if not args.no_timeline:
        written += [
            plot_timeline(t, out / f"{Path(p).stem}-timeline.png")
            for t, p in zip(traces, args.traces, strict=True)
        ]
    if args.gif:
        written += [
            save_gif(t, out / f"{Path(p).stem}.gif", fps=args.fps)
            for t, p in zip(traces, args.traces, strict=True)
        ]
    for w in written:
        print(w)
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    import json

    from daac.agents.launch import build_config, default_preset, run_training
    from daac.overrides import check_skill, config_overrides, saved_run_config

    preset = args.preset or default_preset(args.skill)
    base = build_config(args.skill, preset, {})  # an unknown --preset fails here
    seed = args.seed if args.seed is not None else base.seed
    run_dir = Path(args.run_dir or f"runs/{args.skill}-{preset}-seed{seed}")
    origin = f"preset '{preset}'"
    base_doc = base.to_dict()
    if args.resume:
        # the run's own saved config (budget included) is the base; CLI flags the only changes
        base_doc = saved_run_config(run_dir)
        origin = f"the run in {run_dir}"
    elif (run_dir / "state" / "state.json").exists() or (run_dir / "episodes.csv").exists():
        raise DaacInputError(
            "run directory already holds a run",
            file=run_dir,
            hint=f"continue it with `daac train {args.skill} --run-dir {run_dir} --resume`,"
            " or choose a new --run-dir",
        )
    overrides = config_overrides(base_doc, args.config, args.set or [])
    if args.resume:
        overrides = {**base_doc, **overrides}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.episodes is not None:
        if "total_episodes" not in base_doc:
            raise DaacInputError(
                f"preset '{preset}' has no episode budget: it stops at quality or after"
                " max_env_steps",
                field="--episodes",
                expected=f"--set max_env_steps=N for '{preset}', or an episode-budget preset"
                " (e.g. --preset fast_goal)",
            )
        overrides["total_episodes"] = args.episodes
    config = build_config(args.skill, preset, overrides, file=args.config)
    check_skill(args.skill, config.env_id, getattr(config, "network", None) or {}, origin)
    result = run_training(config, run_dir, resume=args.resume, progress=not args.quiet)
    print(json.dumps(result, indent=2))
    if not args.no_plot:
        from daac.viz.curves import plot_curves

        out = run_dir / "curve.png"
        plot_curves(run_dir, out)
        print(f"learning curve: {out}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from daac.sweep.spec import load_spec

    spec = load_spec(args.spec)
    try:
        from daac.sweep.ray_runner import run_sweep
    except ImportError as exc:  # ray is an optional extra
        raise DaacInputError(
            f"daac sweep needs Ray Tune ({exc})", hint="pip install 'daac[ray]'"
        ) from None
    out = Path(args.out or f"sweeps/{Path(args.spec).stem}")
    records = run_sweep(spec, out, address=args.address, progress=not args.quiet)
    print((out / "sweep.md").read_text())
    failed = [r["trial"] for r in records if r["status"] != "done"]
    print(f"{len(records) - len(failed)}/{len(records)} trials done; records in {out}/sweep.json")
    return 1 if failed else 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from daac.viz.curves import plot_curves

    if len(args.runs) > 1 and not args.each:  # several seeds: their mean and a 95% band
        from daac.viz.seed_curves import plot_seed_curves

        out = Path(args.out or "curves.png")
        print(plot_seed_curves(args.runs, out, window=args.window, x=args.x))
        return 0
    for run in args.runs:
        out = Path(args.out) if args.out and len(args.runs) == 1 else Path(run) / "curve.png"
        plot_curves(run, out, window=args.window)
        print(out)
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    from daac.eval.export import export_navigator
    from daac.eval.setups import setup_named

    setup = setup_named(args.setup)
    out = export_navigator(
        args.out,
        setup,
        rule_name=args.rule,
        lam=args.lam,
        goal_weights=args.goal_weights,
        avoid_weights=args.avoid_weights,
        weights_dir=args.weights,
        setup_name=args.setup,
    )
    print(f"navigator ({args.rule}, setup {args.setup}) written to {out}/")
    return 0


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
        help="Avoidance network of composed policies: avoid-seek | avoid-margin | avoid,"
        " a model folder or a training run folder (default: the setup's)",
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
    from daac.agents.config import PRESETS

    return "one of " + ", ".join(PRESETS) + " (default: fast_SKILL)"


def _suites_help() -> str:
    from daac.bench import SUITES

    return " ".join(SUITES) + " (default: all)"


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
        self.exit(2, f"daac: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="daac",
        description=__doc__.splitlines()[0],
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
    t.add_argument("--episodes", type=A.COUNT, help="total training episodes")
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
    e.add_argument("--batch", type=A.COUNT, default=64, help="robots stepped together")
    e.add_argument("--json", help="write {summary, episodes} here")
    e.add_argument("--record", metavar="DIR", help="save each episode's trace (.npz) here")
    e.add_argument("--noise", type=A.real(0, 1), help="lidar noise std override, metres")
    setups = " | ".join(f"{n} (default)" if n == DEFAULT_SETUP else n for n in SETUPS)
    e.add_argument(
        "--setup",
        default=DEFAULT_SETUP,
        help=f"avoidance network + DAAC constants of composed policies: {setups}"
        " (daac.eval.setups.SETUPS)",
    )
    _weights_args(e)
    e.add_argument(
        "--k-d",
        type=A.real(0, lo_open=True),
        help="k_D of eq. (16) for daac (default: the setup's)",
    )
    e.add_argument("--c-t", type=A.real(), help="c_T of eq. (16) for daac (default: the setup's)")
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
    e.add_argument("--lam", type=A.real(0, 1), default=1.0, help="lambda of --policy fixed")
    e.add_argument("--shield", action="store_true", help="check every action (daac.safety)")
    e.add_argument(
        "--action-set", help="the robot's action set: table1 | spin-stop (default: the setup's)"
    )
    e.add_argument(
        "--planner",
        choices=("astar",),
        help="plan on the scenario's map (A*, inflated by the robot radius) and feed the"
        " policy the path's waypoints (scenarios with a map only)",
    )
    e.set_defaults(func=_cmd_eval)

    b = sub.add_parser(
        "bench", formatter_class=_Help, help="every policy on every suite: one comparison table"
    )
    b.add_argument("--out", default="bench-out")
    b.add_argument(
        "--policies",
        nargs="+",
        help="table rows: a policy name, daac-paper / qd-paper for the paper setup, ROW+planner"
        f" for ROW behind the A* planner (map suites only; default: {' '.join(BENCH_ROWS)})",
    )
    b.add_argument("--suites", nargs="+", help=_Lazy(_suites_help))  # type: ignore[arg-type]
    b.add_argument("--weights", help="folder with goal/, avoid/, e2e/ checkpoints")
    b.add_argument("--batch", type=A.COUNT, default=64, help="robots stepped together")
    _weights_args(b)
    b.add_argument("--shield", action="store_true", help="add a +shield row for every policy")
    b.add_argument("--quiet", action="store_true")
    b.set_defaults(func=_cmd_bench)

    r = sub.add_parser(
        "render",
        formatter_class=_Help,
        help="pictures / GIFs of recorded episodes (no re-simulation)",
    )
    r.add_argument("traces", nargs="+", help=".npz traces (overlaid in one picture)")
    r.add_argument("--out", default="render-out")
    r.add_argument("--gif", action="store_true", help="also write an animation per trace")
    r.add_argument("--fps", type=A.integer(1, 100), default=10, help="frames a second")
    r.add_argument("--color", default="lam", help="trace array to colour by ('none' = plain)")
    r.add_argument("--no-timeline", action="store_true")
    r.set_defaults(func=_cmd_render)

    x = sub.add_parser("export", help="write a composed policy as a torch-free navigator folder")
    x.add_argument("--out", required=True, help="folder to write (daac.runtime.Navigator.load)")
    x.add_argument("--setup", default="seek", help="seek (default) | paper: avoid net + constants")
    x.add_argument("--rule", default="daac", help="daac | qd | goal | avoid | fixed")
    x.add_argument("--lam", type=float, default=1.0, help="lambda of --rule fixed")
    x.add_argument("--goal-weights", default="goal", help="shipped name or checkpoint folder")
    x.add_argument("--avoid-weights", help="shipped name or checkpoint folder (default: setup's)")
    x.add_argument("--weights", help="folder the shipped names are looked up in")
    x.set_defaults(func=_cmd_export)

    sw = sub.add_parser("sweep", help="train seeds x constants on Ray Tune (docs/SWEEP.md)")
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
    except BrokenPipeError:  # `daac ... | head`: the reader left; say nothing more
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == "__main__":
    sys.exit(main())
