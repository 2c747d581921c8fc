"""Each trial's status file (RUN/trial.json) and the sweep's records built from the run folders.

The run folders are the truth: a trial writes ``trial.json`` (done, or failed with its
error) when it ends and then refreshes OUT/sweep.json and OUT/sweep.md under a file lock,
so the reports follow the sweep while it runs and survive a kill of the driver.
:func:`ensemble_members` reads the records back: the trials ``daac ensemble --sweep`` takes.
"""

from __future__ import annotations

import fcntl
import json
import time
import traceback
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from daac._io import atomic_write_json
from daac.sweep import report
from daac.sweep.spec import SweepSpec, config_label
from daac.sweep.trial import run_dir_of, run_trial

STATUS_FILE = "trial.json"


SESSION_KEYS = (
    "session_wall_time",
    "session_trial_seconds",
    "slots",
    "overhead",
    "ray_init_seconds",
    "session_started",
    "phases",
    "session_warm_up_seconds",
    "overhead_without_imports",
)
"""The last session's timing in sweep.json (written by the runner, kept by trial refreshes)."""


def _read(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path``, or None (no file, not JSON, or not an object)."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def record(
    out: Path, trial: Mapping[str, Any], status_from_tune: tuple[str, str | None] | None = None
) -> dict[str, Any]:
    """sweep.json's record of one trial, from its run folder (and Tune's verdict if given)."""
    run = run_dir_of(out, trial["key"])
    mine = _read(run / STATUS_FILE) or {}
    status, error = mine.get("status", "pending"), mine.get("error")
    if status_from_tune is not None and status_from_tune[0] == "failed" and status != "done":
        status, error = status_from_tune[0], error or status_from_tune[1]
    done = status == "done"
    if done and "eval" in mine:  # the summary the trial kept (eval.json is ~1 KB/episode)
        ev = {"summary": mine["eval"]} if mine["eval"] is not None else None
    else:  # a trial.json from before the summary was kept in it
        ev = _read(run / "eval.json") if done else None
    return {
        "trial": trial["key"],
        "config": dict(trial["grid"]),
        "label": config_label(trial["grid"]),
        "seed": trial["seed"],
        "run_dir": str(run),
        "status": status,
        "train": _read(run / "result.json") if done else None,
        "weights_sha256": _weights_sha256(run) if done else None,
        "eval": ev["summary"] if ev else None,
        "error": error,
        "seconds": mine.get("seconds"),
        "started": mine.get("started"),  # epoch seconds: where Ray's overhead sits
        "finished": mine.get("finished"),
        "warm_up_seconds": mine.get("warm_up_seconds"),
    }


def _weights_sha256(run: Path) -> str | None:
    """The sha256 of the trial's final network, as its model.json states it."""
    meta = _read(run / "model" / "model.json") or {}
    return (meta.get("weights") or {}).get("sha256")


def collect(
    spec: SweepSpec, out: Path, tune_status: Mapping[str, tuple[str, str | None]] | None = None
) -> list[dict[str, Any]]:
    """Every trial's record, in ``spec.trials()`` order."""
    ts = tune_status or {}
    return [record(out, t, ts.get(t["key"])) for t in spec.trials()]


def write_reports(
    spec: SweepSpec,
    out: Path,
    records: list[dict[str, Any]] | None = None,
    extra: dict[str, Any] | None = None,
) -> None:
    """OUT/sweep.json and OUT/sweep.md, under OUT/.sweep.lock (trials write concurrently)."""
    out.mkdir(parents=True, exist_ok=True)
    with (out / ".sweep.lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        recs = collect(spec, out) if records is None else records
        old = _read(out / "sweep.json") or {}
        keep: dict[str, Any] = {k: old[k] for k in SESSION_KEYS if k in old}
        report.write_json(out / "sweep.json", spec, recs, extra={**keep, **(extra or {})})
        report.write_markdown(out / "sweep.md", spec, recs)


def run_and_record(
    spec: SweepSpec, out: Path, trial: Mapping[str, Any], warm_up_seconds: float = 0.0
) -> dict[str, Any]:
    """``run_trial`` plus its status file and a refresh of the reports; re-raises failures
    (so Ray Tune marks the trial errored too). ``warm_up_seconds``: the worker's imports
    just before this trial (``trial.warm_up``), kept in its status file."""
    run = run_dir_of(out, trial["key"])
    started = time.time()
    try:
        res = run_trial(spec, out, dict(trial))
    except Exception as exc:
        run.mkdir(parents=True, exist_ok=True)
        line = traceback.format_exception_only(type(exc), exc)[-1].strip()
        atomic_write_json(run / STATUS_FILE, {"status": "failed", "error": line})
        write_reports(spec, out)
        raise
    atomic_write_json(
        run / STATUS_FILE,
        {
            "status": "done",
            "seconds": res["seconds"],
            "started": started,
            "finished": time.time(),
            "eval": res["eval"],
            "warm_up_seconds": warm_up_seconds,
        },
    )
    write_reports(spec, out)
    return res


def ensemble_members(
    out: Path,
    label: str | None = None,
    passed: bool = False,
    min_success: float | None = None,
) -> tuple[str, list[tuple[str, Path]], list[str]]:
    """The trials of sweep ``out`` that make an ensemble (``daac ensemble --sweep``).

    Reads ``out/sweep.json`` and takes the ``done`` trials of one grid combination
    (``label``, as in sweep.md; needed only when the sweep has several), in the sweep's
    order, optionally only those whose training stopped at its quality bar (``passed``:
    ``train.stopped_by == "quality"``) or whose evaluation reached ``min_success``.
    Returns the skill, ``(trial, OUT/runs/TRIAL/model)`` per member, and one line per
    trial of the combination left out (why).

    Raises:
        DaacInputError: no sweep.json, an unknown label (the nearest named), a filter on
            an evaluation the sweep did not run, or fewer than two members left.
    """
    from daac.errors import DaacInputError, unknown_choice

    file = out / "sweep.json"
    if not file.is_file():
        raise DaacInputError(
            "no sweep records", file=file, expected="the --out folder of a `daac sweep`"
        )
    doc = _read(file)
    if doc is None or not isinstance(doc.get("trials"), list):
        raise DaacInputError(
            "not a sweep's records",
            file=file,
            field="trials" if doc is not None else None,
            expected="a JSON object with a trials list (as `daac sweep` writes)",
        )
    for k, t in enumerate(doc["trials"]):
        sub = {f: t.get(f) for f in ("train", "eval")} if isinstance(t, Mapping) else {}
        bad = next(
            (f for f, v in sub.items() if v is not None and not isinstance(v, Mapping)), None
        )
        if not isinstance(t, Mapping) or bad is not None:
            raise DaacInputError(
                f"{t!r:.60}" if bad is None else f"{sub[bad]!r:.60}",
                file=file,
                field=f"trials[{k}]" + ("" if bad is None else f".{bad}"),
                expected="a trial record (an object)" if bad is None else "an object or null",
            )
    if not doc["trials"]:
        raise DaacInputError(
            "the sweep has recorded no trials yet",
            file=file,
            field="trials",
            expected="a sweep with done trials",
        )
    spec = doc.get("spec")
    skill = str(spec.get("skill") if isinstance(spec, Mapping) else None)
    if skill not in ("goal", "avoid"):
        raise DaacInputError(
            f"a {skill!r} sweep: only goal and avoid networks make ensembles",
            file=file,
            field="spec.skill",
            expected="goal or avoid",
        )
    trials: list[dict[str, Any]] = doc["trials"]
    labels = list(dict.fromkeys(str(t.get("label")) for t in trials))
    if label is None and len(labels) > 1:
        raise DaacInputError(
            f"this sweep has {len(labels)} grid combinations",
            file=file,
            field="--label",
            expected="one of " + ", ".join(labels),
        )
    label = labels[0] if label is None and labels else label
    if label not in labels:
        raise unknown_choice("grid combination", str(label), labels, field="--label", file=file)
    if min_success is not None and all(t.get("eval") is None for t in trials):
        raise DaacInputError(
            "the sweep evaluated no trial", file=file, field="--min-success", expected="an eval:"
        )
    members: list[tuple[str, Path]] = []
    left: list[str] = []
    for k, t in enumerate(trials):
        if str(t.get("label")) != label:  # as ``labels`` names them
            continue
        key = str(t.get("trial"))
        stopped = (t.get("train") or {}).get("stopped_by")
        success = (t.get("eval") or {}).get("success_rate")
        if min_success is not None and not isinstance(success, int | float | None):
            raise DaacInputError(
                f"{success!r:.60}",
                file=file,
                field=f"trials[{k}].eval.success_rate",
                expected="a number",
            )
        why = (
            f"status {t.get('status')}"
            if t.get("status") != "done"
            else f"stopped by {stopped}, not at its quality bar"
            if passed and stopped != "quality"
            else f"eval success {success} < {min_success}"
            if min_success is not None and (success is None or success < min_success)
            else None
        )
        if why:
            left.append(f"{key}: {why}")
        else:
            members.append((key, run_dir_of(out, key) / "model"))
    if len(members) < 2:
        raise DaacInputError(
            f"{len(members)} trial(s) of {label!r} left to combine"
            + ("".join(f"; {line}" for line in left)),
            file=file,
            expected="two or more done trials",
        )
    return skill, members, left
