"""Trace pictures mark the obstacles the planner's map did not show (orange), from a count
the trace keeps, and their legends say what orange means (only when there are any);
traces recorded before it was kept load and draw as before."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from _policies import Seeker
from daac.errors import DaacInputError
from daac.eval.planned import PlannedPolicy
from daac.eval.runner import run_episodes
from daac.eval.trace import load_trace, save_trace
from daac.records import Trace, WorldGeometry
from daac.sim.builtin import load_scenario
from daac.sim.world import Circle
from daac.viz.animation import gif_background
from daac.viz.trajectories import plot_trajectories, trajectory_figure
from daac.viz.unmapped import UNMAPPED_LABEL

ORANGE = np.array([1.0, 0.498, 0.055])  # matplotlib's tab:orange


def _orange_pixels(png: Path) -> int:
    rgb = mpimg.imread(png)[..., :3]
    return int((np.abs(rgb - ORANGE).max(axis=-1) < 0.03).sum())


def _says_unmapped(trace: Trace) -> tuple[bool, bool]:
    """Whether the trajectory picture's legend, and the GIF's, name the orange obstacles."""
    fig = trajectory_figure(trace)
    in_png = UNMAPPED_LABEL in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    _, ax = gif_background(trace)
    legend = ax.get_legend()
    in_gif = legend is not None and UNMAPPED_LABEL in [t.get_text() for t in legend.get_texts()]
    return in_png, in_gif


def _without_unmapped(src: Path, dst: Path) -> Path:
    """``src`` as a trace from before session 10: no ``unmapped`` in its metadata."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "meta.npy":
                import io

                meta = json.loads(str(np.load(io.BytesIO(data))))
                del meta["trace"]["unmapped"]
                buf = io.BytesIO()
                np.save(buf, np.array(json.dumps(meta)))
                data = buf.getvalue()
            zout.writestr(item, data)
    return dst


def test_traces_keep_and_draw_the_unmapped_obstacles(tmp_path: Path) -> None:
    sc = load_scenario("turtlebot3-world-unmapped")
    (res,) = run_episodes(sc, PlannedPolicy(Seeker()), episodes=1, seed=123, record=True)
    assert res.trace is not None
    clutter = res.trace.world.unmapped_obstacles()
    ep = sc.episode(0, np.random.default_rng([123, 0]))
    assert len(clutter) == len(ep.world.obstacles) > 0  # the map's are all in the grid
    n_disc = sum(isinstance(o, Circle) for o in ep.world.obstacles)
    assert res.trace.world.unmapped == (n_disc, len(ep.world.obstacles) - n_disc)
    path = save_trace(res, tmp_path / "ep.npz")
    back = load_trace(path).trace
    assert back is not None and back.world.unmapped == res.trace.world.unmapped
    assert [type(o) for o in back.world.unmapped_obstacles()] == [type(o) for o in clutter]
    png = plot_trajectories(back, tmp_path / "ep.png")
    assert _orange_pixels(png) > 50
    assert _says_unmapped(back) == (True, True)  # the legends say what orange is
    # the same trace without the count (an older one): it loads, nothing is marked
    old = load_trace(_without_unmapped(path, tmp_path / "old.npz")).trace
    assert old is not None and old.world.unmapped == (0, 0)
    assert old.world.unmapped_obstacles() == ()
    assert _orange_pixels(plot_trajectories(old, tmp_path / "old.png")) == 0
    assert _says_unmapped(old) == (False, False)  # nothing orange: no legend entry


def test_a_world_without_a_known_map_marks_nothing_and_bad_counts_are_refused(
    tmp_path: Path,
) -> None:
    sc = load_scenario("turtlebot3-world")
    (res,) = run_episodes(sc, PlannedPolicy(Seeker()), episodes=1, seed=1, record=True)
    assert res.trace is not None and res.trace.world.unmapped == (0, 0)
    assert _says_unmapped(res.trace) == (False, False)
    world = load_scenario("turtlebot3-world-unmapped").episode(0, np.random.default_rng(4)).world
    geo = WorldGeometry.from_world(world)  # no known map given: nothing counted
    assert geo.unmapped == (0, 0)
    res.trace.world = WorldGeometry.from_world(world, world)  # the map knows them all
    assert res.trace.world.unmapped == (0, 0)
    res.trace.world.unmapped = (len(res.trace.world.circles) + 1, 0)
    path = save_trace(res, tmp_path / "bad.npz")
    with pytest.raises(DaacInputError, match=r"meta\.trace\.unmapped"):
        load_trace(path)


def test_a_known_map_that_is_not_the_worlds_first_obstacles_marks_nothing() -> None:
    """A Python-built Episode may list its obstacles in any order: when the planner's
    obstacles are not the world's first ones, no obstacle is marked as unmapped (rather
    than the wrong ones)."""
    from daac.sim.world import Circle, World

    a, b = Circle((0.0, 0.0), 0.3), Circle((3.0, 0.0), 0.3)
    both = World(obstacles=(a, b))
    assert WorldGeometry.from_world(both, World(obstacles=(a,))).unmapped == (1, 0)  # b: a disc
    assert WorldGeometry.from_world(both, World(obstacles=(b,))).unmapped == (0, 0)
