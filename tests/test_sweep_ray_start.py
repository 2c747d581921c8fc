"""The local Ray instance of `daac sweep`: which processes it starts, and where the first
trial runs. Each test starts a real local Ray and stops every process it started by pid."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from daac.sweep.procs import alive, descendants, stop_pids

pytest.importorskip("ray.tune")


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""


@pytest.fixture
def local_ray() -> Iterator[set[int]]:
    """Restores the environment and stops every process below this one afterwards; yields
    the pids that were below it before (not Ray's)."""
    import ray

    env = dict(os.environ)
    before = descendants()
    try:
        yield before
    finally:
        live = descendants() - before  # the raylet's workers, listed while it lives
        ray.shutdown()
        stop_pids(live | (descendants() - before))
        os.environ.clear()
        os.environ.update(env)


def test_local_instance_starts_without_monitor_api_server_or_log_monitor(
    local_ray: set[int],
) -> None:
    import ray

    from daac.sweep.ray_runner import start_local

    start_local(1, progress=False)
    procs = {p: _cmdline(p) for p in descendants() - local_ray}
    names = " | ".join(procs.values())
    assert "gcs_server" in names and "raylet" in names  # Ray itself is up
    for unused in ("autoscaler/_private/monitor.py", "dashboard/dashboard.py", "log_monitor.py"):
        assert unused not in names, f"{unused} was started: {names}"
    assert ray.get(ray.remote(lambda: 41 + 1).remote()) == 42  # and runs work
    ray.shutdown()
    assert not any(alive(p) for p in procs if "gcs_server" in procs[p])


def test_progress_keeps_the_log_monitor(local_ray: set[int]) -> None:
    from daac.sweep.ray_runner import start_local

    start_local(1, progress=True)
    names = " | ".join(_cmdline(p) for p in descendants() - local_ray)
    assert "log_monitor.py" in names  # the workers' output is forwarded to the terminal
    assert "autoscaler/_private/monitor.py" not in names


def test_full_start_on_request(local_ray: set[int]) -> None:
    from daac.sweep.ray_runner import start_local

    os.environ["DAAC_RAY_FULL_START"] = "1"
    start_local(1, progress=False)
    names = " | ".join(_cmdline(p) for p in descendants() - local_ray)
    assert "autoscaler/_private/monitor.py" in names and "dashboard/dashboard.py" in names
