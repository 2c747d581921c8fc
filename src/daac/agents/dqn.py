"""Dueling DQN training (sec. 2.2, eqs. 5-7), one readable loop over a vector env.

``train(config, run_dir)`` collects experience from ``config.num_envs``
sub-environments with epsilon-greedy actions, stores transitions in a replay
buffer and minimises the TD loss of eq. (6) against the target of eq. (7).
The loop is :meth:`_Trainer.step`; the gradient step, the targets and Adam are
:mod:`daac.agents.dqn_update`.

Under SAME_STEP autoreset (:mod:`daac.agents.vecenv`) the stored successor of
a transition that ended an episode is the true final observation, and only
``terminated`` (not ``truncated``) stops bootstrapping, so time-limit
truncation is bootstrapped.

n-step returns (``config.n_step``, default 1 = eq. 7): an
:class:`~daac.agents.replay.NStepAccumulator` in front of the replay holds each
env's last n transitions and stores ``(s_t, a_t, sum_{k<m} gamma^k r_{t+k},
s_{t+m}, d, gamma^m)`` with m = n, or the shorter windows left when an episode
ends (terminated: d = 1; truncated: bootstrapped from the final observation).
The TD target is ``R + discount * (1 - d) * max_a Q_target(s', a)``; with
``seek_target: composed`` it values the action DAAC would take in ``s'`` instead
(:mod:`daac.agents.partner`).

One RNG path: a ``numpy.random.Generator`` from ``config.seed`` draws the
torch seed, the env reset seed, the epsilon-greedy coins/actions and the
replay indices. With ``torch_threads=1`` the same seed gives the same run bit
for bit, and a resumed run equals an uninterrupted one (:mod:`daac.agents.state`).

Files written in ``run_dir``: ``config.json``, ``episodes.csv``,
``updates.csv``, ``tb/`` (TensorBoard; all three via :mod:`daac.agents.runlog`),
``state/`` (resume checkpoint), ``model/`` (final model checkpoint, see
:mod:`daac.agents.checkpoint`) and ``result.json``. A loss or weights that stop being
finite end the run with :class:`~daac.agents.divergence.TrainingDiverged`, before any of
them is saved (no ``model/``; the last finite ``state/`` stays).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium.spaces import Discrete

from daac.agents import state as S
from daac.agents.config import DQNConfig
from daac.agents.divergence import diverged, finite_loss, finite_weights
from daac.agents.dqn_update import loss_fn, make_optimizer, sync_target, td_step, td_targets
from daac.agents.networks import build_network, network_spec_for
from daac.agents.partner import PartnerRule, behaviour_actions, replay_obs, stored_shape
from daac.agents.replay import Batch, NStepAccumulator, ObsShape, ReplayBuffer
from daac.agents.run_output import write_outputs
from daac.agents.runlog import (
    EPISODE_FIELDS,
    UPDATE_FIELDS,
    ProgressBar,
    RunLog,
    TrainProgress,
    TrainResult,
    read_episodes_csv,
)
from daac.agents.seeker import WaypointSeeker, load_seeker, poses
from daac.agents.vecenv import (
    action_table,
    final_outcome,
    make_vector_env,
    obs_shape,
    real_next_obs,
    to_torch,
)
from daac.errors import DaacInputError

MODEL_DIR = "model"


class _Trainer(S.ResumableRun):
    """State and steps of one training run; ``train()`` is the public entry point.

    The training-state checkpoint and resume are the :class:`~daac.agents.state.ResumableRun`
    half; this half sets up, acts, learns and logs.
    """

    def __init__(self, config: DQNConfig, run_dir: Path, resume: bool, progress: bool) -> None:
        self.config = config
        self.run_dir = run_dir
        self.progress_enabled = progress
        self.state_dir = run_dir / S.STATE_DIR
        S.check_run_dir(run_dir, resume)
        torch.set_num_threads(config.torch_threads)

        self.envs = make_vector_env(config)
        self.log: RunLog | None = None
        try:
            self._setup(config, resume)
        except BaseException:
            self.close()
            raise

    def _setup(self, config: DQNConfig, resume: bool) -> None:
        """Everything after the envs exist (split out so a failure closes the envs)."""
        self.num_envs = config.num_envs
        actions = self.envs.single_action_space
        assert isinstance(actions, Discrete)  # make_vector_env refuses any other
        self.num_actions = int(actions.n)
        shape = obs_shape(self.envs.single_observation_space)

        # One RNG path: everything random below comes from this Generator.
        self.rng = np.random.default_rng(config.seed)
        torch.manual_seed(int(self.rng.integers(0, 2**63 - 1)))
        self.reset_seed = int(self.rng.integers(0, 2**31 - 1))

        self.spec = network_spec_for(config.network, shape, self.num_actions)
        self.model = build_network(self.spec)
        self.target = build_network(self.spec)
        self.target.load_state_dict(self.model.state_dict())
        self.target.requires_grad_(False)
        self.optimizer = make_optimizer(config, self.model.parameters())
        self.loss_fn = loss_fn(config)
        self.obs_is_dict = isinstance(shape, Mapping)
        self.partner: PartnerRule | None = None
        stored: ObsShape = shape
        if config.seek_target == "composed":
            if isinstance(shape, Mapping):
                raise DaacInputError(
                    f"{config.env_id} has dict observations",
                    field="seek_target",
                    expected="'greedy' (composed targets read a scan-only Avoidance env)",
                )
            self.partner = PartnerRule(config.partner_k_d, config.partner_c_t, config.partner_d_g)
            stored = stored_shape(shape, self.num_actions)
        self.buffer = ReplayBuffer(config.buffer_size, stored, gamma=config.gamma)
        self.nstep = NStepAccumulator(config.n_step, config.gamma, self.num_envs, stored)

        # Counters (all saved in the training state).
        self.env_steps = 0
        self.vector_steps = 0
        self.episodes = 0
        self.updates = 0
        self.update_credit = 0  # env steps collected since the last update round
        self.update_rows = 0
        self.loss_sum = 0.0
        self.q_sum = 0.0
        self.since_log = 0
        self.wall_before = 0.0  # wall time of earlier sessions
        self.ep_return = np.zeros(self.num_envs, dtype=np.float64)
        self.ep_length = np.zeros(self.num_envs, dtype=np.int64)
        self.recent: deque[float] = deque(maxlen=100)
        self.recent_outcomes: deque[str] = deque(maxlen=100)
        self.action_log = S.ActionLog(self.num_envs, self.num_actions)
        self.next_checkpoint = config.checkpoint_every_updates or 0

        self.obs: Any = None
        self.seeker: WaypointSeeker | None = None
        self.pose = np.zeros((self.num_envs, 3))
        if config.seek_prob > 0:
            table = action_table(self.envs, self.num_actions)
            self.seeker = load_seeker(
                config.seek_weights, table, config.seek_extent, config.seek_reach
            )
            goal_actions = self.seeker.net.num_actions
            if self.partner is not None and goal_actions != self.num_actions:
                raise DaacInputError(
                    f"the Goal network '{config.seek_weights}' has {goal_actions} actions,"
                    f" the env {self.num_actions}",
                    field="seek_target",
                    expected="'greedy', or an env whose actions are the Goal network's",
                )
        self.session_start = time.perf_counter()
        self.update_time = 0.0
        self.env_time = 0.0
        self.last_rates = (0.0, 0.0)  # (updates/s, env steps/s) of the last log interval

        if resume:
            self._resume()
        else:
            self.obs, infos = self.envs.reset(seed=self.reset_seed)
            self._start_seeker(infos)
            self._write_config_json(resumes=[])
        self._rate_mark = (time.perf_counter(), self.updates, self.env_steps)
        self.log = RunLog(self.run_dir, purge_step=self.env_steps if resume else None)

    # -- setup ------------------------------------------------------------------------
    def _start_seeker(self, infos: Mapping[str, Any]) -> None:
        """New waypoints for fresh episodes (waypoint-seeking exploration only)."""
        if self.seeker is not None:
            self.pose = poses(infos, self.num_envs, self.config.env_id)
            self.seeker.reset(self.num_envs, self.rng)

    # -- learning ---------------------------------------------------------------------
    def select_actions(self, epsilon: float) -> np.ndarray:
        """Epsilon-greedy over the N sub-envs, with waypoint seeking if ``seek_prob`` > 0
        (composed actions on the seeking steps with ``seek_target: composed``).

        RNG draws do not depend on the network.
        """
        explore = self.rng.random(self.num_envs) < epsilon
        random_actions = self.rng.integers(0, self.num_actions, size=self.num_envs)
        if self.seeker is not None and self.partner is not None:
            seek = self.rng.random(self.num_envs) < self.config.seek_prob
            if explore.all():
                return random_actions
            return np.where(explore, random_actions, self._partner_actions(seek))
        if self.seeker is not None:
            seek = self.rng.random(self.num_envs) < self.config.seek_prob
            random_actions = np.where(
                explore | ~seek, random_actions, self.seeker.actions(self.pose)
            )
            explore = explore | seek
        if explore.all():
            return random_actions
        with torch.inference_mode():
            greedy = self.model(to_torch(self.obs)).argmax(dim=1).numpy()
        return np.where(explore, random_actions, greedy)

    def _partner_actions(self, seek: np.ndarray) -> np.ndarray:
        """DAAC's action where ``seek``, the greedy Avoidance action elsewhere."""
        assert self.seeker is not None and self.partner is not None
        return behaviour_actions(self.partner, self.seeker, self.model, self.obs, self.pose, seek)

    def _stored_obs(self, obs: Any, known: np.ndarray | None) -> Any:
        """``obs`` as the replay holds it (:func:`daac.agents.partner.replay_obs` for
        ``seek_target: composed``, else as is)."""
        if self.partner is None:
            return obs
        assert self.seeker is not None
        return replay_obs(self.seeker, self.pose, obs, known, self.num_actions)

    def _store(self, transitions: Batch) -> None:
        """Append what the n-step accumulator released to the replay."""
        if len(transitions.actions):
            t = transitions
            self.buffer.add_batch(t.obs, t.actions, t.rewards, t.next_obs, t.terminated, t.discount)

    def td_update(self, batch: Batch) -> tuple[float, float]:
        """One gradient step (:func:`~daac.agents.dqn_update.td_step`), then the target
        refresh every ``target_update_period`` updates. Returns (loss, mean Q of the batch)."""
        cfg = self.config
        out = td_step(
            batch, self.model, self.target, self.optimizer, self.loss_fn, cfg, self.partner
        )
        self.updates += 1
        if not finite_loss(out[0]):  # a float already: no extra work per update
            raise diverged(f"the loss is {out[0]}", self.updates, cfg.learning_rate, self.run_dir)
        if self.updates % cfg.target_update_period == 0:
            sync_target(self.target, self.model, cfg.tau)
        return out

    def save_state(self) -> None:
        """The training-state checkpoint (:meth:`ResumableRun.save_state`), never of weights
        that are not finite (a finite loss can still end in a step that made them so)."""
        if not finite_weights(self.model):
            raise diverged(
                "the network's weights are not finite",
                self.updates,
                self.config.learning_rate,
                self.run_dir,
            )
        super().save_state()

    # -- logging ----------------------------------------------------------------------
    def log_episode(self, i: int, infos: Mapping[str, Any], epsilon: float) -> None:
        """Count sub-env ``i``'s finished episode and log its row."""
        assert self.log is not None
        self.episodes += 1
        ret, length = float(self.ep_return[i]), int(self.ep_length[i])
        outcome = final_outcome(infos, i)
        self.recent.append(ret)
        self.recent_outcomes.append(outcome)
        log = self.log
        log.record("episode/index", self.episodes, exclude="tensorboard")
        log.record("episode/env_steps", self.env_steps, exclude="tensorboard")
        log.record("episode/return", ret)
        log.record("episode/length", length)
        log.record("episode/epsilon", epsilon)
        log.record("episode/wall_time", self.wall_time(), exclude="tensorboard")
        log.record("episode/outcome", outcome, exclude="tensorboard")
        if outcome:
            log.record("episode/success", outcome == "success", exclude="csv")
        log.dump(self.env_steps)

    def log_updates(self) -> None:
        """Mean loss / Q since the last row, and the speed: one updates.csv row."""
        assert self.log is not None
        now, u0, s0 = time.perf_counter(), *self._rate_mark[1:]
        dt = max(now - self._rate_mark[0], 1e-9)
        ups, sps = (self.updates - u0) / dt, (self.env_steps - s0) / dt
        self._rate_mark = (now, self.updates, self.env_steps)
        log = self.log
        log.record("train/updates", self.updates, exclude="tensorboard")
        log.record("train/loss", self.loss_sum / self.since_log)
        log.record("train/mean_q", self.q_sum / self.since_log)
        log.record("perf/updates_per_s", ups)
        log.record("perf/env_steps_per_s", sps)
        log.dump(self.env_steps)
        self.update_rows += 1
        self.loss_sum = self.q_sum = 0.0
        self.since_log = 0
        self.last_rates = (ups, sps)

    # -- the loop ---------------------------------------------------------------------
    def run(
        self, callback: Callable[[TrainProgress], None] | None, max_updates: int | None
    ) -> TrainResult:
        cfg = self.config
        stopped_by = "episodes"
        survive = cfg.env_id == "daac/ObstacleAvoidance-v0"  # success = survived the cap
        with ProgressBar(
            cfg.total_episodes, self.episodes, self.progress_enabled, survive=survive
        ) as bar:
            while True:
                if self.episodes >= cfg.total_episodes:
                    stopped_by = "episodes"
                    break
                if cfg.max_env_steps is not None and self.env_steps >= cfg.max_env_steps:
                    stopped_by = "max_env_steps"
                    break
                if max_updates is not None and self.updates >= max_updates:
                    stopped_by = "max_updates"
                    break
                checkpointed = self.step()
                epsilon = cfg.epsilon(self.episodes, self.env_steps)
                bar.show(self.episodes, self.recent, self.recent_outcomes, epsilon, self.last_rates)
                if callback is not None:
                    callback(
                        TrainProgress(
                            episodes=self.episodes,
                            env_steps=self.env_steps,
                            updates=self.updates,
                            epsilon=epsilon,
                            checkpointed=checkpointed,
                        )
                    )
            bar.done(self.episodes)
        return self.finish(stopped_by)

    def step(self) -> bool:
        """One vector step, its episode bookkeeping and the updates it pays for.

        Returns True when a training-state checkpoint was written.
        """
        cfg = self.config
        # 1. act: epsilon-greedy, then one step of every sub-env
        epsilon = cfg.epsilon(self.episodes, self.env_steps)
        actions = self.select_actions(epsilon)
        t0 = time.perf_counter()
        next_obs, rewards, terminated, truncated, infos = self.envs.step(actions)
        self.env_time += time.perf_counter() - t0
        terminated = np.asarray(terminated, dtype=bool)
        truncated = np.asarray(truncated, dtype=bool)
        done = terminated | truncated

        # 2. store (s, a, r, s') with the true successor s' of finished episodes
        true_next = real_next_obs(next_obs, infos, done)
        # the targets read s' only: s's goal fields are left empty (NO_GOAL)
        before = self._stored_obs(self.obs, None)
        if self.seeker is not None:
            self.pose = poses(infos, self.num_envs, self.config.env_id)
            self.seeker.update(self.pose, done, self.rng)
        # self.pose is now the next episode's start where one ended, so a final s' gets
        # NO_GOAL: a truncated row bootstraps greedily (terminated rows do not bootstrap)
        after = self._stored_obs(true_next, ~done)
        self._store(self.nstep.push(before, actions, rewards, after, terminated, truncated))
        self.action_log.append(actions)
        self.obs = next_obs
        self.vector_steps += 1
        self.env_steps += self.num_envs

        # 3. episode bookkeeping
        self.ep_return += np.asarray(rewards, dtype=np.float64)
        self.ep_length += 1
        for i in np.flatnonzero(done):
            if self.episodes < cfg.total_episodes:
                self.log_episode(int(i), infos, epsilon)
            self.ep_return[i] = 0.0
            self.ep_length[i] = 0

        # 4. learn: train_freq env steps buy gradient_steps updates on replayed minibatches
        if self.env_steps >= cfg.learning_starts and len(self.buffer) >= cfg.batch_size:
            self.update_credit += self.num_envs
            t0 = time.perf_counter()
            while self.update_credit >= cfg.train_freq:
                self.update_credit -= cfg.train_freq
                for _ in range(cfg.gradient_steps):
                    loss, mean_q = self.td_update(self.buffer.sample(cfg.batch_size, self.rng))
                    self.loss_sum += loss
                    self.q_sum += mean_q
                    self.since_log += 1
                    if self.updates % cfg.log_every_updates == 0:
                        self.log_updates()
            self.update_time += time.perf_counter() - t0

        # 5. checkpoint the training state for resume
        if cfg.checkpoint_every_updates and self.updates >= self.next_checkpoint:
            while self.next_checkpoint <= self.updates:
                self.next_checkpoint += cfg.checkpoint_every_updates
            self.save_state()
            return True
        return False

    def finish(self, stopped_by: str) -> TrainResult:
        """Final state checkpoint, then model/ and result.json (:mod:`daac.agents.run_output`);
        weights that are not finite stop it first (:mod:`daac.agents.divergence`)."""
        if self.since_log:
            self.log_updates()
        self.save_state()
        wall = self.wall_time()
        mean100 = float(np.mean(self.recent)) if self.recent else float("nan")
        result = TrainResult(
            run_dir=self.run_dir,
            model_dir=self.run_dir / MODEL_DIR,
            episodes=self.episodes,
            env_steps=self.env_steps,
            updates=self.updates,
            wall_time=wall,
            updates_per_s=self.updates / wall if wall > 0 else 0.0,
            env_steps_per_s=self.env_steps / wall if wall > 0 else 0.0,
            update_time=self.update_time,
            env_time=self.env_time,
            mean_return_last100=mean100,
            stopped_by=stopped_by,
        )
        write_outputs(result, self.model, self.envs, self.num_actions, self.config)
        return result

    def close(self) -> None:
        if self.log is not None:
            self.log.close()
        self.envs.close()


def train(
    config: DQNConfig,
    run_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    callback: Callable[[TrainProgress], None] | None = None,
    max_updates: int | None = None,
) -> TrainResult:
    """Train a dueling DQN per ``config``, logging and checkpointing into ``run_dir``.

    Args:
        config: the run's hyper-parameters (see :class:`DQNConfig`, ``PRESETS``).
        run_dir: output directory; must not hold another run unless ``resume``.
        resume: continue the run in ``run_dir`` from its last training-state
            checkpoint (only fields in ``RESUMABLE_CHANGES`` may differ).
        progress: show a rich progress bar.
        callback: called with a :class:`TrainProgress` after every vector step;
            an exception raised there stops the run without a final save (as a
            kill would).
        max_updates: stop cleanly (final state and model saved) at this many updates.

    Returns:
        The run's :class:`TrainResult`; the final model is in ``run_dir/model``.
    """
    threads = torch.get_num_threads()
    try:
        trainer = _Trainer(config, Path(run_dir), resume, progress)
    except BaseException:
        torch.set_num_threads(threads)
        raise
    try:
        return trainer.run(callback, max_updates)
    finally:
        trainer.close()
        torch.set_num_threads(threads)


__all__ = [
    "EPISODE_FIELDS",
    "UPDATE_FIELDS",
    "TrainProgress",
    "TrainResult",
    "make_vector_env",
    "network_spec_for",
    "read_episodes_csv",
    "real_next_obs",
    "td_targets",
    "train",
]
