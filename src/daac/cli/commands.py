"""What each ``daac`` subcommand does, given its parsed arguments.

Every command imports what it needs lazily (``daac --help`` stays fast).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from daac import argtypes as A
from daac.errors import DaacInputError, did_you_mean, unknown_choice
from daac.eval.setups import BENCH_ROWS

if TYPE_CHECKING:
    from daac.eval.setups import Setup
    from daac.planning import PlannerConfig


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


def _planner_config(args: argparse.Namespace) -> PlannerConfig | None:
    """The planner's config from ``daac eval``'s --planner-* flags (None: the default)."""
    from daac.planning import PlannerConfig

    changes: dict[str, Any] = {}
    if args.planner_mark_scan:
        changes["mark_scan"] = True
    if args.planner_rotate_to_path is not None:
        changes["rotate_to_path"] = args.planner_rotate_to_path
    if args.planner_rotate_inside_turn is not None:
        changes["rotate_inside_turn"] = args.planner_rotate_inside_turn
    return PlannerConfig(**changes) if changes else None


def _cmd_eval(args: argparse.Namespace) -> int:
    from daac._io import check_not_an_input, check_output_path, ensure_dir, safe_name
    from daac.eval.factory import COMPOSED, load_user_policy, make_policy
    from daac.eval.metrics import summarize, summary_lines, write_json
    from daac.eval.runner import run_episodes
    from daac.eval.trace import save_trace
    from daac.sim.action_sets import action_table
    from daac.sim.builtin import load_scenario

    daac_only = (("--k-d", args.k_d), ("--c-t", args.c_t), ("--d-g", args.d_g))
    for flag, value in (*daac_only, ("--planner-c-t", args.planner_c_t)):
        if value is not None and args.policy != "daac":  # eqs. (15)-(16) are DAAC's only
            raise DaacInputError(
                f"{flag} with --policy {args.policy}", field=flag,
                expected="--policy daac (a constant of eqs. (15)-(16), which only DAAC runs)",
            )  # fmt: skip
    _refuse_idle_options(args)
    if args.json:
        check_output_path(args.json)
        check_not_an_input(args.json, {"scenario file": args.scenario}, "--json")
    if args.record:
        ensure_dir(args.record, "--record folder")
    scenario = load_scenario(args.scenario)
    if args.planner is not None:
        from daac.eval.planned import require_map

        require_map(scenario, args.planner)
    elif args.planner_c_t is not None:
        raise DaacInputError(
            "a planner threshold without the planner", field="--planner-c-t",
            expected="--planner astar",
        )  # fmt: skip
    elif args.planner_mark_scan:
        raise DaacInputError(
            "scan marking without the planner", field="--planner-mark-scan",
            expected="--planner astar",
        )  # fmt: skip
    elif args.planner_rotate_to_path is not None or args.planner_rotate_inside_turn is not None:
        flag = (
            "--planner-rotate-to-path"
            if args.planner_rotate_to_path is not None
            else "--planner-rotate-inside-turn"
        )
        raise DaacInputError(
            "a rotation option without the planner", field=flag, expected="--planner astar"
        )
    setup = _setup_from_args(args)
    acts = args.action_set or (setup.action_set if args.policy in COMPOSED else None)
    if acts is not None:  # the robot drives with this action set
        robot = dataclasses.replace(
            scenario.robot, actions=action_table(acts, field="--action-set")
        )
        scenario = dataclasses.replace(scenario, robot=robot)
    try:
        policy = (
            load_user_policy(args.policy)
            if ":" in args.policy
            else make_policy(
                args.policy,
                weights_dir=args.weights,
                robot=scenario.robot,
                lidar=scenario.lidar,
                setup=setup,
                lam=A.LAM_DEFAULT if args.lam is None else args.lam,
                planner=args.planner,
                planner_config=_planner_config(args),
                shield=args.shield,
                shield_actions=args.shield_actions,
                goal_weights=args.goal_weights,
            )
        )
    except DaacInputError as exc:  # the scenario's lidar the network cannot take: its file
        file = _scenario_file(args.scenario)
        if file is None or not (exc.field or "").startswith("lidar."):
            raise
        raise exc.in_file(file) from None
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


def _scenario_file(name: str) -> str | None:
    """``daac eval SCENARIO``'s file, or None for a built-in scenario."""
    from daac.sim.builtin import scenario_names

    return None if name in scenario_names() else name


def _refuse_idle_options(args: argparse.Namespace) -> None:
    """An option the chosen policy would not use is one error, as --k-d is for a policy
    that does not run eq. (16): --weights with a policy that loads none (dwa, your own);
    --lam outside --policy fixed; --setup, --d-l and the skill weights with a policy
    built from no skill networks (dwa, e2e, your own); and the weights of a skill the
    rule gives no weight (--avoid-weights with --policy goal), or --d-l, which clips
    only the Avoidance network's scan."""
    from daac.eval.factory import COMPOSED

    policy = args.policy
    if args.weights is not None and (policy == "dwa" or ":" in policy):
        raise DaacInputError(
            f"--weights with --policy {policy}",
            field="--weights",
            expected="a policy built from checkpoints: " + " | ".join((*COMPOSED, "e2e")),
            hint=f"--policy {policy} loads no weights",
        )
    if args.lam is not None and policy != "fixed":
        raise DaacInputError(
            f"--lam with --policy {policy}",
            field="--lam",
            expected="--policy fixed (its constant lambda)",
        )
    skill_options = {
        "--setup": "setup" in getattr(args, "given", ()),
        "--d-l": args.d_l is not None,
        "--goal-weights": args.goal_weights is not None,
        "--avoid-weights": args.avoid_weights is not None,
    }
    if policy not in COMPOSED:
        for flag, given in skill_options.items():
            if given:
                raise DaacInputError(
                    f"{flag} with --policy {policy}",
                    field=flag,
                    expected="a policy composed of a Goal and an Avoidance network: "
                    + " | ".join(COMPOSED),
                    hint=f"--policy {policy} runs no Goal or Avoidance network",
                )
        return
    _refuse_unweighed(policy, args.lam, skill_options, "--policy")


def _refuse_unweighed(
    name: str, lam: float | None, given: Mapping[str, bool], option: str = "--policy"
) -> None:
    """--goal-weights, --avoid-weights or --d-l (it clips only the Avoidance network's scan)
    given for a composition rule ``name`` (``daac eval --policy``, ``daac export --rule``)
    that gives that network no weight, as --avoid-weights with goal or fixed --lam 0."""
    from daac.compose.rules import weighs_avoid, weighs_goal
    from daac.eval.factory import COMPOSED, composition_rule
    from daac.eval.setups import DEFAULT_SETUP, SETUPS

    lam = A.LAM_DEFAULT if lam is None else lam
    rule = composition_rule(name, SETUPS[DEFAULT_SETUP], lam=lam)  # which skills it weighs
    named = f"{option} {name}" + (f" --lam {lam:g}" if name == "fixed" else "")
    what = "a policy" if option == "--policy" else "a rule"
    for flag, skill, weighs in (
        ("--goal-weights", "Goal", weighs_goal),
        ("--avoid-weights", "Avoidance", weighs_avoid),
        ("--d-l", "Avoidance", weighs_avoid),
    ):
        if given.get(flag) and not weighs(rule):
            users = [p for p in COMPOSED if weighs(composition_rule(p, SETUPS[DEFAULT_SETUP]))]
            raise DaacInputError(
                f"{flag} with {named}",
                field=flag,
                expected=f"{what} that runs the {skill} network: " + " | ".join(users),
                hint=f"{named} runs no {skill} network",
            )


def _success_note(scenario: Any) -> str | None:
    """What success means when it isn't 'every goal reached'."""
    if getattr(scenario, "max_goals", 1) < 1:
        return "success = survived to the step cap without a collision (no goals)"
    return None


def _setup_from_args(args: argparse.Namespace) -> Setup:
    """--setup, with any of --avoid-weights / --k-d / --c-t / --planner-c-t / --d-l / --d-g
    laid over it. A --c-t alone holds behind the planner too (it replaces planner_c_t)."""
    from daac.eval.setups import setup_named

    over = {
        "avoid_weights": args.avoid_weights,
        "k_d": args.k_d,
        "c_t": args.c_t,
        "d_close": args.d_g,
    }
    changes: dict[str, Any] = {k: v for k, v in over.items() if v is not None}
    if args.c_t is not None or args.planner_c_t is not None:
        changes["planner_c_t"] = args.planner_c_t
    if args.d_l is not None:
        changes["d_l"] = None if math.isinf(args.d_l) else args.d_l
    return dataclasses.replace(setup_named(args.setup), **changes)


def _cmd_bench(args: argparse.Namespace) -> int:
    from daac.bench import EXTRA_SUITES, SUITES, run_bench
    from daac.eval.factory import policy_for_row

    names = args.policies or list(BENCH_ROWS)
    if args.shield_actions and not args.shield:
        raise DaacInputError(
            "shield actions without the shield", field="--shield-actions", expected="--shield"
        )
    if args.shield_actions:  # named as the user wrote it, not as the rows it makes
        from daac.sim.action_sets import action_table

        action_table(args.shield_actions, field="--shield-actions")
    if args.shield:  # every unshielded row also behind the shield (with its recovery actions)
        suffix = "+shield" + (f"-{args.shield_actions}" if args.shield_actions else "")
        names += [n + suffix for n in names if "+shield" not in n]
        names = list(dict.fromkeys(names))
    mine = {"goal_weights": args.goal_weights, "avoid_weights": args.avoid_weights}
    policies = {n: policy_for_row(n, weights_dir=args.weights, **mine) for n in names}
    known = {**SUITES, **EXTRA_SUITES}
    for k in args.suites or []:
        if k not in known:
            raise unknown_choice("suite", k, known, field="--suites")
    suites = SUITES if not args.suites else {k: known[k] for k in args.suites}
    run_bench(policies, args.out, suites=suites, batch=args.batch, progress=not args.quiet)
    print((Path(args.out) / "results.md").read_text())
    print(f"results in {Path(args.out).resolve()}/")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from daac._io import check_dir, ensure_dir
    from daac.eval.trace import load_trace
    from daac.viz._common import distinct_stems
    from daac.viz.animation import save_gif
    from daac.viz.timeline import plot_timeline
    from daac.viz.trajectories import check_color, plot_trajectories

    check_dir(args.out, "--out folder")  # a file in the way: refused before the traces load
    distinct_stems(args.traces)  # pictures are named after their traces: none overwritten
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
    color = _trace_color(args.color, traces, args.traces)
    check_color(traces, color, args.traces)  # one value a step to colour it by
    out = ensure_dir(args.out, "--out folder")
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


def _trace_color(name: str | None, traces: list[Any], paths: list[str]) -> str | None:
    """``--color``: an array some trace holds (default ``lam`` where a trace has it), or
    None for plain colours ('none'); a name no trace holds is one error, with a did-you-mean."""
    if name == "none":
        return None
    held = [set(getattr(t.trace, "policy_data", ())) for t in traces]  # lam, v_o, q_g, ...
    if name is None or any(name in h for h in held):
        return name or "lam"
    arrays = sorted(set().union(*held))
    one = len(traces) == 1
    raise DaacInputError(
        f"the trace has no array {name!r}" if one else f"no trace has an array {name!r}",
        file=paths[0] if one else None,
        field="--color",
        expected="one of " + ", ".join([*arrays, "none"]),
        hint=did_you_mean(name, arrays),
    )


def _cmd_train(args: argparse.Namespace) -> int:
    import json

    from daac._io import check_dir
    from daac.agents.launch import (
        build_config,
        check_buildable,
        default_preset,
        resume_preset,
        run_training,
    )
    from daac.overrides import config_overrides, saved_run_config

    preset = args.preset or default_preset(args.skill)
    base = build_config(args.skill, preset, {})  # an unknown --preset fails here
    seed = args.seed if args.seed is not None else base.seed
    run_dir = check_dir(
        args.run_dir or f"runs/{args.skill}-{preset}-seed{seed}", "--run-dir folder"
    )
    origin = f"preset '{preset}'"
    base_doc = base.to_dict()
    state = run_dir / "state" / "state.json"
    again = f"daac train {args.skill}" + (f" --preset {args.preset}" if args.preset else "")
    if not state.is_file() and (run_dir / "episodes.csv").exists():  # --resume or not
        raise DaacInputError(
            "holds a run with no training checkpoint (stopped before its first one):"
            " nothing to resume",
            file=run_dir,
            hint="delete it or choose a new --run-dir",
        )
    if args.resume:
        if not state.is_file():
            raise DaacInputError(
                "nothing to resume: no training state",
                file=state,
                hint=f"start the run with `{again} --run-dir {run_dir}`",
            )
        # the run's own saved config (budget included) is the base; CLI flags the only changes
        base_doc = saved_run_config(run_dir)
        preset = resume_preset(args.skill, base_doc, args.preset, run_dir / "config.json")
        origin = f"the run in {run_dir}"
    elif state.exists():
        raise DaacInputError(
            "run directory already holds a run",
            file=run_dir,
            hint=f"continue it with `{again} --run-dir {run_dir} --resume`,"
            " or choose a new --run-dir",
        )
    overrides = config_overrides(base_doc, args.config, args.set or [])
    given = set(overrides)  # the keys the user wrote (not the resumed run's own)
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
    config = build_config(
        args.skill, preset, overrides, file=args.config, origin=origin, given=given
    )
    check_buildable(config, file=args.config)  # a bad env_kwargs / network: before any folder
    new_dirs = [d for d in (run_dir, *run_dir.parents) if not d.exists()]
    try:
        result = run_training(config, run_dir, resume=args.resume, progress=not args.quiet)
    except DaacInputError:  # refused while setting up (e.g. the replay): no empty folder left
        _remove_empty(new_dirs)
        raise
    print(json.dumps(result, indent=2))
    if not args.no_plot:
        from daac.viz.curves import plot_curves

        out = run_dir / "curve.png"
        plot_curves(run_dir, out)
        print(f"learning curve: {out}")
    return 0


def _remove_empty(dirs: list[Path]) -> None:
    """Remove those of ``dirs`` (innermost first) that exist and are empty."""
    for d in dirs:
        try:
            d.rmdir()
        except OSError:  # not empty (or gone): leave it and its parents
            return


def _cmd_sweep(args: argparse.Namespace) -> int:
    from daac._io import check_dir
    from daac.sweep.spec import load_spec

    # a file in the way: one error before the spec's checks build envs (and before Ray)
    out = check_dir(args.out or f"sweeps/{Path(args.spec).stem}", "--out folder")
    spec = load_spec(args.spec)
    try:
        from daac.sweep.ray_runner import run_sweep
    except ImportError as exc:  # ray is an optional extra
        raise DaacInputError(
            f"daac sweep needs Ray Tune ({exc})", hint="pip install 'daac[ray]'"
        ) from None
    records = run_sweep(spec, out, address=args.address, progress=not args.quiet)
    print((out / "sweep.md").read_text())
    failed = [r["trial"] for r in records if r["status"] != "done"]
    print(f"{len(records) - len(failed)}/{len(records)} trials done; records in {out}/sweep.json")
    return 1 if failed else 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from daac.viz.curves import plot_curves

    _refuse_idle_plot_options(args)
    if args.out is not None:
        from daac._io import check_not_an_input

        logs = {f"episode log of {run}": Path(run) / "episodes.csv" for run in args.runs}
        check_not_an_input(args.out, logs, "--out")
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


def _refuse_idle_plot_options(args: argparse.Namespace) -> None:
    """``daac plot curves``: --x sets the axis of the band over several runs and --out
    names one picture. Where no band is drawn (one run, --each) each curve is drawn by
    episode, so another --x did nothing; with --each over several runs --out was
    dropped (each run got its curve.png). Both are one error."""
    band = len(args.runs) > 1 and not args.each
    if args.x != "episode" and not band:
        raise DaacInputError(
            f"--x {args.x} without a band over runs",
            field="--x",
            expected="two or more runs without --each (one run's curve is drawn by episode)",
        )
    if args.out is not None and args.each and len(args.runs) > 1:
        raise DaacInputError(
            "one picture named with --each over several runs",
            field="--out",
            expected="no --out: --each writes RUN/curve.png for each run",
        )


def _cmd_export(args: argparse.Namespace) -> int:
    from daac.errors import DaacInputError
    from daac.eval.export import export_navigator
    from daac.eval.setups import setup_named
    from daac.runtime.rules import RULE_NAMES

    setup = setup_named(args.setup)
    given = args.lam is not None or args.planner_c_t is not None
    if given and args.rule not in RULE_NAMES:  # an unknown rule is that error, not these
        raise unknown_choice("rule", args.rule, RULE_NAMES, field="--rule")
    if args.lam is not None and args.rule != "fixed":
        raise DaacInputError(
            f"--lam with --rule {args.rule}", field="--lam", expected="--rule fixed (its lambda)"
        )
    if args.rule in RULE_NAMES:  # the weights of a network its rule gives no weight: as eval
        weights = {"--goal-weights": args.goal_weights, "--avoid-weights": args.avoid_weights}
        given_weights = {flag: value is not None for flag, value in weights.items()}
        _refuse_unweighed(args.rule, args.lam, given_weights, "--rule")
    if args.planner_c_t is not None:  # the robot's path mode decides with it (ROBOT.md)
        if args.rule != "daac":
            raise DaacInputError(
                f"a planner c_T with --rule {args.rule}",
                field="--planner-c-t",
                expected="--rule daac (eq. (16)'s threshold)",
            )
        setup = dataclasses.replace(setup, planner_c_t=args.planner_c_t)
    out = export_navigator(
        args.out,
        setup,
        rule_name=args.rule,
        lam=A.LAM_DEFAULT if args.lam is None else args.lam,
        goal_weights=args.goal_weights or "goal",
        avoid_weights=args.avoid_weights,
        weights_dir=args.weights,
        setup_name=args.setup,
    )
    print(f"navigator ({args.rule}, setup {args.setup}) written to {out}/")
    return 0


def _cmd_ensemble(args: argparse.Namespace) -> int:
    from daac.agents.ensemble_write import write_ensemble
    from daac.agents.pretrained import resolve_weights
    from daac.errors import DaacInputError

    kind = args.kind or "avoid"
    if args.sweep is not None:
        kind, paths = _sweep_members(args)
    elif args.label is not None or args.passed or args.min_success is not None:
        raise DaacInputError(
            "--label, --passed and --min-success choose among a sweep's trials",
            field="--sweep",
            expected="--sweep DIR with them",
        )
    elif len(args.members) < 2:
        n = "no member" if not args.members else "one member"
        raise DaacInputError(n, field="members", expected="two or more networks, or --sweep DIR")
    else:
        paths = [resolve_weights(m, kind=kind, field="members") for m in args.members]
    out = write_ensemble(args.out, paths, kind, args.combine)  # members checked before copying
    print(f"{kind} ensemble ({args.combine}) of {len(paths)} networks written to {out}/")
    return 0


def _sweep_members(args: argparse.Namespace) -> tuple[str, list[Path]]:
    """``daac ensemble --sweep DIR``: the sweep's skill and the chosen trials' model
    folders (each printed, and each trial left out with why)."""
    from daac.errors import DaacInputError
    from daac.sweep.records import ensemble_members

    if args.members:
        raise DaacInputError(
            "members and --sweep both given", field="members", expected="one of the two"
        )
    skill, members, left = ensemble_members(
        Path(args.sweep), args.label, passed=args.passed, min_success=args.min_success
    )
    if args.kind is not None and args.kind != skill:
        raise DaacInputError(
            f"--kind {args.kind}, but the sweep trained {skill} networks",
            file=Path(args.sweep) / "sweep.json",
            field="--kind",
            expected=skill,
        )
    for key, _ in members:
        print(f"member: {key}")
    for line in left:
        print(f"left out: {line}")
    return skill, [path for _, path in members]
