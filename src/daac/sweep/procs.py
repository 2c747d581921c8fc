"""The processes a local Ray instance leaves behind, found and stopped by their process id.

``ray.shutdown()`` stops what ``ray.init()`` started; these helpers check that it did
(Linux /proc) and end any survivor (a raylet, a worker) by its pid, never by name.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def children(pid: int) -> set[int]:
    """Direct children of ``pid`` (Linux /proc; empty elsewhere)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out.update(int(x) for x in (task / "children").read_text().split())
        except OSError:
            continue
    return out


def descendants(pid: int | None = None) -> set[int]:
    """Every process below ``pid`` (default: this one)."""
    todo, seen = [os.getpid() if pid is None else pid], set()
    while todo:
        for c in children(todo.pop()):
            if c not in seen:
                seen.add(c)
                todo.append(c)
    return seen


def alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[-1].split()[0] != "Z"


def stop_pids(pids: set[int], grace: float = 10.0) -> set[int]:
    """Wait up to ``grace`` s for ``pids`` to exit, then SIGKILL the survivors by pid.

    Returns the pids that had to be killed.
    """
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline and any(alive(p) for p in pids):
        time.sleep(0.1)
    killed = {p for p in pids if alive(p)}
    for p in killed:
        with contextlib.suppress(OSError):
            os.kill(p, signal.SIGKILL)
    return killed


PIDS_FILE = ".ray_pids.json"
"""OUT's list of the local Ray processes a running sweep started (for its watchdog)."""


def start_time(pid: int) -> int | None:
    """``pid``'s start time in clock ticks since boot (None when it is gone): with the pid it
    names one process, not a later one given the same pid."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[-1].split()
    return int(fields[19]) if len(fields) > 19 and fields[0] != "Z" else None


def record_pids(path: Path, driver: int, pids: set[int]) -> None:
    """Write ``path``: the ``driver``'s and its Ray processes' pids with their start times."""
    from daac._io import atomic_write_json

    def entry(p: int) -> list[int] | None:
        t = start_time(p)
        return None if t is None else [p, t]

    atomic_write_json(
        path,
        {
            "driver": entry(driver),
            "pids": [e for e in (entry(p) for p in sorted(pids)) if e is not None],
        },
    )


def stop_recorded(path: Path) -> set[int]:
    """SIGKILL, by pid, the processes ``path`` lists that still run (same pid, same start
    time), once its driver has gone; then remove ``path``. Returns the pids killed.

    A driver killed by SIGKILL runs no clean-up: Ray's agents (DashboardAgent,
    RuntimeEnvAgent) then outlive it, reparented to init (seen with Ray 2.61).
    """
    import json

    try:
        doc = json.loads(path.read_text())
        driver = doc.get("driver")
        pids = [(int(p), int(t)) for p, t in doc.get("pids", [])]
    except (OSError, ValueError, TypeError, AttributeError):
        return set()
    if driver and start_time(int(driver[0])) == int(driver[1]):
        return set()  # its sweep still runs: its processes are its own
    killed = set()
    for p, t in pids:
        if start_time(p) == t:
            with contextlib.suppress(OSError):
                os.kill(p, signal.SIGKILL)
                killed.add(p)
    with contextlib.suppress(OSError):
        path.unlink()
    return killed


def watch(driver: int, path: Path, poll: float = 0.2) -> set[int]:
    """Wait for ``driver`` to exit, then :func:`stop_recorded` ``path`` (the watchdog's body)."""
    born = start_time(driver)
    while born is not None and start_time(driver) == born:
        time.sleep(poll)
    return stop_recorded(path)


def start_watchdog(path: Path) -> subprocess.Popen[bytes]:
    """A process, in its own session, that ends the Ray processes listed in ``path`` if this
    one dies without stopping them (SIGKILL); stop it by its pid when the sweep ends."""
    return subprocess.Popen(
        [sys.executable, "-m", "daac.sweep.procs", str(os.getpid()), str(path)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


if __name__ == "__main__":  # the watchdog: python -m daac.sweep.procs DRIVER_PID PIDS_FILE
    watch(int(sys.argv[1]), Path(sys.argv[2]))
