"""Why the shield let a recorded crash happen (a diagnosis with ground truth the shield never sees).

    daac eval cluttered --policy daac --shield --seed 200000 --episodes 200 --record rec/cluttered
    python benchmarks/shield_crashes.py rec/cluttered --seed 200000 [--list]

Traces of the recovery shield (``daac eval ... --shield --shield-actions spin-stop``)
need the same ``--shield-actions spin-stop`` here: the replayed shield must know the
actions the robot could run, or its verdicts are a Table 1 shield's ("replay differs").
Traces run with the hold (``ShieldConfig.hold_margin``, ``benchmarks/shield_hold.py``)
need the same ``--hold-margin``: each replayed decision is then held as the recorded
one was (read off the recorded tiers and actions, :func:`held_plan`).

For every collision among the traces, the world is rebuilt from the scenario
and seed (``frozen_episodes``) and the shield's decisions are replayed:

* ``fallback steps``: how many decisions before the crash had no action allowed;
* the last decision with an allowed action (t*) is re-checked with what the
  shield could not know: the exact noiseless 270 degree scan and an exact
  360 degree scan at the same beam spacing. The cause is then
  ``noise/beams`` (the recorded scan allowed an action the exact 270 degree
  scan forbids), ``blind sector`` (the exact 270 scan allows it, the 360 scan
  forbids it: the escape ran into what the lidar cannot see) or ``horizon``
  (even the exact 360 scan allows it: the escape was clear for ``horizon``
  seconds but the robot was in a dead end after it; the check is not
  recursively feasible);
* ``contact``: the bearing of the obstacle hit, robot frame (deg; beyond
  +-135 is the blind sector), and the last action.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

from daac.errors import DaacInputError
from daac.eval.factory import shield_robot
from daac.eval.runner import frozen_episodes
from daac.eval.trace import load_trace
from daac.safety import Shield, ShieldConfig
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.kernels.queries import scan_world


def full_lidar(lidar: LidarConfig) -> LidarConfig:
    """A 360 degree lidar with the same beam spacing (no noise)."""
    step = lidar.fov / (lidar.beams - 1)
    beams = int(round(2 * math.pi / step))
    return LidarConfig(beams=beams, fov=2 * math.pi * (beams - 1) / beams,
                       range_max=lidar.range_max, noise_std=0.0)  # fmt: skip


def held_plan(tr, shield: Shield, t: int) -> np.ndarray:
    """A plan (1, 5) for replaying decision t: no escape, held as the recorded shield was.

    The kernel's rule: a tier-0 decision holds the robot and it stays held while the
    action run stays put (v = 0); only with ``hold_margin`` > 0 and a set that can stay.
    """
    plan = Shield.new_plan(1)
    tiers = tr.policy_data.get("shield_tier")
    if tiers is None or not (shield.config.hold_margin > 0 and shield.can_stay):
        return plan
    still = shield.actions[:, 0] == 0.0
    held = False
    for s in range(t):
        held = bool(still[int(tr.action[s])]) and (int(tiers[s]) == 0 or held)
    plan[0, 4] = int(held)
    return plan


def diagnose(tr, world, shield: Shield, shield360: Shield) -> dict:
    fb = np.asarray(tr.policy_data.get("shield_fallback", np.zeros(len(tr.action), bool)))
    steps = len(tr.action)
    tail = 0
    while tail < steps and fb[steps - 1 - tail]:
        tail += 1
    t_star = steps - 1 - tail  # the last decision with an allowed action
    out = {"fallback_steps": tail, "t_star": t_star, "cause": "no allowed action ever"}
    a_end = int(tr.action[-1])
    # contact bearing from an exact 720-beam scan at the crash pose
    ang = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    sc = scan_world(world, tr.pose[-1:], ang, 4.0)[0]
    out["contact_deg"] = math.degrees(float(ang[int(np.argmin(sc))]))
    out["last_action"] = a_end
    tiers = tr.policy_data.get("shield_tier")
    out["tiers"] = "".join(str(int(x)) for x in tiers[-40:]) if tiers is not None else ""
    tiers = tr.policy_data.get("shield_tier")
    if tiers is not None:  # where the safe-for-ever chain broke: the last tier-1 decision
        t1s = np.flatnonzero(np.asarray(tiers) == 1)
        out["break"] = _break(tr, world, shield, shield360, int(t1s[-1])) if len(t1s) else "never 1"
    if t_star < 0:
        return out
    a = int(tr.action[t_star])
    pose = tr.pose[t_star : t_star + 1]
    rec = tr.scan[t_star].astype(np.float64)
    ex270 = scan_world(world, pose, shield.lidar.angles, shield.lidar.range_max)
    ex360 = scan_world(world, pose, shield360.lidar.angles, shield360.lidar.range_max)
    plan = held_plan(tr, shield, t_star)
    ok_rec = shield.decide(rec[None], np.array([a]), plan=plan.copy()).allowed[0, a]
    ok_270 = shield.decide(ex270, np.array([a]), plan=plan.copy()).allowed[0, a]
    ok_360 = shield360.decide(ex360, np.array([a]), plan=plan.copy()).allowed[0, a]
    out.update(allowed_recorded=bool(ok_rec), allowed_exact270=bool(ok_270),
               allowed_exact360=bool(ok_360))  # fmt: skip
    if not ok_rec:
        out["cause"] = "replay differs"
    elif not ok_270:
        out["cause"] = "noise/beams"
    elif not ok_360:
        out["cause"] = "blind sector"
    else:
        out["cause"] = "horizon"
    return out


def _break(tr, world, shield: Shield, shield360: Shield, t1: int) -> str:
    """Why the decision after t1 had no tier-1 action although t1 ran one."""
    if t1 + 1 >= len(tr.action):
        return "crash next"
    pose = tr.pose[t1 + 1 : t1 + 2]
    rec = tr.scan[t1 + 1].astype(np.float64)[None]
    ex270 = scan_world(world, pose, shield.lidar.angles, shield.lidar.range_max)
    ex360 = scan_world(world, pose, shield360.lidar.angles, shield360.lidar.range_max)
    zero = np.zeros(1, dtype=np.int64)
    plan = held_plan(tr, shield, t1 + 1)
    tiers = [int(sh.decide(sc, zero, plan=plan.copy()).tier[0]) for sh, sc in
             ((shield, rec), (shield, ex270), (shield360, ex360))]  # fmt: skip
    if tiers[0] == 1:
        return "replay differs"
    if tiers[1] == 1:
        return "noise"
    if tiers[2] == 1:
        return "blind sector"
    return "world: tier 1 lost in exact 360 scan too"


def lidar_variants(lidar: LidarConfig) -> dict[str, LidarConfig]:
    """Exact lidars that each remove one thing the robot's scan cannot show (noise off)."""
    fine = lidar.beams * 10 - 9  # 10 x the beams over the same field of view
    return {
        "exact 270": LidarConfig(beams=lidar.beams, fov=lidar.fov, range_max=lidar.range_max,
                                 noise_std=0.0),
        "exact 270, 10x beams": LidarConfig(beams=fine, fov=lidar.fov,
                                            range_max=lidar.range_max, noise_std=0.0),
        "exact 270, 10x beams, 8 m": LidarConfig(beams=fine, fov=lidar.fov, range_max=8.0,
                                                 noise_std=0.0),
        "exact 270 + the rear at its spacing": lidar,  # angles set in with_rear()
        "exact 360, 10x beams, 8 m": LidarConfig(
            beams=1080, fov=2 * math.pi * 1079 / 1080, range_max=8.0, noise_std=0.0),
    }  # fmt: skip


def rear_angles(lidar: LidarConfig) -> np.ndarray:
    """The 270 degree lidar's beam angles, continued at the same spacing round the back on
    both sides up to +-pi: one evenly spaced fan (the ray kernels want that), the robot's
    own beams unchanged inside it, only the gap across the very back left unseen."""
    step = lidar.fov / (lidar.beams - 1)
    m = int((math.pi - lidar.fov / 2) / step - 1e-9)  # beams added on each side
    return -lidar.fov / 2 + step * np.arange(-m, lidar.beams + m)


def with_rear(robot: RobotConfig, lidar: LidarConfig, cfg: ShieldConfig) -> Shield:
    """A shield that reads the 270 degree beams plus rear beams at the same spacing.

    The front beams are exactly the robot's, so a verdict that changes names
    the blind sector alone (a 360 degree lidar's beams would also fall elsewhere).
    """
    ang = rear_angles(lidar)
    sh = Shield(robot, LidarConfig(beams=len(ang), fov=lidar.fov, range_max=lidar.range_max,
                                   noise_std=0.0), cfg)  # fmt: skip
    sh._cos, sh._sin = np.cos(ang), np.sin(ang)
    sh.angles = ang  # type: ignore[attr-defined]
    return sh


def why_certified_wrong(tr, world, shields: dict[str, Shield], t1: int) -> str:
    """At the last tier-1 decision t1, which exact lidar still finds the action run safe for
    ever: the first variant that forbids it names what the robot's scan missed."""
    a = int(tr.action[t1])
    pose = tr.pose[t1 : t1 + 1]
    verdict = []
    plan = held_plan(tr, next(iter(shields.values())), t1)
    for name, sh in shields.items():
        sc = scan_world(world, pose, getattr(sh, "angles", sh.lidar.angles), sh.lidar.range_max)
        d = sh.decide(sc, np.array([a]), plan=plan.copy())
        verdict.append((name, bool(d.tier[0] == 1 and d.allowed[0, a])))
    bad = [n for n, ok in verdict if not ok]
    return f"a{a + 1} at t1 forbidden by: {', '.join(bad)}" if bad else "all exact lidars allow it"


def robot_for(shield_actions: str | None) -> RobotConfig:
    """The robot the replayed shield checks: Table 1, or the recovery shield's whole table."""
    return shield_robot(RobotConfig(), shield_actions, "--shield-actions")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--seed", type=int, required=True, help="the seed the traces were run with")
    ap.add_argument("--margin", type=float, default=None)
    ap.add_argument(
        "--hold-margin", type=float, default=None,
        help="m: the recorded shield's ShieldConfig.hold_margin (default: the default's)",
    )  # fmt: skip
    ap.add_argument(
        "--shield-actions",
        default=None,
        help="the action set the recorded shield could run (as daac eval's flag)",
    )
    ap.add_argument("--list", action="store_true")
    ap.add_argument(
        "--why",
        action="store_true",
        help="at the last tier-1 decision, which exact lidar forbids the action run",
    )
    args = ap.parse_args()
    files = sorted(Path(args.dir).glob("*.npz"))
    traces = [load_trace(f).trace for f in files]
    crashes = [t for t in traces if t is not None and t.outcome == "collision"]
    if not crashes:
        print(f"{args.dir}: {len(files)} episodes, no collision")
        return
    n_eps = max(t.index for t in traces if t is not None) + 1
    sc = frozen_episodes(crashes[0].scenario, n_eps, args.seed)
    eps = sc.episodes
    if len(eps) < n_eps:  # a listed scenario (three-goals, open-corner): repeats of its episodes
        eps = tuple(eps[i % len(eps)] for i in range(n_eps))
    cfg = ShieldConfig()
    if args.margin is not None:
        cfg = replace(cfg, margin=args.margin)
    if args.hold_margin is not None:
        try:
            cfg = replace(cfg, hold_margin=args.hold_margin)
        except ValueError as e:
            ap.error(str(e))
    lidar = LidarConfig(noise_std=0.0)
    try:
        robot = robot_for(args.shield_actions)
    except DaacInputError as e:
        ap.error(str(e))
    shield = Shield(robot, lidar, cfg)
    shield360 = Shield(robot, full_lidar(lidar), cfg)
    variants = {k: Shield(robot, v, cfg) for k, v in lidar_variants(lidar).items()}
    variants["exact 270 + the rear at its spacing"] = with_rear(robot, lidar, cfg)
    causes: Counter[str] = Counter()
    breaks: Counter[str] = Counter()
    for t in crashes:
        ep = eps[t.index]
        d = diagnose(t, ep.world, shield, shield360)
        causes[d["cause"]] += 1
        breaks[str(d.get("break"))] += 1
        blind = abs(d["contact_deg"]) > 135
        if args.list:
            print(f"  #{t.index}: {d['cause']}, {d['fallback_steps']} fallback steps before,"
                  f" contact {d['contact_deg']:+.0f} deg{' (blind)' if blind else ''},"
                  f" last action a{d['last_action'] + 1}, tiers {d['tiers']},"
                  f" tier 1 lost: {d.get('break')}")  # fmt: skip
        tiers = t.policy_data.get("shield_tier")
        t1s = np.flatnonzero(np.asarray(tiers) == 1) if tiers is not None else []
        if args.why and len(t1s):
            print(f"      {why_certified_wrong(t, ep.world, variants, int(t1s[-1]))}")
    print(f"{args.dir}: {len(files)} episodes, {len(crashes)} collisions: "
          + ", ".join(f"{k} {v}" for k, v in causes.most_common())
          + "; tier 1 lost: " + ", ".join(f"{k} {v}" for k, v in breaks.most_common()))  # fmt: skip


if __name__ == "__main__":
    main()
