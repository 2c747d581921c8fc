"""Doomed starts: is there any action sequence that does not collide from a start pose?

A diagnosis with the true world, not a policy. From a start, :func:`search_start`
looks for a sequence of the robot's actions (each held ``dt``) that the simulator
would not end as a collision within ``steps`` decisions. It tests exactly what the
simulator tests: the same arc (``integrate_arc``), the same clearance (``clearance_at``
with the simulator's cap), a collision when the disc touches an obstacle at the end
of a step (the simulator does not look between steps), and an episode that ends
without a collision first (its last goal reached within ``c_reach``, or the per-goal
step cap) counts as survived. The search is exhaustive (depth first, the clearest
child first, no merging of nearby poses), so its answer is exact; it gives up only
after ``budget`` expanded poses, and then says so (``unknown``). A *doomed* start
is one where every sequence collides: every policy with that action set collides
there, whatever it sees. :func:`check_start` (what the tools call) first lets
merged searches look for a witness (a witness is exact however it was found),
then tries the set-based proof of :mod:`daac.eval.doomed_sets` (boxes of poses
pushed forward; exact headings), then the exhaustive search.

Why no merging: the search this replaces merged poses in 2 cm / 3 degree cells and
also sampled the disc every 2 cm along each arc (a stricter test than the
simulator's); it called starts doomed whose episodes then reached their goals
(bookstore seed 300004 #42, whose DAAC run passes 6 mm from a shelf). A failed pose
says nothing sure about a pose 1 cm away.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numba as nb
import numpy as np

from daac.errors import DaacInputError
from daac.eval.doomed_sets import prove_doomed
from daac.eval.runner import frozen_episodes
from daac.sim import constants as C
from daac.sim.builtin import load_scenario
from daac.sim.config import RobotConfig
from daac.sim.kernels import CLEARANCE_CAP, WorldSlots, clearance_at, integrate_arc, world_slots
from daac.sim.kernels.state import JIT
from daac.sim.world import World

SURVIVES, DOOMED, UNKNOWN = 1, 0, -1
DEFAULT_BUDGET = 5_000_000
"""Expanded poses before a search gives up (a few seconds of one core)."""

Status = Literal["survives", "doomed", "unknown"]
_STATUS: dict[int, Status] = {SURVIVES: "survives", DOOMED: "doomed", UNKNOWN: "unknown"}


@dataclass(frozen=True)
class StartSearch:
    """The answer for one start.

    Attributes:
        status: ``survives`` (a sequence was found), ``doomed`` (every sequence
            collides within ``steps``) or ``unknown`` (the budget ran out first).
        nodes: poses expanded.
        deepest: the most decisions any sequence found survived (``steps`` or fewer
            when it survives by ending the episode; for a doomed start every
            sequence collides by decision ``deepest + 1``).
        witness: action indices of a surviving sequence (empty unless ``survives``).
        proof: how ``doomed`` was shown: ``search`` (exhaustive) or ``sets``
            (:func:`daac.eval.doomed_sets.prove_doomed`; ``deepest`` is then a bound).
    """

    status: Status
    nodes: int
    deepest: int
    witness: tuple[int, ...] = ()
    proof: str = "search"


@nb.njit(**JIT)
def _cell_key(x: float, y: float, yaw: float, size: float, turn: float) -> int:
    """One int64 naming the (size, size, turn) cell of a pose (20 bits each)."""
    ix = round(x / size) & 0xFFFFF
    iy = round(y / size) & 0xFFFFF
    ia = round(yaw / turn) & 0xFFFFF
    return (ix << 40) | (iy << 20) | ia


@nb.njit(**JIT)
def _search(
    start: np.ndarray,
    acts: np.ndarray,
    dt: float,
    radius: float,
    world_t: tuple[np.ndarray, ...],
    goals: np.ndarray,
    c_reach: float,
    goal_cap: int,
    steps: int,
    budget: int,
    cell: np.ndarray,
    path: np.ndarray,
) -> tuple[int, int, int, int]:
    """Depth-first over action sequences; returns (status, nodes, deepest, witness length).

    ``cell`` = (metres, radians) > 0 merges poses in such cells (a cell that failed is
    not expanded again with as many steps left): fast, but DOOMED then only means
    "none found". (0, 0) merges nothing: exact.
    """
    world = WorldSlots(*world_t)
    reach = CLEARANCE_CAP + radius  # the simulator's own cap (move_and_sense)
    merge = cell[0] > 0.0
    failed = nb.typed.Dict.empty(key_type=nb.types.int64, value_type=nb.types.int64)
    na = acts.shape[0]
    ngoals = goals.shape[0]
    kids = np.empty((steps, na, 3))
    kid_g = np.empty((steps, na), dtype=np.int64)
    kid_s = np.empty((steps, na), dtype=np.int64)
    kid_a = np.empty((steps, na), dtype=np.int64)
    count = np.zeros(steps, dtype=np.int64)
    at = np.zeros(steps, dtype=np.int64)
    keys = np.zeros(steps, dtype=np.int64)
    clear = np.empty(na)
    px, py, pyaw = start[0], start[1], start[2]
    g = 0
    s = 0
    d = 0
    nodes = 0
    deepest = 0
    while True:
        n = 0
        pruned = False
        if merge:
            keys[d] = _cell_key(px, py, pyaw, cell[0], cell[1])
            pruned = failed.get(keys[d], -1) >= steps - d
        if not pruned:
            nodes += 1
            if nodes > budget:
                return UNKNOWN, nodes, deepest, 0
            for a in range(na):
                nx, ny, nyaw = integrate_arc(px, py, pyaw, acts[a, 0], acts[a, 1], dt)
                c = clearance_at(nx, ny, world, 0, reach) - radius
                if c <= 0.0:  # the simulator's test: collided = clearance <= 0 after the move
                    continue
                ng = g
                ns = s + 1
                if ng < ngoals:
                    dx = goals[ng, 0] - nx
                    dy = goals[ng, 1] - ny
                    if math.sqrt(dx * dx + dy * dy) <= c_reach:
                        ng += 1
                        ns = 0
                if (ngoals > 0 and ng >= ngoals) or d + 1 >= steps or ns >= goal_cap:
                    path[d] = a
                    return SURVIVES, nodes, d + 1, d + 1
                j = n  # insert the child, clearest first (survivors are usually that way)
                while j > 0 and clear[j - 1] < c:
                    clear[j] = clear[j - 1]
                    kids[d, j] = kids[d, j - 1]
                    kid_g[d, j] = kid_g[d, j - 1]
                    kid_s[d, j] = kid_s[d, j - 1]
                    kid_a[d, j] = kid_a[d, j - 1]
                    j -= 1
                clear[j] = c
                kids[d, j, 0] = nx
                kids[d, j, 1] = ny
                kids[d, j, 2] = nyaw
                kid_g[d, j] = ng
                kid_s[d, j] = ns
                kid_a[d, j] = a
                n += 1
        count[d] = n
        at[d] = 0
        while d >= 0 and at[d] >= count[d]:  # back up past exhausted poses
            if merge:
                failed[keys[d]] = max(failed.get(keys[d], -1), steps - d)
            d -= 1
        if d < 0:
            return DOOMED, nodes, deepest, 0
        j = at[d]
        at[d] += 1
        path[d] = kid_a[d, j]
        px = kids[d, j, 0]
        py = kids[d, j, 1]
        pyaw = kids[d, j, 2]
        g = kid_g[d, j]
        s = kid_s[d, j]
        d += 1
        deepest = max(deepest, d)


def search_start(
    world: World,
    start: Sequence[float] | np.ndarray,
    robot: RobotConfig,
    steps: int,
    goals: Sequence[Sequence[float]] | np.ndarray = (),
    *,
    c_reach: float = C.C_REACH,
    goal_cap: int | None = None,
    budget: int = DEFAULT_BUDGET,
    merge: tuple[float, float] | None = None,
) -> StartSearch:
    """Whether some action sequence of ``robot`` avoids a collision for ``steps`` decisions.

    ``goals`` (in order) and ``c_reach`` end the episode as the navigation task does
    (the last goal reached is survival); ``goal_cap`` is the scenario's
    ``max_steps_per_goal`` (reaching it is a timeout, not a collision). With no goals
    only ``steps`` counts.
    """
    if steps < 1:
        raise DaacInputError(f"{steps} decisions to search", field="steps", expected=">= 1")
    g = np.ascontiguousarray(np.asarray(goals, dtype=np.float64).reshape(-1, 2))
    path = np.zeros(steps, dtype=np.int64)
    status, nodes, deepest, n = _search(
        np.asarray(start, dtype=np.float64)[:3].copy(),
        np.ascontiguousarray(robot.action_array, dtype=np.float64),
        float(robot.dt),
        float(robot.radius),
        tuple(world_slots(world)),
        g,
        float(c_reach),
        int(goal_cap) if goal_cap is not None else np.iinfo(np.int64).max,
        int(steps),
        int(budget),
        np.asarray(merge if merge is not None else (0.0, 0.0), dtype=np.float64),
        path,
    )
    witness = tuple(int(a) for a in path[:n]) if status == SURVIVES else ()
    return StartSearch(_STATUS[int(status)], int(nodes), int(deepest), witness)


MERGES: tuple[tuple[float, float], ...] = ((0.02, math.radians(3)), (0.005, math.radians(1)))
"""Cells of the quick searches tried first, for a witness only (a witness is exact;
a merged "none found" is not, so the exhaustive search decides)."""


def check_start(
    world: World,
    start: Any,
    robot: RobotConfig,
    steps: int,
    goals: Any = (),
    *,
    c_reach: float = C.C_REACH,
    goal_cap: int | None = None,
    budget: int = DEFAULT_BUDGET,
) -> StartSearch:
    """:func:`search_start`, fast: merged searches look for a witness, then proofs.

    ``survives`` comes with a witness (found by a search that merges nearby poses,
    which is exact when it finds one). Otherwise :func:`prove_doomed` pushes boxes of
    poses forward (a proof when they all collide), then the exhaustive search decides.
    ``doomed`` is a proof either way; ``unknown``: neither finished.
    """
    kw: dict[str, Any] = {"c_reach": c_reach, "goal_cap": goal_cap, "budget": budget}
    nodes = 0
    for cell in MERGES:
        r = search_start(world, start, robot, steps, goals, merge=cell, **kw)
        nodes += r.nodes
        if r.status == "survives":
            return StartSearch(r.status, nodes, r.deepest, r.witness)
    if goal_cap is None or steps < goal_cap:  # the proof has no timeouts
        by = prove_doomed(world, start, robot, steps, goals, c_reach=c_reach)
        if by is not None:
            return StartSearch("doomed", nodes, by - 1, proof="sets")
    r = search_start(world, start, robot, steps, goals, **kw)
    return StartSearch(r.status, nodes + r.nodes, r.deepest, r.witness)


@dataclass(frozen=True)
class SuiteCheck:
    """Every run's start of a scenario, checked.

    Attributes:
        runs: the run indices checked.
        episode_of: the episode each run uses (run k of a listed scenario uses
            listed episode ``k % listed``; of a generated one, draw k).
        listed: how many episodes a listed scenario lists (None: generated).
        results: each distinct episode's search, by episode index.
    """

    scenario: str
    seed: int
    steps: int
    runs: tuple[int, ...]
    episode_of: dict[int, int]
    listed: int | None
    results: dict[int, StartSearch]

    def runs_with(self, status: Status) -> list[int]:
        """The runs whose start has this status."""
        return [k for k in self.runs if self.results[self.episode_of[k]].status == status]

    def summary(self) -> str:
        """One line: how many runs are doomed, and which (or why none can be)."""
        doomed, unknown = self.runs_with("doomed"), self.runs_with("unknown")
        head = f"{self.scenario} seed {self.seed}"
        tail = f"; unknown (no witness, exhaustive search ran out): {unknown}" if unknown else ""
        if self.listed is not None:
            eps = sorted(set(self.episode_of.values()))
            told = ", ".join(f"#{j} {self.results[j].status}" for j in eps)
            many = self.listed > 1
            return (
                f"{head}: listed scenario, {self.listed} episode{'s' if many else ''};"
                f" its {len(self.runs)} runs repeat {'them' if many else 'it'} with other"
                f" lidar noise, on which a start's fate does not depend: {told} for"
                f" {self.steps} steps, so {len(doomed)} of {len(self.runs)} runs doomed"
                f"{': ' + str(doomed) if doomed else ''}{tail}"
            )
        return (
            f"{head}: {len(doomed)} of {len(self.runs)} starts doomed for {self.steps}"
            f" steps: {doomed}{tail}"
        )


def check_suite(
    scenario: str,
    episodes: int,
    seed: int,
    steps: int,
    *,
    only: Sequence[int] | None = None,
    robot: RobotConfig | None = None,
    budget: int = DEFAULT_BUDGET,
) -> SuiteCheck:
    """Check the starts of ``episodes`` runs of ``scenario`` as ``daac eval`` draws them."""
    base = load_scenario(scenario)
    listed = base.num_episodes  # None: generated (frozen_episodes lists its draws)
    sc = frozen_episodes(base, episodes, seed)
    rob = robot or sc.robot
    runs = tuple(range(episodes)) if only is None else tuple(only)
    bad = [k for k in runs if not 0 <= k < episodes]
    if bad:
        raise DaacInputError(
            f"runs {bad} are not among the {episodes} checked", field="only",
            expected=f"run indices in 0..{episodes - 1}",
        )  # fmt: skip
    n = len(sc.episodes)
    episode_of = {k: (k % n if listed is not None else k) for k in runs}
    results = {}
    for j in sorted(set(episode_of.values())):
        ep = sc.episodes[j]
        results[j] = check_start(
            ep.world, ep.start, rob, steps, ep.goals,
            goal_cap=sc.max_steps_per_goal, budget=budget,
        )  # fmt: skip
    return SuiteCheck(sc.name, seed, steps, runs, episode_of, listed, results)
