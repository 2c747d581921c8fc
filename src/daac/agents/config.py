"""DQN training configuration: one frozen pydantic dataclass, Table 2 presets, dict I/O.

Table 2 of the paper fixes: Adam, learning rate 1e-5, replay 10000 (goal) /
30000 (avoid), gamma 0.99, epsilon 1.0 -> 0.01, 250 / 500 steps per episode,
6000 / 3000 training episodes. It leaves open (our choices, see each field):
the epsilon schedule, batch size, warm-up, update frequency, target-network
update, loss form beyond eq. (6), gradient clipping and the number of
parallel environments.

Validation is pydantic's (strict types: ``"8"`` is not a number, ``True`` not
an integer; range constraints in the annotations); every failure, whether from
``DQNConfig(...)``, ``dataclasses.replace`` or :func:`config_from_dict`, is one
:class:`~daac.errors.DaacInputError` naming the field and what was expected
(:mod:`daac.agents.config_errors`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, model_validator
from pydantic.dataclasses import dataclass

from daac.agents.config_errors import Seed, daac_errors, invalid
from daac.agents.network_fit import kind_misfit, seek_misfit
from daac.agents.pretrained import SHIPPED
from daac.envs import AVOID_ENV_ID, GOAL_ENV_ID, NAV_ENV_ID
from daac.errors import DaacInputError, reject_unknown_keys, unknown_choice
from daac.sim import constants as C

LossKind = Literal["huber", "mse"]
EpsilonSchedule = Literal["linear", "exponential"]
OptimizerImpl = Literal["fused", "foreach", "for-loop"]
SeekTarget = Literal["greedy", "composed"]
Vectorization = Literal["auto", "vector_entry_point", "sync"]

Count = Annotated[int, Field(ge=1)]
NonNegative = Annotated[int, Field(ge=0)]
Fraction = Annotated[float, Field(ge=0, le=1)]
Positive = Annotated[float, Field(gt=0)]


# eqs. (15)-(16) inside the training targets of ``seek_target: composed``: the ``seek``
# setup's constants (daac.eval.setups SEEK_K_D, SEEK_C_T, SEEK_D_G; tests check). Not the
# c_T and D_g the trained `partner` setup runs with (daac.eval.setups.PARTNER_C_T, 3, and
# PARTNER_D_G, 0.5 m: both chosen after training, on validation episodes).
TRAIN_K_D: float = 1.0
TRAIN_C_T: float = 5.0
TRAIN_D_G: float = 1.0  # metres
# The c_T and D_g the `partner` setup deployed in session 13 (daac.eval.setups PARTNER_C_T
# and PARTNER_D_G then), for session 13's partner that trains with them: the composed robot
# in its targets is then the deployed one (docs/TRAINING.md "Session 13").
DEPLOYED_C_T: float = 3.0
DEPLOYED_D_G: float = 0.5  # metres
# Session 13's third look: the composed robot of the targets more cautious than seek's
# (c_T 5), since training it at the deployed c_T 3 lost (docs/TRAINING.md "Session 13").
CAUTIOUS_C_T: float = 7.0
# Session 15: the berth a skill's training asks for. A beam closer than the robot radius
# plus this ends the episode as a crash: the 3-5 cm near misses issue 9 saw in scenario
# runs count as crashes in training, not only touching (docs/TRAINING.md "Session 15").
BERTH_MARGIN: float = 0.05  # metres
# Session 17: twice that berth, the same question asked further out (docs/TRAINING.md
# "Session 17").
WIDE_BERTH_MARGIN: float = 0.10  # metres
# Session 22: the lidar a skill learns on, longer than eq. (18)'s d_l = 2 m, so the end of
# a pocket or an aisle corner 2-3 m ahead is in view (docs/TRAINING.md "Session 22, rule 2").
LONG_D_L: float = 3.0  # metres
PARTNER_DEFAULTS = {
    "partner_k_d": TRAIN_K_D,
    "partner_c_t": TRAIN_C_T,
    "partner_d_g": TRAIN_D_G,
}


@daac_errors
@dataclass(frozen=True, config=ConfigDict(strict=True, extra="forbid"))
class DQNConfig:
    """Everything one DQN training run needs; the defaults are the paper's Goal network.

    Units are in each field's comment; "Table 2" marks values taken from the
    paper, "open" marks choices the paper leaves to the implementer.
    """

    # -- environment ------------------------------------------------------------------
    env_id: str = GOAL_ENV_ID
    """Gymnasium id; ``daac/*`` ids are registered by importing ``daac.envs``."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Extra keyword arguments for the environment constructor."""
    num_envs: Count = 1
    """Parallel sub-environments (open; the paper trains one Gazebo robot)."""
    vectorization: Vectorization = "auto"
    """'auto': the id's vector entry point if it autoresets SAME_STEP, else a SyncVectorEnv;
    'vector_entry_point' / 'sync' force one."""
    total_episodes: Count = 6000
    """Training episodes, summed over all sub-envs (Table 2: 6000 goal / 3000 avoid)."""
    max_episode_steps: Count | None = C.GOAL_MAX_STEPS
    """Decision steps (0.2 s each) before truncation (Table 2: 250 goal / 500 avoid);
    passed to the env as ``max_episode_steps``; None keeps the env's own limit."""
    max_env_steps: Count | None = None
    """Optional extra stop after this many env steps in total (not in the paper)."""

    # -- Q-learning (sec. 2.2) ------------------------------------------------------
    learning_rate: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 1e-5
    """Adam step size (Table 2: 1e-5)."""
    buffer_size: int = 10000
    """Replay capacity in transitions (Table 2 'experience memory': 10000 goal / 30000 avoid)."""
    gamma: Fraction = 0.99
    """Discount factor (Table 2: 0.99), eq. (7)."""
    n_step: Count = 1
    """Bootstrap after n steps: target = sum_{k<n} gamma^k r_{t+k} + gamma^n (1-d) max_a
    Q_target(s_{t+n}, a); 1 is eq. (7) as written (open; not in the paper)."""
    batch_size: Count = 64
    """Minibatch size |M| of eq. (6) (open)."""
    learning_starts: NonNegative = 1000
    """Env steps (all sub-envs) collected before the first update (open)."""
    train_freq: Count = 1
    """Env steps (summed over the vector) per round of updates (open)."""
    gradient_steps: Count = 1
    """Gradient updates per round (open)."""
    target_update_period: Count = 1000
    """Updates between target-network refreshes, eq. (7) theta_target (open)."""
    tau: Annotated[float, Field(gt=0, le=1)] = 1.0
    """Target refresh weight: 1.0 copies (hard update), < 1 is Polyak averaging (open)."""
    loss: LossKind = "mse"
    """TD loss: 'mse' is eq. (6) as written; 'huber' is the usual robust variant."""
    double_dqn: bool = False
    """Double-DQN targets; off by default: the paper uses plain dueling DQN, eq. (7)."""
    max_grad_norm: Positive | None = None
    """Clip the gradient's global L2 norm to this; None = no clipping (eq. 6 has none)."""
    optimizer_impl: OptimizerImpl = "fused"
    """Adam kernel: 'fused' measured fastest on 2 CPU cores (~+25% vs 'for-loop')."""

    # -- exploration (sec. 4.1, epsilon-greedy) --------------------------------------
    epsilon_start: Fraction = 1.0
    """Initial exploration rate (Table 2: 1.0)."""
    epsilon_end: Fraction = 0.01
    """Minimum exploration rate (Table 2: 0.01)."""
    epsilon_schedule: EpsilonSchedule = "linear"
    """Decay shape over finished episodes (open): 'linear' or 'exponential'."""
    exploration_fraction: Fraction = 0.25
    """Fraction of ``total_episodes`` over which epsilon falls to ``epsilon_end``
    (open; 0.25 x 6000 = 1500 goal episodes, where Fig. 6 levels off)."""
    exploration_steps: NonNegative | None = None
    """If set, epsilon decays over this many env steps (all sub-envs) instead of episodes:
    steadier when early episodes are short (the Avoidance robot crashes within ~65 steps)."""

    seek_prob: Fraction = 0.0
    """Share of steps where a Goal network heading for random waypoints picks the action
    instead of the greedy network (behaviour only; ``daac.agents.seeker``; not in the
    paper): the Avoidance replay then holds the head-on approaches a composed robot makes.
    Epsilon-random actions still take precedence. 0 = plain epsilon-greedy; > 0 only on
    daac/ObstacleAvoidance-v0 (``daac.agents.network_fit.seek_misfit``, the PQN config's rule)."""
    seek_weights: str = "goal"
    """Shipped Goal network the waypoint seeker drives with (``seek_prob`` > 0)."""
    seek_extent: Positive = 3.0
    """Waypoints are uniform in [-seek_extent, seek_extent]^2 metres around the room centre."""
    seek_reach: Positive = 0.5
    """A robot within this many metres of its waypoint gets the next one."""
    seek_target: SeekTarget = "greedy"
    """What the TD target bootstraps on (not in the paper): 'greedy' is eq. (7)'s
    max_a Q_o(s', a), the skill's own value; 'composed' is the action DAAC would take in
    s' with the seeker's Goal network and the ``partner_*`` constants, so the values are
    the composed robot's (``daac.agents.partner``). 'composed' also makes the seeking
    steps composed actions instead of the Goal network's. Needs ``seek_prob`` > 0."""
    partner_k_d: Annotated[float, Field(gt=0, allow_inf_nan=False)] = TRAIN_K_D
    """k_D of eq. (16) for ``seek_target: composed`` (the ``seek`` setup's, SEEK_K_D)."""
    partner_c_t: Annotated[float, Field(allow_inf_nan=False)] = TRAIN_C_T
    """c_T of eq. (16) for ``seek_target: composed`` (the ``seek`` setup's, SEEK_C_T)."""
    partner_d_g: Annotated[float, Field(ge=0, allow_inf_nan=False)] = TRAIN_D_G
    """D_g of eq. (15), metres, for ``seek_target: composed`` (the ``seek`` setup's, SEEK_D_G)."""

    # -- network ----------------------------------------------------------------------
    network: dict[str, Any] = field(default_factory=lambda: {"kind": "goal"})
    """Network spec for ``build_network`` minus what the env fixes (num_actions, input size)."""

    # -- run control ------------------------------------------------------------------
    seed: Seed = 0
    """Seeds the single numpy Generator that drives everything (env, epsilon, replay, torch)."""
    torch_threads: Count = 1
    """``torch.set_num_threads``; 1 keeps runs bit-reproducible and leaves a core for envs."""
    log_every_updates: Count = 250
    """Updates between rows of updates.csv / TensorBoard update scalars."""
    checkpoint_every_updates: NonNegative = 10000
    """Updates between training-state checkpoints (run_dir/state) for resume; 0 = only at end."""

    @model_validator(mode="after")
    def _fit_together(self) -> DQNConfig:
        """Checks across fields (single fields are checked by their annotations)."""
        if self.buffer_size < max(self.batch_size, self.num_envs):
            raise invalid("buffer_size", self.buffer_size, ">= batch_size, num_envs")
        if self.n_step * self.num_envs > self.buffer_size:
            raise invalid(
                "n_step",
                self.n_step,
                "<= buffer_size / num_envs (an episode end releases up to n_step rows per env)",
            )
        if (
            self.epsilon_schedule == "exponential"
            and min(self.epsilon_start, self.epsilon_end) <= 0
        ):
            raise invalid(
                "epsilon_schedule", self.epsilon_schedule, "'linear' when an epsilon endpoint is 0"
            )
        if "kind" not in self.network:
            raise invalid("network", self.network, "a dict with 'kind'")
        goals = [name for name, kind in SHIPPED.items() if kind == "goal"]
        if self.seek_weights not in goals:
            raise invalid(
                "seek_weights", self.seek_weights, "a shipped Goal network: " + " | ".join(goals)
            )
        seek = seek_misfit(self.env_id, self.seek_prob)
        if seek is not None:
            raise invalid("seek_prob", self.seek_prob, seek)
        if self.seek_target == "composed" and self.seek_prob == 0:
            raise invalid("seek_target", self.seek_target, "'greedy' when seek_prob is 0")
        if self.seek_target == "greedy":
            for name, default in PARTNER_DEFAULTS.items():
                if getattr(self, name) != default:
                    raise invalid(name, getattr(self, name), "unset: seek_target is 'greedy'")
        misfit = kind_misfit(self.env_id, self.network)
        if misfit is not None:
            raise invalid("network.kind", self.network["kind"], misfit)
        return self

    def epsilon(self, episodes_done: int | float, env_steps: int | float = 0) -> float:
        """Exploration rate after ``episodes_done`` finished episodes / ``env_steps`` steps.

        Starts at ``epsilon_start`` and reaches ``epsilon_end`` after
        ``exploration_fraction * total_episodes`` episodes (or, when
        ``exploration_steps`` is set, after that many env steps), then stays there.
        """
        if self.exploration_steps is not None:
            done, horizon = float(env_steps), float(self.exploration_steps)
        else:
            done, horizon = float(episodes_done), self.exploration_fraction * self.total_episodes
        if horizon <= 0:
            return float(self.epsilon_end)
        frac = min(max(done / horizon, 0.0), 1.0)
        if frac >= 1.0:
            return float(self.epsilon_end)
        if self.epsilon_schedule == "linear":
            return float(self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start))
        if self.epsilon_start <= 0 or self.epsilon_end <= 0:
            raise ValueError("an exponential epsilon schedule needs epsilon_start, _end > 0")
        return float(self.epsilon_start * (self.epsilon_end / self.epsilon_start) ** frac)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict; ``config_from_dict(c.to_dict()) == c``."""
        return to_dict(self)


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(DQNConfig))


def to_dict(config: DQNConfig) -> dict[str, Any]:
    """The config as a plain JSON-able dict (deep copies of dict fields)."""
    return dataclasses.asdict(config)


def config_from_dict(
    data: Mapping[str, Any],
    *,
    base: DQNConfig | str | None = None,
    file: str | Path | None = None,
) -> DQNConfig:
    """A config from a (partial) dict laid over ``base`` (a config or preset name).

    Raises:
        DaacInputError: unknown key (with a did-you-mean hint), wrong type or
            out-of-range value; ``file`` is named in the message when given.
    """
    if isinstance(base, str):
        if base not in PRESETS:
            raise unknown_choice("preset", base, PRESETS, field="preset", file=file)
        base = PRESETS[base]
    base = base or DQNConfig()
    reject_unknown_keys(data, FIELD_NAMES, file=file)
    try:
        return dataclasses.replace(base, **data)
    except DaacInputError as exc:
        if file is None:
            raise
        raise DaacInputError(
            exc.problem, file=file, field=exc.field, expected=exc.expected, hint=exc.hint
        ) from exc


# -- presets ------------------------------------------------------------------------------

PAPER_GOAL = DQNConfig()
"""Table 2, Goal network. Open choices: 1 env, batch 64, 1000 warm-up steps, one
update per env step, hard target copy every 1000 updates, MSE loss (eq. 6), no
clipping, linear epsilon decay over the first 25% (1500) of the 6000 episodes."""

PAPER_AVOID = dataclasses.replace(
    PAPER_GOAL,
    env_id=AVOID_ENV_ID,
    total_episodes=3000,  # Table 2
    max_episode_steps=C.AVOID_MAX_STEPS,  # Table 2: 500
    buffer_size=30000,  # Table 2
    exploration_fraction=0.3,  # open: 900 episodes, where Fig. 7's curve stops rising fast
    network={"kind": "avoid"},
)
"""Table 2, Avoidance network; the same open choices as PAPER_GOAL except epsilon
decays over the first 30% (900) of the 3000 episodes."""

FAST_GOAL = dataclasses.replace(
    PAPER_GOAL,
    num_envs=16,  # 16 batched envs: env steps are cheap, updates are not
    learning_rate=3e-4,  # 30x the paper's: learns in far fewer updates
    train_freq=4,  # one update per 4 env steps instead of 1: 4x fewer updates per episode
    batch_size=128,  # bigger batches cost little for the small Goal net
    target_update_period=500,  # faster lr -> refresh the target more often (in updates)
    loss="huber",  # robust to the +10 reach reward at the larger lr
    max_grad_norm=10.0,  # guards against rare large TD errors at the larger lr
    total_episodes=1500,  # a quarter of the paper's: 100% greedy success by then
)
"""Quicker Goal network: same net/reward/gamma/epsilon range as Table 2; 4x fewer
updates per env step, half the episodes, 30x the learning rate. Not the paper's
hyper-parameters. A 1500-episode trial (143k env steps, 35k updates, 73 s) reached
100% success by episode ~200 with returns ~16, the level of Fig. 6."""

FAST_AVOID = dataclasses.replace(
    PAPER_AVOID,
    num_envs=16,  # 16 batched envs: env steps are cheap, the 864 -> 128 updates are not
    learning_rate=5e-4,  # 50x the paper's: learns in far fewer updates
    train_freq=4,  # one update per 4 env steps instead of 1
    batch_size=64,  # Avoidance updates dominate run time; keep the batch small
    learning_starts=2000,
    exploration_steps=60_000,  # by env steps: early episodes crash within ~65 steps
    target_update_period=500,
    loss="huber",  # robust to the -10 crash reward at the larger lr
    max_grad_norm=10.0,
    double_dqn=True,  # less over-estimation at the larger lr
    n_step=3,  # the crash penalty reaches back 3 steps per update
    network={"kind": "avoid", "value": [128], "advantage": [128]},  # streams 864 -> 128
    total_episodes=100_000,  # stopped by max_env_steps instead
    max_env_steps=500_000,
)
"""Quicker Avoidance network: same conv trunk, reward, gamma, epsilon range and replay
size as Table 2; streams of 128 instead of 256 (2x cheaper updates), 50x the learning
rate, double DQN, 3-step returns, epsilon decayed over the first 60k env steps and a
budget of 500k env steps (~125k updates)."""

FAST_AVOID_MARGIN = dataclasses.replace(
    FAST_AVOID,
    env_kwargs={"crash_range": C.C_DANGER},  # a beam under c_danger = 0.5 m is a crash
)
"""fast_avoid, but training counts a beam closer than c_danger = 0.5 m as a crash
(our reading of section 4.1's c_danger): the skill keeps a berth from obstacles,
which is what the composed navigator needs (docs/TRAINING.md)."""

FAST_AVOID_SEEK = dataclasses.replace(
    FAST_AVOID,
    # the e2e baseline's training world, seen through a lidar of eq. (18)'s d_l = 2 m
    env_kwargs={"scenario": "cluttered-dense", "lidar_range": C.D_L},
    seek_prob=0.6,  # 60% of steps: a Goal network heading for random waypoints
)
"""fast_avoid in procedural cluttered-dense rooms (the world the e2e baseline trains in),
with waypoint-seeking exploration: the replay holds the head-on approaches a composed
robot makes (``daac.agents.seeker``), and a 2 m lidar, so the scan it learns on is
the one eq. (18) feeds it at composition time. Touching-only crashes, eq. (12)
reward, same network and budget (500k env steps). The Avoidance network the default composition
setup uses (docs/TRAINING.md, docs/RESULTS.md)."""

FAST_AVOID_PARTNER = dataclasses.replace(
    FAST_AVOID_SEEK,
    seek_prob=1.0,  # every non-random step is the composed robot's
    seek_target="composed",  # values of the composed robot (daac.agents.partner)
)
"""fast_avoid_seek, but the skill learns as a DAAC partner: every non-random step is
the action DAAC takes (the seeker's Goal network + this network, the ``seek``
constants), and the TD target bootstraps on that composed action, so V_o is the
composed robot's value. Same rooms, lidar, reward, network and budget (session 11)."""

FAST_AVOID_PARTNER_WORLDS = dataclasses.replace(
    FAST_AVOID_PARTNER,
    # half cluttered-dense rooms, half corridors, doorways, thin walls, clutter, U-shapes
    # and real-map crops (daac.sim.builtin.Mixture), seen through eq. (18)'s d_l = 2 m
    env_kwargs={"scenario": "partner-worlds", "lidar_range": C.D_L},
)
"""fast_avoid_partner, with half its episodes in ``training-worlds`` instead of
``cluttered-dense`` rooms: the corners and thin shelf ends the partner crashes on with
real maps (docs/RESULTS.md, "Session 11"). Same targets, reward, network and budget
(session 12). Its four seeds' mean lost session 12's declared verdict (74.5% against
89.5% pooled success: it never leaves the open corner) and is not shipped."""

FAST_AVOID_PARTNER_DEPLOYED = dataclasses.replace(
    FAST_AVOID_PARTNER,
    partner_c_t=DEPLOYED_C_T,  # eq. (16)'s c_T of the shipped `partner` setup, not seek's 5
    partner_d_g=DEPLOYED_D_G,  # eq. (15)'s D_g of the shipped `partner` setup, not seek's 1 m
)
"""fast_avoid_partner, with the composed robot of its targets and exploration running the
c_T (3) and D_g (0.5 m) the `partner` setup deploys, instead of seek's 5 and 1 m: its
values are those of the robot that will drive (session 13). Same rooms, lidar, reward,
network and budget. Lost session 13's declared verdict (63.5% against 92.6% pooled
success; one seed failed the member test) and is not shipped."""

FAST_AVOID_PARTNER_CAUTIOUS = dataclasses.replace(
    FAST_AVOID_PARTNER,
    partner_c_t=CAUTIOUS_C_T,  # eq. (16)'s c_T in the targets: 7, not seek's 5
)
"""fast_avoid_partner, with the composed robot of its targets and exploration at c_T 7
instead of seek's 5: lambda e^2 ~ 7 times larger for the same V_o, a more cautious robot
whose values the skill learns (session 13's third look). Same rooms, lidar, reward,
network, D_g and budget. Lost session 13's declared verdict (82.1% against 89.1% pooled
success) and is not shipped."""

FAST_AVOID_PARTNER_BERTH = dataclasses.replace(
    FAST_AVOID_PARTNER,
    # the partner's rooms and 2 m lidar; a beam under radius + 5 cm is a crash (eq. (12)'s
    # R_crash), where the partner counts only the disc touching
    env_kwargs={**FAST_AVOID_PARTNER.env_kwargs, "crash_range": C.ROBOT_RADIUS + BERTH_MARGIN},
)
"""fast_avoid_partner, but its training ends an episode as a crash when any beam reads
under the robot radius + :data:`BERTH_MARGIN` (0.227 m), not only when the disc touches:
the skill learns to keep a 5 cm berth from what it passes (session 15). Same rooms,
lidar, targets, reward, network and budget."""

FAST_AVOID_PARTNER_WIDE_BERTH = dataclasses.replace(
    FAST_AVOID_PARTNER,
    env_kwargs={
        **FAST_AVOID_PARTNER.env_kwargs,
        "crash_range": C.ROBOT_RADIUS + WIDE_BERTH_MARGIN,
    },
)
"""fast_avoid_partner_berth with a 10 cm berth (:data:`WIDE_BERTH_MARGIN`, a crash at
any beam under 0.277 m): session 17's look at whether a wider berth keeps more of the
5 cm berth's gain on corners. Everything else is the partner's."""

FAST_AVOID_PARTNER_BERTH_CROPS = dataclasses.replace(
    FAST_AVOID_PARTNER_BERTH,
    # a third of the episodes on real-map crops with clutter the maps lack (session 21)
    env_kwargs={**FAST_AVOID_PARTNER_BERTH.env_kwargs, "scenario": "partner-crops"},
)
"""fast_avoid_partner_berth with a third of its episodes in ``crops-unmapped`` (crops of
the two real maps with the ``*-unmapped`` suites' boxes and discs on them) and two thirds
in its own ``cluttered-dense`` rooms (``partner-crops``): the aisles, corners and boxes
bare DAAC crashes on in ``bookstore-unmapped`` (docs/RESULTS.md "Session 19"), with the
rooms kept as the floor session 12's half-and-half lost. Same lidar, 5 cm berth,
targets, reward, network and budget (session 21)."""

FAST_AVOID_PARTNER_CROPS_HALF = dataclasses.replace(
    FAST_AVOID_PARTNER_BERTH_CROPS,
    env_kwargs={**FAST_AVOID_PARTNER_BERTH_CROPS.env_kwargs, "scenario": "partner-crops-half"},
)
"""fast_avoid_partner_berth_crops with half its episodes on the cluttered map crops, not a
third (``partner-crops-half``): session 21's second look. Everything else is the same."""

FAST_AVOID_PARTNER_CROPS_LONG = dataclasses.replace(
    FAST_AVOID_PARTNER_BERTH_CROPS,
    env_kwargs={**FAST_AVOID_PARTNER_BERTH_CROPS.env_kwargs, "lidar_range": LONG_D_L},
)
"""fast_avoid_partner_berth_crops on a 3 m lidar (:data:`LONG_D_L`) instead of eq. (18)'s
d_l = 2 m: bare DAAC's crashes among unmapped clutter are mostly pockets and corners it
drove into for ~10 s with the Avoidance network in control, whose far end a 2 m scan
does not show (session 22's second look). Composed with d_l = 3 m. Everything else is
the same."""

FAST_E2E = dataclasses.replace(
    FAST_AVOID,
    env_id=NAV_ENV_ID,
    env_kwargs={"scenario": "cluttered-dense"},  # the shipped e2e's world (TRAINING.md)
    max_episode_steps=None,  # the scenario's max_steps_per_goal (400)
    network={"kind": "nav", "value": [128], "advantage": [128]},
    max_env_steps=650_000,  # = fast_goal (~140k) + fast_avoid (500k) env steps
)
"""The end-to-end baseline: one dueling DQN on daac/Navigation-v0 (scan + goal,
combined reward) in procedural ``cluttered-dense`` rooms (the first benchmark design,
the one the shipped weights were trained in), with the same algorithm settings as
fast_avoid and the env-step budget of fast_goal and fast_avoid together."""

SPIN_STOP = {"action_set": "spin-stop"}  # daac.sim.action_sets: Table 1 + stop + spin in place

FAST_GOAL_SPIN = dataclasses.replace(FAST_GOAL, env_kwargs=SPIN_STOP)
"""fast_goal with the ``spin-stop`` action set (Table 1 + stop + rotate in place)."""

FAST_AVOID_SEEK_SPIN = dataclasses.replace(
    FAST_AVOID_SEEK,
    env_kwargs={**FAST_AVOID_SEEK.env_kwargs, **SPIN_STOP},
    max_env_steps=200_000,  # a short run on the shared CPU (fast_avoid_seek: 500k)
)
"""fast_avoid_seek with the ``spin-stop`` action set and 200k env steps. The waypoint
seeker still drives with the Table 1 Goal network: its actions are the set's first five."""

PRESETS: dict[str, DQNConfig] = {
    "paper_goal": PAPER_GOAL,
    "paper_avoid": PAPER_AVOID,
    "fast_goal": FAST_GOAL,
    "fast_avoid": FAST_AVOID,
    "fast_avoid_margin": FAST_AVOID_MARGIN,
    "fast_avoid_seek": FAST_AVOID_SEEK,
    "fast_avoid_partner": FAST_AVOID_PARTNER,
    "fast_avoid_partner_worlds": FAST_AVOID_PARTNER_WORLDS,
    "fast_avoid_partner_deployed": FAST_AVOID_PARTNER_DEPLOYED,
    "fast_avoid_partner_cautious": FAST_AVOID_PARTNER_CAUTIOUS,
    "fast_avoid_partner_berth": FAST_AVOID_PARTNER_BERTH,
    "fast_avoid_partner_wide_berth": FAST_AVOID_PARTNER_WIDE_BERTH,
    "fast_avoid_partner_berth_crops": FAST_AVOID_PARTNER_BERTH_CROPS,
    "fast_avoid_partner_crops_half": FAST_AVOID_PARTNER_CROPS_HALF,
    "fast_avoid_partner_crops_long": FAST_AVOID_PARTNER_CROPS_LONG,
    "fast_e2e": FAST_E2E,
    "fast_goal_spin": FAST_GOAL_SPIN,
    "fast_avoid_seek_spin": FAST_AVOID_SEEK_SPIN,
}
