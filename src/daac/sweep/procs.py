"""The processes a local Ray instance leaves behind, found and stopped by their process id.

``ray.shutdown()`` stops what ``ray.init()`` started; these helpers check that it did
(Linux /proc) and end any survivor (a raylet, a worker) by its pid, never by name.
"""

from __future__ import annotations

import contextlib
import os
import signal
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
