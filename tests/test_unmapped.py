"""Obstacles the global planner does not know: Episode.known_world, ``world.unmapped:``
in scenario files, and the ``*-unmapped`` suites."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
import yaml

from _policies import Seeker
from _shapes import shapely_shape as shape
from daac.bench import EXTRA_SUITES, Suite, run_bench
from daac.bench import SUITES as BENCH_SUITES
from daac.errors import DaacInputError
from daac.eval.planned import PlannedPolicy
from daac.eval.runner import frozen_episodes, run_episodes
from daac.planning import Costmap, PlannerConfig
from daac.sim.builtin import UnmappedMapPairs, load_scenario, scenario_names
from daac.sim.scenario import Scenario
from daac.sim.scenario_file import dump_scenario_yaml, load_scenario_file
from daac.sim.unmapped import UNMAPPED_DENSITY, enclosing_disc
from daac.sim.world import Circle, World

REPO = Path(__file__).resolve().parent.parent
TB3_MAP = REPO / "src" / "daac" / "data" / "maps" / "turtlebot3_world" / "map.yaml"
# Between the pillar rows y = 0 and y = -1.1 of Turtlebot3 World: a disc here closes the
# straight way from (-2, -0.55) to (2, -0.55) (the gaps beside it are narrower than the robot).
BLOCK = {"circle": {"center": [0.0, -0.55], "radius": 0.2}}
START, GOAL = [-2.0, -0.55, 0.0], [2.0, -0.55]


def tb3(tmp_path: Path, key: str | None, name: str = "blocked.yaml", **world: Any) -> Path:
    """A Turtlebot3 World file with BLOCK under ``world.<key>`` (None: no disc)."""
    doc: dict[str, Any] = {
        "name": "blocked",
        "world": {"map": str(TB3_MAP), **({key: [BLOCK]} if key else {}), **world},
        "episodes": [{"start": START, "goals": [GOAL]}],
        "max_steps_per_goal": 400,
    }
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


# --------------------------------------------------------------------------- the planner's map


def test_the_costmap_ignores_unmapped_obstacles_and_sees_mapped_ones(tmp_path: Path) -> None:
    bare = load_scenario_file(tb3(tmp_path, None, "bare.yaml")).episodes[0]
    mapped = load_scenario_file(tb3(tmp_path, "obstacles", "mapped.yaml")).episodes[0]
    unmapped = load_scenario_file(tb3(tmp_path, "unmapped")).episodes[0]
    assert bare.known_world is None and mapped.known_world is None
    assert unmapped.known_world is not None and unmapped.known_world.obstacles == ()
    assert unmapped.world.obstacles == mapped.world.obstacles == (Circle((0.0, -0.55), 0.2),)

    def costmap(ep: Any) -> Costmap:
        policy = PlannedPolicy(Seeker())
        policy.reset(1)
        policy.begin_episodes(np.array([0]), [ep])
        return policy._costmap(policy._world[0])  # type: ignore[arg-type]

    at = (0.0, -0.55)
    for ep, blocked in ((bare, False), (mapped, True), (unmapped, False)):
        cm = costmap(ep)
        assert bool(cm.lethal_at(np.array([at]))[0]) is blocked
        path = cm.plan(np.array(START[:2]), np.array(GOAL))
        assert path is not None
        passes = float(np.hypot(*(path - at).T).min()) < 0.2
        assert passes is not blocked  # the bare map's path runs through the disc's place
    np.testing.assert_array_equal(costmap(unmapped).cost, costmap(bare).cost)


def test_the_lidar_and_collisions_see_unmapped_obstacles(tmp_path: Path) -> None:
    """A blind seeker on the planner's path: the map-aware planner routes it round a mapped
    disc; an unmapped one it plans straight through, and the robot drives into it."""
    blind = PlannedPolicy(Seeker(), PlannerConfig(lookahead=1.0))
    (mapped,) = run_episodes(tb3(tmp_path, "obstacles", "m.yaml"), blind, episodes=1, noise_std=0)
    (unmapped,) = run_episodes(
        tb3(tmp_path, "unmapped"), blind, episodes=1, noise_std=0, record=True
    )
    assert mapped.outcome == "success"
    assert unmapped.outcome == "collision" and unmapped.trace is not None
    x, y = unmapped.trace.pose[-1, :2]
    assert math.hypot(x - 0.0, y + 0.55) < 0.2 + 0.177 + 0.05  # it hit the disc, not a pillar
    sc = load_scenario_file(tb3(tmp_path, "unmapped"))
    sim = sc.make_sim(1)
    sim.set_world(0, sc.episodes[0].world)
    sim.pose[0] = START
    sim.observe(np.array([0]), np.random.default_rng(0))
    ahead = int(np.argmin(np.abs(sim.angles)))
    assert sim.true_scan[0, ahead] == pytest.approx(2.0 - 0.2, abs=0.01)


# Outcome, steps and path length (float.hex) of PlannedPolicy(Seeker(), lookahead 1) on
# episodes 0-3 of seed 123, measured on main before known_world existed.
PINNED = {
    "turtlebot3-world": [
        ("success", 64, "0x1.d1e0b501016fcp+0"),
        ("success", 60, "0x1.23d2e952ad237p+1"),
        ("collision", 55, "0x1.198ec97be2b76p+0"),
        ("collision", 56, "0x1.2e09aac390cbbp+0"),
    ],
    "bookstore": [
        ("success", 273, "0x1.c1447c3a3f089p+3"),
        ("success", 144, "0x1.0adffa3f723bfp+3"),
        ("success", 196, "0x1.5478d0d24c54bp+3"),
        ("collision", 18, "0x1.7095af530cddcp-2"),
    ],
}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_plain_map_suites_run_bit_for_bit_as_before(name: str) -> None:
    policy = PlannedPolicy(Seeker(), PlannerConfig(lookahead=1.0))
    res = run_episodes(name, policy, episodes=4, seed=123, batch=4)
    assert [(r.outcome, r.steps, r.path_length.hex()) for r in res] == PINNED[name]


# --------------------------------------------------------------------------- scenario files

BAD = [
    ("typo", {"unmaped": [BLOCK]}, ["world.unmaped", "did you mean 'unmapped'"]),
    ("not-a-list", {"unmapped": BLOCK}, ["world.unmapped", "a list"]),
    (
        "missing-radius",
        {"unmapped": [{"circle": {"center": [0.0, -0.55]}}]},
        ["world.unmapped[0].circle.radius", "missing"],
    ),
    (
        "two-kinds",
        {"unmapped": [{**BLOCK, "box": {"center": [0, 0], "size": [1, 1]}}]},
        ["world.unmapped[0]", "exactly one of"],
    ),
    (
        "start-inside",
        {"unmapped": [{"box": {"center": [-2.0, -0.55], "size": [0.4, 0.4]}}]},
        ["episodes[0].start", "inside obstacle world.unmapped[0] (box)"],
    ),
    (
        "goal-inside",
        {"obstacles": [BLOCK], "unmapped": [{"circle": {"center": GOAL, "radius": 0.1}}]},
        ["episodes[0].goals[0]", "inside obstacle world.unmapped[0] (circle)"],
    ),
    (
        "start-disc-overlaps",
        {"unmapped": [{"circle": {"center": [-1.75, -0.55], "radius": 0.1}}]},
        ["episodes[0].start", "robot disc overlaps"],
    ),
]


@pytest.mark.parametrize(("world", "needles"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_unmapped_lists_are_one_clear_error(
    tmp_path: Path, world: dict[str, Any], needles: list[str]
) -> None:
    path = tb3(tmp_path, None, **world)
    with pytest.raises(DaacInputError) as info:
        load_scenario_file(path)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"


def test_unmapped_lists_round_trip(tmp_path: Path) -> None:
    path = tb3(tmp_path, "unmapped", obstacles=[{"circle": {"center": [1.5, 1.7], "radius": 0.1}}])
    first = load_scenario_file(path)
    text = dump_scenario_yaml(first, base_dir=tmp_path)
    assert yaml.safe_load(text)["world"]["unmapped"] == [BLOCK]
    (tmp_path / "again.yaml").write_text(text)
    second = load_scenario_file(tmp_path / "again.yaml")
    assert second.world == first.world
    assert second.episodes[0].known_world == first.episodes[0].known_world
    assert first.episodes[0].known_world is not None
    assert len(first.episodes[0].known_world.obstacles) == 1


# --------------------------------------------------------------------------- the suites

SUITES = ("turtlebot3-world-unmapped", "bookstore-unmapped")


def draw(name: str | Scenario, n: int, seed: int) -> list[Any]:
    sc = load_scenario(name)
    return [sc.episode(k, np.random.default_rng([seed, k])) for k in range(n)]


@pytest.mark.parametrize("name", SUITES)
def test_unmapped_suites_keep_the_plain_pairs_and_are_deterministic(name: str) -> None:
    assert name in scenario_names()
    sc = load_scenario(name)
    assert isinstance(sc, UnmappedMapPairs)
    eps, again = draw(sc, 20, 7), draw(name, 20, 7)
    plain = draw(name.removesuffix("-unmapped"), 20, 7)
    assert [(e.start, e.goals) for e in eps] == [(p.start, p.goals) for p in plain]
    assert [e.world.obstacles for e in eps] == [e.world.obstacles for e in again]
    assert [e.world.obstacles for e in eps] != [e.world.obstacles for e in draw(sc, 20, 8)]
    for e in eps:
        assert e.known_world is sc.world  # the planner's map: the bare map, one costmap
        assert e.known_world.obstacles == () and e.world.grid is sc.grid
        assert len(e.world.obstacles) > 0


@pytest.mark.parametrize("name", SUITES)
def test_unmapped_clutter_follows_the_placement_rules(name: str) -> None:
    sc = load_scenario(name)
    assert isinstance(sc, UnmappedMapPairs)
    cfg, r = sc.unmapped, sc.robot.radius
    bare = sc.world
    lattice = Lattice(bare)
    counts = []
    for ep in draw(sc, 30 if name.startswith("turtlebot3") else 12, 11):
        start, goal = np.array(ep.start[:2]), np.array(ep.goals[0])
        world = ep.world
        assert world.clearance(start[None])[0] > r + sc.clearance
        assert not world.inside_obstacle(goal[None])[0]
        discs = [enclosing_disc(o) for o in world.obstacles]
        for k, (c, reach) in enumerate(discs):
            # every gap it leaves, to the map and to the others, is wider than the robot
            assert bare.clearance(c[None])[0] >= reach + 2 * r + cfg.wall_gap
            for c2, reach2 in discs[k + 1 :]:
                assert math.dist(c, c2) >= reach + reach2 + 2 * r + cfg.wall_gap
            assert math.dist(c, start) - reach >= cfg.spawn_clear
            assert math.dist(c, goal) - reach >= cfg.spawn_clear
            kind = world.obstacles[k]
            lo, hi = (0.1, 0.25) if isinstance(kind, Circle) else (0.1, 0.5 * math.hypot(0.5, 0.5))
            assert lo <= reach <= hi + 1e-12
        # the goal is reachable for the robot disc, checked here on an independent lattice
        assert lattice.reachable(world.obstacles, start, goal, r + cfg.path_margin / 2)
        counts.append(len(world.obstacles))
    area = sc.clutter_field.free_area
    assert max(counts) <= round(UNMAPPED_DENSITY * area)
    assert np.mean(counts) >= 0.5 * UNMAPPED_DENSITY * area  # most candidates find a place


class Lattice:
    """An independent reachability check: a 4 cm lattice of the map's clearance (once),
    the clutter grown by shapely per episode, an 8-connected flood fill from the goal."""

    RES = 0.04

    def __init__(self, bare: World) -> None:
        x0, y0, x1, y1 = bare.extent()
        self.x0, self.y0 = x0, y0
        gx, gy = np.meshgrid(np.arange(x0, x1, self.RES), np.arange(y0, y1, self.RES))
        self.shape = gx.shape
        self.pts = np.column_stack([gx.ravel(), gy.ravel()])
        self.map_clearance = bare.clearance(self.pts)

    def reachable(self, obstacles: Any, start: np.ndarray, goal: np.ndarray, grow: float) -> bool:
        # the clutter inflated by shapely (a disc: its centre point buffered by r + inflate)
        grown = [
            shape(o).buffer(o.radius + grow if isinstance(o, Circle) else grow) for o in obstacles
        ]
        blocked = shapely.intersects_xy(shapely.union_all(grown), self.pts[:, 0], self.pts[:, 1])
        free = ((self.map_clearance > grow) & ~blocked).reshape(self.shape)

        def cell(p: np.ndarray) -> tuple[int, int]:
            return int(round((p[1] - self.y0) / self.RES)), int(round((p[0] - self.x0) / self.RES))

        s, g = cell(start), cell(goal)
        padded = np.pad(free, 1)  # a blocked border: flat offsets never wrap a row
        w = padded.shape[1]
        steps = np.array([di * w + dj for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj])
        flat, seen = padded.ravel(), np.zeros(padded.size, dtype=bool)
        target = (s[0] + 1) * w + s[1] + 1
        front = np.array([(g[0] + 1) * w + g[1] + 1])
        seen[front] = True
        while len(front) and not seen[target]:  # breadth-first, a whole frontier at a time
            nb = np.unique((front[:, None] + steps[None, :]).ravel())
            front = nb[flat[nb] & ~seen[nb]]
            seen[front] = True
        return bool(seen[target])


def test_the_unmapped_suites_run_behind_the_planner() -> None:
    """The runner's episodes carry the bare map to the planner; the clutter is in the world."""
    sc = load_scenario("turtlebot3-world-unmapped")
    assert isinstance(sc, UnmappedMapPairs)
    policy = PlannedPolicy(Seeker())
    res = run_episodes(sc, policy, episodes=3, seed=123, batch=3)
    assert [r.scenario for r in res] == ["turtlebot3-world-unmapped"] * 3
    # every robot planned on the suite's bare map, one costmap for all of them...
    assert len(policy._world) == 3 and all(w is sc.world for w in policy._world)
    assert policy._maps.worlds() == [sc.world] and sc.world.obstacles == ()
    # ...while the episodes it ran had clutter in their worlds
    assert all(e.world.obstacles and e.known_world is sc.world for e in draw(sc, 3, 123))


def test_bench_names_the_unmapped_suites_but_leaves_them_out_by_default(tmp_path: Path) -> None:
    assert set(EXTRA_SUITES) == set(SUITES) and not set(EXTRA_SUITES) & set(BENCH_SUITES)
    frozen = frozen_episodes("bookstore-unmapped", 2, seed=123)  # what the bench runs
    assert all(e.known_world is not None and e.world.obstacles for e in frozen.episodes)
    suites = [Suite("tb3-unmapped", "turtlebot3-world-unmapped", episodes=2, seed=123)]
    table = run_bench({"seek+planner": PlannedPolicy(Seeker())}, tmp_path, suites, progress=False)
    assert table["seek+planner"]["tb3-unmapped"]["episodes"] == 2
    bad = subprocess.run(
        [sys.executable, "-m", "daac.cli", "bench", "--policies", "dwa", "--suites", "bookstor"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "bookstore-unmapped" in bad.stderr, bad.stderr


def test_env_resets_load_the_clutter_into_the_simulator() -> None:
    """``reset_slots`` (the envs' path) puts each slot's own clutter in the world it scans."""
    sc = load_scenario("turtlebot3-world-unmapped")
    sim = sc.make_sim(6)
    idx = np.arange(6)
    goals, ngoals = sc.reset_slots(sim, idx, np.random.default_rng(5))
    sim.observe(idx, np.random.default_rng(6))
    assert (ngoals == 1).all() and not sim.collided.any() and (sim.clearance > 0).all()
    for i in idx:
        world = sim.world(int(i))
        assert world.obstacles and world.grid is sc.grid and sim.use_grid[i]
        assert sim.ncirc[i] == sum(isinstance(o, Circle) for o in world.obstacles)
        assert not world.inside_obstacle(goals[i, :1]).any()
