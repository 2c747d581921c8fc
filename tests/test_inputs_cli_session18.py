"""Review 18's bad CLI inputs: each one line ``daac: error: ...`` (exit 2), before any work.

A file where a folder is expected (--run-dir, render's and sweep's --out), seeds out of
range in configs and sweep specs, a replay larger than the machine, a run stopped before
its first checkpoint, and options that do nothing for the chosen policy.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from daac.errors import DaacInputError

SEED_RANGE = "(expected a seed in 0..9223372036854775807)"


def in_process(capsys: pytest.CaptureFixture[str], *args: str) -> subprocess.CompletedProcess[str]:
    """``daac ARGS`` run by :func:`daac.cli.main` in this process (no interpreter start)."""
    from daac.cli import main

    try:
        rc = main(list(args))
    except SystemExit as e:  # argparse
        rc = int(e.code or 0)
    out = capsys.readouterr()
    return subprocess.CompletedProcess(list(args), rc, out.out, out.err)


def one_line_error(res: subprocess.CompletedProcess[str], *needles: str) -> str:
    """The one ``daac: error:`` line of a refused command (exit 2), holding every needle."""
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("daac: error: "), res.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def afile(tmp_path: Path) -> Path:
    """A plain file where a folder is expected."""
    f = tmp_path / "afile.txt"
    f.write_text("x\n")
    return f


@pytest.fixture
def no_ray(monkeypatch: pytest.MonkeyPatch) -> None:
    """``import ray`` fails: a check that is not reached before Ray would not start it."""
    monkeypatch.setitem(sys.modules, "ray", None)


# -- item 2: a file where a folder is expected -------------------------------------------


@pytest.mark.parametrize("sub", [False, True])
def test_train_run_dir_onto_a_file(
    capsys: pytest.CaptureFixture[str], afile: Path, sub: bool
) -> None:
    run_dir = afile / "sub" if sub else afile
    args = ("train", "goal", "--preset", "fast_goal", "--run-dir", str(run_dir), "--episodes", "1")
    line = one_line_error(in_process(capsys, *args, "--quiet", "--no-plot"), str(run_dir))
    assert ("a parent is a file" if sub else "is a file, not an --run-dir folder") in line
    assert afile.read_text() == "x\n"


def test_train_run_dir_onto_a_file_with_resume(
    capsys: pytest.CaptureFixture[str], afile: Path
) -> None:
    """Not 'nothing to resume' under a file: the file is the problem."""
    res = in_process(capsys, "train", "goal", "--run-dir", str(afile), "--resume")
    one_line_error(res, f"{afile}: is a file, not an --run-dir folder (expected a folder)")


@pytest.mark.parametrize("sub", [False, True])
def test_render_out_onto_a_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, afile: Path, sub: bool
) -> None:
    out = afile / "sub" if sub else afile
    res = in_process(capsys, "render", str(tmp_path / "none.npz"), "--out", str(out))
    line = one_line_error(res, str(out))  # before the traces are read
    assert ("a parent is a file" if sub else "is a file, not an --out folder") in line


def test_sweep_out_onto_a_file_is_refused_before_the_spec_and_ray(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, afile: Path, no_ray: None
) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text("skill: goal\npreset: fast_goal\nseeds: [0]\n")
    for out in (afile, afile / "sub"):
        one_line_error(in_process(capsys, "sweep", str(spec), "--out", str(out)), str(out))


@pytest.mark.parametrize("sub", [False, True])
def test_run_sweep_out_onto_a_file_before_ray(afile: Path, no_ray: None, sub: bool) -> None:
    """The function the CLI calls refuses it too, before ``import ray`` (blocked here)."""
    from daac.sweep.ray_runner import run_sweep
    from daac.sweep.spec import SweepSpec

    spec = SweepSpec(skill="goal", preset="fast_goal", seeds=(0,))
    with pytest.raises(DaacInputError, match="a parent is a file" if sub else "is a file"):
        run_sweep(spec, afile / "sub" if sub else afile)
    assert afile.read_text() == "x\n"
