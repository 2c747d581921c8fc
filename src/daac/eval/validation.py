"""The validation episodes, where constants and setups are chosen (never the benchmark's).

Every choice of this project (composition constants, the planner's, the shield's,
which seed ships, which setup is the default) is made on these sets and then
measured once on the benchmark (``daac.bench.SUITES``: noise seed 0, generated
seeds 0 / 100000). Each set is what ``daac eval SCENARIO --episodes N --seed SEED``
runs: a generated scenario draws episode k from ``default_rng([seed, k])``; the two
listed rooms (Figs. 8-9) are the benchmark's own rooms with other lidar-noise draws,
so only their noise is held out.

:data:`DEFAULT_RULE` is the rule declared in docs/TRAINING.md ("Default: kept at
``seek``") before any later recipe was run: a setup replaces the default only if DAAC's
mean success over the five sets beats the default's by at least 5 points.
:data:`SECOND_RULE` (docs/TRAINING.md, "Session 7") is a second test on 620 episodes
no choice had used (:data:`SECOND_SETS`), each episode weighing the same.
:data:`ROOM_RULE` ("Session 8") puts a floor on the paper's two rooms
(:data:`ROOM_SETS`, 100 new noise draws each); :data:`THIRD_RULE` tests a selected
ensemble (:func:`next_member`) on :data:`THIRD_SETS`, and :data:`FOURTH_RULE` the two
shipped ensembles on :data:`FOURTH_SETS` (800 new episodes each). :data:`FIFTH_RULE`
("Session 9") tests a new recipe's ensemble, its c_T chosen by :func:`pick_threshold` on
the second sets, on :data:`FIFTH_SETS`. :data:`PLANNER_RULE` ("Session 10") chooses the
c_T the default setup runs with behind the global planner, on :data:`PLANNER_SETS`.
:data:`NINETEENTH_RULE` ("Session 18") judges behind the recovery shield, and
:data:`TWENTIETH_RULE` ("Session 21") on the unmapped map suites without it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from daac.eval.metrics import summarize
from daac.eval.runner import run_episodes

if TYPE_CHECKING:
    from daac.eval.policy import Policy


@dataclass(frozen=True)
class ValidationSet:
    """One validation set: ``episodes`` runs of ``scenario`` from ``seed``."""

    scenario: str
    seed: int
    episodes: int


VALIDATION_SETS: dict[str, ValidationSet] = {
    "cluttered": ValidationSet("cluttered", 200_000, 100),
    "turtlebot3-world": ValidationSet("turtlebot3-world", 200_001, 50),
    "three-goals": ValidationSet("three-goals", 200_002, 10),
    "open-corner": ValidationSet("open-corner", 200_003, 10),
    "bookstore": ValidationSet("bookstore", 200_004, 50),
}
"""The sets by name (the name is the scenario's; docs/TRAINING.md lists them)."""


SECOND_SETS: dict[str, ValidationSet] = {
    "cluttered": ValidationSet("cluttered", 300_000, 200),
    "turtlebot3-world": ValidationSet("turtlebot3-world", 300_001, 100),
    "three-goals": ValidationSet("three-goals", 300_002, 10),
    "open-corner": ValidationSet("open-corner", 300_003, 10),
    "bookstore": ValidationSet("bookstore", 300_004, 100),
    "cluttered-dense": ValidationSet("cluttered-dense", 300_005, 200),
}
"""Session 7's second validation sets (docs/TRAINING.md): new seeds, 620 episodes."""


ROOM_SETS: dict[str, ValidationSet] = {
    "three-goals": ValidationSet("three-goals", 400_002, 100),
    "open-corner": ValidationSet("open-corner", 400_003, 100),
}
"""Session 8's room sets (docs/TRAINING.md): 100 new lidar-noise draws of each paper room."""


THIRD_SETS: dict[str, ValidationSet] = {
    "cluttered": ValidationSet("cluttered", 500_000, 200),
    "turtlebot3-world": ValidationSet("turtlebot3-world", 500_001, 100),
    "three-goals": ValidationSet("three-goals", 500_002, 100),
    "open-corner": ValidationSet("open-corner", 500_003, 100),
    "bookstore": ValidationSet("bookstore", 500_004, 100),
    "cluttered-dense": ValidationSet("cluttered-dense", 500_005, 200),
}
"""Session 8's third sets (docs/TRAINING.md, "members chosen by what they add"): 800
episodes on seeds no run had used, the paper rooms with 100 noise draws each."""


def _reseeded(table: Mapping[str, ValidationSet], offset: int) -> dict[str, ValidationSet]:
    """``table``'s sets (scenario, size) on seeds ``offset`` higher: new episodes."""
    return {n: ValidationSet(v.scenario, v.seed + offset, v.episodes) for n, v in table.items()}


FOURTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 100_000)
"""Session 8's fourth sets (docs/TRAINING.md, "a last head-to-head"): the third sets'
sizes on seeds 600000-600005."""


FIFTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 200_000)
"""Session 9's fifth sets (docs/TRAINING.md, "the seek recipe on the fast trainer"): the
third sets' sizes on seeds 700000-700005."""


EPS: float = 1e-12
"""Rounding slack of every rule's "at least" and "no more than": rates are sums of
per-episode fractions, so an exact tie may differ in the last bits."""


@dataclass(frozen=True)
class DefaultRule:
    """A challenger replaces the default setup if its mean success is ``margin`` higher."""

    sets: tuple[str, ...] = tuple(VALIDATION_SETS)
    margin: float = 0.05

    def verdict(self, default_mean: float, challenger_mean: float) -> bool:
        """True if the challenger wins (a tie within the margin keeps the default)."""
        return challenger_mean >= default_mean + self.margin - EPS


DEFAULT_RULE = DefaultRule()
"""Declared in docs/TRAINING.md before the recipes it judges were run."""


@dataclass(frozen=True)
class PooledRule:
    """A challenger replaces the default if, pooled over every episode of the sets, its
    success is ``margin`` higher and its collision rate not higher."""

    sets: tuple[str, ...] = tuple(SECOND_SETS)
    margin: float = 0.03

    def verdict(self, default: tuple[float, float], challenger: tuple[float, float]) -> bool:
        """True if the challenger wins; each argument is a :func:`pooled` (success, collision)."""
        (s_d, c_d), (s_c, c_c) = default, challenger
        return s_c >= s_d + self.margin - EPS and c_c <= c_d + EPS


SECOND_RULE = PooledRule()
"""Declared in docs/TRAINING.md ("Session 7") before the runs it judges."""


@dataclass(frozen=True)
class RoomRule:
    """Session 8's floor on the paper's rooms (docs/TRAINING.md, "Session 8").

    The default is floored when a candidate beats it by ``floor`` on some room; such
    a candidate replaces it if it loses no more than ``floor`` on the other room and
    stays, on the second test, within ``pooled_margin`` of the default's pooled
    success with at most ``collision_margin`` more pooled collisions.
    """

    sets: tuple[str, ...] = tuple(ROOM_SETS)
    floor: float = 0.10
    pooled_margin: float = 0.03
    collision_margin: float = 0.02

    def verdict(
        self,
        default_rooms: Mapping[str, float],
        challenger_rooms: Mapping[str, float],
        default_pooled: tuple[float, float],
        challenger_pooled: tuple[float, float],
    ) -> bool:
        """True if the challenger replaces the default; rooms map set name -> success."""
        gains = [challenger_rooms[r] - default_rooms[r] for r in self.sets]
        floored = max(gains) >= self.floor - EPS
        holds = min(gains) >= -self.floor - EPS
        (s_d, c_d), (s_c, c_c) = default_pooled, challenger_pooled
        near = s_c >= s_d - self.pooled_margin - EPS and c_c <= c_d + self.collision_margin + EPS
        return floored and holds and near


ROOM_RULE = RoomRule()
"""Declared in docs/TRAINING.md ("Session 8") before the runs it judges."""


@dataclass(frozen=True)
class ThirdRule:
    """Session 8's test of the selected ensemble, pooled over :data:`THIRD_SETS`: it wins
    (a) with ``margin`` more success and no more collisions, or (b), with fewer members,
    with at most ``cheaper`` less success and no more collisions, or (c), only where
    ``safer`` is set (session 12's :data:`NINTH_RULE`), with at least the default's
    success and ``safer`` fewer collisions."""

    sets: tuple[str, ...] = tuple(THIRD_SETS)
    margin: float = 0.03
    cheaper: float = 0.01
    safer: float | None = None
    """Session 12's clause (c), off unless set: at least the default's success and
    ``safer`` fewer collisions (a constant of the same networks made safer)."""

    def verdict(
        self,
        default: tuple[float, float],
        challenger: tuple[float, float],
        default_members: int,
        challenger_members: int,
    ) -> bool:
        """True if the challenger replaces the default (arguments: :func:`pooled` pairs)."""
        (s_d, c_d), (s_c, c_c) = default, challenger
        if c_c > c_d + EPS:
            return False
        better = s_c >= s_d + self.margin - EPS
        cheap = challenger_members < default_members and s_c >= s_d - self.cheaper - EPS
        safer = self.safer is not None and s_c >= s_d - EPS and c_c <= c_d - self.safer + EPS
        return better or cheap or safer


THIRD_RULE = ThirdRule()
"""Declared in docs/TRAINING.md ("Session 8: members chosen ...") before its runs."""


FOURTH_RULE = ThirdRule(sets=tuple(FOURTH_SETS))
"""Declared in docs/TRAINING.md ("a last head-to-head") before its runs: the third rule's
thresholds on the fourth sets."""


FIFTH_RULE = ThirdRule(sets=tuple(FIFTH_SETS))
"""Declared in docs/TRAINING.md ("Session 9") before its runs: the third rule's thresholds
on the fifth sets, a new recipe's ensemble against the default."""


SIXTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 300_000)
"""Session 9's sixth sets (its second look): the third sets' sizes on seeds 800000-800005."""

SIXTH_RULE = ThirdRule(sets=tuple(SIXTH_SETS))
"""Declared in docs/TRAINING.md ("Session 9: a second look") before its runs."""


C_T_GRID: tuple[float, ...] = (3.0, 4.0, 5.0, 6.0, 7.0)
"""Session 9's c_T grid for a skill from another trainer (docs/TRAINING.md)."""


K = TypeVar("K")


K_D_C_T_GRID: tuple[tuple[float, float], ...] = tuple(
    (k, c) for k in (1.0, 2.5) for c in (7.5, 8.0, 8.5, 9.0)
)
"""Session 9's second look (docs/TRAINING.md): (k_D, c_T) points scaled to the fast-trainer
skill's V_o, whose range on the tuning scans is ~2.3x narrower and ~3 higher."""


WIDE_GRID: tuple[tuple[float, float], ...] = tuple(
    (k, c) for k in (1.0, 2.5) for c in (3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
)
"""Session 9's grid for the ``seek_trace: peng`` recipe (docs/TRAINING.md)."""

SEVENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 400_000)
"""Session 9's seventh sets (the ``peng`` recipe): the third sets' sizes on seeds
900000-900005."""

SEVENTH_RULE = ThirdRule(sets=tuple(SEVENTH_SETS))
"""Declared in docs/TRAINING.md ("Session 9: the seeker's returns kept in") before its runs."""

LOW_C_T_GRID: tuple[float, ...] = (3.0, 2.0, 1.0)
"""Session 11's second look: the partner's c_T below the grid edge it picked (3)."""

EIGHTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 600_000)
"""Session 11's eighth sets (its second look): the third sets' sizes on seeds
1100000-1100005 (clear of the planner sets' 1000001-1000014)."""

EIGHTH_RULE = ThirdRule(sets=tuple(EIGHTH_SETS))
"""Declared in docs/TRAINING.md ("Session 11: a second look below c_T 3") before its runs."""

DG_GRID: tuple[float, ...] = (1.0, 0.75, 0.5, 0.3)
"""Session 12's look at eq. (15)'s D_g (metres): from the shipped 1 m down to C_REACH
(0.3 m, where a goal counts as reached), since 15 of the default's 19 turtlebot3-world
crashes on the seventh sets ended within D_g of the goal, where lambda is 0."""

NINTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 700_000)
"""Session 12's ninth sets (its D_g look): the third sets' sizes on seeds
1200000-1200005."""

SAFER: float = 0.02
"""Clause (c) of the ninth rule and the rules after it: 2 points fewer pooled collisions."""

NINTH_RULE = ThirdRule(sets=tuple(NINTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 12: D_g") before its runs: the third rule's
clauses on the ninth sets, and clause (c): no less success and 2 points fewer collisions."""

DEPLOYED_C_T_GRID: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0)
"""Session 13's c_T grid for the partner trained at the deployed constants (c_T 3, D_g
0.5 m): two points either side of its training c_T, a tie going to 3."""

TENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 800_000)
"""Session 13's tenth sets: the third sets' sizes on seeds 1300000-1300005."""

TENTH_RULE = ThirdRule(sets=tuple(TENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 13") before its runs: the ninth rule's clauses
(the third rule's, and (c): no less success and 2 points fewer collisions) on the tenth
sets."""

K_D_LOOK: tuple[float, ...] = (1.0, 0.5, 2.0)
"""Session 13's second look: eq. (16)'s k_D (the shipped 1 first), never tuned for a
partner skill."""


def k_d_look_grid(c_t: float) -> tuple[tuple[float, float], ...]:
    """Session 13's second look: (k_D, c_T) for k_D in :data:`K_D_LOOK` and c_T in
    (c_t, c_t - 1, c_t + 1), the default's point (1, c_t) listed first, so a tie the
    fewer collisions do not break goes to it (:func:`pick_threshold`)."""
    return tuple((k, c) for k in K_D_LOOK for c in (c_t, c_t - 1.0, c_t + 1.0))


ELEVENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 900_000)
"""Session 13's eleventh sets (its k_D look): the third sets' sizes on seeds
1400000-1400005."""

ELEVENTH_RULE = ThirdRule(sets=tuple(ELEVENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 13: k_D") before its runs: the ninth rule's
clauses on the eleventh sets."""

CAUTIOUS_C_T_GRID: tuple[float, ...] = (3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0)
"""Session 13's third look: c_T for the partner trained at c_T 7, from the shipped
partner's 3 to two past its training c_T, a tie going to 7."""

TWELFTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_000_000)
"""Session 13's twelfth sets (its third look): the third sets' sizes on seeds
1500000-1500005."""

TWELFTH_RULE = ThirdRule(sets=tuple(TWELFTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 13: a more cautious partner") before its runs:
the ninth rule's clauses on the twelfth sets."""

THIRTEENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_100_000)
"""Session 14's thirteenth sets (its two looks): the third sets' sizes on seeds
1600000-1600005."""

THIRTEENTH_RULE = ThirdRule(sets=tuple(THIRTEENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 14") before its runs: the ninth rule's clauses
on the thirteenth sets, for a fresh draw of the partner recipe and a ``combine: min``
ensemble alike."""

FOURTEENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_200_000)
"""Session 15's fourteenth sets (its look): the third sets' sizes on seeds
1700000-1700005."""

FOURTEENTH_RULE = ThirdRule(sets=tuple(FOURTEENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 15") before its runs: the ninth rule's clauses
on the fourteenth sets, for the partner trained to keep a berth."""

FIFTEENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_300_000)
"""Session 16's fifteenth sets (its look): the third sets' sizes on seeds
1800000-1800005."""

FIFTEENTH_RULE = ThirdRule(sets=tuple(FIFTEENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 16") before its runs: the ninth rule's clauses
on the fifteenth sets, for the berth members' mean."""

SIXTEENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_400_000)
"""Session 17's sixteenth sets (its look): the third sets' sizes on seeds
1900000-1900005."""

SIXTEENTH_RULE = ThirdRule(sets=tuple(SIXTEENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 17") before its runs: the ninth rule's clauses
on the sixteenth sets, for the wide berth's members' mean."""

SEVENTEENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_500_000)
"""Session 17's seventeenth sets (its second rule): the third sets' sizes on seeds
2000000-2000005."""

SEVENTEENTH_RULE = ThirdRule(sets=tuple(SEVENTEENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 17: D_g for the berth, and all seven berth
networks") before its runs: the ninth rule's clauses on the seventeenth sets."""

EIGHTEENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_600_000)
"""Session 17's eighteenth sets (its third rule): the third sets' sizes on seeds
2100000-2100005."""

EIGHTEENTH_RULE = ThirdRule(sets=tuple(EIGHTEENTH_SETS), safer=SAFER)
"""Declared in docs/TRAINING.md ("Session 17: more seeds of the 5 cm berth") before its
runs: the ninth rule's clauses on the eighteenth sets."""

NINETEENTH_SETS: dict[str, ValidationSet] = _reseeded(THIRD_SETS, 1_700_000)
"""Session 18's nineteenth sets: the third sets' sizes on seeds 2200000-2200005."""

MAP_SET_NAMES: tuple[str, ...] = ("turtlebot3-world", "bookstore")
"""The map suites' validation sets, where the default is weakest behind the shield."""

Rates = tuple[float, float]  # a pooled (success, collision) pair, as :func:`pooled` gives


@dataclass(frozen=True)
class ShieldedRule:
    """Session 18's test (docs/TRAINING.md "Session 18"): a challenger judged behind the
    recovery shield, the way a robot would run it, with a floor without the shield.

    It replaces the default only if, behind the shield, it has no more pooled collisions,
    at least the default's pooled success and ``map_margin`` more success pooled over
    ``map_sets``; and, without the shield, at most ``bare_slack`` less pooled success and
    at most ``bare_collision_slack`` more pooled collisions."""

    sets: tuple[str, ...] = tuple(NINETEENTH_SETS)
    map_sets: tuple[str, ...] = MAP_SET_NAMES
    map_margin: float = 0.03
    bare_slack: float = 0.01
    bare_collision_slack: float = 0.005

    def verdict(
        self, shielded: tuple[Rates, Rates], maps: tuple[Rates, Rates], bare: tuple[Rates, Rates]
    ) -> bool:
        """True if the challenger replaces the default; each argument is the pair
        (default's, challenger's) of :func:`pooled` rates: behind the shield over
        ``sets``, behind the shield over ``map_sets``, and without it over ``sets``."""
        (s_d, c_d), (s_c, c_c) = shielded
        (m_d, _), (m_c, _) = maps
        (b_d, bc_d), (b_c, bc_c) = bare
        return (
            c_c <= c_d + EPS
            and s_c >= s_d - EPS
            and m_c >= m_d + self.map_margin - EPS
            and b_c >= b_d - self.bare_slack - EPS
            and bc_c <= bc_d + self.bare_collision_slack + EPS
        )


NINETEENTH_RULE = ShieldedRule()
"""Declared in docs/TRAINING.md ("Session 18: judged behind the shield") before its runs."""

UNMAPPED_SET_NAMES: tuple[str, ...] = ("turtlebot3-world-unmapped", "bookstore-unmapped")
"""The map suites with obstacles the map lacks, where bare DAAC trails DWA the most."""

TWENTIETH_SETS: dict[str, ValidationSet] = {
    **_reseeded(THIRD_SETS, 1_800_000),
    "turtlebot3-world-unmapped": ValidationSet("turtlebot3-world-unmapped", 2_300_011, 100),
    "bookstore-unmapped": ValidationSet("bookstore-unmapped", 2_300_014, 100),
}
"""Session 21's twentieth sets: the third sets' sizes on seeds 2300000-2300005 and the two
unmapped map suites, 100 pairs each on seeds 2300011 and 2300014 (1,000 episodes)."""


@dataclass(frozen=True)
class UnmappedRule:
    """Session 21's test (docs/TRAINING.md "Session 21"): a challenger replaces the default
    only if, without the shield, it has ``margin`` more success pooled over
    ``unmapped_sets`` and, pooled over the other sets, at most ``bare_slack`` less success
    and ``bare_collision_slack`` more collisions; and, behind the recovery shield over all
    ``sets``, no more collisions and at most ``shield_slack`` less success."""

    sets: tuple[str, ...] = tuple(TWENTIETH_SETS)
    unmapped_sets: tuple[str, ...] = UNMAPPED_SET_NAMES
    margin: float = 0.05
    bare_slack: float = 0.01
    bare_collision_slack: float = 0.005
    shield_slack: float = 0.01

    @property
    def other_sets(self) -> tuple[str, ...]:
        """The sets clause 2 pools: ``sets`` but the unmapped ones."""
        return tuple(n for n in self.sets if n not in self.unmapped_sets)

    def verdict(
        self,
        unmapped: tuple[Rates, Rates],
        other: tuple[Rates, Rates],
        shielded: tuple[Rates, Rates],
    ) -> bool:
        """True if the challenger replaces the default; each argument is the pair
        (default's, challenger's) of :func:`pooled` rates: without the shield over
        ``unmapped_sets``, without it over :attr:`other_sets`, behind it over ``sets``."""
        (u_d, _), (u_c, _) = unmapped
        (o_d, oc_d), (o_c, oc_c) = other
        (s_d, sc_d), (s_c, sc_c) = shielded
        return (
            u_c >= u_d + self.margin - EPS
            and o_c >= o_d - self.bare_slack - EPS
            and oc_c <= oc_d + self.bare_collision_slack + EPS
            and sc_c <= sc_d + EPS
            and s_c >= s_d - self.shield_slack - EPS
        )


TWENTIETH_RULE = UnmappedRule()
"""Declared in docs/TRAINING.md ("Session 21: the partner among clutter the maps lack")
before its runs."""

TWENTY_FIRST_SETS: dict[str, ValidationSet] = _reseeded(TWENTIETH_SETS, 100_000)
"""Session 21's second sets: the twentieth sets' sizes on seeds 2400000-2400005, 2400011
and 2400014."""

TWENTY_FIRST_RULE = UnmappedRule(sets=tuple(TWENTY_FIRST_SETS))
"""Declared in docs/TRAINING.md ("Session 21, rule 2") before its runs: rule 1's clauses
on the twenty-first sets."""

TWENTY_SECOND_SETS: dict[str, ValidationSet] = _reseeded(TWENTIETH_SETS, 300_000)
"""Session 22's sets: the twentieth sets' sizes on seeds 2600000-2600005, 2600011 and
2600014 (2500000 went to session 21's 300-pair benchmark runs)."""

TWENTY_SECOND_RULE = UnmappedRule(sets=tuple(TWENTY_SECOND_SETS))
"""Declared in docs/TRAINING.md ("Session 22") before its runs: session 21's clauses on the
twenty-second sets."""

TWENTY_THIRD_SETS: dict[str, ValidationSet] = _reseeded(TWENTIETH_SETS, 500_000)
"""Session 22's second sets: the twentieth sets' sizes on seeds 2800000-2800005, 2800011
and 2800014 (a diagnostic ran on 2700014)."""

TWENTY_THIRD_RULE = UnmappedRule(sets=tuple(TWENTY_THIRD_SETS))
"""Declared in docs/TRAINING.md ("Session 22, rule 2") before its runs: session 21's
clauses on the twenty-third sets."""

TWENTY_FOURTH_SETS: dict[str, ValidationSet] = _reseeded(TWENTIETH_SETS, 600_000)
"""Session 22's third sets: the twentieth sets' sizes on seeds 2900000-2900005, 2900011
and 2900014."""


@dataclass(frozen=True)
class ShieldedOptionRule:
    """Session 22's rule 3 (docs/TRAINING.md): whether a challenger is worth shipping as a
    setup for robots behind the recovery shield (not as the default): behind the shield,
    pooled over ``sets``, no more collisions and ``margin`` more success, and pooled over
    ``unmapped_sets`` ``unmapped_margin`` more success."""

    sets: tuple[str, ...] = tuple(TWENTY_FOURTH_SETS)
    unmapped_sets: tuple[str, ...] = UNMAPPED_SET_NAMES
    margin: float = 0.01
    unmapped_margin: float = 0.03

    def verdict(self, shielded: tuple[Rates, Rates], unmapped: tuple[Rates, Rates]) -> bool:
        """True if the challenger ships; each argument is the pair (default's,
        challenger's) of :func:`pooled` rates behind the shield, over ``sets`` and over
        ``unmapped_sets``."""
        (s_d, c_d), (s_c, c_c) = shielded
        (u_d, _), (u_c, _) = unmapped
        more = s_c >= s_d + self.margin - EPS
        return c_c <= c_d + EPS and more and u_c >= u_d + self.unmapped_margin - EPS


TWENTY_FOURTH_RULE = ShieldedOptionRule()
"""Declared in docs/TRAINING.md ("Session 22, rule 3") before its runs."""

PLANNER_SETS: dict[str, ValidationSet] = {
    "turtlebot3-world": ValidationSet("turtlebot3-world", 1_000_001, 100),
    "bookstore": ValidationSet("bookstore", 1_000_004, 100),
    "turtlebot3-world-unmapped": ValidationSet("turtlebot3-world-unmapped", 1_000_011, 100),
    "bookstore-unmapped": ValidationSet("bookstore-unmapped", 1_000_014, 100),
}
"""Session 10's planner sets (docs/TRAINING.md, "the threshold behind the planner"): the two
map suites and their twins with obstacles the planner's map lacks, 100 pairs each on seeds
no run had used."""

PLANNER_C_T_GRID: tuple[float, ...] = (5.0, 4.0, 3.0, 2.0, 1.0)
"""Session 10's grid of eq. (16)'s c_T behind the planner; 5 is the setups' own c_T."""


@dataclass(frozen=True)
class PlannerRule:
    """Session 10's choice of ``Setup.planner_c_t`` (docs/TRAINING.md).

    Among the grid points whose unshielded pooled collision rate (``daac+planner``) is at
    most ``collision_margin`` above the current c_T's, :func:`pick_threshold` takes the
    shielded (``daac+planner+shield-spin-stop``) pooled success, a tie within ``tie`` going
    to fewer collisions, then to the current c_T. The pick replaces the current c_T only
    with a shielded pooled success at least ``margin`` higher.
    """

    sets: tuple[str, ...] = tuple(PLANNER_SETS)
    grid: tuple[float, ...] = PLANNER_C_T_GRID
    margin: float = 0.03
    collision_margin: float = 0.02
    tie: float = 0.01

    def verdict(
        self,
        shielded: Mapping[float, tuple[float, float]],
        bare: Mapping[float, tuple[float, float]],
        current: float,
    ) -> float | None:
        """The new planner c_T, or None to keep ``current`` (arguments: :func:`pooled` pairs
        by grid point, shielded and unshielded)."""
        cap = bare[current][1] + self.collision_margin + EPS
        allowed = {c: shielded[c] for c in self.grid if bare[c][1] <= cap}
        chosen = pick_threshold(allowed, self.tie, prefer=current)
        if chosen == current or shielded[chosen][0] < shielded[current][0] + self.margin - EPS:
            return None
        return chosen


PLANNER_RULE = PlannerRule()
"""Declared in docs/TRAINING.md ("Session 10") before its runs."""

EARLY_FALL: float = 1.0
"""Session 9's second member criterion: the mean of max_a Q_o (what
``benchmarks/value_spread.py`` bins; not eq. (16)'s V_o, the value stream, which the
script prints beside it) with an obstacle 0.35-0.6 m ahead at least this far below its
mean with none within 1 m."""


def falls_early(clear: float, near: float, drop: float = EARLY_FALL) -> bool:
    """Whether a skill's value (max_a Q_o, as declared) has fallen by ``drop`` from
    ``clear`` (obstacle >= 1 m ahead) to ``near`` (0.35-0.6 m ahead), where Table 1's
    turning circle must start to turn."""
    return clear - near >= drop - EPS


def pick_threshold(
    trials: Mapping[K, tuple[float, float]], tie: float = 0.01, prefer: K | None = None
) -> K:
    """Session 9's constant choice on the tuning sets: the highest pooled success; a tie
    within ``tie`` of it goes to the fewer pooled collisions, then to ``prefer`` (seek's
    c_T, 5, for :data:`C_T_GRID`), then to the point listed first. ``trials`` maps each
    point (a c_T, or a (k_D, c_T) pair) to its pooled (success, collision), in grid order."""
    best = max(s for s, _ in trials.values())
    near = [c for c, (s, _) in trials.items() if s >= best - tie - EPS]
    fewest = min(trials[c][1] for c in near)
    tied = [c for c in near if trials[c][1] <= fewest + EPS]
    return prefer if prefer is not None and prefer in tied else tied[0]


def pick(
    winners: list[str], score: Mapping[str, float], size: Mapping[str, int], tie: float
) -> str:
    """The winner the declared rules take: the highest ``score``; a tie within ``tie`` of
    it goes to the smallest ``size`` (fewer Avoidance networks), then to the first listed."""
    best = max(score[w] for w in winners)
    tied = [w for w in winners if score[w] >= best - tie - EPS]
    return min(tied, key=lambda w: (size[w], tied.index(w)))


def next_member(
    trials: Mapping[str, tuple[float, float]],
    current: float | None,
    min_gain: float,
) -> str | None:
    """One step of session 8's greedy member selection (docs/TRAINING.md): which candidate
    to add, or None to stop.

    ``trials`` maps each candidate, in the order listed, to the pooled (success,
    collision) of the ensemble with it added; ``current`` is the ensemble's own success
    (None: no member yet, so the best always joins). It stops when the best addition
    gains less than ``min_gain``; otherwise the additions within ``min_gain`` of the best
    go to fewer collisions, then to the candidate listed first.
    """
    if not trials:
        return None
    best = max(s for s, _ in trials.values())
    if current is not None and best < current + min_gain - EPS:
        return None
    order = list(trials)
    near = [n for n in order if trials[n][0] >= best - min_gain - EPS]
    return min(near, key=lambda n: (trials[n][1], order.index(n)))


def validate(
    policy: Policy,
    sets: Iterable[str] = VALIDATION_SETS,
    table: Mapping[str, ValidationSet] = VALIDATION_SETS,
    **run_kwargs: Any,
) -> dict[str, dict[str, Any]]:
    """Run ``policy`` on each named set of ``table``; ``{set: daac.eval.metrics.summarize(...)}``.

    ``run_kwargs`` go to :func:`~daac.eval.runner.run_episodes` (``batch``, ``progress``, ...).
    An unknown set name is a KeyError naming it: the names are code, not user input.
    """
    out: dict[str, dict[str, Any]] = {}
    for name in sets:
        v = table[name]
        results = run_episodes(v.scenario, policy, episodes=v.episodes, seed=v.seed, **run_kwargs)
        out[name] = summarize(results)
    return out


def mean_success(summaries: Mapping[str, Mapping[str, Any]]) -> float:
    """The mean of the sets' success rates (each set weighs the same)."""
    rates = [float(s["success_rate"]) for s in summaries.values()]
    return sum(rates) / len(rates)


def pooled(summaries: Mapping[str, Mapping[str, Any]]) -> tuple[float, float]:
    """(success, collision) rates over every episode of the sets (each episode weighs the same)."""
    n = sum(int(s["episodes"]) for s in summaries.values())
    succ = sum(float(s["success_rate"]) * int(s["episodes"]) for s in summaries.values())
    coll = sum(float(s["collision_rate"]) * int(s["episodes"]) for s in summaries.values())
    return succ / n, coll / n
