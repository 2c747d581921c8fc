"""Learning-curve plot (Figs. 6, 7) from episodes.csv."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from daac.errors import DaacInputError
from daac.viz.curves import moving_average, plot_curves


def test_moving_average_is_trailing() -> None:
    assert moving_average(np.array([1.0, 2.0, 3.0, 4.0]), 2).tolist() == [1.0, 1.5, 2.5, 3.5]
    assert moving_average(np.arange(20.0), 10)[-1] == pytest.approx(14.5)


def test_plot_curves_writes_a_png(tmp_path: Path) -> None:
    rows = ["episode,env_steps,return,length,epsilon,wall_time"]
    rows += [
        f"{i},{i * 10},{np.sin(i / 5) + i / 50:.4f},10,0.5,{i * 0.1:.2f}" for i in range(1, 60)
    ]
    (tmp_path / "episodes.csv").write_text("\n".join(rows) + "\n")
    out = plot_curves(tmp_path, tmp_path / "plots" / "curve.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_missing_log(tmp_path: Path) -> None:
    with pytest.raises(DaacInputError, match=r"episodes\.csv"):
        plot_curves(tmp_path, tmp_path / "x.png")
