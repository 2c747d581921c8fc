"""`daac plot curves RUN1 RUN2 ...`: mean over runs and its 95% band."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from daac.errors import DaacInputError
from daac.viz.seed_curves import mean_band, plot_seed_curves


def _run(folder: Path, returns: list[float], steps_per_episode: int = 10) -> Path:
    folder.mkdir(parents=True)
    rows = ["episode,env_steps,return,length,epsilon,wall_time,outcome"]
    rows += [
        f"{i + 1},{(i + 1) * steps_per_episode},{r},10,0.1,{i * 0.5},success"
        for i, r in enumerate(returns)
    ]
    (folder / "episodes.csv").write_text("\n".join(rows) + "\n")
    return folder


def test_mean_band_is_the_t_interval_of_the_mean() -> None:
    x = np.arange(10.0)
    curves = [(x, np.full(10, 1.0)), (x, np.full(10, 3.0)), (x + 0.5, np.full(10, 5.0))]
    grid, mean, lo, hi = mean_band(curves, points=5)
    assert grid[0] == 0.5 and grid[-1] == 9.0  # only where every run has data
    assert mean == pytest.approx(np.full(5, 3.0))
    half = 4.3027 * 2.0 / np.sqrt(3)  # t(2) 0.975 quantile x std 2 / sqrt(3)
    assert lo == pytest.approx(np.full(5, 3.0 - half), abs=1e-3)
    assert hi == pytest.approx(np.full(5, 3.0 + half), abs=1e-3)


def test_plot_over_seeds_and_errors(tmp_path: Path) -> None:
    a = _run(tmp_path / "a", [float(i) for i in range(30)])
    b = _run(tmp_path / "b", [float(i) + 2 for i in range(40)])
    out = plot_seed_curves([a, b], tmp_path / "band.png", x="env_steps")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(DaacInputError, match="at least two runs"):
        plot_seed_curves([a], tmp_path / "x.png")
    with pytest.raises(DaacInputError, match=r"missing.*|episodes\.csv"):
        plot_seed_curves([a, tmp_path / "none"], tmp_path / "x.png")
    far = tmp_path / "far"
    far.mkdir()
    (far / "episodes.csv").write_text(
        "episode,env_steps,return,length,epsilon,wall_time,outcome\n"
        "1,100000,1,10,0.1,0,success\n2,100010,1,10,0.1,1,success\n"
    )
    with pytest.raises(DaacInputError, match="do not overlap"):
        plot_seed_curves([a, far], tmp_path / "x.png", x="env_steps")


def test_cli_plot_curves_over_two_runs(tmp_path: Path) -> None:
    a = _run(tmp_path / "a", [float(i % 7) for i in range(25)])
    b = _run(tmp_path / "b", [float(i % 5) for i in range(25)])
    out = tmp_path / "curves.png"
    res = subprocess.run(
        [sys.executable, "-m", "daac.cli", "plot", "curves", str(a), str(b), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    assert out.stat().st_size > 1000
