"""Configuration of the fast trainer (``daac.agents.pqn``) and its presets.

The fast trainer is Q(lambda) over many vectorised envs without replay, in the style of
PQN (Gallici et al. 2024, "Simplifying Deep Temporal Difference Learning"): collect
``rollout_steps`` steps of ``num_envs`` envs with epsilon-greedy actions, compute
lambda-returns from the Q-values the actor already computed, take ``epochs`` passes of
``minibatches`` large-batch updates over the rollout, repeat. It stops at quality: every
``eval_every`` env steps a greedy evaluation on fresh episodes is checked against the bar.

The networks are the paper's (Figs. 1, 2; ``daac.agents.networks``), unchanged: PQN adds
LayerNorm to make learning without a target network stable; here the bootstrap values
come from the network as it was when the rollout was collected (a target refreshed once
per rollout), which needs no new layers, so the shipped checkpoint format and every
consumer of it stay as they are. Paper constants keep their Table 2 values (gamma 0.99,
Adam, epsilon 1.0 -> its floor, 250 / 500 steps per episode); the rest is open, chosen
for wall time to the issue-3 bars (docs/TRAINING.md, "Fast presets").
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field
from pydantic_core import PydanticCustomError

from daac.agents.config_errors import Seed, config_error, invalid
from daac.agents.network_fit import kind_misfit, seek_misfit
from daac.agents.pretrained import SHIPPED
from daac.errors import reject_unknown_keys
from daac.sim import constants as C

GOAL_ENV_ID = "daac/GoalReaching-v0"
AVOID_ENV_ID = "daac/ObstacleAvoidance-v0"


class QualityBar(BaseModel):
    """When greedy evaluation episodes count as good enough to stop (None = not checked)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    min_success: float | None = None
    """Fraction of episodes that must end in success (goal: reaching it)."""
    max_collision: float | None = None
    """Largest fraction of episodes that may end in a collision (avoid)."""
    min_speed: float | None = None
    """Smallest mean linear speed over the episodes, m/s (avoid)."""
    max_path_ratio: float | None = None
    """Largest summed path length / summed start-goal distance of the successful episodes
    (goal; the issue-3 bar's ratio)."""


class PQNConfig(BaseModel):
    """Everything one fast-trainer run needs. Units in each field's comment."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    trainer: Literal["pqn"] = "pqn"
    """Tells the run folders of this trainer from DQN ones."""
    env_id: str = GOAL_ENV_ID
    env_kwargs: dict[str, Any] = Field(default_factory=dict)
    max_episode_steps: int | None = Field(default=C.GOAL_MAX_STEPS, ge=1)
    """Decision steps before truncation (Table 2: 250 goal / 500 avoid)."""
    num_envs: int = Field(default=128, ge=1)
    """Envs stepped together; one rollout holds num_envs x rollout_steps transitions."""
    rollout_steps: int = Field(default=16, ge=1)
    epochs: int = Field(default=2, ge=1)
    """Passes over each rollout."""
    minibatches: int = Field(default=4, ge=1)
    """Updates per pass; batch = num_envs x rollout_steps / minibatches."""
    max_env_steps: int = Field(default=2_000_000, ge=1)
    """Budget if the bar is not met first."""
    learning_rate: float = Field(default=3e-4, gt=0)
    """Adam step size (Adam: Table 2; the value is open)."""
    gamma: float = Field(default=0.99, ge=0, le=1)
    """Discount (Table 2: 0.99)."""
    lam: float = Field(default=0.65, ge=0, le=1)
    """lambda of the lambda-returns (PQN's default 0.65)."""
    loss: Literal["huber", "mse"] = "huber"
    max_grad_norm: float | None = Field(default=10.0, gt=0)
    epsilon_start: float = Field(default=1.0, ge=0, le=1)
    """Table 2: 1.0."""
    epsilon_end: float = Field(default=0.05, ge=0, le=1)
    """Floor of the exploration rate (Table 2: 0.01; PQN's 0.05 keeps rollouts diverse)."""
    exploration_steps: int = Field(default=200_000, ge=0)
    """Env steps over which epsilon falls linearly to epsilon_end."""
    network: dict[str, Any] = Field(default_factory=lambda: {"kind": "goal"})
    """Network spec for ``build_network`` minus what the env fixes."""
    seek_prob: float = Field(default=0.0, ge=0, le=1)
    """Share of the non-random steps where a Goal network heading for random waypoints
    picks the action (``daac.agents.seeker``; the DQN trainer's field of the same name;
    not in the paper). 0 = plain epsilon-greedy."""
    seek_weights: str = "goal"
    """Shipped Goal network the waypoint seeker drives with (``seek_prob`` > 0)."""
    seek_extent: float = Field(default=3.0, gt=0)
    """Waypoints are uniform in [-seek_extent, seek_extent]^2 metres around the room centre."""
    seek_reach: float = Field(default=0.5, gt=0)
    """A robot within this many metres of its waypoint gets the next one."""
    seek_trace: Literal["cut", "peng"] = "cut"
    """What a seeker's step does to the lambda-return of the step before it. ``cut``
    (Watkins's Q(lambda) at those steps): the return stops there and bootstraps on
    ``max_a Q``, so what is learned is the greedy Avoidance skill's value, as in the DQN
    trainer's targets; ``peng``: Peng's Q(lambda) runs on through them, as through
    epsilon-random steps, and the seeker's returns leak into the values. Open; ``cut``
    because the seeker is another policy, not exploration noise around this one."""
    seed: Seed = 0
    """Seeds the one numpy Generator behind everything (torch, envs, epsilon, minibatches);
    the seeker's waypoints of each fresh-episode batch come from ``default_rng([reset_seed,
    1])``, ``reset_seed`` drawn from it, so a resume redraws them."""
    torch_threads: int = Field(default=1, ge=1)
    update_dtype: Literal["float32", "bfloat16"] = "float32"
    """Precision of an update's forward pass and loss (``torch.autocast`` on the CPU);
    weights, gradients and Adam stay float32. bfloat16 made a pqn_avoid_ln update ~1.5x
    cheaper per CPU second here (benchmarks/pqn_update_speed.py); float32 is the default
    because two bf16 runs stopped after 0.3M and 1.3M env steps (float32: 0.4-0.7M), too
    few to tell noise from instability (docs/PERFORMANCE.md)."""
    eval_every: int = Field(default=50_000, ge=1)
    """Env steps between greedy evaluations against ``bar``."""
    eval_episodes: int = Field(default=256, ge=1)
    """Fresh episodes per evaluation (seeds apart from training's)."""
    bar: QualityBar = QualityBar()
    """Stop when an evaluation meets this; an empty bar never stops early."""
    checkpoint_every: int = Field(default=64, ge=1)
    """Rollouts between training-state checkpoints; the envs start fresh episodes there,
    so it must span at least two of the longest episodes."""

    @pydantic.model_validator(mode="after")
    def _batch_fits(self) -> PQNConfig:
        if (self.num_envs * self.rollout_steps) % self.minibatches:
            raise ValueError("num_envs x rollout_steps must divide into minibatches")
        if self.checkpoint_every * self.rollout_steps < 2 * (self.max_episode_steps or 0):
            raise ValueError(
                "checkpoint_every x rollout_steps must be >= 2 x max_episode_steps"
                " (episodes restart at each checkpoint)"
            )
        seek = seek_misfit(self.env_id, self.seek_prob)
        if seek is not None:
            raise invalid("seek_prob", self.seek_prob, seek)
        goals = [name for name, kind in SHIPPED.items() if kind == "goal"]
        if self.seek_weights not in goals:
            problem = f"invalid value {self.seek_weights!r}"
            expected = "a shipped Goal network: " + " | ".join(goals)
            ctx = {"problem": problem, "field": "seek_weights", "expected": expected}
            raise PydanticCustomError("daac", "{problem}", ctx)
        misfit = kind_misfit(self.env_id, self.network)
        if misfit is not None:
            problem = f"invalid value {self.network.get('kind')!r}"
            ctx = {"problem": problem, "field": "network.kind", "expected": misfit}
            raise PydanticCustomError("daac", "{problem}", ctx)
        return self

    def epsilon(self, env_steps: int) -> float:
        """Linear decay from epsilon_start to epsilon_end over ``exploration_steps``."""
        if self.exploration_steps <= 0:
            return float(self.epsilon_end)
        frac = min(env_steps / self.exploration_steps, 1.0)
        return float(self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; ``pqn_config_from_dict(c.to_dict()) == c``."""
        return self.model_dump(mode="json")


FIELD_NAMES: tuple[str, ...] = tuple(PQNConfig.model_fields)


def pqn_config_from_dict(
    data: Mapping[str, Any], *, base: PQNConfig | str | None = None, file: str | Path | None = None
) -> PQNConfig:
    """A config from a (partial) dict laid over ``base`` (a config or preset name).

    Raises:
        DaacInputError: unknown key (did-you-mean), wrong type or out-of-range value.
    """
    if isinstance(base, str):
        base = PQN_PRESETS[base]
    base = base or PQNConfig()
    reject_unknown_keys(data, FIELD_NAMES, file=file)
    merged = {**base.model_dump(), **dict(data)}
    try:
        return PQNConfig.model_validate(merged)
    except pydantic.ValidationError as exc:  # in the DQN config's words (config_errors)
        err = config_error(exc.errors(include_url=False)[0], PQNConfig)
        raise (err.in_file(file) if file is not None else err) from None


# -- presets ------------------------------------------------------------------------------

PQN_GOAL = PQNConfig(
    env_id=GOAL_ENV_ID,
    max_episode_steps=C.GOAL_MAX_STEPS,  # Table 2: 250
    num_envs=64,
    rollout_steps=16,
    epochs=2,
    minibatches=2,  # batch 512: the 2-64-64 Goal net is cheap per sample
    learning_rate=1e-3,
    exploration_steps=60_000,
    max_env_steps=600_000,
    network={"kind": "goal"},  # Fig. 1 as in paper_goal
    eval_every=40_000,
    eval_episodes=256,
    # issue-3 bar (>= 99%, path <= 1.25 x straight, over 1,000 episodes) with a margin
    bar=QualityBar(min_success=0.995, max_path_ratio=1.2),
)
"""Fast Goal network: Fig. 1's net, 64 envs, Q(lambda) without replay, stopped at quality."""

PQN_AVOID = PQNConfig(
    env_id=AVOID_ENV_ID,
    max_episode_steps=C.AVOID_MAX_STEPS,  # Table 2: 500
    num_envs=128,
    rollout_steps=16,
    epochs=2,
    minibatches=4,  # batch 512
    learning_rate=5e-4,
    exploration_steps=150_000,
    max_env_steps=3_000_000,
    network={"kind": "avoid", "value": [128], "advantage": [128]},  # = fast_avoid's streams
    eval_every=100_000,
    eval_episodes=128,
    # issue-3 bar (<= 10% crashes over 500-step episodes, >= 0.25 m/s) with a margin
    bar=QualityBar(max_collision=0.06, min_speed=0.26),
)
"""Fast Avoidance network: Fig. 2's conv trunk with fast_avoid's 128-wide streams."""

PQN_GOAL_SPIN = PQN_GOAL.model_copy(update={"env_kwargs": {"action_set": "spin-stop"}})
"""pqn_goal on the ``spin-stop`` action set (Table 1 + stop + rotate in place,
``daac.sim.action_sets``): the Goal network of the ``spin`` setup."""

PQN_AVOID_LN = PQN_AVOID.model_copy(
    update={"network": {**PQN_AVOID.network, "layer_norm": True}}  # daac.agents.layernorm
)
"""pqn_avoid with a LayerNorm before every ReLU of the Avoidance network (PQN's fix for
learning without a target network; Gallici et al. 2024). The layers keep Fig. 2's trunk
and fast_avoid's streams; the norms are the one addition (docs/TRAINING.md says why).
Without them pqn_avoid's greedy crash rate swung between 27% and 50% and never met the
bar in 500k env steps; with them seeds 0-2 did at 400-500k."""

PQN_AVOID_SPIN = PQN_AVOID_LN.model_copy(
    update={
        "env_kwargs": {
            "action_set": "spin-stop",  # Table 1 + stop + rotate in place
            "scenario": "cluttered-dense",  # the seek recipe's rooms (fast_avoid_seek)
            "lidar_range": C.D_L,  # the 2 m scan eq. (18) feeds it when composed
        },
        "max_env_steps": 500_000,  # one free core: ~5 min; fast_avoid_seek's budget
    }
)
"""pqn_avoid_ln on the ``spin-stop`` action set, in the ``fast_avoid_seek`` recipe's
cluttered-dense rooms with its 2 m lidar; eq. (12) as written. The bar (<= 6% crashes,
>= 0.26 m/s) asks for driving, not only surviving."""

PQN_AVOID_SPIN_MOVE = PQN_AVOID_SPIN.model_copy(
    update={"env_kwargs": {**PQN_AVOID_SPIN.env_kwargs, "motion_weight": 2.0}}
)
"""pqn_avoid_spin with eq. (12)'s motion term weighted 2 (``TaskConfig.motion_weight``):
under eq. (12) stop is only c_t + (1 - gamma) V below the best action, so the skill learns
to wait; doubling the pay for v cos(w) dt widens that gap (docs/TRAINING.md)."""

PQN_AVOID_SEEK = PQN_AVOID_LN.model_copy(
    update={
        "env_kwargs": {
            "scenario": "cluttered-dense",  # fast_avoid_seek's rooms
            "lidar_range": C.D_L,  # the 2 m scan eq. (18) feeds it when composed
        },
        "seek_prob": 0.6,  # fast_avoid_seek's share of waypoint-seeking steps
        "max_env_steps": 2_000_000,
    }
)
"""fast_avoid_seek's recipe (Table 1, cluttered-dense rooms, 2 m lidar, 60% of the steps
driven by the Goal network towards random waypoints) on the fast trainer with
pqn_avoid_ln's network, the seeker's steps cutting the lambda-returns (``seek_trace``).
Session 9: three of six seeds pass the member test, faster than the DQN ones, but two of
them lose little value until an obstacle is within ~0.35 m, and their ensemble's values
sit ~3 higher; composed by eqs. (14)-(17) it crashes far more than the DQN
``avoid-seek`` ensemble (docs/TRAINING.md, "Session 9"; shipped as setup ``pqn-seek``)."""

PQN_PRESETS: dict[str, PQNConfig] = {
    "pqn_goal": PQN_GOAL,
    "pqn_avoid": PQN_AVOID,
    "pqn_goal_spin": PQN_GOAL_SPIN,
    "pqn_avoid_ln": PQN_AVOID_LN,
    "pqn_avoid_seek": PQN_AVOID_SEEK,
    "pqn_avoid_spin": PQN_AVOID_SPIN,
    "pqn_avoid_spin_move": PQN_AVOID_SPIN_MOVE,
}
