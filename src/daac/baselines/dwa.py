"""A classical, mapless local planner: the Dynamic Window Approach (DWA).

Fox, Burgard & Thrun, "The Dynamic Window Approach to Collision Avoidance"
(IEEE RAM 1997) -- the planner behind ROS Nav's ``dwa_local_planner`` and
Nav2's DWB controller -- adapted to what the learned agents see and do.

Design
------
* **Dynamic window = the action set.** The envs are ``Discrete(5)``: each
  decision holds one Table 1 pair (v, w) (``robot.action_array``) for
  ``robot.dt`` = 0.2 s, so the velocities reachable in the next interval are
  exactly those K actions; there is no continuous window to sample.
* **Candidate trajectories.** Each action is held for ``horizon`` seconds and
  traced as the exact circular arc (:func:`daac.sim.kernels.integrate_arc`,
  the sim's own kinematics) every ``sample_dt`` seconds, in the robot frame.
  They depend only on the action table, so they are computed once.
* **Obstacles, mapless.** The scan becomes points in the robot frame (beam
  angles from ``lidar.angles``); max-range and non-finite returns mean
  "nothing there" and are ignored. No map and no scan memory: each decision
  sees one scan, like the learned agents.
* **Clearance.** Per trajectory, the smallest distance from its sampled
  centres to any obstacle point, minus the robot radius. A trajectory whose
  clearance drops to ``safety_margin`` or below within the horizon collides
  and is inadmissible.
* **Escape check (the robot's "braking").** Classic DWA admits (v, w) only
  if the robot can still brake to a stop before the obstacle. Table 1 has no
  stop and no turn on the spot (v >= 0.1 m/s), so the nearest thing to
  stopping is to circle on the sharpest turn (0.1 m/s at 0.3 rad/s: radius
  0.33 m). With ``escape_check``, among the admissible actions those after
  which (one step ``dt`` later) the sharpest left or right turn held for
  ``escape_angle`` radians (a half circle) is collision-free are preferred;
  the check is dropped when no admissible action passes it (a passage too
  narrow for the half circle). Without it the planner drives into pockets it
  cannot turn out of (``open-corner``).
* **Braking admissibility (optional, off).** ``braking_check`` adds the
  literal DWA rule v <= sqrt(2 * dist(v, w) * brake_decel), dist being the free
  arc length before the disc touches an obstacle point on the full curve. With
  horizon >= v / (2 * brake_decel) the horizon check is already stricter.
* **Objective.** The classic weighted sum of three terms, each in [0, 1]::

      G(v, w) = heading_weight   * (1 - |theta| / pi)
              + clearance_weight * min(clearance, clearance_cap) / clearance_cap
              + velocity_weight  * v / v_max

  theta being the bearing of the goal seen from the trajectory's end pose. The
  best admissible action wins (ties: the lowest index).
* **Oscillation rule.** Nav2 DWB's OscillationCritic: once the robot reverses
  its turn direction it may not reverse again before it has turned
  ``oscillation_reset_angle`` or travelled ``oscillation_reset_dist`` (dead
  reckoning of its own commands; reset by :meth:`DWAPolicy.reset`). Without
  it, left/right dithering creeps straight into obstacles. It yields if it
  would leave no admissible action.
* **Standing still is no candidate.** An action that neither moves nor turns
  (v = w = 0, e.g. ``spin-stop``'s stop) traces no trajectory, so the objective
  would score it with the current heading and the current clearance held for
  the whole horizon: in front of any obstacle it outscores every arc around
  it and the planner parks for good (DWA over ``spin-stop``: 0% success, 0%
  collisions, path length 0). As in ROS's base_local_planner (a sample must
  move at ``min_vel_trans`` or turn at ``min_vel_theta``), it is never
  admissible: it is taken only in the fallback, where holding still is the
  safest thing a robot can do.
* **Turning in place is the recovery.** An in-place turn (v = 0, w != 0)
  makes no progress either, and the heading term makes "face the goal" its
  fixed point: with a wall between robot and goal it spun left and right on
  the spot until the step budget ran out (DWA over ``spin-stop`` after the
  stop fix: 0% success on open-corner and three-goals). So moving actions come
  first: an in-place turn is chosen only when no moving action is admissible
  (as ROS's rotate recovery runs when the local planner finds no valid
  trajectory), and it keeps its direction until the robot moves again. For
  the same reason the escape check uses the sharpest *moving* turns: an
  in-place turn escapes anything, so it would let the planner into every
  pocket. For a set that only moves (Table 1) neither rule changes a choice.
* **Fallback.** If no action is admissible, take the one that stays clear the
  longest: an escapable one first, then the longest time to collision, then
  standing still (where the set can), then the largest clearance before it.
  (Plain "largest clearance" is degenerate here: when every long trajectory
  passes through an obstacle point, all clearances equal -radius.)

Like every DWA it is greedy and local: it remembers no places, so U-shaped
traps can hold it until the step budget runs out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from daac.errors import DaacInputError
from daac.runtime.inputs import (
    episode_mask,
    observation_fields,
    real_floats,
    reject_negative,
    robot_count,
)
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels import integrate_arc


@dataclass(frozen=True)
class DWAConfig:
    """Weights, horizon and admissibility rules of the DWA planner.

    The defaults were picked by a small grid search (horizon, clearance weight,
    oscillation angle, escape rule) over the built-in scenarios ``three-goals``,
    ``open-corner``, ``turtlebot3-tour``, ``cluttered`` and ``turtlebot3-world``;
    results on ``three-goals`` / ``open-corner`` are sensitive to them.

    Attributes:
        horizon: seconds each candidate action is held when simulating its
            trajectory (4.0 s = 20 decision steps, 1.6 m at 0.4 m/s).
        sample_dt: seconds between the trajectory points checked for clearance
            (0.1 s: at most 4 cm apart at 0.4 m/s).
        heading_weight: weight of the goal-heading term (dimensionless).
        clearance_weight: weight of the clearance term (dimensionless).
        velocity_weight: weight of the forward-speed term (dimensionless).
        clearance_cap: metres; clearances above this score the same (a far
            obstacle is as good as none).
        safety_margin: metres; a trajectory whose clearance is <= this collides
            (covers lidar noise and the gaps between beams).
        escape_check: prefer actions after one step of which the sharpest left
            or right turn is still collision-free (see module docs).
        escape_angle: radians the escape turn is held for (pi: a half circle).
        braking_check: also apply the literal DWA admissibility
            v <= sqrt(2 * dist(v, w) * brake_decel).
        brake_decel: braking deceleration in m/s^2 used by ``braking_check``.
        oscillation_reset_angle: radians; after a reversal of the turn
            direction, the next reversal waits until the robot has turned this
            much (or travelled ``oscillation_reset_dist``). 0 turns it off.
        oscillation_reset_dist: metres travelled that also re-allow a reversal.
    """

    horizon: float = 4.0
    sample_dt: float = 0.1
    heading_weight: float = 1.0
    clearance_weight: float = 0.3
    velocity_weight: float = 0.2
    clearance_cap: float = 1.0
    safety_margin: float = 0.03
    escape_check: bool = True
    escape_angle: float = math.pi
    braking_check: bool = False
    brake_decel: float = 0.5
    oscillation_reset_angle: float = 0.4
    oscillation_reset_dist: float = 1.0

    def __post_init__(self) -> None:
        checks = (
            ("horizon", self.horizon > 0, "> 0 s"),
            ("sample_dt", 0 < self.sample_dt <= self.horizon, "in (0, horizon] s"),
            ("clearance_cap", self.clearance_cap > 0, "> 0 m"),
            ("safety_margin", self.safety_margin >= 0, ">= 0 m"),
            ("escape_angle", self.escape_angle > 0, "> 0 rad"),
            ("brake_decel", self.brake_decel > 0, "> 0 m/s^2"),
            ("oscillation_reset_angle", self.oscillation_reset_angle >= 0, ">= 0 rad"),
            ("oscillation_reset_dist", self.oscillation_reset_dist >= 0, ">= 0 m"),
        )
        for name, ok, expected in checks:
            if not ok:
                got = getattr(self, name)
                raise DaacInputError(f"got {got}", field=f"dwa.{name}", expected=expected)


def arc_poses(v: float, w: float, times: np.ndarray) -> np.ndarray:
    """Robot-frame poses (len(times), 3) after holding (v, w) from the origin for each time."""
    return np.array([integrate_arc(0.0, 0.0, 0.0, float(v), float(w), float(t)) for t in times])


def arc_trajectories(actions: np.ndarray, horizon: float, sample_dt: float) -> np.ndarray:
    """Robot-frame poses (K, S, 3) of each (v, w) held for ``horizon`` s, every ``sample_dt``.

    The last sample is exactly at ``horizon``; the start pose is not included.
    """
    steps = math.ceil(horizon / sample_dt - 1e-9)
    times = np.minimum(sample_dt * np.arange(1, steps + 1), horizon)
    return np.stack([arc_poses(v, w, times) for v, w in actions])


def compose(base: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Points (..., 2) of ``local`` poses (M, 3) seen from each ``base`` pose (..., 3)."""
    c, s = np.cos(base[..., 2:3]), np.sin(base[..., 2:3])
    x = base[..., 0:1] + c * local[:, 0] - s * local[:, 1]
    y = base[..., 1:2] + s * local[:, 0] + c * local[:, 1]
    return np.stack((x, y), axis=-1)


def free_arc_length(
    points: np.ndarray, actions: np.ndarray, radius: float, cap: float
) -> np.ndarray:
    """Distance (N, K) the disc travels along each action's full curve before touching a point.

    ``points`` (N, B, 2) in the robot frame; the result is capped at ``cap`` metres.
    Exact for a disc of ``radius`` moving along the line (w = 0) or the circle
    of radius v / w from the origin; a point already inside the disc gives 0.
    """
    px = points[:, None, :, 0]  # (N, 1, B)
    py = points[:, None, :, 1]
    v = actions[None, :, 0, None]  # (1, K, 1)
    w = actions[None, :, 1, None]
    straight = np.abs(w) < 1e-12
    rho = np.where(straight, 0.0, v / np.where(straight, 1.0, w))  # signed turn radius
    lat = np.abs(py)  # straight line along +x
    s_line = px - np.sqrt(np.maximum(radius**2 - lat**2, 0.0))
    hit_line = (lat < radius) & (px > 0.0)
    # arc about (0, rho): the point is at distance D from the centre and angle theta
    # ahead along the motion; the disc touches it over theta +- half, where
    # cos(half) = (rho^2 + D^2 - radius^2) / (2 |rho| D) (law of cosines)
    big = np.abs(rho)
    dist_c = np.maximum(np.hypot(px, py - rho), 1e-12)
    sgn = np.sign(w)
    theta = np.mod(sgn * (np.arctan2(py - rho, px) + sgn * np.pi / 2), 2 * np.pi)
    cos_half = (big**2 + dist_c**2 - radius**2) / (2.0 * np.maximum(big, 1e-12) * dist_c)
    half = np.arccos(np.clip(cos_half, -1.0, 1.0))
    s_arc = big * (theta - half)
    hit_arc = np.abs(dist_c - big) < radius
    touching = np.hypot(px, py) < radius
    s = np.where(straight, s_line, s_arc)
    hit = np.where(straight, hit_line, hit_arc)
    s = np.where(touching, 0.0, np.where(hit, np.maximum(s, 0.0), cap))
    return np.minimum(s.min(axis=2), cap)


@nb.njit(cache=True, nogil=True)
def nearest_obstacle(
    scan: np.ndarray,
    cos: np.ndarray,
    sin: np.ndarray,
    range_max: float,
    px: np.ndarray,
    py: np.ndarray,
) -> np.ndarray:
    """Distance (N, P) from each robot-frame point (``px``, ``py``) to the nearest scan return.

    ``scan`` (N, B) holds ranges along the beam directions (``cos``, ``sin``);
    returns at or beyond ``range_max`` and non-finite ones are no obstacle. A
    robot with no return at all gets inf.
    """
    n, beams = scan.shape
    npts = px.shape[0]
    out = np.empty((n, npts))
    acc = np.empty(npts)
    for i in range(n):
        acc[:] = np.inf
        for b in range(beams):
            r = scan[i, b]
            if np.isfinite(r) and r < range_max:
                ox = r * cos[b]
                oy = r * sin[b]
                for p in range(npts):  # inner loop over contiguous points: vectorises
                    dx = px[p] - ox
                    dy = py[p] - oy
                    acc[p] = min(acc[p], dx * dx + dy * dy)
        for p in range(npts):
            out[i, p] = math.sqrt(acc[p])
    return out


class DWAPolicy:
    """Dynamic Window Approach over the robot's discrete actions (a mapless baseline).

    ``last`` after :meth:`act` holds, per robot and action (N, K): ``score``
    (-inf where not chosen from), ``clearance`` (m), ``heading_error`` (rad),
    ``time_to_collision`` (s; ``horizon`` if none), ``escapable`` and
    ``admissible`` (bool); per robot (N,): ``fallback`` (no action admissible).
    """

    name = "dwa"

    def __init__(
        self, robot: RobotConfig, lidar: LidarConfig, config: DWAConfig = DWAConfig()
    ) -> None:
        self.robot = robot
        self.lidar = lidar
        self.config = config
        self.last: dict[str, np.ndarray] = {}
        acts = robot.action_array
        self.actions = acts
        k = len(acts)
        vmax = float(np.abs(acts[:, 0]).max())
        self._vel_term = acts[:, 0] / vmax if vmax > 0 else np.zeros(k)
        self._turn = np.sign(acts[:, 1])  # (K,) +1 left, 0 straight, -1 right
        self._moves = np.abs(acts[:, 0]) > 1e-9  # (K,) drives somewhere
        self._still = ~self._moves & (np.abs(acts[:, 1]) < 1e-9)  # (K,) stop

        # candidate trajectories (K, S, 3) and the samples within the first step
        self.traj = arc_trajectories(acts, config.horizon, config.sample_dt)
        s = self.traj.shape[1]
        self._times = np.minimum(config.sample_dt * np.arange(1, s + 1), config.horizon)
        self._s1 = max(1, int(np.sum(self._times <= robot.dt + 1e-9)))
        self._end = self.traj[:, -1, :]  # (K, 3)

        # escapes: sharpest left / right turn from the pose after one step of each action
        # (moving turns only: turning in place escapes anything, so it would admit every pocket)
        moving = np.where(np.abs(acts[:, 0]) > 1e-9, acts[:, 1], 0.0)
        esc = [int(np.argmax(moving))] if moving.max() > 0 else []
        esc += [int(np.argmin(moving))] if moving.min() < 0 else []
        self.escapes = esc
        ds = max(vmax * config.sample_dt, 1e-3)  # arc length between escape samples
        paths = []
        for e in esc:
            v, w = acts[e]
            dur = config.escape_angle / abs(w)
            n = max(1, math.ceil(abs(v) * dur / ds))
            paths.append(arc_poses(v, w, dur * np.arange(1, n + 1) / n))
        m = max((len(p) for p in paths), default=0)
        local = [np.concatenate([p, np.repeat(p[-1:], m - len(p), axis=0)]) for p in paths]
        first = np.array([integrate_arc(0.0, 0.0, 0.0, v, w, robot.dt) for v, w in acts])
        self._esc_shape = (k, len(esc), m)  # escape points (K, E, M, 2)

        pts = self.traj[..., :2].reshape(-1, 2)
        self._n_main = len(pts)
        if esc:
            esc_pts = np.stack([compose(first, p) for p in local], axis=1)
            pts = np.concatenate([pts, esc_pts.reshape(-1, 2)])
        self._px = np.ascontiguousarray(pts[:, 0])  # (P,) every sample point checked
        self._py = np.ascontiguousarray(pts[:, 1])
        self._cos = np.cos(lidar.angles)
        self._sin = np.sin(lidar.angles)
        self.reset(0)

    def reset(self, num: int) -> None:
        """Forget the turn-direction memory of the oscillation rule; ``num`` robots follow."""
        self.last = {}
        num = robot_count(num)
        self._sign = np.zeros(num)  # last non-zero turn direction taken
        self._turned = np.full(num, np.inf)  # rad turned since it last changed
        self._moved = np.full(num, np.inf)  # m travelled since it last changed
        self._spin = np.zeros(num)  # direction of the in-place turn just taken (0: none)

    def episode_start(self, mask: np.ndarray) -> None:
        """Forget the turn-direction memory of the slots where ``mask`` (num,) is True."""
        m = episode_mask(mask)
        if m.shape != self._sign.shape:
            n = len(self._sign)
            raise DaacInputError(
                f"got {m.shape[0]} entries for reset({n})", field="mask", expected=f"shape ({n},)"
            )
        self._sign[m] = 0.0
        self._turned[m] = np.inf
        self._moved[m] = np.inf
        self._spin[m] = 0.0

    def obstacle_points(self, scan: np.ndarray) -> np.ndarray:
        """Robot-frame obstacle points (N, B, 2); ignored beams are placed 1e4 m away."""
        r = np.asarray(scan, dtype=np.float64)
        if r.ndim != 2 or r.shape[1] != self.lidar.beams:
            raise ValueError(f"scan must be (N, {self.lidar.beams}), got {r.shape}")
        valid = np.isfinite(r) & (r < self.lidar.range_max)
        r = np.where(valid, r, 1.0e4)
        return np.stack((r * self._cos, r * self._sin), axis=-1)

    def _observation(self, obs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Scans (N, beams) and goals (N, 2) as float64, or one DaacInputError: not real
        numbers, shapes that do not pair up, a goal that is NaN or inf (every action
        scored NaN: action 0), a negative range or a bearing outside [-pi, pi], which
        the composed policies refuse too. A NaN or inf beam is a beam with no return."""
        raw_scan, raw_goal = observation_fields(obs)
        scan = np.ascontiguousarray(real_floats(raw_scan, "scan", np.float64))
        goal = real_floats(raw_goal, "goal", np.float64)
        if scan.ndim != 2 or scan.shape[1] != self.lidar.beams:
            raise DaacInputError(
                f"got shape {scan.shape}", field="scan", expected=f"(N, {self.lidar.beams})"
            )
        n = scan.shape[0]
        if goal.shape != (n, 2):
            raise DaacInputError(
                f"got shape {goal.shape} beside {n} scans", field="goal", expected=f"({n}, 2)"
            )
        if not np.isfinite(goal).all():
            raise DaacInputError(
                "goal observations must be finite (got NaN or inf)",
                field="goal",
                expected="(d_g m, phi_g rad)",
            )
        reject_negative(np.where(np.isnan(scan), np.inf, scan), goal)
        return scan, goal

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The best admissible action (N,) int64 for each robot's scan and goal."""
        cfg = self.config
        scan, goal = self._observation(obs)
        n = scan.shape[0]
        if self._sign.shape[0] != n:
            self.reset(n)
        k, s, _ = self.traj.shape

        # clearance of every sample point (N, P): nearest obstacle point less the radius
        near = nearest_obstacle(
            scan, self._cos, self._sin, self.lidar.range_max, self._px, self._py
        )
        clear_all = near - self.robot.radius
        sample_clear = clear_all[:, : self._n_main].reshape(n, k, s)
        clearance = sample_clear.min(axis=2)  # (N, K)
        hits = sample_clear <= cfg.safety_margin
        first_hit = np.where(hits.any(axis=2), hits.argmax(axis=2), s)  # free samples
        escapable = first_hit >= self._s1
        if self.escapes:
            esc_clear = clear_all[:, self._n_main :].reshape(n, *self._esc_shape)
            escapable &= (esc_clear.min(axis=3) > cfg.safety_margin).any(axis=2)
        admissible = (first_hit == s) & ~self._still[None, :]  # standing still: no candidate
        if cfg.braking_check:
            obstacles = self.obstacle_points(scan)
            dist = free_arc_length(obstacles, self.actions, self.robot.radius, self.lidar.range_max)
            admissible &= self.actions[None, :, 0] <= np.sqrt(2.0 * dist * cfg.brake_decel)

        # heading: bearing of the goal from each trajectory's end pose
        gx = goal[:, 0:1] * np.cos(goal[:, 1:2])  # (N, 1)
        gy = goal[:, 0:1] * np.sin(goal[:, 1:2])
        ex, ey, eyaw = self._end[:, 0], self._end[:, 1], self._end[:, 2]
        err = np.arctan2(gy - ey, gx - ex) - eyaw  # (N, K)
        err = np.arctan2(np.sin(err), np.cos(err))
        score = (
            cfg.heading_weight * (1.0 - np.abs(err) / np.pi)
            + cfg.clearance_weight * np.minimum(clearance, cfg.clearance_cap) / cfg.clearance_cap
            + cfg.velocity_weight * self._vel_term[None, :]
        )

        # preferences, dropped in this order when they would leave nothing to choose:
        # the oscillation rule, then the escape check, then moving
        locked = (self._turned < cfg.oscillation_reset_angle) & (
            self._moved < cfg.oscillation_reset_dist
        )
        steady = ~(locked[:, None] & (self._turn[None, :] * self._sign[:, None] < 0))
        # an in-place turn keeps its direction while it lasts (no dithering on the spot)
        steady &= ~(~self._moves[None, :] & (self._turn[None, :] * self._spin[:, None] < 0))
        tiers = [escapable & steady, escapable] if cfg.escape_check else []
        tiers.append(steady)
        # ...and before them all, moving: turning in place is the recovery when no move is
        # admissible (module docs)
        moves = np.broadcast_to(self._moves, admissible.shape)
        tiers = [*(moves & t for t in tiers), moves, *tiers]
        usable = admissible
        for tier in reversed(tiers):
            cand = admissible & tier
            usable = np.where(cand.any(axis=1, keepdims=True), cand, usable)
        score = np.where(usable, score, -np.inf)
        fallback = ~usable.any(axis=1)

        # fallback: escapable first, then longest clear, then standing still, then widest berth
        before = np.arange(s) < np.maximum(first_hit, 1)[..., None]
        berth = np.where(before, sample_clear, np.inf).min(axis=2)
        escape = escapable * (s + 1.0) + first_hit + 0.5 * self._still + 0.25 * np.tanh(berth)
        action = np.where(fallback, escape.argmax(axis=1), score.argmax(axis=1))
        self._remember(action)
        self.last = {
            "score": score,
            "clearance": clearance,
            "heading_error": err,
            "time_to_collision": np.where(first_hit < s, self._times[first_hit % s], cfg.horizon),
            "escapable": escapable,
            "admissible": admissible,
            "fallback": fallback,
        }
        return action.astype(np.int64)

    def _remember(self, action: np.ndarray) -> None:
        """Update the turn-direction memory with the actions just chosen."""
        v, w = self.actions[action, 0], self.actions[action, 1]
        turn = self._turn[action]
        changed = (turn != 0) & (turn != self._sign)
        self._turned = np.where(changed, 0.0, self._turned) + np.abs(w) * self.robot.dt
        self._moved = np.where(changed, 0.0, self._moved) + np.abs(v) * self.robot.dt
        self._sign = np.where(turn != 0, turn, self._sign)
        self._spin = np.where(self._moves[action], 0.0, turn)
