"""Outputs never clobber, never escape their folder, respect the umask (issue 11: 1, 2, 5)."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from daac._io import atomic_open, atomic_write_bytes, check_output_path, ensure_dir, safe_name
from daac.errors import DaacInputError
from daac.sim.scenario_file import load_scenario_file

DAAC = [sys.executable, "-m", "daac.cli"]


def run(
    *args: str, cwd: Path | None = None, umask: int | None = None
) -> subprocess.CompletedProcess:
    def pre() -> None:
        if umask is not None:
            os.umask(umask)

    return subprocess.run(
        [*DAAC, *args], capture_output=True, text=True, cwd=cwd, timeout=600, preexec_fn=pre
    )


def test_dev_full_is_written_through_and_stays_a_device() -> None:
    with pytest.raises(DaacInputError, match=r"/dev/full: cannot write: No space left"):
        atomic_write_bytes("/dev/full", b"{}")
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_cli_json_to_dev_full_keeps_the_device() -> None:
    res = run("eval", "open-corner", "--policy", "goal", "--episodes", "1", "--json", "/dev/full")
    assert res.returncode == 2, res.stderr
    assert res.stderr.startswith("daac: error: /dev/full: cannot write"), res.stderr
    assert "Traceback" not in res.stderr
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)


def test_dev_null_is_written_through() -> None:
    atomic_write_bytes("/dev/null", b"x")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_fifo_is_written_through_not_replaced(tmp_path: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = subprocess.Popen(["cat", str(fifo)], stdout=subprocess.PIPE)
    atomic_write_bytes(fifo, b"hello")
    out, _ = reader.communicate(timeout=30)
    assert out == b"hello"
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_symlink_is_refused_and_left_alone(tmp_path: Path) -> None:
    target = tmp_path / "real.json"
    target.write_text("keep")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    with pytest.raises(DaacInputError, match="symbolic link"):
        atomic_write_bytes(link, b"new")
    assert link.is_symlink() and target.read_text() == "keep"
    res = run("eval", "open-corner", "--policy", "goal", "--episodes", "1", "--json", str(link))
    assert res.returncode == 2 and "symbolic link" in res.stderr, res.stderr
    assert link.is_symlink() and target.read_text() == "keep"


def test_directory_and_file_parent_are_refused(tmp_path: Path) -> None:
    with pytest.raises(DaacInputError, match="is a directory"):
        atomic_write_bytes(tmp_path, b"x")
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(DaacInputError, match="not a folder"):
        check_output_path(f / "out.json")
    with pytest.raises(DaacInputError, match="is a file"):
        ensure_dir(f)
    with pytest.raises(DaacInputError), atomic_open(f / "out.json") as fh:
        fh.write("x")
    assert f.read_text() == "x"


def test_cli_json_to_a_directory_or_under_a_file_and_record_onto_a_file(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    base = ("eval", "open-corner", "--policy", "goal", "--episodes", "1")
    for extra in (("--json", str(tmp_path)), ("--json", str(f / "x.json")), ("--record", str(f))):
        res = run(*base, *extra)
        assert res.returncode == 2, (extra, res.stderr)
        assert res.stderr.startswith("daac: error: "), res.stderr
        assert "Traceback" not in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert f.read_text() == "x"


@pytest.mark.parametrize("mode", [0o644, 0o600, 0o755])
def test_a_replaced_file_keeps_its_mode(tmp_path: Path, mode: int) -> None:
    f = tmp_path / "r.json"
    f.write_text("old")
    f.chmod(mode)
    atomic_write_bytes(f, b"new")
    assert stat.S_IMODE(f.stat().st_mode) == mode and f.read_bytes() == b"new"


def test_new_files_respect_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        atomic_write_bytes(tmp_path / "a", b"x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a").stat().st_mode) == 0o640


def test_cli_outputs_are_0644_under_umask_022(tmp_path: Path) -> None:
    out, rec, pics = tmp_path / "r.json", tmp_path / "rec", tmp_path / "pics"
    res = run(
        "eval", "open-corner", "--policy", "goal", "--episodes", "1",
        "--json", str(out), "--record", str(rec), umask=0o022,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    traces = sorted(rec.glob("*.npz"))
    res = run("render", *map(str, traces), "--out", str(pics), "--gif", umask=0o022)
    assert res.returncode == 0, res.stderr
    files = [out, *traces, *pics.iterdir()]
    assert {p.suffix for p in files} == {".json", ".npz", ".png", ".gif"}
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) == 0o644, p


# -- names used in file names are checked when a scenario loads ----------------------------


def scenario(tmp_path: Path, name: str) -> Path:
    doc = {"name": name, "episodes": [{"start": [0, 0, 0], "goals": [[1, 0]]}]}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("name", ["../../escaped", "/tmp/x", "a\x00b", "..", ".hidden", "a/b"])
def test_scenario_names_that_would_escape_are_refused_at_load(tmp_path: Path, name: str) -> None:
    path = scenario(tmp_path, name)
    with pytest.raises(DaacInputError, match=r"s\.yaml: name: .*cannot be used in a file name"):
        load_scenario_file(path)


def test_cli_record_with_an_escaping_name_writes_nothing_outside(tmp_path: Path) -> None:
    path = scenario(tmp_path, "../../escaped")
    rec = tmp_path / "a" / "b" / "rec"
    res = run("eval", str(path), "--policy", "goal", "--record", str(rec))
    assert res.returncode == 2 and "name" in res.stderr, res.stderr
    assert not (tmp_path / "escaped__goal__0000.npz").exists()
    assert not list(tmp_path.rglob("*.npz"))


def test_good_names_load_and_safe_name_sanitises() -> None:
    assert safe_name("../../x") == "_._.._x"
    assert "/" not in safe_name("/tmp/x") and "\x00" not in safe_name("a\x00b")
    assert safe_name("open-corner") == "open-corner"
    assert not safe_name("..").startswith(".")
