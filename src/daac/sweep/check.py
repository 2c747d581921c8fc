"""Build what each trial of a sweep would build, without training, before Ray starts.

``parse_spec`` checks the keys and values of the sweep file; this module builds each
distinct trial's environment (one sub-env) and its network from the config that trial
would train, and checks the evaluation against them: the ``eval.policy`` name, that the
policy runs the network the sweep trains, and that the eval scenario's robot and lidar
fit it. A mistake that would otherwise surface inside every Ray worker, after minutes of
training, is one :class:`DaacInputError` naming the sweep file and the key the user wrote
(``set.network.sharde``, ``grid.env_kwargs``, ``eval.scenario``, ...).
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from daac.errors import DaacInputError, did_you_mean, unknown_choice

ENV_KEYS = ("env_id", "env_kwargs", "max_episode_steps", "vectorization")
"""The config fields that decide what env (hence what network input and action table) a
trial trains on; trials that agree on these and ``network`` are built once."""


@dataclass(frozen=True)
class TrialShape:
    """What a trial's network would be: its spec, action table and input description."""

    network: dict[str, Any]
    actions: np.ndarray
    input: dict[str, Any]


@dataclass(frozen=True)
class Trial:
    """One trial as the sweep file gives it: its grid point and every config override."""

    grid: Mapping[str, Any]
    overrides: Mapping[str, Any]  # the file's ``set``, then the grid point, then the seed


@dataclass(frozen=True)
class Sweep:
    """What the check needs of a sweep file (``daac.sweep.spec.SweepSpec`` gives it)."""

    skill: str
    preset: str
    file: str | None
    trials: Sequence[Trial]
    policy: str | None = None  # the eval's policy; None: no eval
    scenario: str | None = None
    d_l: float | None = None
    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)  # each field's values
    written: Mapping[str, str] = field(default_factory=dict)  # field -> key as written (lr)


def same_value(a: Any, b: Any) -> bool:
    """Two config values that train the same run (``1`` and ``1.0``; not ``1`` and ``true``,
    which the config reads as two types)."""
    return isinstance(a, bool) == isinstance(b, bool) and bool(a == b)


def sweep_field(sweep: Sweep, trial: Trial, path: str) -> str | None:
    """Config field ``path`` (``learning_rate``, ``network.shard``) at the key the sweep file
    writes it: ``grid.lr[1]`` (the grid point's value), ``set.network.shard``; None when
    neither ``grid`` nor ``set`` gives it (the preset's, or the trial's seed)."""
    top = re.match(r"[^.\[]*", path)
    key = top.group(0) if top else path
    rest, name = path[len(key) :], sweep.written.get(key, key)
    if key in trial.grid:
        values = list(sweep.grid.get(key, ()))
        at = next((i for i, v in enumerate(values) if same_value(v, trial.grid[key])), None)
        return f"grid.{name}" + ("" if at is None else f"[{at}]") + rest
    if key in trial.overrides and key != "seed":
        return f"set.{name}{rest}"
    return None


def _point(trial: Trial) -> str:
    """`` (grid point lr=0.001,...)``, or nothing for a sweep without a grid."""
    if not trial.grid:
        return ""
    point = ",".join(f"{k}={json.dumps(v, sort_keys=True)}" for k, v in trial.grid.items())
    return f" (grid point {point})"


def _refused(
    sweep: Sweep, trial: Trial, key: str, sub: str | None, exc: Exception
) -> DaacInputError:
    """``exc`` (raised while building config field ``key``, at ``key.sub``) as an error on
    the sweep file, at the key the user wrote (``grid.KEY[i]``, ``set.KEY`` or ``preset``)."""
    field = sweep_field(sweep, trial, f"{key}.{sub}" if sub else key)
    problem = exc.problem if isinstance(exc, DaacInputError) else str(exc)
    if field is None or not field.startswith("grid."):  # a grid key's index names the point
        problem += _point(trial)
    if field is None:
        field = "preset"
        problem += f" (preset {sweep.preset}'s {key})"
    expected = exc.expected if isinstance(exc, DaacInputError) else None
    hint = exc.hint if isinstance(exc, DaacInputError) else None
    return DaacInputError(problem, file=sweep.file, field=field, expected=expected, hint=hint)


def _config_refused(sweep: Sweep, trial: Trial, exc: DaacInputError) -> DaacInputError:
    """A trial's config error (a bad value, a check across fields) at the key the sweep
    file writes: ``grid.lr[1]: invalid value -1``, ``set.total_episodes: ...``; a field the
    file does not give (the preset's, named by a check across fields) keeps its name, with
    the grid point."""
    if exc.file not in (None, sweep.file) or not exc.field:
        return exc
    field = sweep_field(sweep, trial, exc.field)
    problem = exc.problem
    if field is None or not field.startswith("grid."):
        problem += _point(trial)
    return DaacInputError(
        problem,
        file=sweep.file,
        field=field or exc.field,
        expected=exc.expected,
        hint=exc.hint,
    )


def _refusal(sweep: Sweep, trial: Trial, key: str, exc: Exception) -> DaacInputError:
    """``exc``, raised building config field ``key``, as an error on the sweep file's key."""
    sub = getattr(exc, "field", None)
    if isinstance(sub, str) and sub.startswith(f"{key}."):
        sub = sub[len(key) + 1 :]  # network.sharde -> sharde
    return _refused(sweep, trial, key, sub if sub and sub != key else None, exc)


def build_shape(config: Any, sweep: Sweep, trial: Trial) -> TrialShape:
    """Build ``config``'s env (one sub-env) and network once, then close the env."""
    from daac.agents.launch import config_network, config_replay, one_sub_env
    from daac.agents.vecenv import action_table, input_spec

    def refuse(key: str, exc: Exception) -> DaacInputError:
        return _refusal(sweep, trial, key, exc)

    with one_sub_env(config, refuse) as (envs, one, n, shape):
        config_replay(config, shape, n, refuse)
        model = config_network(config, shape, n, refuse)
        actions = np.asarray(action_table(envs, n), dtype=np.float64).reshape(n, -1)
        inputs = input_spec(envs, model.spec["obs_offset"], model.spec["obs_scale"], one.env_id)
    return TrialShape(network=model.spec, actions=actions, input=inputs)


def _uses(policy: str, skill: str) -> bool:
    """Whether ``daac eval --policy POLICY`` runs the network of ``skill``."""
    from daac.compose.rules import weighs_avoid, weighs_goal
    from daac.eval.factory import COMPOSED, composition_rule, setup_named

    if policy in ("e2e", "dwa") or skill == "e2e":
        return policy == skill
    if policy not in COMPOSED:
        return False
    rule = composition_rule(policy, setup_named("seek"))
    return weighs_goal(rule) if skill == "goal" else weighs_avoid(rule)


def check_eval(sweep: Sweep, policy: str, scenario_name: str, shape: TrialShape) -> None:
    """The evaluation can run on the trained network: policy name, skill, robot and lidar."""
    import warnings

    from daac.agents.action_table import check_action_table
    from daac.agents.checkpoint import read_json
    from daac.agents.pretrained import weights_path
    from daac.eval.factory import POLICY_NAMES, check_lidar
    from daac.sim.builtin import load_scenario
    from daac.sweep.robot import eval_set

    f, skill, d_l = sweep.file, sweep.skill, sweep.d_l
    if policy not in POLICY_NAMES:
        raise unknown_choice("policy", policy, POLICY_NAMES, field="eval.policy", file=f)
    if not _uses(policy, skill):
        users = [p for p in POLICY_NAMES if _uses(p, skill)]
        raise DaacInputError(
            f"policy '{policy}' does not run the {skill} network this sweep trains",
            file=f,
            field="eval.policy",
            expected=" | ".join(users),
            hint=did_you_mean(policy, users),
        )
    if d_l is not None and not _uses(policy, "avoid"):  # as daac eval --d-l: one error
        raise DaacInputError(
            f"d_l with policy '{policy}', which runs no Avoidance network",
            file=f,
            field="eval.d_l",
            expected="none, or a policy that runs one: "
            + " | ".join(p for p in POLICY_NAMES if _uses(p, "avoid")),
            hint="d_l clips only the Avoidance network's scan (eq. 18)",
        )
    scenario = load_scenario(scenario_name)  # its robot drives the trained network's actions
    beside = beside_skills(policy, skill)
    shipped = eval_set(shape.actions, policy, bool(beside), f).shipped
    metas = {f"trained {skill}": {"network": shape.network, "input": shape.input}}
    for other in beside:  # the shipped network the trial runs beside
        name = shipped[other]
        path = weights_path(name) / "model.json"
        metas[f"shipped {name}"] = meta = read_json(path, "model metadata")
        try:
            check_action_table(meta, shape.actions, path)
        except DaacInputError as exc:
            raise DaacInputError(
                f"policy '{policy}' runs the shipped {other} network beside the trained one,"
                f" and on scenario '{scenario_name}': {exc.problem}",
                file=f, field="eval.scenario", expected=exc.expected,
            ) from None  # fmt: skip
    for name, meta in metas.items():
        if "beams" not in (meta.get("network") or {}):
            continue  # a goal network reads no scan
        try:
            with warnings.catch_warnings():  # a range / fov note is for the worker to give
                warnings.simplefilter("ignore")
                check_lidar(meta, scenario.lidar, name, d_l)
        except DaacInputError as exc:
            raise DaacInputError(
                f"scenario '{scenario_name}': {exc.problem}", file=f, field="eval.scenario",
                expected=exc.expected,
            ) from None  # fmt: skip


def beside_skills(policy: str, skill: str) -> list[str]:
    """The skills (``goal``, ``avoid``) whose shipped network a composed policy runs beside
    the trial's (``daac.sweep.trial`` links them into the trial's weights folder; which
    network, per action set: ``daac.sweep.robot.EVAL_SETS``)."""
    if skill == "e2e" or policy not in ("daac", "qd", "fixed", "goal", "avoid"):
        return []
    other = "avoid" if skill == "goal" else "goal"
    return [other] if _uses(policy, other) else []


def _env_key(config: Any) -> str:
    data = {k: getattr(config, k, None) for k in (*ENV_KEYS, "network")}
    return json.dumps(data, sort_keys=True, default=str)


def check_trials(sweep: Sweep) -> None:
    """Build every trial's config, and each distinct env + network once; check the eval.

    Raises:
        DaacInputError: naming the sweep file and the key (``grid.lr``, ``set.network``,
            ``eval.policy``, ...) of the first trial that could not run.
    """
    from daac.agents.launch import build_config

    seen: set[str] = set()
    for trial in sweep.trials:
        try:  # what the user wrote: an env_id of theirs is theirs, not the preset's
            config = build_config(
                sweep.skill, sweep.preset, trial.overrides, file=sweep.file, given=trial.overrides
            )
        except DaacInputError as exc:
            raise _config_refused(sweep, trial, exc) from None
        key = _env_key(config)
        if key in seen:
            continue
        seen.add(key)
        shape = build_shape(config, sweep, trial)
        if sweep.policy is not None and sweep.scenario is not None:
            check_eval(sweep, sweep.policy, sweep.scenario, shape)
