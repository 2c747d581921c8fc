"""Trajectory, timeline and animation pictures of recorded episodes (Agg, no window)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from _policies import Seeker
from daac.agents.networks import AvoidNet, GoalNet
from daac.compose import DAAC, Composer, QDecomposition, TorchQModel
from daac.eval.policy import ComposedPolicy
from daac.eval.runner import EpisodeResult, run_episodes
from daac.eval.trace import load_trace, save_trace
from daac.viz.animation import frame_indices, save_gif
from daac.viz.timeline import plot_timeline
from daac.viz.trajectories import plot_trajectories, trajectory_labels

PNG = b"\x89PNG\r\n\x1a\n"


def _composed(rule: object) -> ComposedPolicy:
    torch.manual_seed(0)
    return ComposedPolicy(Composer(TorchQModel(GoalNet()), TorchQModel(AvoidNet()), rule))  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def corner() -> list[EpisodeResult]:
    """DAAC (untrained) and a scripted seeker on open-corner, recorded, capped short."""
    import dataclasses

    from daac.sim.builtin import load_scenario

    sc = dataclasses.replace(load_scenario("open-corner"), max_steps_per_goal=40)
    daac = run_episodes(sc, _composed(DAAC()), episodes=1, record=True)[0]
    qd = run_episodes(sc, _composed(QDecomposition()), episodes=1, record=True)[0]
    seek = run_episodes(sc, Seeker(), episodes=1, record=True)[0]
    return [daac, qd, seek]


def _is_png(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG


def test_trajectories_png(tmp_path: Path, corner: list[EpisodeResult]) -> None:
    out = plot_trajectories(corner, tmp_path / "fig8.png", title="Fig. 8")
    assert _is_png(out)
    assert trajectory_labels(corner)[0].startswith("daac: ")
    # plain lines only, from traces read back from disk
    back = [load_trace(save_trace(r, tmp_path / f"{k}.npz")) for k, r in enumerate(corner)]
    assert _is_png(plot_trajectories(back, tmp_path / "plain.png", color_by=None))
    assert [p.name for p in tmp_path.glob("*.png.*")] == []  # no temp files left


def test_repeated_outcomes_are_one_legend_entry(corner: list[EpisodeResult]) -> None:
    """Three draws of one outcome, then another: two entries with their counts, not four
    (ten noise seeds each of Fig. 8 made a legend of 21 lines that covered the plot)."""
    from daac.viz.trajectories import trajectory_figure

    daac, _qd, seek = corner
    fig = trajectory_figure([daac, daac, daac, seek])
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    first, last = trajectory_labels([daac, seek])
    assert texts == [f"{first} x 3", last, "start (heading)"]


def test_trajectories_on_a_map(tmp_path: Path) -> None:
    (r,) = run_episodes("turtlebot3-tour", Seeker(), episodes=1, record=True)
    assert _is_png(plot_trajectories(r, tmp_path / "map.png"))


def test_trajectories_need_traces(tmp_path: Path, corner: list[EpisodeResult]) -> None:
    import dataclasses

    bare = dataclasses.replace(corner[0], trace=None)
    with pytest.raises(ValueError, match="record=True"):
        plot_trajectories([bare], tmp_path / "x.png")
    with pytest.raises(ValueError, match="no traces"):
        plot_trajectories([], tmp_path / "x.png")


def test_timeline_png(tmp_path: Path, corner: list[EpisodeResult]) -> None:
    assert _is_png(plot_timeline(corner[0], tmp_path / "timeline.png"))
    assert _is_png(plot_timeline(corner[2].trace, tmp_path / "no_lambda.png"))


def test_timeline_marks_goals(tmp_path: Path) -> None:
    (r,) = run_episodes("goal-training", Seeker(), episodes=1, record=True)
    assert r.trace is not None and len(r.trace.reach_steps) == 1
    assert _is_png(plot_timeline(r, tmp_path / "reach.png"))


def test_gif(tmp_path: Path, corner: list[EpisodeResult]) -> None:
    out = save_gif(corner[0], tmp_path / "run.gif", fps=5, max_frames=6)
    assert out.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    with Image.open(out) as im:
        assert 2 <= im.n_frames <= 6
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]


def test_frame_indices() -> None:
    np.testing.assert_array_equal(frame_indices(5, 10), np.arange(5))
    idx = frame_indices(1001, 200)
    assert len(idx) == 200 and idx[0] == 0 and idx[-1] == 1000 and np.all(np.diff(idx) > 0)
    with pytest.raises(ValueError):
        frame_indices(5, 0)


def test_traces_keep_the_composition_constants(tmp_path: Path) -> None:
    from daac.eval.factory import SETUPS, make_policy
    from daac.eval.runner import run_episodes
    from daac.eval.trace import load_trace, save_trace

    for setup in ("seek", "paper"):
        res = run_episodes("open-corner", make_policy("daac", setup=setup), record=True)[0]
        back = load_trace(save_trace(res, tmp_path / f"{setup}.npz")).trace
        st = SETUPS[setup]
        assert back.policy_params == {
            "k_d": st.k_d, "c_t": st.c_t, "d_close": st.d_close, "d_l": st.d_l,
        }  # fmt: skip
