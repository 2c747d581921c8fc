"""The episode runner: one policy, one scenario, many episodes, batched.

Which episodes run:

* a listed (file) scenario runs each of its episodes once; with
  ``episodes=N`` it runs N episodes cycling through the list (run k uses
  listed episode ``k % len(list)``), so repeats of one episode differ only
  by the lidar noise;
* a generated scenario (``cluttered``, ``turtlebot3-world``,
  ``goal-training``) draws ``episodes`` episodes (default
  :data:`DEFAULT_GENERATED_EPISODES`); episode k comes from
  ``scenario.episode(k, np.random.default_rng([seed, k]))``, so which
  world, start and goals episode k has depends only on ``(seed, k)``, never
  on the batch size or on the other episodes.

The runner drives one :class:`~daac.envs.core.TaskCore` in navigation mode
with up to ``batch`` slots. Each step the policy sees
``{"scan": float32 (n, beams), "goal": float32 (n, 2)}`` for the n slots
still running an episode; a slot whose episode ends is recorded and gets
the next pending episode. The policy always sees all n rows (row i = slot
i; a slot with no episode left repeats its last observation and its action
is ignored), and ``episode_start(mask)`` (:func:`daac.eval.policy.episode_start`)
tells it which slots just began a new episode, so a stateful policy (DWA's
oscillation memory) never carries one episode's memory into another and its
results do not depend on ``batch``.
``obs["slot"]`` (n,) names each row's slot (``arange(n)``), ``obs["pose"]``
(n, 3) is each robot's world pose and ``obs["running"]`` (n,) bool says which
rows' slots still run an episode, for map-aware wrappers (``--planner``, which
also hears of each new episode's world through
:func:`daac.eval.planned.begin_episodes`, and plans nothing for a slot whose
episode has ended); the mapless policies ignore all three.

Randomness: the lidar noise comes from one ``numpy.random.Generator``
seeded by ``seed`` and shared by all slots, so with noise on the results
depend on ``seed`` *and* on ``batch`` (the slots draw their noise in turn).
With noise off (``noise_std=0``) and a deterministic policy, episode k is
the same whatever the batch size.

A goal sequence succeeds only if every goal is reached without a collision
(the kernel's outcome). ``shortest`` is the sum of straight-line distances
start -> g1 -> g2 -> ..., a lower bound of the geodesic (obstacles only make
the real shortest path longer), used for SPL (Anderson et al., 2018):
``success * shortest / max(path_length, shortest)``. Because a goal counts as
reached within ``c_reach`` (0.3 m) of it, a straight run can be up to
``c_reach`` per goal shorter than ``shortest``; SPL is then 1.
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from daac.envs import _kernel as K
from daac.envs.config import TaskConfig
from daac.envs.core import TaskCore
from daac.errors import DaacInputError
from daac.eval.planned import begin_episodes
from daac.eval.policy import episode_start
from daac.records import EpisodeResult, Trace, WorldGeometry
from daac.runtime.inputs import real_number, whole_number
from daac.sim.builtin import load_scenario
from daac.sim.scenario import Episode, ListedScenario, Scenario

if TYPE_CHECKING:
    from daac.eval.policy import Policy

DEFAULT_GENERATED_EPISODES = 100
Progress = Callable[[int, int], None]


def shortest_length(start: Sequence[float], goals: Sequence[Sequence[float]]) -> float:
    """Straight-line length start -> g1 -> g2 -> ... (metres)."""
    pts = np.vstack(
        [np.asarray(start[:2], dtype=np.float64), np.asarray(goals, float).reshape(-1, 2)]
    )
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def spl(success: bool, shortest: float, path_length: float) -> float:
    """Success weighted by (normalised inverse) path length, one episode."""
    if not success:
        return 0.0
    denom = max(path_length, shortest)
    return float(shortest / denom) if denom > 0 else 1.0


def with_actions(scenario: Scenario, policy: object) -> Scenario:
    """The scenario's robot with the policy's action table, if it declares another one.

    A policy made for another action set (``policy.actions``, e.g. the
    ``spin`` setup's) drives a robot that has it; the world is unchanged.
    """
    acts = getattr(policy, "actions", None)
    if acts is None:
        return scenario
    table = np.asarray(acts, dtype=np.float64).reshape(-1, 2)
    mine = scenario.robot.action_array
    if table.shape == mine.shape and np.array_equal(table, mine):
        return scenario
    pairs = tuple((float(v), float(w)) for v, w in table)
    robot = dataclasses.replace(scenario.robot, actions=pairs)
    return dataclasses.replace(scenario, robot=robot)


def with_noise(scenario: Scenario, noise_std: float | None) -> Scenario:
    """The scenario with its lidar noise std (metres) replaced, if ``noise_std`` is given."""
    if noise_std is None:
        return scenario
    lidar = dataclasses.replace(scenario.lidar, noise_std=float(noise_std))
    return dataclasses.replace(scenario, lidar=lidar)


def frozen_episodes(
    scenario: str | Path | Scenario, episodes: int, seed: int = 0
) -> ListedScenario:
    """A generated scenario's first ``episodes`` draws for ``seed``, as a listed scenario.

    Episode k is ``scenario.episode(k, np.random.default_rng([seed, k]))``, exactly
    what :func:`run_episodes` would draw, so running the frozen scenario with the
    same seed and batch gives identical results; it only saves re-drawing the
    worlds when several policies run the same episodes (the benchmark does this).
    A listed scenario is returned unchanged.
    """
    sc = load_scenario(scenario)
    if isinstance(sc, ListedScenario) or sc.num_episodes is not None:
        return sc  # type: ignore[return-value]
    eps = tuple(sc.episode(k, np.random.default_rng([seed, k])) for k in range(episodes))
    return ListedScenario(
        name=sc.name,
        max_steps_per_goal=sc.max_steps_per_goal,
        robot=sc.robot,
        lidar=sc.lidar,
        grid=sc.grid,
        max_goals=max([sc.max_goals, *(len(e.goals) for e in eps)]),
        bounds_hint=sc.bounds_hint,
        description=sc.description,
        episodes=eps,
    )


@contextlib.contextmanager
def limit_torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with torch limited to ``n`` intra-op threads (if torch is loaded).

    The skill networks are small: one thread is as fast as several on an idle
    machine and many times faster when the cores are shared (threads spin-wait).
    ``None`` leaves torch alone. The previous setting is restored afterwards.
    """
    torch = sys.modules.get("torch")
    if n is None or torch is None:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


class _Recorder:
    """Per-slot buffers of one episode's time series (record=True only)."""

    def __init__(self) -> None:
        self.rows: dict[str, list[np.ndarray]] = {}
        self.last: dict[str, list[np.ndarray]] = {}

    def add(self, key: str, value: Any) -> None:
        self.rows.setdefault(key, []).append(np.array(value))

    def add_last(self, key: str, value: Any) -> None:
        self.last.setdefault(key, []).append(np.array(value))

    def arrays(self, key: str, dtype: Any = None) -> np.ndarray:
        return np.asarray(self.rows.get(key, []), dtype=dtype)


def _check_int(name: str, value: object, lo: int, expected: str) -> None:
    """A whole number (not a bool) >= lo, else a DaacInputError naming the argument."""
    if not whole_number(value, lo=lo):
        raise DaacInputError(f"got {value!r}", field=name, expected=expected)


def _check_run_args(
    policy: object, noise_std: object, task: object, progress: object, torch_threads: object
) -> None:
    """One DaacInputError for a :func:`run_episodes` argument of the wrong kind: a policy
    name for a Policy (an AttributeError on ``reset``), noise_std as text (float("0.1")
    read it), a task or progress of another type, torch threads below 1 (torch's
    RuntimeError after the run began)."""
    from daac.eval.policy import Policy

    if not isinstance(policy, Policy):
        hint = "make_policy(name) builds one by name" if isinstance(policy, str) else None
        raise DaacInputError(
            f"got {type(policy).__name__} {policy!r}",
            field="policy",
            expected="a daac.eval.policy.Policy (name, last, reset(num), act(obs))",
            hint=hint,
        )
    if noise_std is not None and not real_number(noise_std):
        raise DaacInputError(f"got {noise_std!r}", field="noise_std", expected="a number >= 0 m")
    if task is not None and not isinstance(task, TaskConfig):
        raise DaacInputError(
            f"got {type(task).__name__} {task!r}", field="task", expected="a TaskConfig or None"
        )
    if progress is not None and not callable(progress):
        raise DaacInputError(
            f"got {progress!r}", field="progress", expected="progress(done, total), or None"
        )
    if torch_threads is not None:
        _check_int("torch_threads", torch_threads, 1, "a whole number >= 1, or None")


def run_episodes(
    scenario: str | Path | Scenario,
    policy: Policy,
    *,
    episodes: int | None = None,
    seed: int = 0,
    batch: int = 64,
    record: bool = False,
    noise_std: float | None = None,
    progress: Progress | None = None,
    task: TaskConfig | None = None,
    torch_threads: int | None = 1,
) -> list[EpisodeResult]:
    """Run ``policy`` on episodes of ``scenario``; results sorted by run index.

    Args:
        scenario: a built-in name, a YAML path or a Scenario.
        policy: any :class:`~daac.eval.policy.Policy`.
        episodes: how many runs (None: each listed episode once, or
            DEFAULT_GENERATED_EPISODES draws for a generated scenario).
        seed: seeds the lidar noise and, for generated scenarios, the episodes.
        batch: at most this many robots run at once.
        record: keep a :class:`~daac.records.Trace` of every episode.
        noise_std: override the scenario's lidar noise std (metres; 0 = off).
        progress: called as ``progress(done, total)`` after each finished episode.
        task: reward/goal constants (default: the paper's TaskConfig).
        torch_threads: torch intra-op threads while the policy runs (restored
            afterwards; see :func:`limit_torch_threads`); None leaves torch alone.

    A scenario without goals (``avoid-training``) runs the obstacle-avoidance
    task instead (eq. 12 rewards): an episode succeeds when it reaches the step
    cap (Table 2: 500) without a collision; its SPL is 0.

    Raises:
        DaacInputError: bad arguments.
    """
    _check_run_args(policy, noise_std, task, progress, torch_threads)
    sc = with_actions(with_noise(load_scenario(scenario), noise_std), policy)
    # A scenario without goals (avoid-training) runs the avoidance task: eq. (12)
    # rewards, and an episode succeeds when it reaches the step cap without a crash.
    mode = K.MODE_NAV if sc.max_goals >= 1 else K.MODE_AVOID
    _check_int("seed", seed, 0, "a seed: a whole number >= 0")
    _check_int("batch", batch, 1, "a whole number >= 1")
    if episodes is not None:
        _check_int("episodes", episodes, 0, "a whole number of runs >= 0, or None")
    listed = sc.num_episodes
    if listed is not None and listed < 1:
        raise DaacInputError(f"scenario '{sc.name}' lists no episodes", field="episodes")
    total = episodes if episodes is not None else (listed or DEFAULT_GENERATED_EPISODES)
    if total == 0:
        return []
    task = task or TaskConfig()

    def get(k: int) -> tuple[int, Episode]:
        if listed is not None:
            j = k % listed
            return j, sc.episode(j, np.random.default_rng([seed, j]))
        return k, sc.episode(k, np.random.default_rng([seed, k]))

    n = min(batch, total)
    core = TaskCore(sc, n, mode, task)
    sim = core.sim
    noise_rng = np.random.default_rng(seed)
    sim.seed_noise(noise_rng)
    policy.reset(n)
    dt = float(sim.robot.dt)

    run_of = np.full(n, -1, dtype=np.int64)  # run index in each slot
    which = np.zeros(n, dtype=np.int64)  # listed episode index in each slot
    eps: list[Episode | None] = [None] * n
    min_clear = np.zeros(n)
    dec_ms = np.zeros(n)
    overrides = np.zeros(n, dtype=np.int64)
    recs: list[_Recorder | None] = [None] * n
    active = np.zeros(n, dtype=bool)
    actions = np.zeros(n, dtype=np.int64)
    results: list[EpisodeResult] = []
    next_k = 0

    def start(slots: np.ndarray) -> None:
        nonlocal next_k
        drawn = []
        for i in slots:
            j, ep = get(next_k)
            run_of[i], which[i], eps[i] = next_k, j, ep
            drawn.append(ep)
            next_k += 1
        core.load_episodes(slots, drawn, noise_rng)
        active[slots] = True
        begin_episodes(policy, slots, drawn)  # map-aware policies (the planner) see the world
        fresh = np.zeros(n, dtype=bool)
        fresh[slots] = True
        episode_start(policy, fresh)
        min_clear[slots] = sim.clearance[slots]
        dec_ms[slots] = 0.0
        overrides[slots] = 0
        if record:
            for i in slots:
                r = _Recorder()
                _record_state(r, core, int(i))
                recs[i] = r

    def finish(i: int) -> EpisodeResult:
        ep = eps[i]
        assert ep is not None
        steps = int(core.steps[i])
        path = float(core.path_length[i])
        short = shortest_length(ep.start, ep.goals)
        outcome = K.OUTCOMES[int(core.outcome[i])]
        if mode == K.MODE_AVOID and outcome == "timeout":
            outcome = "success"  # survived every step of the episode
        res = EpisodeResult(
            scenario=sc.name,
            index=int(run_of[i]),
            seed=int(seed),
            policy=str(getattr(policy, "name", type(policy).__name__)),
            outcome=outcome,
            goals_reached=int(core.goal_index[i]),
            num_goals=len(ep.goals),
            steps=steps,
            path_length=path,
            spl=spl(outcome == "success", short, path),
            shortest=short,
            min_clearance=float(min_clear[i]),
            mean_speed=path / (steps * dt) if steps else 0.0,
            decision_ms=float(dec_ms[i] / steps) if steps else 0.0,
            episode_return=float(core.episode_return[i]),
            overrides=int(overrides[i]),
            episode=int(which[i]),
            start=tuple(float(v) for v in ep.start),  # type: ignore[arg-type]
            goals=tuple((float(x), float(y)) for x, y in ep.goals),
        )
        rec = recs[i]
        if rec is not None:
            res.trace = _make_trace(rec, ep, res, core, task, getattr(policy, "params", {}))
            recs[i] = None
        return res

    with limit_torch_threads(torch_threads):
        start(np.arange(min(n, total)))
        # every slot's latest observation while it ran an episode (idle slots keep theirs)
        scan_obs = sim.scan.astype(np.float32)
        goal_obs = core.goal_obs.astype(np.float32)
        while active.any():
            idx = np.flatnonzero(active)
            scan_obs[idx] = sim.scan[idx]
            goal_obs[idx] = core.goal_obs[idx]
            obs = {
                "scan": scan_obs.copy(),
                "goal": goal_obs.copy(),
                "pose": sim.pose.copy(),
                "slot": np.arange(n),
                "running": active.copy(),
            }
            t0 = time.perf_counter()
            a = policy.act(obs)
            elapsed_ms = (time.perf_counter() - t0) * 1e3
            acts = _check_actions(a, n, core.n_actions, policy)
            actions[:] = 0
            actions[idx] = acts[idx]
            core.step(actions, noise_rng)
            dec_ms[idx] += elapsed_ms / n
            over = (getattr(policy, "last", None) or {}).get("override")
            if over is not None and np.shape(over) == (n,):
                overrides[idx] += np.asarray(over, dtype=bool)[idx]
            np.minimum(min_clear, sim.clearance, out=min_clear, where=active)
            if record:
                last = getattr(policy, "last", None) or {}
                for i in idx:
                    rec = recs[i]
                    assert rec is not None
                    rec.add("action", actions[i])
                    rec.add("reward", core.reward[i])
                    _record_state(rec, core, int(i))
                    for key, val in last.items():
                        arr = np.asarray(val)
                        if arr.ndim >= 1 and arr.shape[0] == n and arr.dtype.kind in "biuf":
                            rec.add_last(key, arr[i])
            done = idx[core.outcome[idx] != K.RUNNING]
            if len(done) == 0:
                continue
            for i in done:
                results.append(finish(int(i)))
                if progress is not None:
                    progress(len(results), total)
            active[done] = False
            refill = done[: max(0, total - next_k)]
            if len(refill):
                start(refill)
            idle = done[len(refill) :]
            core.park(idle)  # a finished slot without a new episode keeps being stepped
    results.sort(key=lambda r: r.index)
    return results


def _check_actions(a: Any, n: int, n_actions: int, policy: Any) -> np.ndarray:
    """The policy's actions as int64 (n,), or a ValueError naming the policy."""
    acts = np.asarray(a)
    name = getattr(policy, "name", type(policy).__name__)
    if acts.shape != (n,) or acts.dtype.kind not in "iu":
        raise ValueError(
            f"policy '{name}' returned {acts.dtype} shape {acts.shape}; expected {n} integers"
        )
    if n and (acts.min() < 0 or acts.max() >= n_actions):
        raise ValueError(f"policy '{name}' returned actions outside [0, {n_actions})")
    return acts.astype(np.int64, copy=False)


def _record_state(rec: _Recorder, core: TaskCore, i: int) -> None:
    sim = core.sim
    rec.add("pose", sim.pose[i])
    rec.add("scan", sim.scan[i].astype(np.float32))
    rec.add("goal", core.goal_obs[i].astype(np.float32))
    rec.add("goal_index", core.goal_index[i])
    rec.add("clearance", sim.clearance[i])


def _make_trace(
    rec: _Recorder,
    ep: Episode,
    res: EpisodeResult,
    core: TaskCore,
    task: TaskConfig,
    params: dict[str, float],
) -> Trace:
    sim = core.sim
    t = len(rec.rows.get("action", []))
    return Trace(
        pose=rec.arrays("pose", np.float64).reshape(t + 1, 3),
        action=rec.arrays("action", np.int64).reshape(t),
        scan=rec.arrays("scan", np.float32).reshape(t + 1, -1),
        goal=rec.arrays("goal", np.float32).reshape(t + 1, 2),
        goal_index=rec.arrays("goal_index", np.int64).reshape(t + 1),
        reward=rec.arrays("reward", np.float64).reshape(t),
        clearance=rec.arrays("clearance", np.float64).reshape(t + 1),
        goals=np.asarray(ep.goals, dtype=np.float64).reshape(-1, 2),
        world=WorldGeometry.from_world(ep.world, ep.known_world),
        policy_data={k: np.asarray(v) for k, v in rec.last.items() if len(v) == t},
        policy_params=dict(params),
        dt=float(sim.robot.dt),
        radius=float(sim.robot.radius),
        angles=np.asarray(sim.angles, dtype=np.float64).copy(),
        range_max=float(sim.lidar.range_max),
        c_reach=float(task.c_reach),
        scenario=res.scenario,
        policy=res.policy,
        outcome=res.outcome,
        index=res.index,
    )
