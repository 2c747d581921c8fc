"""Decision time with the safety shield, at batch 1 and 64 (a benchmark, not a test).

    python benchmarks/shield_speed.py [--calls 2000] [--repeats 5] [--models points polyline] \
        [--shield-actions spin-stop] [--setup ensemble] [--members 5]

Scans and goals are the ones DAAC met on 20 validation ``cluttered`` rooms
(seed 200000, recorded), so the shield sees real clutter (and its fallback
as often as DAAC needs it), plus a worst case: random scans of returns
0.06-4 m on every beam. Prints the median time of one decision, the median
of ``--repeats`` runs of ``--calls`` calls each (at batch 1 the calls cycle
through the first ``--calls`` recorded decisions: 2028 covers them all):

* the torch-free runtime (``daac export`` + ``daac.runtime.Navigator.act``,
  numpy and onnxruntime where installed), alone and behind the shield
  (``daac.safety.navigator.ShieldedNavigator.act``): what a robot runs;
* the eval path (torch networks, ``make_policy("daac"[, shield=True]).act``);
* ``Shield.decide`` / ``Shield.decide_one`` alone.

``--models``: the scan as points (session 2) and/or as a polyline
(``ShieldConfig.polyline``, session 3), each measured in turn in one run.
``--shield-actions spin-stop``: the shield may also stop and rotate in place
behind the Table 1 policy (recovery actions, session 5).

``--unfused``: the runtime rows also with the ensemble answered member by member
(``runtime_speed.unfused``: what ran before daac.runtime.fused). ``--batches`` with no
value skips the eval-path rows. ``--members K``: the runtime rows run an exported
ensemble of K Avoidance networks (``runtime_speed.perturbed_ensemble``:
avoid-seek-ensemble's members, cycled, the copies perturbed) with the setup's
constants; the scans, the eval-path rows and the shield stay the setup's.

Target (issue 9): a decision with the shield <= 0.3 ms at batch 1.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from daac.eval.export import export_navigator
from daac.eval.factory import make_policy, setup_named
from daac.eval.runner import frozen_episodes, run_episodes
from daac.runtime import Navigator
from daac.safety import Shield, ShieldConfig
from daac.safety.navigator import ShieldedNavigator
from daac.sim.action_sets import ACTION_SETS
from daac.sim.config import LidarConfig, RobotConfig


def median_ms(fn: Callable[[int], object], n: int, calls: int, repeats: int) -> float:
    for j in range(50):  # warm-up (numba, torch)
        fn(j % n)
    runs = []
    for _ in range(repeats):
        t = []
        for j in range(calls):
            t0 = time.perf_counter()
            fn(j % n)
            t.append(time.perf_counter() - t0)
        runs.append(statistics.median(t))
    return statistics.median(runs) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--models", nargs="+", default=["points"], choices=["points", "polyline"])
    ap.add_argument(
        "--batches", type=int, nargs="*", default=[1, 64], help="batch sizes of the eval-path rows"
    )
    ap.add_argument("--shield-actions", help="recovery actions: an action set (spin-stop)")
    ap.add_argument(
        "--hold-margin",
        type=float,
        default=ShieldConfig().hold_margin,
        help="m: ShieldConfig.hold_margin (the held robot's extra clearance; default the default)",
    )
    ap.add_argument("--setup", default="seek", help="composition setup (seek, ensemble, ...)")
    ap.add_argument("--members", type=int, help="runtime rows: a K-member avoid ensemble")
    ap.add_argument("--avoid-weights", help="the setup with this Avoidance network (or ensemble)")
    ap.add_argument(
        "--unfused", action="store_true", help="runtime rows also member by member (as before)"
    )
    args = ap.parse_args()
    torch.set_num_threads(1)  # as the runner does: small nets, shared cores
    res = run_episodes(
        frozen_episodes("cluttered", 20, 200_000),
        make_policy("daac", setup=args.setup, avoid_weights=args.avoid_weights),
        seed=200_000,
        record=True,
    )
    scans = np.concatenate([r.trace.scan[:-1] for r in res if r.trace]).astype(np.float32)
    goals = np.concatenate([r.trace.goal[:-1] for r in res if r.trace]).astype(np.float32)
    rng = np.random.default_rng(0)
    worst = rng.uniform(0.06, 4.0, scans.shape).astype(np.float32)
    tmp = Path(tempfile.mkdtemp())
    avoid = args.avoid_weights
    if args.members and avoid:
        ap.error("--members builds its own ensemble: give it or --avoid-weights")
    if args.members:
        from runtime_speed import perturbed_ensemble

        avoid = str(perturbed_ensemble(tmp / f"avoid-{args.members}", args.members))
    folder = export_navigator(tmp / args.setup, setup_named(args.setup), avoid_weights=avoid)
    print(f"runtime: {Navigator.load(folder).summary()}")
    backends = ["numpy"] + (["onnxruntime"] if Navigator.load(folder).backend != "numpy" else [])
    daac = make_policy("daac", setup=args.setup, avoid_weights=args.avoid_weights)
    for model in args.models:
        config = ShieldConfig(polyline=model == "polyline", hold_margin=args.hold_margin)
        print(f"\n=== the scan as {model}")
        measure(config, daac, folder, backends, scans, goals, worst, args)


def measure(
    config: ShieldConfig,
    daac: object,
    folder: Path,
    backends: list[str],
    scans: np.ndarray,
    goals: np.ndarray,
    worst: np.ndarray,
    args: argparse.Namespace,
) -> None:
    """Print the decision times of one shield configuration."""
    acts = args.shield_actions
    robot = RobotConfig() if acts is None else RobotConfig(actions=ACTION_SETS[acts])
    shield = Shield(robot, LidarConfig(), config)
    shielded = make_policy(
        "daac", setup=args.setup, avoid_weights=args.avoid_weights, shield=config,
        shield_actions=acts,
    )  # fmt: skip
    cfg = shield.config
    print(f"{len(scans)} recorded decisions; margin {cfg.margin:g} m, lead {cfg.lead:g} s,"
          f" tier-3 horizon {cfg.horizon:.3f} s")  # fmt: skip
    for name, sc in (("recorded cluttered scans", scans), ("random scans (worst case)", worst)):
        d = shield.decide(sc.astype(np.float64), np.zeros(len(sc), dtype=np.int64))
        tiers = np.bincount(d.tier, minlength=4) / len(sc)
        print(f"\n{name}: tier 1 (safe for ever) {tiers[1]:.1%}, tier 3 {tiers[3]:.1%},"
              f" no action allowed {tiers[0]:.1%}")  # fmt: skip
        sc64 = sc.astype(np.float64)
        n1 = len(sc)
        variants = [(b, False) for b in backends]
        if args.unfused:
            variants += [(b, True) for b in backends]
        for backend, slow in variants:
            nav = Navigator.load(folder, backend=backend)
            if slow:
                from runtime_speed import unfused

                nav = unfused(nav, folder)
            snav = ShieldedNavigator(nav, config, acts)

            def run_nav(j: int, nav: Navigator = nav, sc: np.ndarray = sc) -> object:
                return nav.act(sc[j], goals[j])

            def run_snav(j: int, snav: ShieldedNavigator = snav, sc: np.ndarray = sc) -> object:
                return snav.act(sc[j], goals[j])

            t_nav = median_ms(run_nav, n1, args.calls, args.repeats)
            t_snav = median_ms(run_snav, n1, args.calls, args.repeats)
            how = ", member by member" if slow else ""
            print(f"  runtime ({backend}{how}), batch  1: Navigator.act {t_nav:.3f} ms,"
                  f" ShieldedNavigator.act {t_snav:.3f} ms per decision")  # fmt: skip

        def run_one(j: int, sc64: np.ndarray = sc64) -> object:
            return shield.decide_one(sc64[j], 0)

        t_one = median_ms(run_one, n1, args.calls, args.repeats)
        print(f"  Shield.decide_one alone: {t_one:.3f} ms")
        for batch in args.batches:
            n = len(sc) // batch
            obs = [
                {
                    "scan": sc[j * batch : (j + 1) * batch],
                    "goal": goals[j * batch : (j + 1) * batch],
                }
                for j in range(n)
            ]
            prop = np.zeros(batch, dtype=np.int64)
            for pol in (daac, shielded):
                pol.reset(batch)  # type: ignore[attr-defined]

            def run_daac(j: int, obs: list = obs) -> object:
                return daac.act(obs[j])  # type: ignore[attr-defined]

            def run_shielded(j: int, obs: list = obs) -> object:
                return shielded.act(obs[j])

            def run_core(j: int, obs: list = obs, prop: np.ndarray = prop) -> object:
                return shield.decide(obs[j]["scan"], prop)

            t_daac = median_ms(run_daac, n, args.calls, args.repeats)
            t_sh = median_ms(run_shielded, n, args.calls, args.repeats)
            t_core = median_ms(run_core, n, args.calls, args.repeats)
            print(f"  batch {batch:2d}: daac {t_daac:.3f} ms, daac+shield {t_sh:.3f} ms,"
                  f" Shield.decide alone {t_core:.3f} ms per call")  # fmt: skip


if __name__ == "__main__":
    main()
