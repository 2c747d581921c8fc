"""The fast trainer: Q(lambda) over many vectorised envs, no replay, stopped at quality.

In the style of PQN (Gallici et al. 2024). One iteration:

1. act ``rollout_steps`` times in ``num_envs`` envs, epsilon-greedy on the online
   network under ``torch.inference_mode`` (no autograd on the actor side), keeping each
   step's ``max_a Q(s_t, a)``;
2. lambda-returns, eq. (7)'s target spread over the rollout (Peng's Q(lambda); cut
   before the seeker's steps with ``seek_trace: cut``):
   ``G_t = r_t + gamma * ((1 - lambda) max_a Q(s_{t+1}, a) + lambda G_{t+1})``, with
   ``G_t = r_t`` after a termination, the max over ``Q(final_obs)`` after a time-limit
   truncation and ``max_a Q(s_T, a)`` after the last step: values of the network as it
   acted, i.e. a target network refreshed once per rollout;
3. ``epochs`` passes of ``minibatches`` updates of eq. (6)'s loss on ``(s_t, a_t, G_t)``
   (Huber by default), fused Adam, global-norm clipping.

Every ``eval_every`` env steps the greedy network drives ``eval_episodes`` fresh
episodes (their own seeds) and the run stops once they meet ``config.bar``.

One RNG path: a numpy Generator from ``config.seed`` draws the torch seed, every env
reset seed, the epsilon coins and random actions and the minibatch orders. Resume: every
``checkpoint_every`` rollouts the envs start fresh episodes from a drawn seed and the
state (network, Adam, both RNGs, counters) is written atomically to ``state/``
(safetensors + JSON); a resumed run redraws the same episodes and continues bit for bit.
Episodes cut at a checkpoint are not logged.

Files in ``run_dir``: ``config.json``, ``episodes.csv`` (the DQN trainer's columns),
``updates.csv`` (one row per rollout), ``evals.csv``, ``state/``, ``model/`` and
``result.json`` (both by the writer the DQN trainer shares, :mod:`daac.agents.run_output`).
A loss or weights that stop being finite end the run before either is written
(:mod:`daac.agents.divergence`; the last finite ``state/`` stays).

Steps 2 and 3 (the returns, the loss and its minibatches) are :mod:`daac.agents.pqn_update`.
"""

from __future__ import annotations

import csv
import math
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch

from daac.agents import state_fields as fields
from daac.agents.checkpoint import (
    atomic_write_bytes,
    atomic_write_json,
    flatten_optimizer_state,
    model_tensors,
    read_json,
    save_training_state,
)
from daac.agents.config import DQNConfig
from daac.agents.divergence import diverged, finite_weights
from daac.agents.networks import build_network, network_spec_for
from daac.agents.pqn_config import PQNConfig, pqn_config_from_dict
from daac.agents.pqn_update import fit_returns, lambda_returns, seeker_cut
from daac.agents.quality import EVAL_SEED_BASE, greedy_episodes, passes
from daac.agents.run_output import write_outputs
from daac.agents.runlog import EPISODE_FIELDS, git_commit, versions
from daac.agents.seeker import WaypointSeeker, load_seeker, poses
from daac.agents.state import LoadedState
from daac.agents.vecenv import action_table, make_vector_env, obs_shape
from daac.errors import DaacInputError

UPDATE_FIELDS = ("rollout", "env_steps", "updates", "loss", "mean_q", "env_steps_per_s")
EVAL_FIELDS = (
    "eval",
    "env_steps",
    "wall_time",
    "episodes",
    "success",
    "collision",
    "speed",
    "path_ratio",
    "passed",
)
RESUMABLE_CHANGES = frozenset({"max_env_steps", "torch_threads", "bar", "eval_every"})


class _Csv:
    """Append-only CSV that a resume cuts back to the checkpointed number of rows."""

    def __init__(self, path: Path, fields: tuple[str, ...], keep: int | None) -> None:
        if keep is not None and path.exists():
            lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
            whole = [ln for ln in lines if ln.endswith("\n")][: keep + 1]
            atomic_write_bytes(path, "".join(whole).encode("utf-8"))
        new = not path.exists() or path.stat().st_size == 0
        self.fh = path.open("a", newline="", encoding="utf-8")
        self.w = csv.writer(self.fh)
        if new:
            self.w.writerow(fields)
        self.rows = keep or 0

    def row(self, values: tuple[Any, ...]) -> None:
        self.w.writerow(values)
        self.rows += 1

    def flush(self) -> None:
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


def env_config(cfg: PQNConfig, num_envs: int) -> DQNConfig:
    """The vector-env part of ``cfg`` in the form ``make_vector_env`` takes."""
    return DQNConfig(
        env_id=cfg.env_id,
        env_kwargs=dict(cfg.env_kwargs),
        num_envs=num_envs,
        max_episode_steps=cfg.max_episode_steps,
        buffer_size=max(10_000, num_envs),
        network=dict(cfg.network),
    )


# Counters saved in the training state (whole numbers >= 0; restored on resume).
PQN_COUNTERS = ("env_steps", "rollouts", "updates", "episodes", "evals", "next_eval", "reset_seed")


class _PQN:
    """One run's state and loop; ``train_pqn`` is the entry point."""

    def __init__(self, cfg: PQNConfig, run_dir: Path, resume: bool, progress: bool) -> None:
        self.cfg, self.run_dir, self.progress = cfg, run_dir, progress
        self.state_dir = run_dir / "state"
        run_dir.mkdir(parents=True, exist_ok=True)
        has_state = (self.state_dir / "state.json").is_file()
        if resume and not has_state:
            raise DaacInputError(
                "nothing to resume: no training state", file=self.state_dir / "state.json"
            )
        if not resume and (has_state or (run_dir / "episodes.csv").exists()):
            raise DaacInputError(
                "run directory already holds a run",
                file=run_dir,
                hint="resume it, or choose a new directory",
            )
        torch.set_num_threads(cfg.torch_threads)
        self.envs = make_vector_env(env_config(cfg, cfg.num_envs))
        self.eval_envs = make_vector_env(env_config(cfg, cfg.eval_episodes))
        self.rng = np.random.default_rng(cfg.seed)
        torch.manual_seed(int(self.rng.integers(0, 2**63 - 1)))
        space = self.envs.single_action_space
        assert isinstance(space, gymnasium.spaces.Discrete)  # make_vector_env checks it
        self.num_actions = int(space.n)
        self.seeker: WaypointSeeker | None = None
        if cfg.seek_prob > 0:
            table = action_table(self.envs, self.num_actions)
            self.seeker = load_seeker(cfg.seek_weights, table, cfg.seek_extent, cfg.seek_reach)
        self.pose = np.zeros((cfg.num_envs, 3))
        self.last_seek = np.zeros((cfg.rollout_steps, cfg.num_envs), dtype=bool)  # (T, N)
        shape = obs_shape(self.envs.single_observation_space)
        self.spec = network_spec_for(cfg.network, shape, self.num_actions)
        self.model = build_network(self.spec)
        self.opt = torch.optim.Adam(self.model.parameters(), lr=cfg.learning_rate, fused=True)
        self.env_steps = self.rollouts = self.updates = self.episodes = self.evals = 0
        self.wall_before = 0.0
        self.next_eval = cfg.eval_every
        self.last_eval: dict[str, float] = {}
        self.recent: deque[float] = deque(maxlen=100)
        self.session_start = time.perf_counter()
        self.update_time = self.env_time = self.act_time = self.eval_time = 0.0
        if resume:
            self._resume()
        else:
            atomic_write_json(run_dir / "config.json", self._config_doc([]))
            self.reset_seed = int(self.rng.integers(0, 2**31 - 1))
        keep = (self.episodes, self.rollouts, self.evals) if resume else (None, None, None)
        self.ep_log = _Csv(run_dir / "episodes.csv", EPISODE_FIELDS, keep[0])
        self.up_log = _Csv(run_dir / "updates.csv", UPDATE_FIELDS, keep[1])
        self.ev_log = _Csv(run_dir / "evals.csv", EVAL_FIELDS, keep[2])
        self._fresh_episodes()

    # -- bookkeeping ---------------------------------------------------------------------
    def _config_doc(self, resumes: list[Any]) -> dict[str, Any]:
        return {
            "config": self.cfg.to_dict(),
            "network_spec": self.spec,
            "versions": versions(),
            "git_commit": git_commit(),
            "resumes": resumes,
        }

    def _fresh_episodes(self) -> None:
        self.obs, infos = self.envs.reset(seed=self.reset_seed)
        n = self.cfg.num_envs
        if self.seeker is not None:  # waypoints from the reset seed: a resume redraws them
            self.pose = poses(infos, n, self.cfg.env_id)
            self.seeker.reset(n, np.random.default_rng([self.reset_seed, 1]))
        self.ep_return = np.zeros(n)
        self.ep_length = np.zeros(n, dtype=np.int64)

    def wall_time(self) -> float:
        return self.wall_before + time.perf_counter() - self.session_start

    def _counters(self) -> dict[str, Any]:
        return {
            "env_steps": self.env_steps,
            "rollouts": self.rollouts,
            "updates": self.updates,
            "episodes": self.episodes,
            "evals": self.evals,
            "next_eval": self.next_eval,
            "wall_time": self.wall_time(),
            "reset_seed": self.reset_seed,
            "last_eval": {k: (v if math.isfinite(v) else None) for k, v in self.last_eval.items()},
        }

    def save_state(self) -> None:
        self._check_weights()
        for log in (self.ep_log, self.up_log, self.ev_log):
            log.flush()
        opt_t, opt_doc = flatten_optimizer_state(self.opt.state_dict())
        tensors = {f"model.{k}": v for k, v in model_tensors(self.model).items()}
        tensors.update(opt_t)
        tensors["rng.torch"] = torch.get_rng_state()
        arrays = {"recent": np.asarray(list(self.recent), dtype=np.float64)}
        meta = {
            "counters": self._counters(),
            "optimizer": opt_doc,
            "numpy_rng": self.rng.bit_generator.state,
            "config": self.cfg.to_dict(),
        }
        save_training_state(
            self.state_dir, tag=f"r{self.rollouts}", tensors=tensors, arrays=arrays, meta=meta
        )

    def _resume(self) -> None:
        path = self.run_dir / "config.json"
        saved = read_json(path, what="run config")
        old = pqn_config_from_dict(saved.get("config", {}), file=path).to_dict()
        new = self.cfg.to_dict()
        changed = sorted(k for k in new if old[k] != new[k] and k not in RESUMABLE_CHANGES)
        if changed:
            raise DaacInputError(
                f"config differs from the run being resumed in {changed}", file=path
            )
        state = LoadedState.read(self.state_dir)
        arrays, meta = state.arrays, state.meta
        file = self.state_dir / "state.json"  # its JSON fields first, each checked
        fields.restore_rng(self.rng, meta.get("numpy_rng"), file)
        c = fields.section(meta, "counters", file)
        for k, v in fields.wholes(c, PQN_COUNTERS, file, "counters.").items():
            setattr(self, k, v)
        self.wall_before = fields.real(c, "wall_time", file, prefix="counters.", lo=0.0)
        # strict JSON holds an infinite path ratio as null
        self.last_eval = fields.reals(c, "last_eval", file, prefix="counters.", null=math.inf)
        state.restore({"model": self.model}, self.opt, {})  # then the torch RNG state
        recent = arrays.get("recent")
        if not isinstance(recent, np.ndarray) or recent.ndim != 1 or recent.dtype.kind != "f":
            raise fields.misfit(
                "array 'recent' is not the 1-d float array of recent returns a run saved", file
            )
        self.recent.extend(float(x) for x in recent)
        resumes = [*saved.get("resumes", []), {"at_env_steps": self.env_steps}]
        atomic_write_json(path, self._config_doc(resumes))

    # -- acting, learning ------------------------------------------------------------------
    def _q(self, obs: np.ndarray) -> torch.Tensor:
        with torch.inference_mode():
            return self.model(torch.from_numpy(np.asarray(obs, dtype=np.float32)))

    def rollout(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """T steps of every env; flat (obs, actions, lambda-returns); the seeker's in last_seek."""
        cfg, n, T = self.cfg, self.cfg.num_envs, self.cfg.rollout_steps
        obs_buf = np.empty((T, n, *np.shape(self.obs)[1:]), dtype=np.float32)
        act = np.empty((T, n), dtype=np.int64)
        rew = np.empty((T, n), dtype=np.float32)
        term = np.empty((T, n), dtype=bool)
        done = np.empty((T, n), dtype=bool)
        qmax = np.empty((T + 1, n), dtype=np.float32)  # max Q of s_t as acted
        final_q = np.zeros((T, n), dtype=np.float32)  # max Q of final_obs where truncated
        seek = np.zeros((T, n), dtype=bool)  # the seeker chose step t's action
        for t in range(T):
            eps = cfg.epsilon(self.env_steps)
            t0 = time.perf_counter()
            q = self._q(self.obs)
            self.act_time += time.perf_counter() - t0
            qmax[t] = q.max(dim=1).values.numpy()
            greedy = q.argmax(dim=1).numpy()
            coin = self.rng.random(n) < eps
            rand = self.rng.integers(0, self.num_actions, size=n)
            a = np.where(coin, rand, greedy)
            if self.seeker is not None:
                seek[t] = ~coin & (self.rng.random(n) < cfg.seek_prob)
                a = np.where(seek[t], self.seeker.actions(self.pose), a)
            obs_buf[t] = self.obs
            act[t] = a
            t0 = time.perf_counter()
            nxt, r, te, tr, infos = self.envs.step(a)
            self.env_time += time.perf_counter() - t0
            te, tr = np.asarray(te, dtype=bool), np.asarray(tr, dtype=bool)
            rew[t], term[t], done[t] = r, te, te | tr
            cut = np.flatnonzero(tr & ~te)
            if len(cut):
                final = np.asarray(infos["final_obs"], dtype=np.float32)[cut]
                final_q[t, cut] = self._q(final).max(dim=1).values.numpy()
            self._log_episodes(np.asarray(r, dtype=np.float64), done[t], infos, eps)
            if self.seeker is not None:
                self.pose = poses(infos, n, cfg.env_id)
                self.seeker.update(self.pose, done[t], self.rng)
            self.obs = nxt
            self.env_steps += n
        qmax[T] = self._q(self.obs).max(dim=1).values.numpy()
        next_q = np.where(done, final_q, qmax[1:])
        self.last_seek = seek
        trace_cut = seeker_cut(seek) if cfg.seek_trace == "cut" else None
        g = lambda_returns(rew, next_q, term, done, cfg.gamma, cfg.lam, trace_cut)
        return obs_buf.reshape(T * n, *obs_buf.shape[2:]), act.reshape(-1), g.reshape(-1)

    def _log_episodes(self, r: np.ndarray, done: np.ndarray, infos: dict, eps: float) -> None:
        self.ep_return += r
        self.ep_length += 1
        for i in np.flatnonzero(done):
            self.episodes += 1
            ret = float(self.ep_return[i])
            self.recent.append(ret)
            fin = infos.get("final_info") or {}
            outcome = str(np.asarray(fin["outcome"])[i]) if "outcome" in fin else ""
            self.ep_log.row(
                (
                    self.episodes,
                    self.env_steps + self.cfg.num_envs,
                    f"{ret:.10g}",
                    int(self.ep_length[i]),
                    f"{eps:.10g}",
                    f"{self.wall_time():.3f}",
                    outcome,
                )
            )
            self.ep_return[i] = 0.0
            self.ep_length[i] = 0

    def learn(self, obs: np.ndarray, act: np.ndarray, g: np.ndarray) -> tuple[float, float]:
        """Eq. (6)'s updates on one rollout (:func:`daac.agents.pqn_update.fit_returns`)."""
        t0 = time.perf_counter()
        loss, mean_q, n, bad = fit_returns(self.model, self.opt, self.rng, obs, act, g, self.cfg)
        if bad is not None:  # a NaN or infinite loss in one of this rollout's updates
            update = self.updates + bad + 1
            raise diverged("the loss is not finite", update, self.cfg.learning_rate, self.run_dir)
        self.updates += n
        self.update_time += time.perf_counter() - t0
        return loss, mean_q

    def _check_weights(self) -> None:
        """Weights that are not finite stop the run (before a checkpoint, an evaluation
        or the final model): a finite loss can still end in a step that made them so."""
        if not finite_weights(self.model):
            what = "the network's weights are not finite"
            raise diverged(what, self.updates, self.cfg.learning_rate, self.run_dir)

    # -- evaluation ------------------------------------------------------------------------
    def evaluate(self) -> dict[str, float]:
        """Greedy episodes, one per eval env, from seed EVAL_SEED_BASE + k; logged."""
        self._check_weights()
        t0 = time.perf_counter()

        def act(obs: np.ndarray) -> np.ndarray:
            return self._q(obs).argmax(dim=1).numpy()

        res = greedy_episodes(
            self.eval_envs, act, EVAL_SEED_BASE + self.evals, self.cfg.max_episode_steps
        )
        self.evals += 1
        self.eval_time += time.perf_counter() - t0
        res["passed"] = float(passes(self.cfg.bar, res))
        self.ev_log.row(
            (
                self.evals,
                self.env_steps,
                f"{self.wall_time():.3f}",
                res["episodes"],
                *(f"{res[k]:.6g}" for k in ("success", "collision", "speed", "path_ratio")),
                int(res["passed"]),
            )
        )
        self.last_eval = res
        return res

    # -- the loop --------------------------------------------------------------------------
    def run(
        self,
        callback: Callable[[int, bool], None] | None = None,
        on_eval: Callable[[int, dict[str, float]], None] | None = None,
    ) -> dict[str, Any]:
        cfg = self.cfg
        stopped_by = "max_env_steps"
        mark = (time.perf_counter(), self.env_steps)
        if self.last_eval.get("passed"):
            stopped_by = "quality"
        while stopped_by != "quality" and self.env_steps < cfg.max_env_steps:
            loss, mean_q = self.learn(*self.rollout())
            self.rollouts += 1
            now = time.perf_counter()
            sps = (self.env_steps - mark[1]) / max(now - mark[0], 1e-9)
            mark = (now, self.env_steps)
            self.up_log.row(
                (
                    self.rollouts,
                    self.env_steps,
                    self.updates,
                    f"{loss:.6g}",
                    f"{mean_q:.6g}",
                    f"{sps:.1f}",
                )
            )
            if self.env_steps >= self.next_eval:
                self.next_eval += cfg.eval_every
                res = self.evaluate()
                if on_eval is not None:
                    on_eval(self.env_steps, res)
                if self.progress:
                    print(
                        f"env steps {self.env_steps:>9,d}  {self.wall_time():7.1f} s  "
                        f"return100 {np.mean(self.recent) if self.recent else math.nan:6.2f}"
                        f"  eval success {res['success']:.3f} collision {res['collision']:.3f}"
                        f" speed {res['speed']:.3f} path {res['path_ratio']:.3f}",
                        flush=True,
                    )
                if res["passed"]:
                    stopped_by = "quality"
            checkpointed = self.rollouts % cfg.checkpoint_every == 0
            if checkpointed:
                self.reset_seed = int(self.rng.integers(0, 2**31 - 1))
                self._fresh_episodes()
                self.save_state()
            if callback is not None:
                callback(self.rollouts, checkpointed)
        return self.finish(stopped_by)

    def finish(self, stopped_by: str) -> dict[str, Any]:
        """Final state checkpoint, then model/ and result.json (:mod:`daac.agents.run_output`)."""
        self.save_state()
        wall = self.wall_time()
        result: dict[str, Any] = {
            "run_dir": str(self.run_dir),
            "model_dir": str(self.run_dir / "model"),
            "trainer": "pqn",
            "episodes": self.episodes,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "wall_time": wall,
            "updates_per_s": self.updates / wall if wall > 0 else 0.0,
            "env_steps_per_s": self.env_steps / wall if wall > 0 else 0.0,
            "update_time": self.update_time,
            "env_time": self.env_time,
            "act_time": self.act_time,
            "eval_time": self.eval_time,
            "mean_return_last100": float(np.mean(self.recent)) if self.recent else None,
            "stopped_by": stopped_by,
            "last_eval": {
                k: (None if not math.isfinite(v) else v) for k, v in self.last_eval.items()
            },
        }
        write_outputs(result, self.model, self.envs, self.num_actions, self.cfg)
        return result

    def close(self) -> None:
        for name in ("ep_log", "up_log", "ev_log"):
            log = getattr(self, name, None)
            if log is not None:
                log.close()
        self.envs.close()
        self.eval_envs.close()


def train_pqn(
    config: PQNConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    callback: Callable[[int, bool], None] | None = None,
    on_eval: Callable[[int, dict[str, float]], None] | None = None,
) -> dict[str, Any]:
    """Train per ``config`` into ``run_dir`` until the bar or the budget; result.json's dict.

    ``callback(rollouts, checkpointed)`` runs after every rollout; an exception raised
    there stops the run without a final save, as a kill would. ``on_eval(env_steps,
    figures)`` runs after every greedy evaluation (``greedy_episodes``'s figures, plus
    ``passed``), for progress lines.
    """
    threads = torch.get_num_threads()
    try:
        trainer = _PQN(config, Path(run_dir), resume, progress)
        try:
            return trainer.run(callback, on_eval)
        finally:
            trainer.close()
    finally:
        torch.set_num_threads(threads)
