"""Doomed starts (daac.eval.doomed): the search answers what the simulator would do."""

from __future__ import annotations

import itertools
import runpy
import sys
from pathlib import Path

import numpy as np
import pytest

from daac.errors import DaacInputError
from daac.eval.doomed import check_start, check_suite, search_start
from daac.eval.doomed_sets import heading_quanta, prove_doomed
from daac.sim.action_sets import action_table
from daac.sim.batch import BatchSim
from daac.sim.builtin import load_scenario
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels import clearance_batch
from daac.sim.world import Box, Circle, World

TABLE1 = RobotConfig()
BOX_ROOM = World(bounds=(-0.3, -0.25, 0.25, 0.25))  # 0.073 m each side, 0.123 behind


def sim_survivors(world: World, start, robot: RobotConfig, steps: int) -> list[tuple[int, ...]]:
    """Every action sequence of ``steps`` decisions the simulator itself ends without a
    collision (brute force: one robot per sequence in a BatchSim)."""
    seqs = list(itertools.product(range(len(robot.actions)), repeat=steps))
    sim = BatchSim(len(seqs), robot, LidarConfig(noise_std=0.0))
    for i in range(len(seqs)):
        sim.set_world(i, world)
        sim.pose[i] = start
    acts = np.array(seqs, dtype=np.int64)
    alive = np.ones(len(seqs), dtype=bool)
    for t in range(steps):
        sim.step(acts[:, t], None)
        alive &= ~sim.collided
    return [s for s, ok in zip(seqs, alive, strict=True) if ok]


def test_a_step_that_ends_clear_is_no_collision_even_if_the_disc_grazed_mid_step() -> None:
    """The simulator tests the disc after each 0.2 s step only. A pin 0.175 m beside
    the middle of a straight 0.08 m step is inside the disc at mid-step but 0.1795 m
    from both ends: the step is no collision, so the start is not doomed (the old search
    sampled the arc every 2 cm and called it doomed)."""
    world = World(obstacles=(Circle((0.04, 0.175), 1e-6),))
    straight = RobotConfig(actions=((0.4, 0.0),))
    assert sim_survivors(world, (0.0, 0.0, 0.0), straight, 1) == [(0,)]
    r = search_start(world, (0.0, 0.0, 0.0), straight, 1)
    assert r.status == "survives" and r.witness == (0,)


def test_the_search_agrees_with_the_simulator_on_every_short_horizon_start() -> None:
    """Random poses close to obstacles (a box, discs, walls): survives for 3 decisions
    exactly when some one of the 125 sequences survives in the simulator, and the
    witness is one of those."""
    world = World(
        obstacles=(Box((0.5, 0.0), (0.3, 0.6), 0.4), Circle((-0.4, 0.3), 0.12)),
        bounds=(-1.0, -0.8, 1.0, 0.8),
    )
    rng = np.random.default_rng(7)
    starts = []
    while len(starts) < 40:
        p = np.array([rng.uniform(-0.85, 0.85), rng.uniform(-0.65, 0.65), rng.uniform(-3, 3)])
        c = clearance_batch(p[None, :2], world)[0] - TABLE1.radius
        if 0.0 < c < 0.1:
            starts.append(p)
    kinds = set()
    proofs = 0
    for p in starts:
        truth = sim_survivors(world, p, TABLE1, 3)
        r = search_start(world, p, TABLE1, 3)
        assert r.status == ("survives" if truth else "doomed")
        if truth:
            assert r.witness in truth
        kinds.add(r.status)
        by = prove_doomed(world, p, TABLE1, 3, c_reach=0.3)
        if by is not None:  # the set proof is sound: never for a start that survives
            assert not truth and by <= 3
            proofs += 1
    assert kinds == {"survives", "doomed"}  # both answers are exercised
    assert proofs >= 1


def test_a_box_smaller_than_the_turning_circle_dooms_every_start() -> None:
    """Table 1 never stops and turns no tighter than 0.33 m: in a 0.55 x 0.5 m box
    every sequence collides, which only the exhaustive search can say."""
    r = check_start(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40)
    assert r.status == "doomed" and r.witness == ()
    assert 1 <= r.deepest < 40
    assert not sim_survivors(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, r.deepest + 1)
    # the search ran out: unknown, never doomed
    assert search_start(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40, budget=3).status == "unknown"


def test_the_set_proof_finds_the_box_room_doomed_and_never_a_survivor() -> None:
    """Headings are yaw0 + m * 0.02 rad exactly with Table 1, so boxes of positions move
    as wholes; in the box room they all collide, as the exhaustive search says."""
    q, k = heading_quanta(TABLE1.action_array, TABLE1.dt)  # type: ignore[misc]
    assert q == pytest.approx(0.02) and k.tolist() == [0, 2, -2, 3, -3]
    assert heading_quanta(np.array([[0.1, 0.3], [0.1, 0.3 * np.sqrt(2)]]), 0.2) is None
    exact = search_start(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40)
    by = prove_doomed(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40, c_reach=0.3)
    assert exact.status == "doomed" and by is not None and by >= exact.deepest + 1
    # a goal the robot may reach, or a start that survives: no proof
    assert prove_doomed(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40, [(0.32, 0.0)], c_reach=0.3) is None
    assert prove_doomed(World(), (0.0, 0.0, 0.0), TABLE1, 5, c_reach=0.3) is None


def test_reaching_the_last_goal_before_any_collision_is_surviving() -> None:
    """In the same box a goal 0.32 m ahead is within c_reach (0.3 m) after one gentle
    turn, before the wall: the episode ends as a success, so the start is not doomed."""
    r = check_start(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40, goals=[(0.32, 0.0)])
    assert r.status == "survives" and len(r.witness) == 1
    assert check_start(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40, goals=[(2.0, 0.0)]).status == (
        "doomed"
    )
    # a per-goal step cap reached first is a timeout, not a collision
    assert search_start(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 40, goal_cap=1).status == "survives"


def test_bookstore_300004_42_is_not_doomed_and_its_witness_survives_the_simulator() -> None:
    """The old search (2 cm / 3 degree merging, Table 1's order) called this start
    doomed for 40 steps although DAAC's episode reached its goal in 73 steps."""
    sc = load_scenario("bookstore")
    ep = sc.episode(42, np.random.default_rng([300004, 42]))
    r = check_start(ep.world, ep.start, sc.robot, 40, ep.goals, goal_cap=sc.max_steps_per_goal)
    assert r.status == "survives" and len(r.witness) == 40
    sim = BatchSim(1, sc.robot, LidarConfig(noise_std=0.0), grid=sc.grid)
    sim.set_world(0, ep.world)
    sim.pose[0] = ep.start
    for a in r.witness:
        sim.step(np.array([a]), None)
        assert not sim.collided[0]


def test_a_listed_scenario_checks_its_one_start_for_all_its_noise_repeats() -> None:
    """three-goals lists one episode; 10 runs repeat it with other noise (the old tool
    raised IndexError at run 1)."""
    res = check_suite("three-goals", 10, 300002, 5)
    assert res.listed == 1 and res.runs == tuple(range(10))
    assert set(res.episode_of.values()) == {0} and list(res.results) == [0]
    assert res.runs_with("survives") == list(range(10))
    line = res.summary()
    assert "listed" in line and "noise" in line and "0 of 10 runs doomed" in line
    with pytest.raises(DaacInputError, match="only"):
        check_suite("three-goals", 10, 300002, 5, only=[10])


def test_a_horizon_whose_heading_indices_could_collide_in_a_key_gets_no_set_proof() -> None:
    """A cell key holds the heading index mod 2**13: past 4096 / max|k| decisions two
    headings could share a box (and one be dropped), so the proof declines and the
    exhaustive search decides; Table 1's largest turn is 3 quanta."""
    start = (0.0, 0.0, 0.0)
    assert prove_doomed(BOX_ROOM, start, TABLE1, 1365, c_reach=0.3) is not None  # 4095 < 4096
    assert prove_doomed(BOX_ROOM, start, TABLE1, 1366, c_reach=0.3) is None
    spin = RobotConfig(actions=action_table("spin-stop"))
    _, k = heading_quanta(spin.action_array, spin.dt)  # type: ignore[misc]
    assert prove_doomed(BOX_ROOM, start, spin, 4096 // int(abs(k).max()) + 1, c_reach=0.3) is None
    r = check_start(BOX_ROOM, start, TABLE1, 1366)
    assert r.status == "doomed" and r.proof == "search"


def test_a_turn_off_the_quantum_by_1e_10_rad_is_not_exact() -> None:
    """Over 40 steps 1e-10 rad per step moves a box by more than SLACK (1e-9 m): no quanta,
    so no set proof; the shipped tables stay exact."""
    dt = TABLE1.dt
    off = np.array([[0.1, 0.02 / dt], [0.1, (0.04 + 1e-10) / dt]])
    assert heading_quanta(off, dt) is None
    robot = RobotConfig(actions=tuple(map(tuple, off.tolist())))
    assert prove_doomed(BOX_ROOM, (0.0, 0.0, 0.0), robot, 40, c_reach=0.3) is None
    spin = RobotConfig(actions=action_table("spin-stop"))
    assert heading_quanta(spin.action_array, spin.dt) is not None


def test_steps_below_1_is_one_input_error_in_the_library_and_the_script(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """``steps < 1`` is a DaacInputError naming the field; benchmarks/doomed_starts.py
    prints a library DaacInputError (here ``--only`` out of range) as one usage error."""
    with pytest.raises(DaacInputError, match=r"steps: .*\(expected >= 1\)"):
        search_start(BOX_ROOM, (0.0, 0.0, 0.0), TABLE1, 0)
    script = str(Path(__file__).parents[1] / "benchmarks" / "doomed_starts.py")
    for extra, says in ((["--steps", "0"], "--steps"), (["--only", "7"], "only: runs [7]")):
        argv = [script, "three-goals", "--seed", "1", "--episodes", "2", *extra]
        monkeypatch.setattr(sys, "argv", argv)
        with pytest.raises(SystemExit) as ex:
            runpy.run_path(script, run_name="__main__")
        err = capsys.readouterr().err
        last = err.strip().splitlines()[-1]
        assert ex.value.code == 2 and "error: " in last and says in last, err
