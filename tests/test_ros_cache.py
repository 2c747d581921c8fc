"""The ROS nodes' default-export cache: stale digest folders are pruned, safely (no ROS)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from daac.ros import cache

DAY = 86400.0


def _digest(parent: Path, name: str, age: float, export: bool = True) -> Path:
    """A cache-like folder ``age`` seconds old (navigator.json inside if ``export``)."""
    d = parent / name
    d.mkdir()
    if export:
        (d / "navigator.json").write_text("{}")
    (d / "goal.safetensors").write_bytes(b"x")
    t = time.time() - age
    os.utime(d, (t, t))
    return d


def _hex(i: int) -> str:
    return f"{i:012x}"


def test_prune_keeps_the_newest_the_recent_and_what_is_not_the_caches(tmp_path: Path) -> None:
    cur = _digest(tmp_path, f"daac-navigator-ensemble-{_hex(1)}", 0)
    recent = _digest(tmp_path, f"daac-navigator-ensemble-{_hex(2)}", 60)  # newest other
    loading = _digest(tmp_path, f"daac-navigator-seek-{_hex(3)}", 600)  # inside the grace
    old = [
        _digest(tmp_path, f"daac-navigator-ensemble5-{_hex(4 + i)}", (8 + i) * DAY)
        for i in range(3)
    ]
    lookalike = _digest(tmp_path, f"daac-navigator-x-{_hex(9)}", 30 * DAY, export=False)
    other = _digest(tmp_path, "my-runs", 30 * DAY)
    wrong_name = _digest(tmp_path, "daac-navigator-ensemble-notahexdigest", 30 * DAY)
    (tmp_path / "elsewhere").mkdir()
    target = _digest(tmp_path / "elsewhere", "kept", 30 * DAY)  # a symlink's target
    link = tmp_path / f"daac-navigator-ensemble-{_hex(10)}"
    link.symlink_to(target, target_is_directory=True)
    file_named = tmp_path / f"daac-navigator-ensemble-{_hex(11)}"
    file_named.write_text("not a folder")
    stale_tmp = _digest(
        tmp_path, f".daac-navigator-ensemble-{_hex(12)}.tmp-ab12_x9z", 2 * DAY, False
    )
    writing = _digest(tmp_path, f".{cur.name}.tmp-k2j3h4g5", 60, export=False)  # being written

    removed = cache.prune_cache(cur, keep=2, grace=3600.0, stale=DAY)

    assert sorted(removed) == sorted([*old, stale_tmp])
    for gone in (*old, stale_tmp):
        assert not gone.exists()
    for kept in (cur, recent, loading, lookalike, other, wrong_name, target, writing):
        assert (kept / "goal.safetensors").exists()
    assert link.is_symlink() and file_named.is_file()
    assert not [p for p in tmp_path.iterdir() if ".old-" in p.name]  # nothing half-removed
    assert cache.prune_cache(cur, keep=2, grace=3600.0, stale=DAY) == []


def test_prune_keeps_the_newest_k_even_when_old(tmp_path: Path) -> None:
    """Outside the grace, the newest ``keep`` (the current one counted) still stay."""
    cur = _digest(tmp_path, f"daac-navigator-ensemble-{_hex(1)}", 0)
    by_age = [
        _digest(tmp_path, f"daac-navigator-ensemble-{_hex(2 + i)}", (2 + i) * DAY) for i in range(4)
    ]
    removed = cache.prune_cache(cur, keep=3, grace=3600.0)
    assert sorted(removed) == sorted(by_age[2:])
    assert all(p.exists() for p in by_age[:2]) and cur.exists()


def test_a_new_default_export_prunes_the_old_ones(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """default_navigator: writing a new digest folder removes stale siblings (and this
    user's stale folders where the cache lived before, the temporary folder itself); a
    cache hit only marks its folder used (its mtime), so the pruning of another node
    keeps it."""
    import tempfile

    from daac.runtime import Navigator

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    home = tmp_path / f"daac-{os.getuid()}"
    home.mkdir(mode=0o700)
    old = [_digest(home, f"daac-navigator-ensemble-{_hex(i)}", (3 + i) * DAY) for i in range(4)]
    lookalike = _digest(home, f"daac-navigator-ensemble-{_hex(99)}", 9 * DAY, export=False)
    legacy = _digest(tmp_path, f"daac-navigator-ensemble-{_hex(50)}", 2 * DAY)
    legacy_recent = _digest(tmp_path, f"daac-navigator-ensemble-{_hex(51)}", 60)
    first = cache.default_navigator()
    assert first.parent == home
    assert Navigator.load(first, backend="numpy").avoid_members >= 1
    kept = old[: cache.CACHE_KEEP - 1]  # the newest others, up to CACHE_KEEP with the new one
    assert sorted(p for p in home.iterdir()) == sorted([first, *kept, lookalike])
    assert not legacy.exists() and legacy_recent.exists()
    t = time.time() - 5 * DAY
    os.utime(first, (t, t))
    assert cache.default_navigator() == first
    assert time.time() - first.stat().st_mtime < 600  # used now


def test_the_cache_lives_in_a_private_folder_that_no_one_else_can_plant(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The cache's home is made 0700; one another user can write into (or, run as root,
    one another user owns, or a symlink) is not used: the default setup is exported
    afresh into a new private folder each time, and a planted export is not driven."""
    import stat
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    home = cache.cache_home()
    assert home == tmp_path / f"daac-{os.getuid()}"
    assert stat.S_IMODE(home.stat().st_mode) == 0o700
    assert cache.cache_home() == home  # there already, and fine
    first = cache.default_navigator()
    assert first.parent == home

    # another user's planted export under the cache's very name, in an open home
    home.chmod(0o777)
    assert cache.cache_home() is None
    (first / "navigator.json").write_text('{"planted": true}')
    with pytest.warns(UserWarning, match="not this user's private folder"):
        fresh = cache.default_navigator()
    assert fresh.name == first.name and fresh.parent != home and fresh.parent.parent == tmp_path
    assert stat.S_IMODE(fresh.parent.stat().st_mode) == 0o700
    assert "planted" not in (fresh / "navigator.json").read_text()

    home.chmod(0o700)
    elsewhere = tmp_path / "elsewhere"
    home.rename(elsewhere)
    home.symlink_to(elsewhere, target_is_directory=True)  # a symlink, even to one's own
    assert cache.cache_home() is None
    home.unlink()
    if os.getuid() == 0:  # root can make the folder another user's
        home.mkdir(mode=0o700)
        os.chown(home, 12345, 12345)
        assert cache.cache_home() is None


def test_an_unsafe_home_exports_once_per_process_and_leaves_nothing_behind(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """With an unsafe cache home a second start in the same process reuses the one
    uncached export, and a node process that exits removes it: starts do not pile up
    exports in the temporary folder."""
    import subprocess
    import sys
    import tempfile
    import warnings

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    home = tmp_path / f"daac-{os.getuid()}"
    home.mkdir()
    home.chmod(0o777)  # another user could plant in it: not used
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        first = cache.default_navigator()
        made = (first / "navigator.json").stat().st_mtime_ns
        assert cache.default_navigator() == first  # reused, not exported again
    assert (first / "navigator.json").stat().st_mtime_ns == made
    assert first.parent.name.startswith(cache.UNCACHED_PREFIX)
    assert [p for p in tmp_path.iterdir() if p.name.startswith(cache.UNCACHED_PREFIX)] == [
        first.parent
    ]

    node = tmp_path / "node"
    node.mkdir()
    (node / f"daac-{os.getuid()}").mkdir(mode=0o700)
    (node / f"daac-{os.getuid()}").chmod(0o777)
    code = (
        "from daac.ros import cache\n"
        "p = cache.default_navigator()\n"
        "print(p, (p / 'navigator.json').is_file())\n"
    )
    env = {**os.environ, "TMPDIR": str(node), "OMP_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, "-W", "ignore::UserWarning", "-c", code],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    ).stdout.split()
    used = Path(out[0])
    assert out[1] == "True" and used.parent.parent == node  # it was there while it ran
    assert not used.parent.exists()
    assert sorted(p.name for p in node.iterdir()) == [f"daac-{os.getuid()}"]


def test_a_cache_hit_prunes_the_stale_exports_too(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Pruning is not only for a new export: a start that finds its folder cached removes
    the stale digests beside it (the newest CACHE_KEEP and the recent ones stay)."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    first = cache.default_navigator()
    old = [
        _digest(first.parent, f"daac-navigator-ensemble-{_hex(i)}", (3 + i) * DAY) for i in range(3)
    ]
    recent = _digest(first.parent, f"daac-navigator-seek-{_hex(7)}", 60)
    assert cache.default_navigator() == first  # a hit
    assert sorted(first.parent.iterdir()) == sorted([first, recent])
    assert not any(p.exists() for p in old)


def test_prune_uncached_removes_only_this_users_stale_folders(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The uncached exports of killed nodes go once CACHE_STALE old; a recent one (a node
    still loading it), a symlink, a file and other names stay."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    p = cache.UNCACHED_PREFIX
    stale = _digest(tmp_path, f"{p}ab12cd34", 2 * DAY)
    fresh = _digest(tmp_path, f"{p}ef56gh78", 600)
    other = _digest(tmp_path, "daac-navigator-keepme", 9 * DAY)
    target = _digest(tmp_path, "target", 9 * DAY)
    link = tmp_path / f"{p}linked00"
    link.symlink_to(target, target_is_directory=True)
    file_named = tmp_path / f"{p}afile000"
    file_named.write_text("x")
    t = time.time() - 9 * DAY
    os.utime(file_named, (t, t))
    assert cache.prune_uncached() == [stale]
    assert not stale.exists()
    assert fresh.exists() and other.exists() and file_named.is_file()
    assert link.is_symlink() and (target / "goal.safetensors").exists()
