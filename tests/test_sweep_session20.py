"""Session 20: a sweep killed by SIGKILL (its own pid only) leaves no Ray process behind.

Ray 2.61's DashboardAgent and RuntimeEnvAgent outlived a driver killed with SIGKILL,
reparented to init (docs/SWEEP.md "Ray, failures, resume"); the sweep's watchdog
(``daac.sweep.procs.start_watchdog``) ends them by pid. Every process a test starts is
stopped by its pid at the end.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from daac.sweep.procs import (
    PIDS_FILE,
    alive,
    descendants,
    record_pids,
    start_time,
    stop_pids,
    stop_recorded,
)

DRIVER = """\
import subprocess, sys, time
from pathlib import Path
from daac.sweep.procs import record_pids, start_watchdog
path = Path(sys.argv[1])
dog = start_watchdog(path)
agent = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"],
                         start_new_session=True)
record_pids(path, __import__("os").getpid(), {agent.pid})
print(agent.pid, dog.pid, flush=True)
time.sleep(120)
"""


def _until(cond: object, timeout: float) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():  # type: ignore[operator]
            return True
        time.sleep(0.05)
    return False


def test_the_watchdog_ends_the_recorded_processes_of_a_killed_driver(tmp_path: Path) -> None:
    path = tmp_path / PIDS_FILE
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    driver = subprocess.Popen(
        [sys.executable, "-c", DRIVER, str(path)], env=env, stdout=subprocess.PIPE, text=True
    )
    assert driver.stdout is not None
    agent, dog = (int(x) for x in driver.stdout.readline().split())
    try:
        assert alive(agent) and alive(dog) and path.is_file()
        driver.send_signal(signal.SIGKILL)  # no clean-up runs in the driver
        driver.wait(timeout=10)
        assert _until(lambda: not alive(agent), 10), "the orphaned process outlived the driver"
        assert _until(lambda: not alive(dog), 10) and not path.exists()
    finally:
        stop_pids({agent, dog, driver.pid}, grace=0)


def test_stop_recorded_spares_a_live_driver_and_a_reused_pid(tmp_path: Path) -> None:
    path = tmp_path / PIDS_FILE
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        record_pids(path, os.getpid(), {proc.pid})  # this process: the driver still runs
        assert stop_recorded(path) == set() and alive(proc.pid) and path.is_file()
        t = start_time(proc.pid)
        assert t is not None  # a pid given to another process since: another start time
        path.write_text(json.dumps({"driver": None, "pids": [[proc.pid, t + 1]]}))
        assert stop_recorded(path) == set() and alive(proc.pid) and not path.exists()
        path.write_text(json.dumps({"driver": [1, -1], "pids": [[proc.pid, t]]}))
        assert stop_recorded(path) == {proc.pid}
        proc.wait(timeout=10)
    finally:
        stop_pids({proc.pid}, grace=0)


SPEC = """\
skill: goal
preset: fast_goal
seeds: [0]
max_concurrent: 1
cpus_per_trial: 1
set: {total_episodes: 200, max_episode_steps: 30, learning_starts: 64}
"""


def test_a_sweep_killed_alone_by_sigkill_leaves_no_ray_process(tmp_path: Path) -> None:
    pytest.importorskip("ray.tune")
    spec, out = tmp_path / "s.yaml", tmp_path / "out"
    spec.write_text(SPEC)
    cmd = [sys.executable, "-m", "daac.cli", "sweep", str(spec), "--out", str(out), "--quiet"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    seen: set[int] = set()
    try:

        def training() -> bool:
            seen.update(descendants(proc.pid))
            return (out / "runs" / "preset__seed0").is_dir()

        assert _until(training, 120), "the trial never started"
        os.kill(proc.pid, signal.SIGKILL)  # the driver alone, as `kill -9 PID` does
        proc.wait(timeout=10)
        assert _until(lambda: not any(alive(p) for p in seen), 15), [
            Path(f"/proc/{p}/cmdline").read_bytes()[:80] for p in seen if alive(p)
        ]
        assert not (out / PIDS_FILE).exists()
    finally:
        stop_pids(seen | {proc.pid}, grace=0)
