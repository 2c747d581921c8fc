"""One sweep trial in plain Python: train (or resume) a run folder, then evaluate it.

Idempotent, so a killed sweep can simply run a trial again: a finished run folder
(``result.json`` + ``model/``) is not retrained, a half-trained one resumes from its
``state/`` checkpoint, a written ``eval.json`` is read back instead of re-run.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path
from typing import Any

from daac.sweep.spec import DEFAULT_POLICY, EvalSpec, SweepSpec

WEIGHT_NAMES = {"goal": "goal", "avoid": "avoid", "e2e": "e2e"}
"""The weights name under which a trial's network is evaluated."""


def run_dir_of(out: Path, key: str) -> Path:
    """The trial's run folder: ``OUT/runs/KEY``."""
    return out / "runs" / key


def _weights_folder(run: Path, skill: str, shipped: dict[str, str]) -> Path:
    """``RUN/weights`` with the trial's model as ``SKILL/`` and the shipped network of the
    other skill (``shipped[other]``) beside it as ``OTHER/`` (composed policies need both
    networks), as symlinks."""
    from daac.agents.pretrained import weights_path

    folder = run / "weights"
    folder.mkdir(exist_ok=True)
    links = {WEIGHT_NAMES[skill]: run / "model"}
    for other in ("goal", "avoid"):
        links.setdefault(other, weights_path(shipped[other]))
    for name, target in links.items():
        link = folder / name
        if not link.exists():
            os.symlink(Path(target).resolve(), link, target_is_directory=True)
    return folder


def evaluate(run: Path, skill: str, ev: EvalSpec) -> dict[str, Any]:
    """``daac eval`` of the trial's network per ``ev``; the summary (also in RUN/eval.json)."""
    import dataclasses

    from daac.agents.checkpoint import read_json
    from daac.eval.factory import make_policy, setup_named
    from daac.eval.metrics import summarize, write_json
    from daac.eval.runner import run_episodes
    from daac.sim.builtin import load_scenario
    from daac.sweep.check import beside_skills
    from daac.sweep.robot import eval_set, with_actions

    out = run / "eval.json"
    if out.is_file():
        return dict(json.loads(out.read_text())["summary"])
    name = ev.policy or DEFAULT_POLICY[skill]
    actions = read_json(run / "model" / "model.json", "model metadata")["actions"]
    scenario = load_scenario(ev.scenario)
    scenario = dataclasses.replace(scenario, robot=with_actions(scenario.robot, actions))
    chosen = eval_set(actions, name, bool(beside_skills(name, skill)), None)
    setup = dataclasses.replace(
        setup_named(chosen.setup), goal_weights="goal", avoid_weights="avoid", d_l=ev.d_l
    )
    policy = make_policy(
        name,
        weights_dir=_weights_folder(run, skill, chosen.shipped),
        robot=scenario.robot,
        lidar=scenario.lidar,
        setup=setup,
    )
    results = run_episodes(scenario, policy, episodes=ev.episodes, seed=ev.seed, batch=ev.batch)
    summary = summarize(results)
    write_json(out, results, summary)
    return dict(json.loads(out.read_text())["summary"])  # the JSON-safe form


def warm_up(spec: SweepSpec) -> float:
    """Import what a trial runs (torch, numba, the trainer, the evaluation) before its clock
    starts; returns the seconds it took (~0 once the worker has them). The sweep's
    ``overhead`` counts this time; ``overhead_without_imports`` does not (a run without Ray
    pays it too, once per process)."""
    t0 = time.perf_counter()
    from daac.agents import launch  # noqa: F401

    if spec.eval is not None:
        from daac.eval import factory, metrics, runner  # noqa: F401
    return time.perf_counter() - t0


def run_trial(spec: SweepSpec, out: Path, trial: dict[str, Any]) -> dict[str, Any]:
    """Train and evaluate one trial; returns ``{"train": result.json, "eval": summary|None,
    "seconds": this call's wall time}``. Errors propagate (the runner records them)."""
    from daac.agents.launch import build_config, run_training

    t0 = time.perf_counter()
    run = run_dir_of(out, trial["key"])
    result_file = run / "result.json"
    config = build_config(
        spec.skill, spec.preset, spec.overrides(trial["grid"], trial["seed"]), file=spec.file
    )
    if result_file.is_file() and (run / "model").is_dir():
        train = json.loads(result_file.read_text())
    else:
        resume = (run / "state" / "state.json").is_file()
        if not resume and run.exists():  # killed before its first checkpoint: start again
            shutil.rmtree(run)
        train = run_training(config, run, resume=resume, progress=False)
    summary = evaluate(run, spec.skill, spec.eval) if spec.eval is not None else None
    return {"train": train, "eval": summary, "seconds": time.perf_counter() - t0}
