"""Draw docs/img's Fig. 8 and Fig. 9 pictures with a composition setup (default: the default).

python docs/scripts/fig_pictures.py [--setup NAME] [--out DIR]

Fig. 8: DAAC and QD out of the open corner, lidar-noise seeds 0-9 each (the
bench's open-corner episodes). Fig. 9: DAAC through the three goals, noise seed
0 (``daac demo``'s run), coloured by lambda, and its lambda / V_o / action timeline.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from daac.eval.factory import make_policy
from daac.eval.runner import run_episodes
from daac.eval.setups import DEFAULT_SETUP, SETUPS
from daac.viz.timeline import plot_timeline
from daac.viz.trajectories import plot_trajectories

OUT = Path(__file__).resolve().parents[1] / "img"
SEED = 0  # Fig. 9's noise seed and Fig. 8's first one, as `daac demo` and `daac bench` use


def draw(setup: str = DEFAULT_SETUP, out: Path = OUT) -> list[Path]:
    """The three pictures for ``setup``; returns their paths."""
    daac, qd = make_policy("daac", setup=setup), make_policy("qd", setup=setup)
    corner = [
        r
        for p in (daac, qd)
        for r in run_episodes("open-corner", p, episodes=10, seed=SEED, record=True)
    ]
    three = run_episodes("three-goals", daac, seed=SEED, batch=1, record=True)[0]
    for r in (*corner, three):
        print(f"{r.scenario:12s} {r.policy:5s} {r.outcome:9s} goals {r.goals_reached}/{r.num_goals}"
              f"  steps {r.steps}")  # fmt: skip
    return [
        plot_trajectories(
            corner,
            out / "fig8-open-corner-daac-vs-qd.png",
            title=f"open-corner (Fig. 8): DAAC vs QD ({setup}),\n10 lidar-noise seeds each",
            color_by=None,
        ),
        plot_trajectories(
            [three],
            out / "fig9-three-goals-daac.png",
            title=f"three-goals (Fig. 9): DAAC ({setup}),\ncoloured by lambda",
        ),
        plot_timeline(
            three,
            out / "fig9-three-goals-timeline.png",
            title=f"three-goals: lambda, V_o and actions (DAAC, setup {setup})",
        ),
    ]


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setup", default=DEFAULT_SETUP, choices=sorted(SETUPS))
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for f in draw(args.setup, args.out):
        print(f)
