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
    """default_navigator: writing a new digest folder removes stale siblings; a cache hit
    only marks its folder used (its mtime), so the pruning of another node keeps it."""
    import tempfile

    from daac.runtime import Navigator

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    old = [_digest(tmp_path, f"daac-navigator-ensemble-{_hex(i)}", (3 + i) * DAY) for i in range(4)]
    lookalike = _digest(tmp_path, f"daac-navigator-ensemble-{_hex(99)}", 9 * DAY, export=False)
    first = cache.default_navigator()
    assert Navigator.load(first, backend="numpy").avoid_members >= 1
    kept = old[: cache.CACHE_KEEP - 1]  # the newest others, up to CACHE_KEEP with the new one
    assert sorted(p for p in tmp_path.iterdir()) == sorted([first, *kept, lookalike])
    t = time.time() - 5 * DAY
    os.utime(first, (t, t))
    assert cache.default_navigator() == first
    assert time.time() - first.stat().st_mtime < 600  # used now
