"""``daac demo``: the composed DAAC agent, with the shipped weights, drives the paper's scenarios.

It runs DAAC through the three successive goals of Fig. 9 and, beside QD,
out of the open corner of Fig. 8; prints the metrics; and writes the
trajectory pictures (coloured by lambda), the lambda timeline and a GIF into
one folder. Each run is printed again with DAAC behind the safety shield
(``daac eval --shield``, docs/shield.md) beside it, so the output shows what the
shield changes: its clearance, goals and the crashes over 10 seeds; and once
more behind the shield with recovery actions (``--shield-actions spin-stop``:
the shield may also stop and turn in place, the policy still picks among
Table 1's five). No training; about 17 CPU s once numba's kernels are cached.
The composed policies use the default composition setup
(``daac.eval.factory.SETUPS``, ``partner-crops``): the shipped goal network and four
``fast_avoid_partner_berth_crops`` seeds answered by their mean (docs/TRAINING.md,
"Session 21").
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from daac._io import check_dir, ensure_dir
from daac.eval.factory import DEFAULT_SETUP, SETUPS, make_policy
from daac.eval.metrics import format_rate, summarize
from daac.eval.policy import Policy
from daac.eval.runner import EpisodeResult, run_episodes
from daac.eval.trace import save_trace
from daac.safety import ShieldConfig

RECOVERY = "spin-stop"  # the action set whose stop and in-place turns the shield may add


def _row(r: EpisodeResult) -> str:
    return (
        f"{r.scenario:12s} {r.policy:21s} {r.outcome:9s} goals {r.goals_reached}/{r.num_goals}"
        f"  steps {r.steps:4d}  path {r.path_length:5.2f} m  SPL {r.spl:.2f}"
        f"  min clearance {r.min_clearance:.3f} m"
    )


def _clear(s: dict[str, Any]) -> str:
    """The mean of the episodes' min clearances, metres."""
    return f"{s['mean_min_clearance']:.3f} m (mean)"


def run_demo(
    out_dir: str | Path = "demo-out",
    seed: int = 0,
    gif: bool = True,
    weights_dir: str | Path | None = None,
    goal_weights: str | Path | None = None,
    avoid_weights: str | Path | None = None,
) -> dict[str, object]:
    """Run the demo and write its pictures; returns the metrics it printed.

    ``goal_weights`` / ``avoid_weights``: the user's own networks (a shipped name,
    a model folder or a training run folder; see ``make_policy``).
    """
    from daac.viz.animation import save_gif
    from daac.viz.timeline import plot_timeline
    from daac.viz.trajectories import plot_trajectories

    t0 = time.perf_counter()
    out = check_dir(out_dir)  # a file in the way: refused now; the folder made once the
    # networks load, so a bad --weights leaves no empty folder behind

    def policy(name: str, shield: bool = False, actions: str | None = None) -> Policy:
        return make_policy(
            name, weights_dir=weights_dir, goal_weights=goal_weights,
            avoid_weights=avoid_weights, shield=shield, shield_actions=actions,
        )  # fmt: skip

    daac, qd, shielded = policy("daac"), policy("qd"), policy("daac", shield=True)
    recovering = policy("daac", shield=True, actions=RECOVERY)
    ensure_dir(out)

    three, three_shielded, three_recovering = (
        run_episodes("three-goals", p, seed=seed, batch=1, record=True)[0]
        for p in (daac, shielded, recovering)
    )
    corner = [
        run_episodes("open-corner", p, seed=seed, batch=1, record=True)[0]
        for p in (daac, shielded, recovering, qd)
    ]
    corner_seeds = {
        p.name: summarize(run_episodes("open-corner", p, episodes=10, seed=seed))
        for p in (daac, shielded, recovering, qd)
    }

    st = SETUPS[DEFAULT_SETUP]
    clip = f"scan clipped at {st.d_l:g} m" if st.d_l else "raw scan"
    print(
        f"Danger-aware adaptive composition, setup '{DEFAULT_SETUP}':"
        f" {goal_weights or 'shipped goal'} + {avoid_weights or st.avoid_weights} networks,"
        f" k_D {st.k_d:g}, c_T {st.c_t:g}, D_g {st.d_close:g} m,"
        f" {clip}\n"
    )
    for r in (three, three_shielded, three_recovering, *corner):
        print(_row(r))
    print("\nopen-corner over 10 lidar-noise seeds:")
    for name, s in corner_seeds.items():
        rates = [
            f"{k} {format_rate(s[f'{k}_rate'], s.get(f'{k}_ci'))}"
            for k in ("success", "collision", "timeout")
        ]
        print(f"  {name:21s} " + "  ".join(rates) + f"  min clearance {_clear(s)}")
    print(
        f"\n{shielded.name}: the same DAAC behind the safety shield (daac eval --shield):"
        f" an action runs only if the robot keeps more than {ShieldConfig().margin:g} m"
        " from every obstacle point of the scan along it and along an escape\n(docs/shield.md)."
    )
    plain, safe = corner_seeds[daac.name], corner_seeds[shielded.name]
    print(
        f"What --shield changed here: three-goals {three.goals_reached} -> "
        f"{three_shielded.goals_reached} of {three.num_goals} goals, min clearance"
        f" {three.min_clearance:.3f} -> {three_shielded.min_clearance:.3f} m; open-corner"
        f" collisions {plain['collision_rate']:.0%} -> {safe['collision_rate']:.0%},"
        f" mean min clearance {plain['mean_min_clearance']:.3f} ->"
        f" {safe['mean_min_clearance']:.3f} m."
    )
    rec = corner_seeds[recovering.name]
    print(
        f"{recovering.name}: the same shield, which may also stop and turn in place"
        f" (--shield-actions {RECOVERY}; DAAC still picks among Table 1's five actions):"
        f" three-goals {three_recovering.goals_reached} of {three.num_goals} goals, min"
        f" clearance {three_recovering.min_clearance:.3f} m; open-corner collisions"
        f" {rec['collision_rate']:.0%}, success {rec['success_rate']:.0%}."
    )

    files = [
        plot_trajectories(
            [three],
            out / "three-goals-trajectory.png",
            title="three-goals (Fig. 9): DAAC, coloured by lambda",
        ),
        plot_timeline(
            three,
            out / "three-goals-lambda-timeline.png",
            title="three-goals: lambda, V_o and actions",
        ),
        plot_trajectories(
            corner,
            out / "open-corner-daac-vs-qd.png",
            title="open-corner (Fig. 8): DAAC, behind the shield (and its recovery), QD",
            color_by=None,
        ),
    ]
    for r in (three, three_shielded, three_recovering, *corner):
        files.append(save_trace(r, out / "traces" / f"{r.scenario}__{r.policy}.npz"))
    if gif:
        files.append(save_gif(three, out / "three-goals.gif", fps=10, max_frames=120))
    print(f"\nwrote {len(files)} files to {out.resolve()}/ in {time.perf_counter() - t0:.1f} s:")
    for f in files:
        print(f"  {Path(f).relative_to(out) if Path(f).is_relative_to(out) else f}")
    return {
        "three-goals": three.to_dict(),
        "three-goals-shield": three_shielded.to_dict(),
        "three-goals-shield-recovery": three_recovering.to_dict(),
        "open-corner": [r.to_dict() for r in corner],
        "open-corner-10-seeds": corner_seeds,
    }
