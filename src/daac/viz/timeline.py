"""One episode over time: lambda, V_o, the action taken and the nearest lidar return.

Time is ``step * dt`` seconds (dt from the trace); dotted vertical lines mark
the moments a goal was reached. Panels whose data the policy did not record
(``lam``, ``v_o``: only composed policies have them) say so.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from daac.viz._common import as_trace, clip_lambda, new_figure, outcome_label, save_figure

ACTION_NAMES = ("straight", "left", "right", "sharp left", "sharp right")  # Table 1 order


def plot_timeline(trace: Any, out_png: str | Path, title: str | None = None) -> Path:
    """Draw lambda (log scale), V_o, the action index and the minimum scan range vs time."""
    tr = as_trace(trace)
    t = np.arange(tr.steps) * tr.dt  # decision t is taken at time t * dt
    fig = new_figure(7.5, 7.0)
    axes = fig.subplots(4, 1, sharex=True)
    ax_lam, ax_v, ax_a, ax_r = axes

    if "lam" in tr.policy_data and tr.steps:
        ax_lam.plot(t, clip_lambda(tr["lam"]).reshape(tr.steps, -1)[:, 0], color="#6a4c93", lw=1.4)
        ax_lam.set_yscale("log")
        ax_lam.axhline(1.0, color="0.6", lw=0.8, ls="--")
    else:
        ax_lam.text(
            0.5, 0.5, "no lambda recorded", ha="center", va="center", transform=ax_lam.transAxes
        )
    ax_lam.set_ylabel("lambda")

    if "v_o" in tr.policy_data and tr.steps:
        ax_v.plot(t, np.asarray(tr["v_o"]).reshape(tr.steps, -1)[:, 0], color="#2a9d8f", lw=1.4)
        c_t = tr.policy_params.get("c_t")
        if c_t is not None:  # DAAC's threshold, as the recorded policy used it
            ax_v.axhline(c_t, color="0.6", lw=0.8, ls="--", label=f"c_T = {c_t:g}")
            ax_v.legend(loc="best", fontsize=7)
    else:
        ax_v.text(0.5, 0.5, "no V_o recorded", ha="center", va="center", transform=ax_v.transAxes)
    ax_v.set_ylabel("V_o")

    if tr.steps:
        ax_a.step(t, tr.action, where="post", color="#e76f51", lw=1.4)
    n_act = max(len(ACTION_NAMES), int(tr.action.max()) + 1 if tr.steps else 0)
    ax_a.set_yticks(range(n_act))
    ax_a.set_yticklabels(
        [f"{i} {ACTION_NAMES[i]}" if i < len(ACTION_NAMES) else str(i) for i in range(n_act)],
        fontsize=7,
    )
    ax_a.set_ylim(-0.5, n_act - 0.5)
    ax_a.set_ylabel("action")

    ax_r.plot(tr.time, np.asarray(tr.scan, dtype=np.float64).min(axis=1), color="#264653", lw=1.2)
    ax_r.set_ylabel("min range (m)")
    ax_r.set_xlabel("time (s)")

    for k, step in enumerate(tr.reach_steps):
        for ax in axes:
            ax.axvline(step * tr.dt, color="#2a9d8f", ls=":", lw=1.2)
        ax_lam.annotate(
            f"goal {k + 1}",
            (step * tr.dt, 1.0),
            xycoords=("data", "axes fraction"),
            fontsize=7,
            ha="right",
            va="top",
            rotation=90,
        )
    fig.suptitle(title if title is not None else f"{tr.scenario}  {outcome_label(tr)}", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, out_png)
