"""Run a sweep's trials on Ray Tune: locally (Ray started and stopped here) or on a cluster.

Each Tune trial is one ``(grid combination, seed)`` (``spec.trials()``), run by
``daac.sweep.trial.run_trial`` with ``cpus_per_trial`` CPUs. Tune's experiment state lives
in ``OUT/ray/NAME``; run folders in ``OUT/runs/KEY``. A killed sweep started again with the
same ``--out`` restores Tune's experiment (finished trials stay finished) and every
unfinished trial resumes its run folder from its last checkpoint. A failing trial is
recorded as ``failed`` with its error and the others carry on. ``OUT/sweep.json`` and
``OUT/sweep.md`` are rewritten as trials finish. On a cluster (``address``) ``OUT`` must
be a folder every node sees at the same path.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import subprocess
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from daac._io import ensure_dir
from daac.errors import DaacInputError
from daac.sweep.procs import (
    PIDS_FILE,
    descendants,
    record_pids,
    start_watchdog,
    stop_pids,
    stop_recorded,
)
from daac.sweep.records import collect, run_and_record, write_reports
from daac.sweep.spec import SweepSpec
from daac.sweep.trial import warm_up

WORKER_NICENESS = 0
"""Nice value of the local instance's workers (Ray's default is 15)."""
OBJECT_STORE_BYTES = 100 * 1024**2
"""A small object store: trials pass only file paths and a few numbers through Ray."""


def slots(spec: SweepSpec) -> int:
    """Trials that run at once on this machine: the CPUs over each trial's, at most
    ``max_concurrent`` (the overhead figure divides the trials' time by this)."""
    fit = max(1, int((os.cpu_count() or 1) // spec.cpus_per_trial))
    return min(fit, spec.max_concurrent) if spec.max_concurrent else fit


def _error_line(err: Any) -> str:
    """The last line of a (Ray-wrapped) exception: ``DaacInputError: ...``."""
    lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
    return lines[-1] if lines else type(err).__name__


def _check_same_sweep(spec: SweepSpec, out: Path) -> None:
    old = out / "sweep.json"
    if not old.is_file():
        return
    keys = [r.get("trial") for r in json.loads(old.read_text()).get("trials", [])]
    if keys and keys != [t["key"] for t in spec.trials()]:
        raise DaacInputError(
            "this folder holds another sweep (its trials differ from the spec's)",
            file=old,
            hint="choose a new --out for a changed spec",
        )


def _import_tune(box: dict[str, Any]) -> None:
    """``from ray import tune`` (pandas, pyarrow, ray.data: seconds), for a thread."""
    try:
        from ray import tune

        box["tune"] = tune
    except BaseException as exc:  # re-raised in the caller's thread
        box["error"] = exc


def _local_env() -> None:
    """Environment of a local instance, set before Ray starts (a user's own values win)."""
    # Ray starts its workers at nice 15; on a machine shared with other work that starves
    # the trials (here: ~1% CPU each), so the local instance runs them at 0.
    os.environ.setdefault("RAY_worker_niceness", str(WORKER_NICENESS))
    # no usage-stats reporting (documented opt-out): nothing to send from a sweep
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    # Ray prestarts one idle worker per CPU when the driver connects; Tune's trials run in
    # actors in placement groups and a prestarted worker is never given to those (checked:
    # Ray 2.61 starts a new worker for them), so they would only compete for the CPU while
    # the first trial's worker starts (RAY_enable_worker_prestart is already off).
    os.environ.setdefault("RAY_prestart_worker_first_driver", "0")


LEAN_START_TESTED = "2.61"
"""The Ray release (major.minor) ``_lean_start``'s private hooks were measured and tested on
(tests/test_sweep_ray_start.py); pyproject.toml's ``ray`` extra pins it."""


def _lean_hooks() -> tuple[Any, Any] | str:
    """Ray's private ``parameter`` and ``node`` modules if they have what ``_lean_start``
    sets (``RayParams(no_monitor=, include_log_monitor=)``, ``Node.start_api_server``),
    else what is missing, in words."""
    import inspect

    try:
        from ray._private import node, parameter
    except ImportError as exc:
        return f"no ray._private.node / .parameter ({exc})"
    try:
        fields = inspect.signature(parameter.RayParams.__init__).parameters
    except (AttributeError, TypeError, ValueError):
        return "no ray._private.parameter.RayParams"
    missing = [f"RayParams({k}=)" for k in ("no_monitor", "include_log_monitor") if k not in fields]
    if not callable(getattr(getattr(node, "Node", None), "start_api_server", None)):
        missing.append("Node.start_api_server")
    return ", ".join(missing) if missing else (parameter, node)


def _full_start_warning(ray_version: str, missing: str) -> str:
    """The one-line warning of a Ray whose private hooks ``_lean_start`` cannot find."""
    return (
        f"daac sweep: Ray {ray_version} lacks the private start-up hooks daac's lean local"
        f" start sets ({missing}; tested on Ray {LEAN_START_TESTED}.x), so Ray starts in"
        " full (its autoscaler monitor, dashboard API server and log monitor too). The"
        " sweep runs the same trials, with a slower start (session 4: ray.init 2.2 s instead"
        " of 1.4 s, docs/SWEEP.md);"
        f" `pip install 'daac[ray]'` gets the tested Ray, DAAC_RAY_FULL_START=1 asks for the"
        " full start without this warning"
    )


@contextlib.contextmanager
def _lean_start(log_monitor: bool) -> Iterator[None]:
    """Inside: ``ray.init()`` starts a local instance without the processes a single-machine
    sweep never uses (each measured, docs/SWEEP.md "Session 4").

    Skipped: the autoscaler monitor (nothing to scale on one machine), the dashboard's API
    server (``ray.init`` waits for it to register even with the dashboard off; it serves
    only the state/job HTTP API and usage stats, which are off) and, when
    ``log_monitor`` is False (``--quiet``: nothing is printed from the workers), the log
    monitor. The raylet, GCS and their two agents start as usual. Ray has no public switch
    for these, so this sets the private ``RayParams`` fields ``no_monitor`` /
    ``include_log_monitor`` (``ray start --no-monitor`` sets the first) and skips
    ``Node.start_api_server`` for this one call; a Ray without them starts everything, as
    before, with a warning that says so (``_full_start_warning``). ``DAAC_RAY_FULL_START=1``
    turns it off (e.g. to use ``ray list ...`` on a local sweep).
    """
    if os.environ.get("DAAC_RAY_FULL_START") == "1":
        yield
        return
    hooks = _lean_hooks()
    if isinstance(hooks, str):  # another Ray: the full start, said once
        import warnings

        import ray

        warnings.warn(_full_start_warning(ray.__version__, hooks), RuntimeWarning, stacklevel=3)
        yield
        return
    parameter, node = hooks
    params_init = parameter.RayParams.__init__
    api_server = node.Node.start_api_server

    def lean_params(self: Any, *args: Any, **kwargs: Any) -> None:
        params_init(self, *args, **kwargs)
        self.no_monitor = True
        if not log_monitor:
            self.include_log_monitor = False

    def no_api_server(self: Any, **kwargs: Any) -> None:
        return None

    parameter.RayParams.__init__ = lean_params  # type: ignore[method-assign]
    node.Node.start_api_server = no_api_server  # type: ignore[method-assign]
    try:
        yield
    finally:
        parameter.RayParams.__init__ = params_init  # type: ignore[method-assign]
        node.Node.start_api_server = api_server  # type: ignore[method-assign]


def start_local(num_cpus: int, progress: bool) -> None:
    """``ray.init()`` of this sweep's local instance: ``num_cpus`` CPUs, no dashboard, a small
    object store, the environment of ``_local_env`` and the lean start of ``_lean_start``
    (worker output forwarded, and so the log monitor started, only with ``progress``)."""
    import ray

    _local_env()
    with _lean_start(log_monitor=progress):
        ray.init(
            num_cpus=num_cpus,
            include_dashboard=False,
            object_store_memory=OBJECT_STORE_BYTES,
            log_to_driver=progress,
            logging_level=logging.INFO if progress else logging.WARNING,
        )


def _stop_monitor() -> None:
    """SIGKILL the local instance's autoscaler monitor before ``ray.shutdown()``.

    ``ray.shutdown()`` sends it SIGTERM after the GCS has gone and waits 1 s before killing
    it anyway (measured here: it took the whole second); a single-machine sweep has nothing
    for an autoscaler to do, so this saves that second. Private Ray API, hence the guard.
    """
    try:
        from ray._private import worker

        node: Any = worker._global_node
        procs = node.all_processes.get("monitor", [])
        for info in procs:
            info.process.kill()
            info.process.wait(timeout=5)
    except Exception:  # a Ray without this table: ray.shutdown() does it the slow way
        return


def _stop_watchdog(dog: subprocess.Popen[bytes] | None, pid_file: Path) -> None:
    """End this session's watchdog (by its pid) and drop its pid file: Ray is stopped."""
    if dog is not None:
        dog.kill()
        dog.wait(timeout=10)
    with contextlib.suppress(OSError):
        pid_file.unlink()


def run_sweep(
    spec: SweepSpec, out: str | Path, *, address: str | None = None, progress: bool = True
) -> list[dict[str, Any]]:
    """Run (or resume) every trial of ``spec`` into ``out``; returns the sweep.json records.

    Without ``address`` a local Ray instance is started on this machine and stopped at the
    end (``ray.shutdown()``, then any process it left is ended by pid). The session's wall
    time runs from before ``import ray`` to the last Ray process stopped; ``phases`` in
    sweep.json says where it went.
    """
    out = ensure_dir(Path(out).resolve())  # a file in the way: one error, before Ray starts
    _check_same_sweep(spec, out)
    pid_file = out / PIDS_FILE
    dog = None
    if not address:
        # an earlier session killed together with its watchdog left these; and this
        # session's watchdog ends its Ray processes if this process is killed (SIGKILL)
        stop_recorded(pid_file)
        dog = start_watchdog(pid_file)
    before = descendants()
    t0, started = time.perf_counter(), time.time()
    phases: dict[str, float] = {}

    def mark(name: str) -> None:
        phases[name] = time.perf_counter() - t0

    import ray

    mark("ray_imported")
    # Tune's import (pandas, pyarrow, ray.data) runs in a thread while ray.init() below
    # waits for the processes it starts (GCS, raylet, agents): the two overlap.
    box: dict[str, Any] = {}
    importer = threading.Thread(target=_import_tune, args=(box,), daemon=True)
    importer.start()
    level = logging.INFO if progress else logging.WARNING  # --quiet: no INFO lines either
    if address:
        ray.init(address=address, log_to_driver=progress, logging_level=level)
    else:
        start_local(os.cpu_count() or 1, progress)
    ray_pids = descendants() - before
    if not address:
        record_pids(pid_file, os.getpid(), ray_pids)
    mark("ray_started")
    init_s = phases["ray_started"] - phases["ray_imported"]
    importer.join()
    mark("tune_imported")
    try:
        if "error" in box:
            raise box["error"]
        records = _fit(spec, out, box["tune"], progress)
        mark("tune_done")
    finally:
        live: set[int] = set()
        if not address:
            _stop_monitor()
            # the workers the raylet started: once ray.shutdown() has stopped the raylet
            # they are no longer below this process, so they are listed before it
            live = descendants() - before
        ray.shutdown()
        mark("ray_shutdown")
        if not address:
            stop_pids(ray_pids | live | (descendants() - before))
            _stop_watchdog(dog, pid_file)
    wall = time.perf_counter() - t0
    mine = [r for r in records if r["seconds"] is not None and (r.get("started") or 0) >= started]
    if mine:  # when this session's trials ran, from the session's start
        phases["first_trial_started"] = min(r["started"] for r in mine) - started
        phases["last_trial_finished"] = max(r["finished"] for r in mine) - started
    phases["stopped"] = wall
    secs = [r["seconds"] for r in mine]
    ideal = sum(secs) / slots(spec)
    warm = sum(r.get("warm_up_seconds") or 0.0 for r in mine)
    extra = {
        "session_wall_time": wall,
        "session_trial_seconds": sum(secs),
        "slots": slots(spec),
        "overhead": wall / ideal - 1 if ideal > 0 else None,  # issue 10: <= 15%
        "ray_init_seconds": init_s,
        "session_started": started,
        "phases": phases,
        # the workers' one-time import of torch, numba and daac, which any way of running
        # the trials pays: counted in `overhead`, left out of this one
        "session_warm_up_seconds": warm,
        "overhead_without_imports": (
            (wall - warm / slots(spec)) / ideal - 1 if ideal > 0 else None
        ),
    }
    write_reports(spec, out, records, extra)
    return records


def _fit(spec: SweepSpec, out: Path, tune: Any, progress: bool) -> list[dict[str, Any]]:
    """Tune's run of every trial (restored from OUT/ray/NAME when an earlier session died)."""
    trials = spec.trials()
    by_key = {t["key"]: t for t in trials}

    def trainable(config: dict[str, Any]) -> None:
        warm = warm_up(spec)  # outside the trial's own time
        res = run_and_record(spec, out, by_key[config["trial"]], warm_up_seconds=warm)
        tune.report({"seconds": float(res["seconds"]), "done": 1})

    resources = tune.with_resources(trainable, {"cpu": spec.cpus_per_trial})
    storage = out / "ray"
    experiment = storage / spec.name
    if tune.Tuner.can_restore(str(experiment)):
        tuner = tune.Tuner.restore(
            str(experiment), resources, resume_unfinished=True, resume_errored=True
        )
    else:
        tuner = tune.Tuner(
            resources,
            param_space={"trial": tune.grid_search([t["key"] for t in trials])},
            tune_config=tune.TuneConfig(
                max_concurrent_trials=spec.max_concurrent,
                reuse_actors=spec.reuse_workers,  # Ray 2.61's default is False
                trial_dirname_creator=lambda t: str(t.config["trial"]),
                trial_name_creator=lambda t: str(t.config["trial"]),
            ),
            run_config=tune.RunConfig(
                name=spec.name,
                storage_path=str(storage),
                failure_config=tune.FailureConfig(max_failures=0, fail_fast=False),
                verbose=1 if progress else 0,
            ),
        )
    # --quiet: Tune's output engine prints its configuration box and result paths whatever
    # `verbose` says; they go nowhere (sweep.md and sweep.json hold the results)
    quiet = contextlib.nullcontext() if progress else contextlib.redirect_stdout(io.StringIO())
    with quiet:
        grid = tuner.fit()
    tune_status: dict[str, tuple[str, str | None]] = {}
    for res in grid:
        key = (res.config or {}).get("trial")
        if key is None:  # a trial an interrupted run never started
            continue
        if res.error is not None:  # "done" only ever comes from the trial's own trial.json
            tune_status[key] = ("failed", _error_line(res.error))
    return collect(spec, out, tune_status)
