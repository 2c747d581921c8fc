"""Review 19's `daac render --color` and output names: an array other than lambda is
drawn on a linear scale labelled with its name (V_o < 0, the most dangerous, was
clipped to lambda's log floor under "lambda (danger)"); a (T, K) array such as q is
one error (its column 0 was drawn without a word); traces recorded by `daac eval`
still render."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

from daac.errors import DaacInputError
from daac.eval.trace import load_trace
from daac.records import Trace
from daac.viz.trajectories import trajectory_figure
from test_inputs_cli import in_process, one_line_error


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """One DAAC and one DWA episode, recorded by `daac eval --record` (the runner)."""
    from daac.cli import main

    rec = tmp_path_factory.mktemp("rec")
    for policy in ("daac", "dwa"):
        args = ["eval", "open-corner", "--policy", policy, "--episodes", "1", "--record"]
        assert main([*args, str(rec)]) == 0
    return {p: next(rec.glob(f"*__{p}__*.npz")) for p in ("daac", "dwa")}


def _trace(path: Path) -> Trace:
    tr = load_trace(path).trace
    assert tr is not None
    return tr


def _colouring(fig: Figure) -> tuple[LineCollection, str]:
    """The coloured trajectory of ``fig`` and its colour bar's label."""
    (lc,) = [c for c in fig.axes[0].collections if isinstance(c, LineCollection)]
    return lc, fig.axes[1].get_ylabel()


def test_an_array_but_lambda_is_coloured_linearly_under_its_name(
    recorded: dict[str, Path],
) -> None:
    tr = _trace(recorded["daac"])
    tr.policy_data["v_o"] = tr["v_o"].copy()
    tr.policy_data["v_o"][3] = -5.0  # more dangerous than the rest: the scale's bottom
    lc, label = _colouring(trajectory_figure(tr, color_by="v_o"))
    assert label == "v_o" and not isinstance(lc.norm, LogNorm)
    assert lc.norm.vmin == -5.0 and lc.norm.vmax == tr["v_o"].max()
    np.testing.assert_array_equal(lc.get_array(), tr["v_o"])  # as recorded, not clipped
    lc, label = _colouring(trajectory_figure(tr))  # lambda keeps its log scale
    assert label == "lambda (danger)" and isinstance(lc.norm, LogNorm)


def test_nan_steps_are_grey_and_said_so(recorded: dict[str, Path]) -> None:
    tr = _trace(recorded["daac"])
    tr.policy_data["x"] = np.where(np.arange(tr.steps) % 2, np.nan, 1.0)
    lc, label = _colouring(trajectory_figure(tr, color_by="x"))
    assert label == "x (grey: NaN or inf)"
    assert np.ma.count_masked(lc.get_array()) == tr.steps // 2
    tr.policy_data["x"] = np.full(tr.steps, np.nan)
    with pytest.raises(DaacInputError, match=r"last\.x: holds no finite value"):
        trajectory_figure(tr, color_by="x")


@pytest.mark.parametrize("name", ["q", "q_g", "q_o"])
def test_a_value_per_action_is_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, recorded: dict[str, Path], name: str
) -> None:
    out = tmp_path / "pics"
    trace = recorded["daac"]
    res = in_process(capsys, "render", str(trace), "--out", str(out), "--color", name)
    line = one_line_error(res, f"{trace}: last.{name}: shape (", ", 5) (expected one real value")
    assert line.endswith(": lam, v_o, none)"), line
    assert not out.exists()


def test_recorded_episodes_render(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, recorded: dict[str, Path]
) -> None:
    """DAAC (lam, v_o, q...) and DWA (booleans, -inf scores) as `daac eval` wrote them,
    overlaid, with timelines and GIFs; DWA coloured by a boolean array."""
    out = tmp_path / "pics"
    both = [str(recorded["daac"]), str(recorded["dwa"])]
    for color in ("lam", "v_o"):
        res = in_process(capsys, "render", *both, "--out", str(out), "--gif", "--color", color)
        assert res.returncode == 0, res.stderr
    assert len(list(out.glob("*.png"))) == 3 and len(list(out.glob("*.gif"))) == 2
    res = in_process(capsys, "render", both[1], "--out", str(out), "--color", "fallback")
    assert res.returncode == 0, res.stderr


def test_traces_named_alike_are_refused(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, recorded: dict[str, Path]
) -> None:
    """Their pictures are named after them: the second overwrote the first's."""
    out = tmp_path / "pics"
    trace = recorded["daac"]
    res = in_process(capsys, "render", str(trace), str(trace), "--out", str(out))
    one_line_error(res, f"{trace}: traces: given twice (expected traces of distinct file names")
    (tmp_path / "b").mkdir()
    twin = Path(shutil.copy(trace, tmp_path / "b"))
    res = in_process(capsys, "render", str(trace), str(twin), "--out", str(out))
    line = one_line_error(res, f"{twin}: traces: named like {trace}")
    assert line.endswith("; copy or link one of them under another name")
    assert not out.exists()
