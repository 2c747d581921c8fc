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


def test_a_ray_without_the_private_fields_starts_in_full_and_says_so(
    local_ray: set[int], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A Ray release whose RayParams no longer names the fields the lean start sets."""
    from ray._private import parameter

    from daac.sweep.ray_runner import start_local

    init = parameter.RayParams.__init__

    def renamed(self: object, *args: object, **kwargs: object) -> None:  # no such fields
        init(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(parameter.RayParams, "__init__", renamed)
    with pytest.warns(RuntimeWarning) as caught:
        start_local(1, progress=False)
    text = str(caught[0].message)
    assert text.startswith("daac sweep: Ray 2.") and "\n" not in text
    missing = "RayParams(no_monitor=), RayParams(include_log_monitor=)"
    for words in (missing, "tested on Ray", "starts in full", "daac[ray]", "DAAC_RAY_FULL_START"):
        assert words in text, text
    assert parameter.RayParams.__init__ is renamed  # nothing was patched
    names = " | ".join(_cmdline(p) for p in descendants() - local_ray)
    assert "autoscaler/_private/monitor.py" in names and "dashboard/dashboard.py" in names


def test_a_ray_without_start_api_server_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    from ray._private import node

    from daac.sweep.ray_runner import _lean_hooks

    assert not isinstance(_lean_hooks(), str)  # the installed Ray has every hook
    monkeypatch.delattr(node.Node, "start_api_server")
    assert _lean_hooks() == "Node.start_api_server"


def test_the_ray_extra_pins_the_release_the_lean_start_was_tested_on() -> None:
    import ray

    from daac.sweep.ray_runner import LEAN_START_TESTED

    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

    doc = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    major, minor = LEAN_START_TESTED.split(".")
    pin = f"ray[tune]>={LEAN_START_TESTED},<{major}.{int(minor) + 1}"
    extras = doc["project"]["optional-dependencies"]
    assert extras["ray"] == [pin] and pin in extras["dev"]
    assert ray.__version__.startswith(LEAN_START_TESTED + ".")  # what these tests ran on
