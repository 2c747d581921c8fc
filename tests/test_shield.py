"""The safety shield: scripted approaches to a wall and a too-narrow gap, geometry, scan only."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import daac.safety.kernels as shield_kernels_mod
import daac.safety.policy as shield_policy_mod
import daac.safety.recovery as recovery_mod
import daac.safety.shield as shield_mod
from _policies import Seeker, Straight
from daac.eval.runner import frozen_episodes, run_episodes
from daac.safety import Shield, ShieldConfig
from daac.safety.policy import ShieldedPolicy, policy_rank
from daac.safety.shield import PLAN_COLS
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels import integrate_arc

ROBOT = RobotConfig()
LIDAR = LidarConfig()


def scenario(tmp: Path, name: str, obstacles: str, steps: int = 150) -> Path:
    """A 6 x 3 m walled room, the robot at (0.6, 0) facing +x, obstacles ahead, noise on."""
    path = tmp / f"{name}.yaml"
    path.write_text(
        f"name: {name}\n"
        "world:\n  bounds: [0.0, -1.5, 6.0, 1.5]\n  obstacles:\n"
        f"{obstacles}"
        "episodes:\n  - start: [0.6, 0.0, 0.0]\n    goals: [[5.5, 0.0]]\n"
        f"max_steps_per_goal: {steps}\n"
    )
    return path


WALL = "    - wall: {from: [2.5, -1.5], to: [2.5, 1.5], thickness: 0.1}\n"
# two boxes leaving a 0.30 m gap on the robot's line: narrower than its 0.354 m body
GAP = (
    "    - box: {center: [2.5, 0.9], size: [0.2, 1.5], yaw: 0.0}\n"
    "    - box: {center: [2.5, -0.9], size: [0.2, 1.5], yaw: 0.0}\n"
)


@pytest.mark.parametrize("obstacles", [WALL, GAP], ids=["wall", "narrow-gap"])
def test_head_on_approach_collides_without_the_shield_and_never_with_it(
    tmp_path: Path, obstacles: str
) -> None:
    path = scenario(tmp_path, "approach", obstacles)
    bare = run_episodes(path, Straight(), episodes=5, seed=3)
    assert all(r.outcome == "collision" for r in bare)
    shielded = run_episodes(path, ShieldedPolicy(Straight(), ROBOT, LIDAR), episodes=5, seed=3)
    assert all(r.outcome != "collision" for r in shielded)
    assert all(r.min_clearance > 0 for r in shielded)
    assert all(r.overrides > 0 for r in shielded)  # it had to step in


def wall_scan(distance: float, lidar: LidarConfig = LIDAR) -> np.ndarray:
    """Ranges (1, beams) of an endless wall ``distance`` metres ahead, square to the heading."""
    c = np.cos(lidar.angles)
    with np.errstate(divide="ignore"):
        r = np.where(c > 1e-9, distance / np.maximum(c, 1e-9), np.inf)
    return np.minimum(r, lidar.range_max)[None]


def obstacles(scan: np.ndarray, shield: Shield) -> Any:
    """The scan's obstacles as shapely geometry, from the rule of ``ShieldConfig.polyline``:
    the returns; if polyline, a segment between neighbours closer than 2 (radius + margin),
    else each shadow's edge along the farther beam, out to its return (or range_max) but
    at most ``shadow`` beyond the nearer one."""
    from shapely.geometry import LineString, MultiPoint
    from shapely.ops import unary_union

    rmax, ang = LIDAR.range_max, LIDAR.angles
    hit = np.isfinite(scan) & (scan < rmax)
    xy = np.stack([scan * np.cos(ang), scan * np.sin(ang)], 1)
    parts: list[Any] = [MultiPoint(xy[hit])] if hit.any() else []
    link = 2 * (shield.robot.radius + shield.config.margin)
    for b in range(len(scan) - 1) if shield.config.polyline else ():
        if not (hit[b] or hit[b + 1]):
            continue
        if hit[b] and hit[b + 1] and np.hypot(*(xy[b + 1] - xy[b])) < link:
            parts.append(LineString([xy[b], xy[b + 1]]))
            continue
        near_b = b if not hit[b + 1] or (hit[b] and scan[b] <= scan[b + 1]) else b + 1
        far_b = b + 1 if near_b == b else b
        far = min(scan[far_b] if hit[far_b] else rmax, scan[near_b] + shield.config.shadow)
        u = np.array([np.cos(ang[far_b]), np.sin(ang[far_b])])
        parts.append(LineString([scan[near_b] * u, far * u]))
    return unary_union(parts) if parts else None


def brute_allowed(scan: np.ndarray, shield: Shield, fine: float = 0.004) -> np.ndarray:
    """Tier-1 slack (K,) by dense sampling: the step, a first leg of j whole steps, a full circle.

    The disc centre's paths are polylines sampled every ``fine`` metres; their distance
    to the obstacles (points and segments) is shapely's (the kernel: exact rings).
    """
    from shapely.geometry import LineString

    cfg, robot = shield.config, shield.robot
    geom = obstacles(scan, shield)

    def clear(poses: np.ndarray) -> float:
        if geom is None:
            return np.inf
        path = LineString(poses[:, :2]) if len(poses) > 1 else LineString([poses[0, :2]] * 2)
        return float(path.distance(geom) - robot.radius)

    def arc(pose: tuple[float, ...], v: float, w: float, dur: float) -> np.ndarray:
        ts = np.linspace(0.0, dur, max(2, int(np.ceil(abs(v) * dur / fine)) + 1))
        return np.array([integrate_arc(*pose, v, w, float(t)) for t in ts])

    j_max = round(cfg.lead / robot.dt)
    slack = []
    for v, w in shield.actions:
        step = arc((0.0, 0.0, 0.0), v, w, robot.dt)
        c_step, best = clear(step), -np.inf
        for vp, wp in shield.actions:
            leg = arc(tuple(step[-1]), vp, wp, robot.dt * j_max)
            for j in range(j_max + 1):
                upto = leg[: 1 + int(round(j * (len(leg) - 1) / max(j_max, 1)))] if j else leg[:1]
                c_leg = clear(upto)
                for e in shield.escapes:
                    ve, we = shield.actions[e]
                    circle = arc(tuple(upto[-1]), ve, we, 2 * np.pi / abs(we))
                    best = max(best, min(c_leg, clear(circle)))
        slack.append(min(c_step, best) - cfg.margin)
    return np.array(slack)


@pytest.mark.parametrize(
    ("polyline", "shadow"),
    [(False, np.inf), (True, np.inf), (True, 0.3)],
    ids=["points", "polyline", "polyline-shadow-0.3"],
)
def test_allowed_matches_dense_brute_force(polyline: bool, shadow: float) -> None:
    # 3 steps of first leg: quick to check
    shield = Shield(ROBOT, LIDAR, ShieldConfig(lead=0.6, polyline=polyline, shadow=shadow))
    rng = np.random.default_rng(0)
    checked, allowed = 0, 0
    for _ in range(25):
        scan = rng.uniform(0.3, 4.0, LIDAR.beams)
        scan[rng.random(LIDAR.beams) < 0.6] = LIDAR.range_max  # nothing there
        if polyline:  # stretches of one surface too: a wall 1-3 m out over 30 beams
            s0 = rng.integers(0, LIDAR.beams - 30)
            scan[s0 : s0 + 30] = rng.uniform(1.0, 3.0) + np.linspace(0, rng.uniform(-0.5, 0.5), 30)
        slack = brute_allowed(scan, shield)
        d = shield.decide(scan[None], np.zeros(1, dtype=np.int64))
        got = d.allowed[0] if d.tier[0] == 1 else np.zeros(len(slack), dtype=bool)
        sure = np.abs(slack) > 0.006  # away from the sampling tolerance of both
        assert np.array_equal(got[sure], slack[sure] > 0)
        checked += int(sure.sum())
        allowed += int((slack[sure] > 0).sum())
    assert checked > 80 and 10 < allowed < checked - 10  # both answers are checked


def test_wall_close_ahead_forbids_straight_and_allows_a_turn() -> None:
    shield = Shield(ROBOT, LIDAR)
    far = shield.decide(wall_scan(3.0), np.zeros(1, dtype=np.int64))
    assert far.allowed.all() and not far.override[0]
    near = shield.decide(wall_scan(0.6), np.zeros(1, dtype=np.int64))
    assert not near.allowed[0, 0]  # straight leaves no room for a half turn
    assert not near.override[0] or near.action[0] != 0


def test_ranking_decides_among_allowed_actions_and_in_the_fallback() -> None:
    shield = Shield(ROBOT, LIDAR)
    scan = wall_scan(0.6)
    allowed = shield.decide(scan, np.zeros(1, dtype=np.int64)).allowed[0]
    assert allowed.any() and not allowed[0]
    rank = np.zeros((1, 5))
    best = int(np.flatnonzero(allowed)[-1])
    rank[0, best] = 10.0
    assert shield.decide(scan, np.zeros(1, dtype=np.int64), rank).action[0] == best
    # inside a closed ring of returns 0.25 m away nothing is allowed; straight ahead
    # touches first, and the ranking decides between the two mirror-image sharp turns
    ring = np.full((1, LIDAR.beams), 0.25)
    for turn in (3, 4):
        rank = np.zeros((1, 5))
        rank[0, 0] = 100.0  # the policy would drive straight on
        rank[0, turn] = 1.0
        d = shield.decide(ring, np.zeros(1, dtype=np.int64), rank)
        assert d.fallback[0] and not d.allowed.any()
        assert d.override[0] and d.action[0] == turn


def test_stop_in_the_action_set_makes_any_clear_step_safe() -> None:
    robot = RobotConfig(actions=((0.4, 0.0), (0.1, 0.3), (0.1, -0.3), (0.0, 0.0)))
    shield = Shield(robot, LIDAR)
    assert shield.can_stay and shield.escapes == [1, 2]  # the sharpest turns
    d = shield.decide(wall_scan(0.45), np.zeros(1, dtype=np.int64))
    assert d.allowed[0, 0] and d.allowed[0, 3]  # 8 cm more, then stop: still 0.19 m clear
    d = shield.decide(wall_scan(0.27), np.zeros(1, dtype=np.int64))  # 8 cm on: 1.3 cm left
    assert not d.allowed[0, 0] and d.allowed[0, 3] and d.action[0] != 0


class Guarded(dict):  # type: ignore[type-arg]
    """An observation dict that records which keys were read."""

    def __init__(self, *a: object) -> None:
        super().__init__(*a)
        self.read: set[str] = set()

    def __getitem__(self, key: str) -> np.ndarray:
        self.read.add(key)
        return super().__getitem__(key)


def test_the_shield_reads_nothing_but_the_scan() -> None:
    """At run time it reads obs["scan"] only; its code imports neither envs, eval nor a map."""
    pol = ShieldedPolicy(Straight(), ROBOT, LIDAR)
    pol.reset(1)
    obs = Guarded({"scan": wall_scan(0.6).astype(np.float32), "goal": np.zeros((1, 2))})
    pol.act(obs)
    assert obs.read == {"scan"}  # Straight reads "scan" for its length; the shield: scan only
    for mod in (shield_mod, shield_kernels_mod, shield_policy_mod, recovery_mod):
        tree = ast.parse(inspect.getsource(mod))
        imported = {
            n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module
        } | {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        daac_mods = {m for m in imported if m.startswith("daac")}
        assert daac_mods <= {
            "daac.sim.config",
            "daac.sim.kernels",
            "daac.safety.shield",
            "daac.safety.kernels",
            "daac.safety.recovery",
            "daac.errors",  # the one error type (a leaf: imports nothing of daac)
            "daac.runtime.inputs",  # the input checks (numpy and daac.errors only)
        }
        assert "torch" not in imported
    params = inspect.signature(Shield.decide).parameters
    assert list(params) == ["self", "scan", "proposed", "rank", "plan"]


def test_rank_comes_from_the_policy() -> None:
    class Ranked(Straight):
        def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
            self.last = {"q": np.arange(5.0)[None].repeat(len(obs["scan"]), 0)}
            return super().act(obs)

    pol = Ranked()
    pol.act({"scan": wall_scan(1.0)})
    assert policy_rank(pol, 1, 5) is not None
    assert policy_rank(Straight(), 1, 5) is None
    assert policy_rank(pol, 1, 7) is None  # wrong shape: no ranking


def test_bad_config_and_inputs() -> None:
    with pytest.raises(ValueError, match="margin"):
        ShieldConfig(margin=-0.1)
    with pytest.raises(ValueError, match="horizon"):
        ShieldConfig(horizon=float("nan"))
    shield = Shield(ROBOT, LIDAR)
    with pytest.raises(ValueError, match="scan"):
        shield.decide(np.zeros((1, 3)), np.zeros(1, dtype=np.int64))
    with pytest.raises(ValueError, match="proposed"):
        shield.decide(wall_scan(1.0), np.array([7]))


def test_once_an_action_is_allowed_a_noiseless_robot_never_collides() -> None:
    """Recursive feasibility: the escapes end in a clear full circle, and what is left of an
    escape after one step is an escape again. The first shield's quarter-circle escape was
    clear for its horizon and then walled the robot in (dense rooms: 5 of these 60 collided
    after the shield had allowed actions); now only a start with no allowed action can."""
    sc = frozen_episodes("cluttered-dense", 60, 7)
    pol = ShieldedPolicy(Seeker(), ROBOT, LIDAR)
    res = run_episodes(sc, pol, seed=7, noise_std=0.0, record=True)
    crashed = [r for r in res if r.outcome == "collision"]
    assert len(crashed) <= 2
    for r in crashed:
        assert r.trace is not None
        assert np.all(r.trace.policy_data["shield_fallback"])  # never had an allowed action
    assert sum(r.success for r in res) >= 54


def test_tier_two_follows_the_last_certified_escape() -> None:
    """Lidar noise used to break the safe-for-ever chain: one beam read 2 cm short and every
    escape looked blocked, so the robot drove on the quarter-turn check or the fallback.
    Where no action is safe for ever, the rest of the escape the shield certified last runs
    while the scan shows it collision-free (``keep`` = 0)."""
    scan = wall_scan(0.75)  # a circle fits with 0.02 m to spare, not with 0.3 m
    plan = Shield.new_plan(1)
    first = Shield(ROBOT, LIDAR).decide(scan, np.zeros(1, dtype=np.int64), plan=plan)
    assert first.tier[0] == 1 and plan[0, 0] >= 0  # certified: a plan is left
    # the same scan, judged with a margin no escape meets: no action is safe for ever
    strict = Shield(ROBOT, LIDAR, ShieldConfig(margin=0.3, keep=0.0))
    fresh = strict.decide(scan, np.zeros(1, dtype=np.int64))
    assert fresh.tier[0] != 1 and fresh.tier[0] != 2
    nxt = int(plan[0, 0])
    kept = strict.decide(scan, np.full(1, (nxt + 1) % 5, dtype=np.int64), plan=plan)
    assert kept.tier[0] == 2 and kept.action[0] == nxt and kept.override[0]
    assert plan[0, 0] >= 0  # what is left of the escape is still the plan
    # a plan that the scan shows blocked is dropped
    plan2 = plan.copy()
    blocked = strict.decide(wall_scan(0.25), np.zeros(1, dtype=np.int64), plan=plan2)
    assert blocked.tier[0] != 2 and plan2[0, 0] == -1


def test_the_policy_keeps_one_plan_per_robot_and_clears_it_at_a_new_episode() -> None:
    pol = ShieldedPolicy(Straight(), ROBOT, LIDAR)
    pol.reset(3)
    assert (pol.plan[:, 0] == -1).all()
    scan = np.repeat(wall_scan(1.5), 3, axis=0).astype(np.float32)
    pol.act({"scan": scan})
    assert (pol.plan[:, 0] >= 0).all()  # each robot ran a tier-1 action: a plan is left
    assert (pol.last["shield_tier"] == 1).all()
    pol.episode_start(np.array([False, True, False]))
    assert pol.plan[1, 0] == -1 and pol.plan[0, 0] >= 0 and pol.plan[2, 0] >= 0


def test_one_shield_method_resizes_the_plans_when_the_batch_changes() -> None:
    """``Shield.plan_for``: the plans are kept while the batch size holds and start anew
    (no plan) when it changes, the same for the policy's act and episode_start."""
    plan = Shield.new_plan(2)
    plan[:, 0] = 3
    assert Shield.plan_for(plan, 2) is plan
    fresh = Shield.plan_for(plan, 3)
    assert fresh.shape == (3, PLAN_COLS) and (fresh[:, 0] == -1).all() and (plan[:, 0] == 3).all()
    pol = ShieldedPolicy(Straight(), ROBOT, LIDAR)
    pol.act({"scan": np.repeat(wall_scan(1.5), 2, axis=0).astype(np.float32)})  # no reset
    assert pol.plan.shape == (2, PLAN_COLS) and (pol.plan[:, 0] >= 0).all()
    kept = pol.plan
    pol.episode_start(np.array([True, False]))
    assert pol.plan is kept and pol.plan[0, 0] == -1 and pol.plan[1, 0] >= 0
    pol.episode_start(np.array([False, False, False]))  # three robots now: none has a plan
    assert pol.plan.shape == (3, PLAN_COLS) and (pol.plan[:, 0] == -1).all()


def test_polyline_joins_returns_the_disc_could_not_pass_between() -> None:
    """Two returns 0.30 m apart (< 2 (radius + margin) = 0.394 m) are one surface: the
    points let the disc's step end 0.15 m from the line between them (0.21 m from each
    return), the polyline does not. A robot that can stop: only the step is checked."""
    robot = RobotConfig(actions=((0.2, 0.0), (0.0, 0.0)))
    x0 = 0.04 + 0.15  # the step ends at x = 0.04
    theta = float(np.arctan2(0.15, x0))
    lidar = LidarConfig(beams=2, fov=2 * theta, range_max=4.0, noise_std=0.0)
    scan = np.full((1, 2), float(np.hypot(x0, 0.15)))
    go = np.zeros(1, dtype=np.int64)
    points = Shield(robot, lidar, ShieldConfig(margin=0.02, polyline=False)).decide(scan, go)
    line = Shield(robot, lidar, ShieldConfig(margin=0.02, polyline=True)).decide(scan, go)
    assert points.allowed[0, 0] and not line.allowed[0, 0] and line.action[0] == 1
    # 0.40 m apart the disc could pass between them: no surface, each return's shadow only
    wide = np.full((1, 2), float(np.hypot(x0, 0.20)))
    lidar_w = LidarConfig(beams=2, fov=2 * float(np.arctan2(0.20, x0)), noise_std=0.0)
    apart = Shield(robot, lidar_w, ShieldConfig(margin=0.02, polyline=True)).decide(wide, go)
    assert apart.allowed[0, 0]


def test_polyline_closes_the_shadow_along_the_farther_beam() -> None:
    """A post 0.5 m out on the left beam (+15 deg), nothing on the right beam (-15 deg):
    what the post belongs to may reach anywhere between the beams, up to the right beam's
    ray. A 1.8 s arc to the right (radius 1 m) keeps 0.25 m from the post but crosses
    that ray 0.52 m out: allowed on points, refused on the polyline."""
    robot = RobotConfig(actions=((0.3, -0.3), (0.0, 0.0)), dt=1.8)  # the arc; stop
    lidar = LidarConfig(beams=2, fov=np.radians(30), range_max=4.0, noise_std=0.0)
    scan = np.array([[4.0, 0.5]])  # beam 0 at -15 deg: nothing; beam 1 at +15 deg: 0.5 m
    post = 0.5 * np.array([np.cos(np.radians(15)), np.sin(np.radians(15))])
    arc = np.array([integrate_arc(0.0, 0.0, 0.0, 0.3, -0.3, t) for t in np.linspace(0, 1.8, 91)])
    assert np.hypot(arc[:, 0] - post[0], arc[:, 1] - post[1]).min() > 0.177 + 0.02 + 0.03
    go = np.zeros(1, dtype=np.int64)
    a, b = (Shield(robot, lidar, ShieldConfig(polyline=p)) for p in (False, True))
    assert a.decide(scan, go).allowed[0, 0] and not b.decide(scan, go).allowed[0, 0]


def test_polyline_only_adds_obstacles() -> None:
    """The polyline's segments contain every return: where both judge a robot in tier 1,
    the polyline allows a subset of the points' actions."""
    sc = frozen_episodes("cluttered-dense", 12, 3)
    from daac.sim.kernels.queries import scan_world

    rng = np.random.default_rng(0)
    scans = []
    for ep in sc.episodes:
        x0, y0, x1, y1 = ep.world.bounds
        poses = np.column_stack(
            [rng.uniform(x0, x1, 20), rng.uniform(y0, y1, 20), rng.uniform(-3, 3, 20)]
        )
        scans.append(scan_world(ep.world, poses, LIDAR.angles, LIDAR.range_max))
    scan = np.concatenate(scans)
    prop = np.zeros(len(scan), dtype=np.int64)
    pts = Shield(ROBOT, LIDAR, ShieldConfig(polyline=False)).decide(scan, prop)
    line = Shield(ROBOT, LIDAR).decide(scan, prop)  # the default
    both = (pts.tier == 1) & (line.tier == 1)
    assert both.sum() > 50
    assert not (line.allowed[both] & ~pts.allowed[both]).any()
    assert (line.allowed != pts.allowed).any()  # it does see more
