"""daac.runtime against the torch policy: same actions, and how long a decision takes.

    python benchmarks/runtime_speed.py [--random 100000] [--episodes 40] [--calls 3000]
    python benchmarks/runtime_speed.py --layer-norm [--calls 3000]
    python benchmarks/runtime_speed.py --ensemble [--random 20000] [--calls 3000] [--members 3 5]

For every composition rule (daac, qd, goal, avoid, fixed; setup seek, plus
daac with the paper setup) the policy is exported (`daac export`) and the
Navigator's actions are compared with the torch ComposedPolicy's on
``--random`` random observations (a quarter with every beam within 0.6 m) and
on the observations recorded while the torch DAAC policy drove ``--episodes``
cluttered and three-goals episodes. A disagreement is a *tie* when the torch
fused Q-values of the two actions differ by at most ``TIE_RTOL`` of the row's
largest |Q| (float32 rounding can then pick either).

Then the median wall time of ``Navigator.act`` (batch 1) and ``act_batch``
(batch 64) per backend (numpy, onnxruntime) beside the torch policy's
``act`` (1 torch thread). Targets (issue 12): batch 1 <= 0.05 ms, batch 64 <= 0.2 ms.

``--layer-norm`` times only the Navigator with an Avoidance network of the
``pqn_avoid_ln`` shape (Fig. 2 trunk, 128-wide streams, a LayerNorm before every
ReLU; random weights) beside the same network without the norms (fast_avoid's
shape), both exported with the seek setup.

``--ensemble`` exports the seek setup with its Avoidance network (avoid-seek) alone
and as ensembles (``daac ensemble``) of 2 members (avoid-seek, avoid-robust) and 4
(the two twice: the time does not depend on the weights), compares each with the
torch ensemble policy on ``--random`` observations, and times ``Navigator.act``
(batch 1) and ``act_batch`` (batch 64) per backend, all cases in interleaved rounds.
``--members K ...`` times ensembles of K members instead: the shipped
avoid-seek-ensemble's members, cycled, the copies beyond the first pass perturbed by
seeded noise (:func:`perturbed_ensemble`; K = 3 is the shipped ensemble itself).
Every ensemble is also timed ``unfused``: member by member on numpy, and on a graph
of one subgraph per member and ``Mean`` nodes on onnxruntime (what ran before
daac.runtime.fused / onnx_fused), in the same rounds.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: one core per decision

import numpy as np
import torch

from daac.eval.export import export_navigator
from daac.eval.factory import make_policy, setup_named
from daac.eval.runner import run_episodes
from daac.runtime import Navigator
from daac.sim.builtin import load_scenario

TIE_RTOL = 1e-4
CASES = [("seek", r) for r in ("daac", "qd", "goal", "avoid", "fixed")] + [("paper", "daac")]


class Recorder:
    """Wraps a policy; keeps every observation it is asked about."""

    def __init__(self, inner: object) -> None:
        self.inner, self.name, self.last = inner, "recorder", {}
        self.scans: list[np.ndarray] = []
        self.goals: list[np.ndarray] = []

    def reset(self, num: int) -> None:
        self.inner.reset(num)  # type: ignore[attr-defined]

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.scans.append(np.array(obs["scan"], np.float32))
        self.goals.append(np.array(obs["goal"], np.float32))
        return self.inner.act(obs)  # type: ignore[attr-defined]


def random_obs(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    scan = rng.uniform(0.06, 4.0, (n, 108)).astype(np.float32)
    scan[: n // 4] = rng.uniform(0.06, 0.6, (n // 4, 108))
    goal = np.column_stack([rng.uniform(0, 6, n), rng.uniform(-np.pi, np.pi, n)])
    return scan, goal.astype(np.float32)


def recorded_obs(episodes: int) -> tuple[np.ndarray, np.ndarray]:
    rec = Recorder(make_policy("daac"))
    for name, n in (("cluttered", episodes), ("three-goals", 4)):
        run_episodes(load_scenario(name), rec, episodes=n, seed=7, batch=16)  # type: ignore[arg-type]
    return np.concatenate(rec.scans), np.concatenate(rec.goals)


def agreement(nav: Navigator, policy: object, scan: np.ndarray, goal: np.ndarray) -> str:
    want = policy.composer.decide(scan, goal)  # type: ignore[attr-defined]
    got = nav.decide(scan, goal)
    diff = np.flatnonzero(got.action != want.action)
    rows = np.arange(len(scan))
    scale = np.maximum(1.0, np.abs(want.q).max(axis=1))
    gap = np.abs(want.q[diff, got.action[diff]] - want.q[diff, want.action[diff]]) / scale[diff]
    ties = int((gap <= TIE_RTOL).sum())
    qerr = float(np.max(np.abs(got.q - want.q)[rows] / scale[:, None]))
    share = 100.0 * (len(scan) - len(diff)) / len(scan)
    worst = f", largest gap {gap.max():.1e}" if len(diff) else ""
    return (
        f"{share:8.4f}% same ({len(diff)} differ, {ties} of them ties{worst}); "
        f"max |dQ|/max|Q| {qerr:.1e}"
    )


def median_ms(fn: object, calls: int, repeats: int = 5) -> float:
    for _ in range(100):
        fn()  # type: ignore[operator]
    meds = []
    for _ in range(repeats):
        ts = []
        for _ in range(calls // repeats):
            t0 = time.perf_counter()
            fn()  # type: ignore[operator]
            ts.append(time.perf_counter() - t0)
        meds.append(statistics.median(ts))
    return statistics.median(meds) * 1e3


def layer_norm_timing(calls: int) -> None:
    """Decision time of a LayerNorm Avoidance network vs the same one without norms."""
    from daac.agents.checkpoint import save_checkpoint
    from daac.agents.networks import AvoidNet
    from daac.sim import constants as C

    tmp = Path(tempfile.mkdtemp(prefix="daac-runtime-ln-"))
    s, g = random_obs(64)
    print(f"decision time, median ms ({os.cpu_count()} cores, shared with other work):")
    print(f"{'':34s} {'batch 1':>9s} {'batch 64':>9s}")
    for label, ln in (("plain", False), ("layer_norm", True)):
        torch.manual_seed(0)
        net = AvoidNet(value=[128], advantage=[128], layer_norm=ln)
        model = save_checkpoint(tmp / label, net, {"actions": C.ACTIONS})
        folder = export_navigator(
            tmp / f"nav-{label}", setup_named("seek"), avoid_weights=str(model)
        )
        for backend in ("numpy", "onnxruntime"):
            nav = Navigator.load(folder, backend=backend)
            b1 = median_ms(lambda nav=nav: nav.act(s[0], g[0]), calls)
            b64 = median_ms(lambda nav=nav: nav.act_batch(s, g), calls // 4)
            print(f"Navigator {label:10s} ({backend:11s}) {b1:9.4f} {b64:9.4f}")


def perturbed_ensemble(out: Path, k: int, seed: int = 0, noise: float = 0.1) -> Path:
    """An ensemble folder of ``k`` members: avoid-seek-ensemble's, cycled; member i >= 3 is
    member i % 3 with seeded Gaussian noise of ``noise`` times each array's spread added."""
    import safetensors.numpy

    from daac.agents.ensemble_write import write_ensemble
    from daac.agents.pretrained import weights_path

    shipped = weights_path("avoid-seek-ensemble")
    srcs = sorted(p.parent for p in shipped.glob("m*/model.json"))
    rng = np.random.default_rng(seed)
    members = []
    for i in range(k):
        src = srcs[i % len(srcs)]
        if i < len(srcs):
            members.append(src)
            continue
        m = out.parent / f".{out.name}-m{i}"
        m.mkdir(parents=True)
        arrays = safetensors.numpy.load_file(str(src / "model.safetensors"))
        for name, a in arrays.items():
            if a.dtype.kind == "f" and not name.startswith("obs_"):  # not the input scale
                d = noise * (float(a.std()) or 1.0) * rng.standard_normal(a.shape)
                arrays[name] = (a + d).astype(a.dtype)
        raw = safetensors.numpy.save(arrays)
        (m / "model.safetensors").write_bytes(raw)
        meta = json.loads((src / "model.json").read_text())
        meta["weights"]["sha256"] = hashlib.sha256(raw).hexdigest()  # the pair stays one save
        (m / "model.json").write_text(json.dumps(meta))
        members.append(m)
    return write_ensemble(out, members, "avoid")


def unfused(nav: Navigator, folder: Path) -> Navigator:
    """``nav`` with its ensemble answered member by member: numpy without the fused stream,
    onnxruntime on a graph of one subgraph per member and ``Mean`` nodes (as before
    daac.runtime.fused / onnx_fused)."""
    from daac.runtime.bundle import read_bundle
    from daac.runtime.onnx_graph import OrtNetworks, build_onnx

    nav.avoid_net.fused = None  # type: ignore[union-attr]
    if nav.onnx is not None:
        meta, arrays = read_bundle(folder)
        path = folder.parent / f"{folder.name}-mean.onnx"
        path.write_bytes(build_onnx(meta["networks"], arrays, fuse_members=False))
        nav.onnx = OrtNetworks(path)
    return nav


def ensemble_timing(
    calls: int, n_random: int, members: list[int] | None = None, rounds: int = 5
) -> None:
    """Decision time of exported 2- and 4-member Avoidance ensembles (or ``members``-member
    ones, :func:`perturbed_ensemble`) vs the single network.

    The cases are timed in interleaved rounds (each round times every case once,
    ``calls / rounds`` calls each; the figure is the median over rounds of each
    round's median), so a change in the machine's load falls on all of them alike.
    """
    from daac.agents.ensemble_write import write_ensemble
    from daac.agents.pretrained import weights_path

    tmp = Path(tempfile.mkdtemp(prefix="daac-runtime-ens-"))
    a, b = weights_path("avoid-seek"), weights_path("avoid-robust")
    rs, rg = random_obs(n_random)
    s, g = rs[:64], rg[:64]
    cases: dict[tuple[str, str, int], object] = {}
    builds: list[tuple[str, object]] = [("single", None)]
    if members:
        builds += [(f"{k} members", k) for k in members]
    else:
        builds += [("2 members", [a, b]), ("4 members", [a, b, a, b])]
    for label, what in builds:
        stem = label.replace(" ", "-")
        if isinstance(what, int):
            ref: str | None = str(perturbed_ensemble(tmp / stem, what))
        else:
            ref = str(write_ensemble(tmp / stem, what, "avoid")) if what else None
        folder = export_navigator(tmp / f"nav-{stem}", setup_named("seek"), avoid_weights=ref)
        policy = make_policy("daac", setup="seek", avoid_weights=ref)
        for backend in ("numpy", "onnxruntime"):
            nav = Navigator.load(folder, backend=backend)
            print(f"{label:9s} {backend:11s} random   {agreement(nav, policy, rs, rg)}")
            cases[(label, backend, 1)] = lambda nav=nav: nav.act(s[0], g[0])
            cases[(label, backend, 64)] = lambda nav=nav: nav.act_batch(s, g)
            if ref is not None:  # the same ensemble member by member (before fusing)
                slow = unfused(Navigator.load(folder, backend=backend), folder)
                print(f"{label:9s} {backend:11s} unfused  {agreement(slow, policy, rs, rg)}")
                cases[(f"{label} unfused", backend, 1)] = lambda nav=slow: nav.act(s[0], g[0])
                cases[(f"{label} unfused", backend, 64)] = lambda nav=slow: nav.act_batch(s, g)
    meds: dict[tuple[str, str, int], list[float]] = {k: [] for k in cases}
    for fn in cases.values():
        for _ in range(100):
            fn()  # type: ignore[operator]
    for _ in range(rounds):
        for key, fn in cases.items():
            n = (calls if key[2] == 1 else calls // 4) // rounds
            ts = []
            for _ in range(n):
                t0 = time.perf_counter()
                fn()  # type: ignore[operator]
                ts.append(time.perf_counter() - t0)
            meds[key].append(statistics.median(ts) * 1e3)
    print(f"\ndecision time, median ms ({os.cpu_count()} cores, shared with other work):")
    print(f"{'':10s} {'b1 numpy':>9s} {'b64 numpy':>9s} {'b1 ort':>9s} {'b64 ort':>9s}")
    for label in dict.fromkeys(key[0] for key in cases):
        t = [
            statistics.median(meds[(label, be, n)])
            for be in ("numpy", "onnxruntime")
            for n in (1, 64)
        ]
        print(f"{label:10s} " + " ".join(f"{x:9.4f}" for x in t))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--random", type=int, default=100_000)
    ap.add_argument("--episodes", type=int, default=40, help="cluttered episodes recorded")
    ap.add_argument("--calls", type=int, default=3000)
    ap.add_argument("--layer-norm", action="store_true", help="LN vs plain decision time only")
    ap.add_argument("--ensemble", action="store_true", help="ensembles vs single network only")
    ap.add_argument(
        "--members", type=int, nargs="+", help="with --ensemble: K-member ensembles (perturbed)"
    )
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.layer_norm:
        layer_norm_timing(args.calls)
        return
    if args.ensemble:
        ensemble_timing(args.calls, args.random, args.members)
        return
    rs, rg = random_obs(args.random)
    cs, cg = recorded_obs(args.episodes)
    print(f"observations: {len(rs):,} random, {len(cs):,} recorded (cluttered, three-goals)")
    tmp = Path(tempfile.mkdtemp(prefix="daac-runtime-"))
    for setup, rule in CASES:
        folder = export_navigator(
            tmp / f"{setup}-{rule}", setup_named(setup), rule_name=rule, lam=0.5
        )
        policy = make_policy(rule, setup=setup, lam=0.5)
        for backend in ("numpy", "onnxruntime"):
            nav = Navigator.load(folder, backend=backend)
            for label, (s, g) in (("random", (rs, rg)), ("recorded", (cs, cg))):
                line = agreement(nav, policy, s, g)
                print(f"{rule:6s} {setup:5s} {backend:11s} {label:8s} {line}")
    print(f"\ndecision time, median ms ({os.cpu_count()} cores, shared with other work):")
    print(f"{'':24s} {'batch 1':>9s} {'batch 64':>9s}")
    folder = tmp / "seek-daac"
    s1, g1 = rs[0], rg[0]
    s64, g64 = rs[:64], rg[:64]
    for backend in ("numpy", "onnxruntime"):
        nav = Navigator.load(folder, backend=backend)
        b1 = median_ms(lambda nav=nav: nav.act(s1, g1), args.calls)
        b64 = median_ms(lambda nav=nav: nav.act_batch(s64, g64), args.calls // 4)
        print(f"Navigator ({backend:11s}) {b1:9.4f} {b64:9.4f}")
    pol = make_policy("daac")
    o1 = {"scan": rs[:1], "goal": rg[:1]}
    o64 = {"scan": s64, "goal": g64}
    t1 = median_ms(lambda: pol.act(o1), args.calls)
    t64 = median_ms(lambda: pol.act(o64), args.calls // 4)
    print(f"{'torch ComposedPolicy':24s} {t1:9.4f} {t64:9.4f}")


if __name__ == "__main__":
    main()
