"""The sweep file (docs/SWEEP.md): what to train, over which seeds and constants, and how to
evaluate each trial. Every key is checked up front; a typo names the file, the key and the
nearest valid one.

    skill: avoid                  # goal | avoid | e2e
    preset: fast_avoid            # any training preset
    seeds: [0, 1, 2, 3]
    grid: {lr: [0.001, 0.003]}    # optional: every combination x every seed
    set: {total_episodes: 300}    # optional fixed overrides
    eval: {scenario: avoid-training, episodes: 200, seed: 32}   # optional
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from daac.argtypes import SEED_EXPECTED, seed_problem
from daac.errors import DaacInputError, did_you_mean, unknown_choice
from daac.sweep.check import same_value

SKILLS = ("goal", "avoid", "e2e")
DEFAULT_POLICY = {"goal": "goal", "avoid": "avoid", "e2e": "e2e"}
"""The ``daac eval`` policy that runs a trial's network alone."""
ALIASES = {"lr": "learning_rate"}
"""Short names accepted in ``grid`` / ``set`` (the issue's example uses ``lr``)."""

TOP_KEYS = (
    "skill",
    "preset",
    "seeds",
    "grid",
    "set",
    "eval",
    "name",
    "cpus_per_trial",
    "max_concurrent",
    "reuse_workers",
)
EVAL_KEYS = ("scenario", "episodes", "seed", "policy", "d_l", "batch")


@dataclass(frozen=True)
class EvalSpec:
    """The named evaluation after each training run (``daac eval`` with these options)."""

    scenario: str
    episodes: int | None = None
    seed: int = 0
    policy: str | None = None  # default: the skill's network alone (DEFAULT_POLICY)
    d_l: float | None = None  # eq. (18) scan clip, metres; None = the raw scan
    batch: int = 64


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file."""

    skill: str
    preset: str
    seeds: tuple[int, ...]
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    set: dict[str, Any] = field(default_factory=dict)
    eval: EvalSpec | None = None
    name: str = "sweep"
    cpus_per_trial: float = 1.0
    max_concurrent: int | None = None
    reuse_workers: bool = True
    """One Ray worker process runs trial after trial (Tune's ``reuse_actors``), so torch,
    numba and daac are imported once per worker instead of once per trial."""
    file: str | None = None
    written: dict[str, str] = field(default_factory=dict)
    """The config field of each ``grid`` / ``set`` key -> the key as the file writes it
    (``learning_rate`` -> ``lr``), for errors."""

    def combos(self) -> list[dict[str, Any]]:
        """Every combination of the grid values (one empty dict without a grid)."""
        keys, values = list(self.grid), self.grid.values()
        return [dict(zip(keys, v, strict=True)) for v in itertools.product(*values)]

    def trials(self) -> list[dict[str, Any]]:
        """Every (grid combination, seed): ``{"key", "grid", "seed"}``, in a fixed order."""
        return [
            {"key": trial_key(c, s), "grid": c, "seed": s}
            for c in self.combos()
            for s in self.seeds
        ]

    def overrides(self, grid: Mapping[str, Any], seed: int) -> dict[str, Any]:
        """Config fields of one trial: ``set``, then the grid values, then the seed."""
        return {**self.set, **grid, "seed": int(seed)}


def config_label(grid: Mapping[str, Any]) -> str:
    """``lr=0.001,batch_size=64`` (or ``preset`` without a grid): the row label of sweep.md."""
    if not grid:
        return "preset"
    return ",".join(f"{k}={json.dumps(v, sort_keys=True)}" for k, v in grid.items())


def trial_key(grid: Mapping[str, Any], seed: int) -> str:
    """A file-name-safe, unique, stable name of one trial: its run folder's name."""
    safe = "".join(ch if ch.isalnum() or ch in "=.-_," else "_" for ch in config_label(grid))
    return f"{safe}__seed{seed}"


def _need(ok: bool, file: str, key: str, problem: str, expected: str) -> None:
    if not ok:
        raise DaacInputError(problem, file=file, field=key, expected=expected)


def _check_keys(data: Mapping[str, Any], allowed: tuple[str, ...], file: str, where: str) -> None:
    for k in data:
        if k not in allowed:
            raise DaacInputError(
                f"unknown key {k!r}",
                file=file,
                field=f"{where}{k}",
                expected="one of " + ", ".join(allowed),
                hint=did_you_mean(str(k), allowed),
            )


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def _check_seed(value: int, file: str, key: str) -> None:
    """A seed in the CLI's ``--seed`` range, in its words (before any trial trains)."""
    problem = seed_problem(value)
    _need(problem is None, file, key, problem or "", SEED_EXPECTED)


def _fields(
    mapping: Any, file: str, where: str, preset: str
) -> tuple[dict[str, Any], dict[str, str]]:
    """Config overrides with aliases resolved and every key a field of the preset's config,
    and each field's key as written (an alias beside its field is refused: one would be
    dropped)."""
    from daac.agents.launch import config_fields

    _need(isinstance(mapping, Mapping), file, where, "not a mapping", "KEY: VALUE pairs")
    fields = config_fields(preset)
    out: dict[str, Any] = {}
    written: dict[str, str] = {}
    for k, v in mapping.items():
        name = ALIASES.get(str(k), str(k))
        if name in written:
            raise DaacInputError(
                f"{written[name]} and {k} are the same field",
                file=file,
                field=where,
                expected="one of them",
            )
        if name == "seed":
            raise DaacInputError(
                "the seed is set per trial", file=file, field=f"{where}.seed", expected="seeds:"
            )
        if name not in fields:
            raise DaacInputError(
                f"unknown config key {k!r}",
                file=file,
                field=f"{where}.{k}",
                expected=f"a config field of preset {preset} or lr",
                hint=did_you_mean(str(k), [*fields, *ALIASES]),
            )
        out[name] = v
        written[name] = str(k)
    return out, written


def _distinct(values: list[Any], file: str, key: str) -> None:
    """No value of a grid list twice: the two trials would share one run folder."""
    for i, value in enumerate(values):
        if any(same_value(value, earlier) for earlier in values[:i]):
            shown = json.dumps(value, sort_keys=True, default=str)
            _need(False, file, key, f"repeated value {shown}", "distinct values")


def _eval_spec(data: Any, file: str) -> EvalSpec:
    _need(isinstance(data, Mapping), file, "eval", "not a mapping", "scenario, episodes, seed")
    _check_keys(data, EVAL_KEYS, file, "eval.")
    _need("scenario" in data, file, "eval.scenario", "missing", "a scenario name or YAML path")
    _need(isinstance(data["scenario"], str), file, "eval.scenario", "not a string", "a name")
    episodes = data.get("episodes")
    _need(
        episodes is None or (_is_int(episodes) and episodes >= 1),
        file,
        "eval.episodes",
        f"invalid value {episodes!r}",
        "an integer >= 1",
    )
    seed = data.get("seed", 0)
    _need(_is_int(seed), file, "eval.seed", f"invalid value {seed!r}", "an integer")
    _check_seed(seed, file, "eval.seed")
    d_l = data.get("d_l")
    if isinstance(d_l, str) and d_l.lower() == "none":
        d_l = None
    _need(
        d_l is None or (isinstance(d_l, (int, float)) and d_l > 0),
        file,
        "eval.d_l",
        f"invalid value {d_l!r}",
        "metres > 0 or none",
    )
    policy = data.get("policy")
    _need(policy is None or isinstance(policy, str), file, "eval.policy", "not a string", "a name")
    batch = data.get("batch", 64)
    _need(_is_int(batch) and batch >= 1, file, "eval.batch", f"invalid {batch!r}", "an int >= 1")
    from daac.sim.builtin import load_scenario

    try:
        load_scenario(data["scenario"])
    except DaacInputError as exc:
        raise DaacInputError(
            exc.problem, file=file, field="eval.scenario", expected=exc.expected, hint=exc.hint
        ) from None
    return EvalSpec(
        scenario=data["scenario"],
        episodes=episodes,
        seed=int(seed),
        policy=policy,
        d_l=None if d_l is None or math.isinf(float(d_l)) else float(d_l),
        batch=int(batch),
    )


def parse_spec(data: Any, file: str | Path = "<sweep spec>") -> SweepSpec:
    """A SweepSpec from parsed YAML, checked whole before Ray starts: its keys and values,
    every trial's training config, each distinct env and network (``daac.sweep.check``)
    and the evaluation against them.

    Raises:
        DaacInputError: naming the file, the key and what was expected.
    """
    from daac.agents.launch import default_preset, preset_names

    f = str(file)
    _need(isinstance(data, Mapping), f, "(top level)", "not a mapping", "skill, preset, seeds, ...")
    _check_keys(data, TOP_KEYS, f, "")
    skill = data.get("skill")
    if skill not in SKILLS:
        raise DaacInputError(
            f"invalid skill {skill!r}",
            file=f,
            field="skill",
            expected=" | ".join(SKILLS),
            hint=did_you_mean(str(skill), SKILLS),
        )
    preset = data.get("preset", default_preset(skill))
    names = preset_names()
    if preset not in names:
        raise unknown_choice("preset", str(preset), names, field="preset", file=f)
    seeds = data.get("seeds", [0])
    _need(
        isinstance(seeds, list) and len(seeds) >= 1 and all(_is_int(s) for s in seeds),
        f,
        "seeds",
        f"invalid value {seeds!r}",
        "a list of integers",
    )
    for i, value in enumerate(seeds):  # each trial's config would refuse it, naming no seeds[i]
        _check_seed(value, f, f"seeds[{i}]")
    _need(len(set(seeds)) == len(seeds), f, "seeds", "repeated seeds", "distinct integers")
    grid_in, in_grid = _fields(data.get("grid") or {}, f, "grid", preset)
    grid: dict[str, tuple[Any, ...]] = {}
    for k, vals in grid_in.items():
        _need(
            isinstance(vals, list) and len(vals) >= 1,
            f,
            f"grid.{in_grid[k]}",
            f"invalid value {vals!r}",
            "a non-empty list of values",
        )
        _distinct(vals, f, f"grid.{in_grid[k]}")
        grid[k] = tuple(vals)
    fixed, in_set = _fields(data.get("set") or {}, f, "set", preset)
    for k in grid:
        _need(
            k not in fixed,
            f,
            f"set.{in_set.get(k)}",
            f"the same field as grid.{in_grid[k]}",
            "each key in one of grid and set",
        )
    cpus = data.get("cpus_per_trial", 1)
    _need(
        isinstance(cpus, (int, float)) and not isinstance(cpus, bool) and cpus > 0,
        f,
        "cpus_per_trial",
        f"invalid value {cpus!r}",
        "a number > 0",
    )
    conc = data.get("max_concurrent")
    _need(
        conc is None or (_is_int(conc) and conc >= 1),
        f,
        "max_concurrent",
        f"invalid value {conc!r}",
        "an integer >= 1",
    )
    reuse = data.get("reuse_workers", True)
    _need(isinstance(reuse, bool), f, "reuse_workers", f"invalid value {reuse!r}", "true or false")
    name = data.get("name", "sweep")
    _need(
        isinstance(name, str) and name.replace("-", "").replace("_", "").isalnum(),
        f,
        "name",
        f"invalid value {name!r}",
        "letters, digits, - and _",
    )
    spec = SweepSpec(
        skill=skill,
        preset=preset,
        seeds=tuple(int(s) for s in seeds),
        grid=grid,
        set=fixed,
        eval=_eval_spec(data["eval"], f) if data.get("eval") is not None else None,
        name=name,
        cpus_per_trial=float(cpus),
        max_concurrent=conc,
        reuse_workers=reuse,
        file=f,
        written={**in_grid, **in_set},
    )
    from daac.sweep.check import Sweep, Trial, check_trials

    trials = [Trial(t["grid"], spec.overrides(t["grid"], t["seed"])) for t in spec.trials()]
    ev = spec.eval
    check_trials(  # each trial's env + network built once here, not inside a Ray worker
        Sweep(
            skill, preset, f, trials,
            policy=None if ev is None else ev.policy or DEFAULT_POLICY[skill],
            scenario=None if ev is None else ev.scenario,
            d_l=None if ev is None else ev.d_l,
            grid=grid, written=spec.written,
        )
    )  # fmt: skip
    _own_folders(spec)
    return spec


def _own_folders(spec: SweepSpec) -> None:
    """Every trial has a run folder of its own (distinct values whose names are alike once
    made file-name safe, ``a/b`` and ``a_b``, would share one)."""
    seen: dict[str, dict[str, Any]] = {}
    for t in spec.trials():
        if t["key"] in seen:
            raise DaacInputError(
                f"grid points {config_label(seen[t['key']])} and {config_label(t['grid'])}"
                f" would share the run folder runs/{t['key']}",
                file=spec.file,
                field="grid",
                expected="values that differ in more than characters a file name cannot hold",
            )
        seen[t["key"]] = t["grid"]


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep YAML file, with the package's one strict YAML reader (as a
    ``--config`` file: ``1e-3`` is a number, a key written twice is refused)."""
    from daac._yaml import read_yaml_mapping

    expected = "a mapping of skill, preset, seeds, grid, set, eval, ..."
    return parse_spec(read_yaml_mapping(path, what="sweep spec", expected=expected), path)
