"""The names a user picks from: policies, composition setups, bench rows (torch-free).

:mod:`daac.eval.factory` builds the policies; this module only names them, so
the command line can list the choices and defaults in ``--help`` without
importing torch.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from daac.errors import unknown_choice
from daac.sim import constants as C
from daac.sim.action_sets import DEFAULT_ACTION_SET

POLICY_NAMES = ("daac", "qd", "goal", "avoid", "fixed", "e2e", "dwa")
COMPOSED = ("daac", "qd", "goal", "avoid", "fixed")  # built from a goal and an avoid network
# Rows of `daac bench`: every policy with the default setup, then DAAC and QD with the paper's.
# A row ROW+planner runs ROW behind the A* planner, on the suites with a map only.
BENCH_ROWS = (
    "daac",
    "qd",
    "goal",
    "avoid",
    "e2e",
    "dwa",
    "daac-paper",
    "qd-paper",
    "daac+planner",
    "daac+shield",  # behind the safety shield (daac.safety)
    "qd+shield",
    "dwa-spin-stop",  # DWA over the spin-stop action set (daac.sim.action_sets)
    "daac-spin",  # the spin setup: skills trained on spin-stop (Table 1 + stop + spin)
    "daac-spin+shield",
    "daac-robust",  # the `robust` setup: the skill trained on training-worlds
    "daac-robust+shield",
    "daac-robust+planner",
    "daac+planner+shield",  # the planner's waypoints, the shield in front of the actions
    "daac-robust+planner+shield",
    "daac-spin+planner+shield",
    # the Table 1 policy, and a shield that may also stop and rotate in place (recovery)
    "daac+shield-spin-stop",
    "qd+shield-spin-stop",
    "e2e+shield-spin-stop",  # the end-to-end network behind the same shield: composition vs e2e
    "daac+planner+shield-spin-stop",
    # the Goal network alone on the planner's waypoints behind the recovery shield: what the
    # declared D_g grid chose (D_g 2 m = the lookahead, so eq. 15 keeps lambda at 0)
    "goal+planner+shield-spin-stop",
    # the `partner-berths` setup, the default in sessions 18-20: seven networks of the 5 cm
    # berth by their mean (`daac` is the `partner-crops` setup's since session 21)
    "daac-partner-berths",
    "daac-partner-berths+shield-spin-stop",
    "daac-partner-berths+planner+shield-spin-stop",
    # the `partner-berth` setup, the default in sessions 16-17: three networks of the 5 cm
    # berth by their mean
    "daac-partner-berth",
    "daac-partner-berth+shield-spin-stop",
    "daac-partner-berth+planner+shield-spin-stop",
    # the `partner-min` setup, the default in sessions 14-15: the partner's four networks by
    # their minimum
    "daac-partner-min",
    "daac-partner-min+shield-spin-stop",
    "daac-partner-min+planner+shield-spin-stop",
    # the `partner` setup, the default in sessions 11-13: the mean of its four networks
    "daac-partner",
    "daac-partner+shield-spin-stop",
    "daac-partner+planner+shield-spin-stop",
    # the `ensemble` setup, the default in sessions 8-10: the mean of three of avoid-seek's
    # seeds
    "daac-ensemble",
    "daac-ensemble+shield-spin-stop",
    "daac-ensemble+planner+shield-spin-stop",
    # the `ensemble5` setup, the default in session 7: the mean of the five of avoid-seek's
    # nine seeds that pass the skill bar
    "daac-ensemble5",
    "daac-ensemble5+shield-spin-stop",
    # the `seek` setup, the default until session 7 (one Avoidance network, the same constants)
    "daac-seek",
    "daac-seek+shield-spin-stop",
    # the `pqn-seek` setup (session 9): avoid-seek's recipe on the fast trainer, shipped
    # by the declared rule though it composes poorly (docs/TRAINING.md "Session 9")
    "daac-pqn-seek",
    "daac-pqn-seek+shield-spin-stop",
)

# DAAC constants of the "spin" setup: the declared grid on validation episodes beat seek's
# by more than 5 points (benchmarks/ablate_compose.py --action-set spin-stop, docs/TRAINING.md)
SPIN_K_D: float = 0.5
SPIN_C_T: float = 6.0

# DAAC constants of the "seek" setup (benchmarks/ablate_compose.py, docs/RESULTS.md)
SEEK_K_D: float = 1.0
SEEK_C_T: float = 5.0  # V_o of this skill tops out at ~7 in open space (0.07 reward / (1 - gamma))
SEEK_D_L: float | None = C.D_L  # the skill was trained on a 2 m lidar
SEEK_D_G: float = 1.0

# c_T of the "pqn-seek" setup: session 9's declared grid on the tuning sets (its edge)
PQN_SEEK_C_T: float = 7.0

# c_T of the "partner" setup: session 11's declared grid {3, ..., 7} on the tuning sets
# (its edge; daac.eval.validation.C_T_GRID, docs/TRAINING.md "Session 11")
PARTNER_C_T: float = 3.0

# D_g (eq. 15) of the "partner" setup: session 12's declared grid {1, 0.75, 0.5, 0.3} m on
# the tuning sets, then NINTH_RULE's clause (c) on the ninth sets (docs/TRAINING.md
# "Session 12: D_g"): lambda is 0 only within 0.5 m of the goal, not 1 m (seek's SEEK_D_G)
PARTNER_D_G: float = 0.5

# c_T of the "partner-min" setup: session 14's declared grid {1, ..., 5} on the tuning sets
# (daac.eval.validation.DEPLOYED_C_T_GRID; 87.3 / 10.5 pooled, docs/TRAINING.md "Session 14")
PARTNER_MIN_C_T: float = 3.0

# c_T of the "partner-berth" setup: session 16's declared grid {1, ..., 5} on the tuning
# sets (daac.eval.validation.DEPLOYED_C_T_GRID; 93.1 / 5.3 pooled, docs/TRAINING.md
# "Session 16")
PARTNER_BERTH_C_T: float = 3.0

# c_T of the "partner-berths" setup: session 17's declared grid {1, ..., 5} on the tuning
# sets (daac.eval.validation.DEPLOYED_C_T_GRID; 93.5 / 4.2 pooled, docs/TRAINING.md
# "Session 17, rule 3")
PARTNER_BERTHS_C_T: float = 3.0

# c_T of the "partner-berths" setup behind the A* planner: session 10's planner rule
# (daac.eval.validation.PLANNER_RULE, grid {5, ..., 1} on PLANNER_SETS) run on it in
# session 18: behind the recovery shield 98.0 / 0.0 pooled against 94.8 / 0.0 at its own
# c_T 3, bare collisions 10.0 against 9.8 (docs/TRAINING.md "Session 18: result")
PARTNER_BERTHS_PLANNER_C_T: float = 2.0

# c_T of the "partner-crops" setup: session 21's declared grid {1, ..., 5} on the tuning
# sets (daac.eval.validation.DEPLOYED_C_T_GRID; 92.6 / 5.2 pooled, docs/TRAINING.md
# "Session 21: result")
PARTNER_CROPS_C_T: float = 3.0


@dataclass(frozen=True)
class Setup:
    """What a composed policy is made of: an Avoidance network and the constants that suit it.

    c_T is in units of V_o, whose scale depends on how the skill was trained
    (reward scale, crash test, training rooms), so the eq. (16) constants travel
    with the network they were chosen for (docs/RESULTS.md).

    Attributes:
        avoid_weights: shipped Avoidance network name (or its folder under --weights).
        k_d: eq. (16) decay factor.
        c_t: eq. (16) threshold, units of V_o.
        d_l: eq. (18) clip of the Avoidance network's scan, metres; None = raw scan.
        d_close: eq. (15) D_g, metres.
        goal_weights: shipped Goal network name.
        action_set: the robot action set both networks were trained on
            (``daac.sim.action_sets``); the policy drives a robot with it.
        may_stop: whether eq. (17) may pick the set's stop action (v = w = 0);
            False leaves it out (docs/TRAINING.md, the spin-stop skills).
        hold_turn: an in-place turn keeps its direction until the robot moves
            (``ComposedPolicy``; the exported runtime has no such memory).
            Both apply to the fused rules; ``goal`` / ``avoid`` run a skill as trained.
        planner_c_t: eq. (16)'s c_T when the A* planner leads (``--planner``): the
            path already keeps the robot off the mapped obstacles, so the Avoidance
            network may be wanted only at nearer danger. None: ``c_t`` (docs/TRAINING.md,
            "Session 10").
    """

    avoid_weights: str
    k_d: float
    c_t: float
    d_l: float | None
    d_close: float
    goal_weights: str = "goal"
    action_set: str = DEFAULT_ACTION_SET
    may_stop: bool = True
    hold_turn: bool = False
    planner_c_t: float | None = None

    def behind_planner(self) -> Setup:
        """This setup as it runs behind the global planner: c_T = ``planner_c_t`` if set."""
        if self.planner_c_t is None:
            return self
        return replace(self, c_t=self.planner_c_t)


SETUPS: dict[str, Setup] = {
    # The paper's eqs. (16)/(18) constants with the Fig. 5-room skill trained on
    # the c_danger crash test; D_g from benchmarks/ablate_compose.py.
    "paper": Setup("avoid-margin", k_d=C.K_D, c_t=C.C_T_COMPOSE, d_l=C.D_L, d_close=C.D_G),
    # The skill trained in cluttered rooms on a 2 m lidar with waypoint-seeking
    # exploration, with constants chosen on validation episodes by
    # benchmarks/ablate_compose.py.
    "seek": Setup("avoid-seek", k_d=SEEK_K_D, c_t=SEEK_C_T, d_l=SEEK_D_L, d_close=SEEK_D_G),
    # Both skills trained on the spin-stop action set (Table 1 + stop + rotate in place)
    # by seek's recipe; stop left out of eq. (17) and in-place turns held, with constants
    # from the validation grid (docs/TRAINING.md: the declared rules).
    "spin": Setup(
        "avoid-spin",
        k_d=SPIN_K_D,
        c_t=SPIN_C_T,
        d_l=SEEK_D_L,
        d_close=SEEK_D_G,
        goal_weights="goal-spin",
        action_set="spin-stop",
        may_stop=False,
        hold_turn=True,
    ),
    # seek's recipe in the mixed training-worlds (corridors, doorways, thin walls,
    # clutter, U-shapes, real-map crops), picked by the skill-level rule declared in
    # docs/TRAINING.md; the seek constants, not re-tuned (declared before the runs).
    "robust": Setup("avoid-robust", k_d=SEEK_K_D, c_t=SEEK_C_T, d_l=SEEK_D_L, d_close=SEEK_D_G),
    # the mean of avoid-seek's recipe over the seeds that pass the skill bar (an ensemble,
    # daac.agents.ensemble); seek's constants, not re-tuned (declared before the runs,
    # docs/TRAINING.md "An ensemble of Avoidance networks").
    "ensemble": Setup(
        "avoid-seek-ensemble", k_d=SEEK_K_D, c_t=SEEK_C_T, d_l=SEEK_D_L, d_close=SEEK_D_G
    ),
    # the same with every seed of 0-8 that passes the skill bar (0, 2, 3, 6, 8), declared
    # before seeds 5-8 were trained (docs/TRAINING.md "Session 7"); seek's constants
    "ensemble5": Setup(
        "avoid-seek-ensemble5", k_d=SEEK_K_D, c_t=SEEK_C_T, d_l=SEEK_D_L, d_close=SEEK_D_G
    ),
    # session 9: avoid-seek's recipe on the fast trainer (pqn_avoid_seek), the three of six
    # seeds that pass the member test; c_T 7 from the declared grid {3, ..., 7} on the
    # tuning sets (daac.eval.validation.pick_threshold), seek's other constants. Shipped
    # by the declared rule; on the fifth sets 30.5% success / 69.4% collisions against
    # ensemble's 87.1 / 10.0 (docs/TRAINING.md "Session 9": its values fall late).
    "pqn-seek": Setup(
        "avoid-pqn-seek-ensemble", k_d=SEEK_K_D, c_t=PQN_SEEK_C_T, d_l=SEEK_D_L, d_close=SEEK_D_G
    ),
    # session 11: avoid-seek's recipe with the values learned as DAAC's partner
    # (fast_avoid_partner, seek_target: composed), the mean of its four seeds (all pass the
    # member test); c_T 3 from the declared grid, seek's k_D and d_l; D_g 0.5 m since
    # session 12 (1 m before; docs/TRAINING.md)
    "partner": Setup(
        "avoid-partner-ensemble", k_d=SEEK_K_D, c_t=PARTNER_C_T, d_l=SEEK_D_L, d_close=PARTNER_D_G
    ),
    # session 14: partner's four networks answered by their most pessimistic member
    # (combine: min: each action's lowest Q, the lowest V); c_T 3 chosen again from the
    # declared grid {1, ..., 5} on the tuning sets, partner's other constants
    "partner-min": Setup(
        "avoid-partner-min", k_d=SEEK_K_D, c_t=PARTNER_MIN_C_T, d_l=SEEK_D_L, d_close=PARTNER_D_G
    ),
    # session 16: the partner recipe trained to keep a 5 cm berth (fast_avoid_partner_berth),
    # the mean of the three seeds that pass the member test; c_T 3 from the declared grid
    # {1, ..., 5} on the tuning sets, partner's other constants
    "partner-berth": Setup(
        "avoid-partner-berth",
        k_d=SEEK_K_D,
        c_t=PARTNER_BERTH_C_T,
        d_l=SEEK_D_L,
        d_close=PARTNER_D_G,
    ),
    # session 18: seven networks of the same recipe (partner-berth's three and seeds 4-7, all
    # pass the member test), their mean; c_T 3 from the declared grid on the tuning sets,
    # partner-berth's other constants; chosen behind the recovery shield (NINETEENTH_RULE);
    # c_T 2 behind the planner (session 10's planner rule)
    "partner-berths": Setup(
        "avoid-partner-berths",
        k_d=SEEK_K_D,
        c_t=PARTNER_BERTHS_C_T,
        d_l=SEEK_D_L,
        d_close=PARTNER_D_G,
        planner_c_t=PARTNER_BERTHS_PLANNER_C_T,
    ),
    # session 21: the berth recipe with a third of its training on real-map crops with
    # clutter the maps lack (fast_avoid_partner_berth_crops), seeds 0-3 (all pass the member
    # test), their mean; c_T 3 from the declared grid on the tuning sets, partner-berths'
    # other constants; chosen on the unmapped map suites without a shield (TWENTIETH_RULE)
    "partner-crops": Setup(
        "avoid-partner-crops",
        k_d=SEEK_K_D,
        c_t=PARTNER_CROPS_C_T,
        d_l=SEEK_D_L,
        d_close=PARTNER_D_G,
    ),
}
# `robust` passed its declared composed validation by 0.6 points (67.3% vs 66.7%, inside a
# +-7-point interval) but escapes the validation open-corner / three-goals rooms (noise
# seeds 200003 / 200002) 6/10 and 3/10 against seek's 10/10 and 10/10, so it is not
# better and seek stayed the default (docs/TRAINING.md, "robust"). `ensemble5` replaced
# seek by session 7's second test, declared before its runs (pooled over 620 new
# validation episodes: 85.3% success / 11.5% collisions against seek's 73.9% / 24.2% and
# the 3-member ensemble's 83.1% / 13.5%; daac.eval.validation.SECOND_RULE,
# docs/TRAINING.md "Session 7"). `ensemble` (3 members) replaced `ensemble5` by session
# 8's head-to-head on 800 new episodes, declared before its runs (87.0% / 10.5% against
# 84.1% / 12.9%; daac.eval.validation.FOURTH_RULE, docs/TRAINING.md "Session 8").
# `partner` replaced `ensemble` by session 11's test on 800 new episodes, declared before
# its runs (90.1% / 9.9% against 87.0% / 10.4%; daac.eval.validation.SEVENTH_RULE,
# docs/TRAINING.md "Session 11"). `partner-min` replaced `partner` by session 14's test on
# 800 new episodes, declared before its runs (92.0% / 6.8% against 90.5% / 9.2%, clause
# (c); daac.eval.validation.THIRTEENTH_RULE, docs/TRAINING.md "Session 14").
# `partner-berth` replaced `partner-min` by session 16's test on 800 new episodes, declared
# before its runs (95.6% / 2.8% against 90.8% / 7.6%, clause (a);
# daac.eval.validation.FIFTEENTH_RULE, docs/TRAINING.md "Session 16").
# `partner-berths` replaced `partner-berth` by session 18's test on 800 new episodes,
# declared before its runs, judged behind the recovery shield with a floor without it
# (98.1% / 0.0% against 97.0% / 0.0% shielded, the map suites 98.5 against 94.0; bare
# 96.2% / 2.1% against 94.8% / 2.9%; daac.eval.validation.NINETEENTH_RULE,
# docs/TRAINING.md "Session 18").
# `partner-crops` replaced `partner-berths` by session 21's test on 1,000 new episodes,
# declared before its runs (without a shield 85.0% against 77.5% success on the two
# unmapped map suites, the other sets 94.1% / 3.2% against 94.1% / 4.4%; behind the
# recovery shield 95.7% / 0.0% against 96.1% / 0.0%; daac.eval.validation.TWENTIETH_RULE,
# docs/TRAINING.md "Session 21").
DEFAULT_SETUP = "partner-crops"


def setup_named(name: str) -> Setup:
    """A Setup by name; one clear error for an unknown one."""
    if name not in SETUPS:
        raise unknown_choice("setup", name, SETUPS, field="--setup")
    return SETUPS[name]
