"""benchmarks/value_spread.py --scans: values of recorded scans, one clear error for none."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "value_spread.py"


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, str(SCRIPT), "avoid-seek", "--action-set", "table1", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_scans_mode_prints_the_value_of_recorded_scans(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    np.savez(tmp_path / "a.npz", scan=rng.uniform(0.1, 4.0, size=(30, 108)))
    np.savez(tmp_path / "b.npz", scan=np.full((10, 108), 4.0))
    res = _run("--scans", str(tmp_path))
    assert res.returncode == 0, res.stderr
    assert "avoid-seek: 40 recorded scans (2 traces), V 5th / 50th / 95th" in res.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    res = _run("--scans", str(empty))
    assert res.returncode != 0 and "no .npz traces there" in res.stderr
    assert "Traceback" not in res.stderr
