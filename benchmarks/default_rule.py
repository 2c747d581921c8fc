"""The default-setup rule (docs/TRAINING.md, "Default: kept at `seek`"): DAAC with each
setup on the five validation sets, and whether a challenger replaces the default.

    python benchmarks/default_rule.py seek spin [robust ...] [seek:RUN/model ...]

The first setup is the current default; each further setup is a challenger. Sets
(``daac.eval.validation.VALIDATION_SETS``, never the benchmark's seeds): 100
`cluttered` rooms of seed 200000, 50 `turtlebot3-world` pairs of seed 200001, 10
`three-goals` and 10 `open-corner` runs with lidar-noise seeds 200002 / 200003, 50
`bookstore` pairs of seed 200004. Prints success / collision per set, the mean
success (each set weighs the same) and the verdict of the declared rule: a challenger
wins only with a mean success at least 5 points above the default's. ``SETUP:WEIGHTS``
is that setup with another Avoidance network (a shipped name or a model/run folder),
e.g. ``seek:runs/seek-seed3/model`` for a new seed of the default's skill;
``SETUP:goal=W`` swaps its Goal network instead (``avoid=W`` is the long form of the first).

``--second``: session 7's second test (docs/TRAINING.md) instead, on
``SECOND_SETS`` (620 new episodes, seeds 300000-300005): a challenger wins with a
pooled success at least 3 points higher and a pooled collision rate no higher; if
several win, the highest pooled success, a tie within 1 point going to the smaller
ensemble (fewer Avoidance networks; then the one listed first). ``--shield``: every setup behind the
recovery shield (``--shield-actions spin-stop``), reported only: the rule judges
the unshielded runs.

``--rooms``: session 8's floor on the paper's rooms (docs/TRAINING.md) instead, on
``ROOM_SETS`` (100 new noise draws of three-goals and open-corner), with each setup's
second test run again for its pooled figures (``ROOM_RULE``). ``--rooms --shield``
reports the rooms behind the recovery shield.

``--third``: session 8's test of a selected ensemble (docs/TRAINING.md, "members chosen
by what they add"), pooled over ``THIRD_SETS`` (800 new episodes; ``THIRD_RULE``: +3
points and no more collisions, or fewer members, at most 1 point less and no more
collisions). ``--third --shield`` reports them behind the recovery shield. ``--fourth``:
the same test on ``FOURTH_SETS`` (seeds 600000-600005), session 8's last head-to-head
of ``ensemble5`` and ``ensemble``. ``--fifth``: the same test on ``FIFTH_SETS`` (seeds
700000-700005), session 9's new recipe against the default.

``--tune GRID SETUP``: SETUP at each point of a grid on the second sets (tuning sets
since session 8), and the point ``pick_threshold`` takes: the highest pooled success;
within 1 point the fewer collisions, then ``PREFER[GRID]``, then the point listed first.
Grids: ``GRIDS``' ``ct``, ``kd-ct``, ``wide`` (session 9), ``ct-low`` (session 11), ``dg``
(session 12, D_g), ``ct-deployed`` and ``ct-cautious`` (session 13), and ``kd-look``
(session 13, round the setup's own c_T, ``k_d_look_grid``). ``--sixth`` ...
``--eighteenth`` (``POOLED_TESTS``): the third rule's thresholds, from ``--ninth`` on
with clause (c) too (no less success, 2 points fewer collisions), on the sets of that name
(seeds 800000-5, 900000-5, then 1100000-5 to 2100000-5): session 9's second and third
recipes, sessions 11-12's looks, session 13's three looks, then sessions 14-17's
(``WHAT``; docs/TRAINING.md).

``--nineteenth``: session 18's test (``NINETEENTH_RULE``, ``ShieldedRule``): each setup
behind the recovery shield and without it on ``NINETEENTH_SETS`` (seeds 2200000-5); a
challenger replaces the default only with no more shielded collisions, at least its
shielded success, 3 points more shielded success on the two map suites, and without the
shield at most 1 point less success and 0.5 points more collisions.

``--twentieth``: session 21's test (``TWENTIETH_RULE``, ``UnmappedRule``): each setup
behind the recovery shield and without it on ``TWENTIETH_SETS`` (seeds 2300000-5 and the
two unmapped map suites on 2300011 and 2300014); a challenger replaces the default only
with 5 points more bare success on the unmapped suites, at most 1 point less bare success
and 0.5 points more bare collisions on the other sets, and behind the shield no more
collisions and at most 1 point less success.

``--twenty-first``: session 21's rule 2, the same clauses on ``TWENTY_FIRST_SETS`` (the
twentieth sets' sizes on seeds 2400000-5, 2400011 and 2400014); ``--twenty-second``:
session 22's look, the same clauses on ``TWENTY_SECOND_SETS`` (seeds 2600000-5, 2600011
and 2600014); ``--twenty-third``: its rule 2 on ``TWENTY_THIRD_SETS`` (2800000-5, 2800011
and 2800014). These four are ``UNMAPPED_TESTS``.

``--twenty-fourth``: session 22's rule 3 (``TWENTY_FOURTH_RULE``, ``ShieldedOptionRule``):
each setup behind the recovery shield and without it on ``TWENTY_FOURTH_SETS`` (seeds
2900000-5, 2900011, 2900014); a challenger ships as a setup for shielded robots (not the
default) only with no more shielded collisions, 1 point more shielded success over all
sets and 3 points more over the two unmapped ones. The bare runs decide nothing.

``--planner-ct SETUP``: session 10's choice of the c_T SETUP runs with behind the A*
planner (``Setup.planner_c_t``): DAAC behind the planner at each point of
``PLANNER_C_T_GRID`` on ``PLANNER_SETS`` (the two map suites and their unmapped twins,
seeds 1000001-1000014), behind the recovery shield and without it, then the verdict of
``PLANNER_RULE``. The Goal network alone behind the planner and the shield is reported
beside them.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from daac.agents.config import CAUTIOUS_C_T, DEPLOYED_C_T
from daac.eval import validation
from daac.eval.factory import make_policy, setup_named
from daac.eval.setups import PARTNER_C_T, SEEK_C_T, SEEK_D_G
from daac.eval.validation import (
    C_T_GRID,
    CAUTIOUS_C_T_GRID,
    DEFAULT_RULE,
    DEPLOYED_C_T_GRID,
    DG_GRID,
    K_D_C_T_GRID,
    LOW_C_T_GRID,
    NINETEENTH_RULE,
    NINETEENTH_SETS,
    PLANNER_RULE,
    PLANNER_SETS,
    ROOM_RULE,
    ROOM_SETS,
    SECOND_RULE,
    SECOND_SETS,
    THIRD_RULE,
    THIRD_SETS,
    TWENTIETH_RULE,
    TWENTIETH_SETS,
    TWENTY_FIRST_RULE,
    TWENTY_FIRST_SETS,
    TWENTY_FOURTH_RULE,
    TWENTY_FOURTH_SETS,
    TWENTY_SECOND_RULE,
    TWENTY_SECOND_SETS,
    TWENTY_THIRD_RULE,
    TWENTY_THIRD_SETS,
    VALIDATION_SETS,
    WIDE_GRID,
    Rates,
    ShieldedOptionRule,
    ThirdRule,
    UnmappedRule,
    ValidationSet,
    k_d_look_grid,
    mean_success,
    pick,
    pick_threshold,
    pooled,
    validate,
)

TIE: float = 0.01  # --second: challengers within this of the best pooled success tie
ROOM_TIE: float = 0.02  # --rooms: within this of the best summed room success tie


NUMBERS = ("c_t", "k_d", "d_close", "d_l", "planner_c_t")  # the constants a name may override


def _setup(name: str) -> Any:
    """``seek`` -> the named setup; ``seek:W`` / ``seek:avoid=W`` -> it with Avoidance
    network ``W``; ``seek:goal=W`` -> it with Goal network ``W``; ``seek:avoid=W,c_t=4``
    -> also with eq. (16)'s c_T = 4 (``k_d``, ``d_close``, eq. (18)'s ``d_l`` and
    ``planner_c_t`` likewise).

    Parts are split only at a ``,`` that starts another ``KEY=`` (avoid, goal, c_t, k_d,
    d_close, d_l, planner_c_t), so a path may hold commas
    (``seek:avoid=runs/a,b/model,c_t=4``). A value in quotes (``avoid="runs/x,c_t=1"`` or
    ``'...'``) is taken as written, for a path holding ``,KEY=`` itself. Anything else
    (``,c_x=4``, an empty value, an unclosed quote) is one SystemExit naming the part,
    and for a typo the nearest key."""
    import difflib

    if ":" not in name:
        return name
    base, spec = name.split(":", 1)
    keys = ("avoid", "goal", *NUMBERS)
    quoted = re.compile(rf"(?:({'|'.join(keys)})=)?(['\"])")  # [KEY=] then a quote
    next_key = re.compile(rf",(?=(?:{'|'.join(keys)})=)")
    key_like = re.compile(r",([A-Za-z_]\w*)=")  # inside a value: a mistyped key?

    def fail(part: str, why: str) -> SystemExit:
        return SystemExit(f"default_rule.py: {name}: {part!r}: {why}")

    def unknown(part: str, key: str) -> SystemExit:
        near = difflib.get_close_matches(key, keys, n=1)
        hint = f" (did you mean {near[0]}=?)" if near else ""
        return fail(
            part,
            f"{key}= is not avoid=, goal= or {NUMBERS}{hint}; quote a path that holds"
            f' ",{key}=": avoid="..."',
        )

    parts: list[tuple[str | None, str, str]] = []  # (key or None for bare, value, as written)
    rest = spec
    while True:
        m = quoted.match(rest)
        if m:  # a quoted value: up to the same quote, then "," or the end
            close = rest.find(m.group(2), m.end())
            if close < 0:
                raise fail(rest, f"no closing {m.group(2)}")
            part, value, rest = rest[: close + 1], rest[m.end() : close], rest[close + 1 :]
            parts.append((m.group(1), value, part))
            if rest and not rest.startswith(","):
                raise fail(part + rest, "expected , or the end after the closing quote")
        else:
            cut = next_key.search(rest)
            part, rest = (rest[: cut.start()], rest[cut.start() :]) if cut else (rest, "")
            field, sep, value = part.partition("=")
            if not sep:  # a part without "=" is the Avoidance network
                field, value = "avoid", part
            elif field not in keys:
                raise unknown(part, field)
            inner = key_like.search(value)
            if inner and inner.group(1) not in keys:
                raise unknown(part, inner.group(1))
            parts.append((field, value, part))
        if not rest:
            break
        rest = rest[1:]  # the "," before the next part
    changes: dict[str, Any] = {}
    for field, value, part in parts:
        field = field or "avoid"
        if not value:
            raise fail(part, "empty value")
        if f"{field}_weights" in changes or field in changes:
            raise fail(part, f"{field} given twice")
        if field in NUMBERS:
            try:
                changes[field] = float(value)
            except ValueError:
                raise fail(part, f"{value!r} is not a number") from None
        else:
            changes[f"{field}_weights"] = value
    return replace(setup_named(base), **changes)


def _policy(name: str, shield: bool, planner: str | None = None, policy: str = "daac") -> Any:
    """``policy`` (DAAC) with setup ``name`` (``_setup``), behind the recovery shield if
    ``shield`` and behind ``planner`` if given."""
    kw: dict[str, Any] = {"shield": True, "shield_actions": "spin-stop"} if shield else {}
    return make_policy(policy, setup=_setup(name), planner=planner, **kw)


def _members(policy: Any) -> int:
    """How many Avoidance networks a (possibly shielded) composed policy runs."""
    while hasattr(policy, "inner"):  # the shield's and the planner's wrappers
        policy = policy.inner
    avoid = policy.composer.avoid
    return 0 if avoid is None else len(getattr(avoid.module, "members", [None]))


SHIELD_NOTE = "(behind the shield: reported only, the rule judges the unshielded runs)"


def _announce(
    default: str, winners: list[str], score: dict[str, float], members: dict[str, int], tie: float
) -> None:
    """Print the verdict: the default stays, or the winner ``pick`` takes."""
    if not winners:
        print(f"the default stays {default}")
        return
    print(f"the new default: {pick(winners, score, members, tie)}")


def _pooled_table(
    setups: list[str],
    sets: tuple[str, ...],
    table: dict[str, ValidationSet],
    shield: bool,
    *,
    show_members: bool = False,
    planner: str | None = None,
    policy_name: str = "daac",
    header: bool = True,
    parts: dict[str, dict[str, Any]] | None = None,
    note: bool = True,
) -> tuple[dict[str, tuple[float, float]], dict[str, int]]:
    """Run ``policy_name`` (DAAC) with each setup on ``sets`` of ``table`` (behind
    ``planner`` if given) and print one markdown row each (success / collision per set,
    then pooled; the table's head first if ``header``); the pooled rates and member counts.
    ``parts``, if given, receives each setup's per-set summaries; ``note``: print
    ``SHIELD_NOTE`` under a shielded table without the planner."""
    cols = " | ".join(f"{n} ({table[n].episodes}, seed {table[n].seed})" for n in sets)
    if header:
        head = f"| setup |{' members |' if show_members else ''} {cols}"
        print(f"{head} | pooled success / collision |")
        print("|---" * (2 + show_members + len(sets)) + "|")
    rates, members = {}, {}
    for name in setups:
        policy = _policy(name, shield, planner, policy_name)
        summaries = validate(policy, sets, table)
        cells = [f"{s['success_rate']:.1%} / {s['collision_rate']:.1%}" for s in summaries.values()]
        rates[name], members[name] = pooled(summaries), _members(policy)
        if parts is not None:
            parts[name] = summaries
        s, c = rates[name]
        size = f" {members[name]} |" if show_members else ""
        label = name if policy_name == "daac" else f"{policy_name} ({name})"
        print(f"| {label} |{size} {' | '.join(cells)} | {s:.1%} / {c:.1%} |", flush=True)
    if shield and planner is None and note:
        print(SHIELD_NOTE)
    return rates, members


def _second(setups: list[str], shield: bool) -> None:
    """Session 7's pooled test on the second validation sets (module docstring)."""
    rates, members = _pooled_table(setups, SECOND_RULE.sets, SECOND_SETS, shield)
    if shield:
        return
    default, *challengers = setups
    winners = []
    for name in challengers:
        wins = SECOND_RULE.verdict(rates[default], rates[name])
        s, c = rates[name]
        print(
            f"{name}: {s:.1%} / {c:.1%} vs {default} {rates[default][0]:.1%} /"
            f" {rates[default][1]:.1%}: {'wins' if wins else 'does not win'}"
            f" (needs +{SECOND_RULE.margin:.0%} success and no more collisions)"
        )
        if wins:
            winners.append(name)
    _announce(default, winners, {w: rates[w][0] for w in winners}, members, TIE)


def _rooms(setups: list[str], shield: bool) -> None:
    """Session 8's floor on the paper's rooms (module docstring)."""
    sets = ROOM_RULE.sets
    cols = " | ".join(f"{n} ({ROOM_SETS[n].episodes}, seed {ROOM_SETS[n].seed})" for n in sets)
    tail = "" if shield else " | second test pooled success / collision"
    print(f"| setup | {cols}{tail} |")
    print("|---" * (1 + len(sets) + (not shield)) + "|")
    rooms, second, members = {}, {}, {}
    for name in setups:
        policy = _policy(name, shield)
        summaries = validate(policy, sets, ROOM_SETS)
        rooms[name] = {n: float(s["success_rate"]) for n, s in summaries.items()}
        members[name] = _members(policy)
        cells = [f"{s['success_rate']:.0%} / {s['collision_rate']:.0%}" for s in summaries.values()]
        if not shield:
            second[name] = pooled(validate(policy, SECOND_RULE.sets, SECOND_SETS))
            cells.append(f"{second[name][0]:.1%} / {second[name][1]:.1%}")
        print(f"| {name} | {' | '.join(cells)} |", flush=True)
    if shield:
        print(SHIELD_NOTE)
        return
    default, *challengers = setups
    winners = []
    for name in challengers:
        wins = ROOM_RULE.verdict(rooms[default], rooms[name], second[default], second[name])
        print(f"{name} against {default}: {'replaces it' if wins else 'does not replace it'}")
        if wins:
            winners.append(name)
    _announce(default, winners, {w: sum(rooms[w].values()) for w in winners}, members, ROOM_TIE)


def _third(
    setups: list[str],
    shield: bool,
    rule: ThirdRule = THIRD_RULE,
    table: dict[str, ValidationSet] = THIRD_SETS,
) -> None:
    """Session 8's test of a selected ensemble on the third sets (module docstring), or,
    with ``rule`` / ``table`` the fourth ones, its head-to-head of the shipped ensembles."""
    rates, members = _pooled_table(setups, rule.sets, table, shield, show_members=True)
    if shield:
        return
    default, *challengers = setups
    for name in challengers:
        wins = rule.verdict(rates[default], rates[name], members[default], members[name])
        print(f"{name} against {default}: {'replaces it' if wins else 'does not replace it'}")


LOOK: str = "kd-look"  # the grid built round the setup's own c_T (k_d_look_grid)
GRIDS: dict[str, tuple[Any, ...]] = {
    "ct": C_T_GRID,
    "kd-ct": K_D_C_T_GRID,
    "wide": WIDE_GRID,
    "ct-low": LOW_C_T_GRID,
    "dg": DG_GRID,
    "ct-deployed": DEPLOYED_C_T_GRID,
    "ct-cautious": CAUTIOUS_C_T_GRID,
}
PREFER: dict[str, float] = {  # tie-breaks
    "ct": SEEK_C_T,
    "ct-low": PARTNER_C_T,
    "dg": SEEK_D_G,
    "ct-deployed": DEPLOYED_C_T,  # the c_T it trained with
    "ct-cautious": CAUTIOUS_C_T,
}
KEY: dict[str, str] = {"dg": "d_close"}  # the constant a one-number grid sets (else c_t)


def grid_of(setup: str, grid_name: str) -> tuple[Any, ...]:
    """The points of ``grid_name``: ``GRIDS``' tuple, or for ``kd-look`` (not in ``GRIDS``:
    it depends on the setup) the (k_D, c_T) pairs round ``setup``'s c_T (a setup named
    with ``c_t=`` or ``k_d=`` is refused: the look sets both, round the c_T the setup
    runs with)."""
    if grid_name != LOOK:
        return GRIDS[grid_name]
    if re.search(r"(^|,)(c_t|k_d)=", setup.partition(":")[2]):
        raise SystemExit(
            f"default_rule.py: {setup}: --tune {LOOK} sets k_D and c_T round the c_T the"
            " setup runs with; name the setup without c_t= or k_d="
        )
    st = _setup(setup)
    return k_d_look_grid((setup_named(st) if isinstance(st, str) else st).c_t)


def grid_names(setup: str, grid_name: str) -> list[str]:
    """``setup`` at each point of ``grid_of(setup, grid_name)``, as :func:`_setup` names them."""
    sep = "," if ":" in setup else ":"
    grid = grid_of(setup, grid_name)
    if grid_name not in PREFER:  # (k_D, c_T) pairs
        return [f"{setup}{sep}k_d={k:g},c_t={c:g}" for k, c in grid]
    return [f"{setup}{sep}{KEY.get(grid_name, 'c_t')}={c:g}" for c in grid]


def _tune(setup: str, grid_name: str) -> None:
    """Session 9's constant choice: ``setup`` at each point of ``grid_of`` (a c_T, a
    (k_D, c_T) pair, or a D_g for ``dg``) on the second sets (tuning sets since session
    8), unshielded, and the point ``pick_threshold`` takes (a tie goes to ``PREFER``:
    seek's c_T, 5, for ``ct``; the partner's, 3, for ``ct-low`` and ``ct-deployed``; the
    training c_T, 7, for ``ct-cautious``; 1 m for ``dg``; for pairs, the point listed
    first)."""
    grid, names = grid_of(setup, grid_name), grid_names(setup, grid_name)
    pairs = grid_name not in PREFER
    rates, _ = _pooled_table(names, SECOND_RULE.sets, SECOND_SETS, shield=False)
    trials = {p: rates[n] for p, n in zip(grid, names, strict=True)}
    chosen = pick_threshold(trials) if pairs else pick_threshold(trials, prefer=PREFER[grid_name])
    what = "k_D, c_T" if pairs else {"dg": "D_g"}.get(grid_name, "c_T")
    print(f"chosen: {what} = {chosen}")


def _planner_ct(setup: str) -> None:
    """Session 10's planner c_T (module docstring): each grid point behind the planner,
    shielded and bare, on the planner sets, then ``PLANNER_RULE``'s verdict."""
    sep = "," if ":" in setup else ":"
    rule = PLANNER_RULE
    st = _setup(setup)
    current = (setup_named(st) if isinstance(st, str) else st).behind_planner().c_t
    if current not in rule.grid:  # before any episode runs
        raise SystemExit(f"default_rule.py: {setup}: its c_T {current:g} is not in {rule.grid}")
    names = [f"{setup}{sep}planner_c_t={c:g}" for c in rule.grid]
    runs: dict[bool, dict[float, tuple[float, float]]] = {}
    for shield in (True, False):
        print(f"DAAC behind the planner, {'behind the recovery shield' if shield else 'bare'}:")
        rates, _ = _pooled_table(names, rule.sets, PLANNER_SETS, shield, planner="astar")
        runs[shield] = {c: rates[n] for c, n in zip(rule.grid, names, strict=True)}
        print()
    print("Reported only: the Goal network alone behind the planner and the shield:")
    _pooled_table([setup], rule.sets, PLANNER_SETS, True, planner="astar", policy_name="goal")
    chosen = rule.verdict(runs[True], runs[False], current)
    if chosen is None:
        print(f"planner_c_t stays unset: behind the planner {setup} keeps c_T = {current:g}")
    else:
        print(f"the new planner_c_t of {setup}: {chosen:g}")


def _both_ways(
    setups: list[str], sets: tuple[str, ...], table: dict[str, ValidationSet], parts_of: bool
) -> tuple[dict[bool, dict[str, tuple[float, float]]], dict[str, dict[str, Any]]]:
    """Each setup behind the recovery shield, then without it, on ``sets`` of ``table``
    (one table each): the pooled rates by shield, and the per-set summaries of the runs
    with the shield if ``parts_of`` else of those without it."""
    runs: dict[bool, dict[str, tuple[float, float]]] = {}
    parts: dict[str, dict[str, Any]] = {}
    for shield in (True, False):
        print(f"DAAC {'behind the recovery shield' if shield else 'without a shield'}:")
        runs[shield], _ = _pooled_table(
            setups, sets, table, shield, show_members=True,
            parts=parts if shield == parts_of else None, note=False,
        )  # fmt: skip
        print()
    return runs, parts


def _pooled_over(parts: dict[str, dict[str, Any]], sets: tuple[str, ...]) -> dict[str, Rates]:
    """Each setup's rates pooled over ``sets`` of its per-set summaries ``parts``."""
    return {n: pooled({k: per[k] for k in sets}) for n, per in parts.items()}


def _judge(
    setups: list[str],
    wins: Callable[[str, str], bool],
    says: tuple[str, str] = ("replaces it", "does not replace it"),
    where: str = "",
) -> None:
    """Each challenger's verdict against the first setup, ``wins(default, challenger)``,
    printed as ``says`` (won, lost)."""
    default, *challengers = setups
    if not challengers:
        print(f"no challenger: {default}'s figures only, nothing to judge")
    for name in challengers:
        print(f"{name} against {default}{where}: {says[0] if wins(default, name) else says[1]}")


def _nineteenth(setups: list[str]) -> None:
    """Session 18's test (``NINETEENTH_RULE``): each setup behind the recovery shield, then
    without it, on the nineteenth sets; each challenger's verdict against the first."""
    rule = NINETEENTH_RULE
    runs, parts = _both_ways(setups, rule.sets, NINETEENTH_SETS, parts_of=True)
    maps = _pooled_over(parts, rule.map_sets)
    for n in setups:
        print(f"{n}: the map suites behind the shield {maps[n][0]:.1%} / {maps[n][1]:.1%}")
    _judge(
        setups,
        lambda d, c: rule.verdict(
            (runs[True][d], runs[True][c]), (maps[d], maps[c]), (runs[False][d], runs[False][c])
        ),
    )


def _twentieth(
    setups: list[str],
    rule: UnmappedRule = TWENTIETH_RULE,
    table: dict[str, ValidationSet] = TWENTIETH_SETS,
) -> None:
    """Session 21's test (``TWENTIETH_RULE``, and rule 2's ``TWENTY_FIRST_RULE`` on its
    own sets): each setup behind the recovery shield, then without it, on ``table``; each
    challenger's verdict against the first."""
    runs, parts = _both_ways(setups, rule.sets, table, parts_of=False)
    unmapped = _pooled_over(parts, rule.unmapped_sets)
    other = _pooled_over(parts, rule.other_sets)
    for n in setups:
        print(
            f"{n} without a shield: the unmapped suites {unmapped[n][0]:.1%} /"
            f" {unmapped[n][1]:.1%}, the other sets {other[n][0]:.1%} / {other[n][1]:.1%}"
        )
    _judge(
        setups,
        lambda d, c: rule.verdict(
            (unmapped[d], unmapped[c]), (other[d], other[c]), (runs[True][d], runs[True][c])
        ),
    )


def _twenty_fourth(
    setups: list[str],
    rule: ShieldedOptionRule = TWENTY_FOURTH_RULE,
    table: dict[str, ValidationSet] = TWENTY_FOURTH_SETS,
) -> None:
    """Session 22's rule 3: each setup behind the recovery shield, then without it (printed,
    deciding nothing), on ``table``; each challenger's verdict against the first."""
    runs, parts = _both_ways(setups, rule.sets, table, parts_of=True)
    unmapped = _pooled_over(parts, rule.unmapped_sets)
    for n in setups:
        print(
            f"{n} behind the shield: the unmapped suites {unmapped[n][0]:.1%} /"
            f" {unmapped[n][1]:.1%}"
        )
    _judge(
        setups,
        lambda d, c: rule.verdict((runs[True][d], runs[True][c]), (unmapped[d], unmapped[c])),
        ("ships as a setup", "does not ship"),
        " behind the shield",
    )


WHAT = {  # what each pooled test was declared for (--help)
    "third": "session 8's third sets",
    "fourth": "session 8's fourth sets",
    "fifth": "session 9's fifth sets",
    "sixth": "session 9's second look: sixth sets",
    "seventh": "session 9's peng recipe: 7th sets",
    "eighth": "8th sets: session 12's verdict",
    "ninth": "9th sets: session 12's D_g look",
    "tenth": "10th sets: session 13's verdict",
    "eleventh": "11th sets: session 13's k_D look",
    "twelfth": "12th sets: session 13's third look",
    "thirteenth": "13th sets: session 14's two looks",
    "fourteenth": "14th sets: session 15's berth look",
    "fifteenth": "15th sets: session 16's look at the berth members' mean",
    "sixteenth": "16th sets: session 17's wide-berth look",
    "seventeenth": "17th sets: session 17's D_g and seven-network looks",
    "eighteenth": "18th sets: session 17's look at more 5 cm berth seeds",
}
POOLED_TESTS: dict[str, tuple[ThirdRule, dict[str, ValidationSet]]] = {
    test: (getattr(validation, f"{test.upper()}_RULE"), getattr(validation, f"{test.upper()}_SETS"))
    for test in WHAT  # the tests judged by the third rule's clauses
}
UNMAPPED_TESTS: dict[str, tuple[str, UnmappedRule, dict[str, ValidationSet]]] = {
    "twentieth": ("20th sets: session 21's unmapped-suite test", TWENTIETH_RULE, TWENTIETH_SETS),
    "twenty_first": ("21st sets: session 21's rule 2", TWENTY_FIRST_RULE, TWENTY_FIRST_SETS),
    "twenty_second": ("22nd sets: session 22's look", TWENTY_SECOND_RULE, TWENTY_SECOND_SETS),
    "twenty_third": ("23rd sets: session 22's rule 2", TWENTY_THIRD_RULE, TWENTY_THIRD_SETS),
}  # the tests judged by session 21's clauses (UnmappedRule)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("setups", nargs="+", help="the default setup first, then challengers")
    ap.add_argument("--second", action="store_true", help="session 7's pooled second test")
    ap.add_argument("--rooms", action="store_true", help="session 8's floor on the paper rooms")
    for test, what in WHAT.items():
        ap.add_argument(f"--{test}", action="store_true", help=what)
    ap.add_argument(
        "--tune",
        choices=sorted([*GRIDS, LOOK]),
        help="a constant's grid on the tuning sets, one setup",
    )
    ap.add_argument("--planner-ct", action="store_true", help="session 10's planner c_T, one setup")
    ap.add_argument(
        "--nineteenth", action="store_true", help="19th sets: session 18's test behind the shield"
    )
    for test, (what, _, _) in UNMAPPED_TESTS.items():
        ap.add_argument(f"--{test.replace('_', '-')}", action="store_true", help=what)
    ap.add_argument(
        "--twenty-fourth", action="store_true", help="24th sets: session 22's rule 3 (shielded)"
    )
    ap.add_argument("--shield", action="store_true", help="with a named test: shielded")
    args = ap.parse_args()
    tests = (
        *("second", "rooms", *POOLED_TESTS, "nineteenth", *UNMAPPED_TESTS, "twenty_fourth"),
        *("tune", "planner_ct"),
    )
    chosen = [t for t in tests if getattr(args, t)]
    last = f"--{list(POOLED_TESTS)[-1]}"  # the newest pooled test
    own = ("tune", "planner_ct", "nineteenth", "twenty_fourth", *UNMAPPED_TESTS)
    own_shield = any(getattr(args, t) for t in own)  # tests that choose the shield themselves
    if args.shield and (not chosen or own_shield):
        ap.error(f"--shield goes with one of --second ... {last}")
    if len(chosen) > 1:
        ap.error(
            f"the tests (--second ... {last}, --nineteenth, --twentieth ... --twenty-fourth,"
            " --tune, --planner-ct) run one at a time"
        )
    if args.planner_ct:
        if len(args.setups) != 1:
            ap.error("--planner-ct takes one setup")
        _planner_ct(args.setups[0])
        return
    if args.tune:
        if len(args.setups) != 1:
            ap.error("--tune takes one setup")
        _tune(args.setups[0], args.tune)
        return
    if args.nineteenth:
        _nineteenth(args.setups)
        return
    if args.twenty_fourth:
        _twenty_fourth(args.setups)
        return
    for test, (_, unmapped_rule, unmapped_sets) in UNMAPPED_TESTS.items():
        if getattr(args, test):
            _twentieth(args.setups, unmapped_rule, unmapped_sets)
            return
    for test, (rule, table) in POOLED_TESTS.items():
        if getattr(args, test):
            _third(args.setups, args.shield, rule, table)
            return
    if args.rooms:
        _rooms(args.setups, args.shield)
        return
    if args.second:
        _second(args.setups, args.shield)
        return
    sets = DEFAULT_RULE.sets
    cols = " | ".join(
        f"{n} ({VALIDATION_SETS[n].episodes}, seed {VALIDATION_SETS[n].seed})" for n in sets
    )
    print(f"| setup | {cols} | mean success |")
    print("|---" * (2 + len(sets)) + "|")
    means = {}
    for name in args.setups:
        summaries = validate(_policy(name, shield=False), sets)
        cells = [f"{s['success_rate']:.0%} / {s['collision_rate']:.0%}" for s in summaries.values()]
        means[name] = mean_success(summaries)
        print(f"| {name} | {' | '.join(cells)} | {means[name]:.1%} |", flush=True)
    default, *challengers = args.setups
    for name in challengers:
        wins = DEFAULT_RULE.verdict(means[default], means[name])
        print(
            f"{name}: {means[name]:.1%} vs {default} {means[default]:.1%}:"
            f" {'replaces' if wins else 'does not replace'} the default"
            f" (needs +{DEFAULT_RULE.margin:.0%})"
        )


if __name__ == "__main__":
    main()
