"""The benchmark: every policy on every suite, one comparison table.

An application on top of ``daac.eval`` (runs, metrics, trace files) and
``daac.viz`` (pictures), like ``daac.demo`` (docs/design.md, "Layers").

Suites (:data:`SUITES`):

* ``open-corner`` (Fig. 8, listed): its one episode repeated 10 times; the
  repeats differ only by the lidar noise (one noise Generator, seed 0).
* ``three-goals`` (Fig. 9, listed): likewise, 10 noisy repeats.
* ``turtlebot3-world`` (generated): 50 start/goal pairs on the real ROS map.
* ``bookstore`` (generated): 50 start/goal pairs on the AWS RoboMaker
  Bookstore map (seed 0), >= 3 m apart.
* ``cluttered`` (generated): 200 procedural rooms with seed 100000. Episode k
  is drawn from ``np.random.default_rng([100000, k])``; training never uses
  the ``cluttered`` scenario and its Generators are seeded with a single
  integer, so these worlds are disjoint from anything a skill was trained on.

:data:`EXTRA_SUITES`, run only when ``--suites`` names them: ``turtlebot3-world-unmapped``
and ``bookstore-unmapped``, the two map suites' 50 pairs (seed 0) among obstacles the
planner's map does not show (docs/scenarios.md).

Results depend on the seeds and on ``batch`` (the lidar noise is drawn slot
by slot from one Generator); a run is reproducible for a fixed seed and batch.

Outputs in ``out_dir``: ``results.json`` (every summary and episode),
``results.csv`` (one row per policy x suite), ``results.md`` (one markdown
table: success / collision / SPL per suite and the mean decision time),
``success.png`` (grouped bars), and for the suites marked ``trace`` one
recorded episode per policy under ``traces/`` (``SUITE__POLICY.npz``) plus
``traces/SUITE.png`` with every policy's trajectory overlaid. The traced
episode is run k = 0 of the suite, alone (batch 1), so its noise differs from
the batched run's.

Each suite's episodes are drawn once (:func:`~daac.eval.runner.frozen_episodes`)
and shared by every policy, so all policies face the same worlds. Policies
run with torch limited to one thread (see ``run_episodes``).
"""

from __future__ import annotations

import csv
import json
import re
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from daac._io import atomic_open, check_dir, ensure_dir
from daac._json_safe import json_safe
from daac.errors import DaacInputError
from daac.eval.metrics import CI_KEYS, SUMMARY_KEYS, format_rate, summarize
from daac.eval.runner import EpisodeResult, frozen_episodes, run_episodes, with_noise
from daac.eval.trace import save_trace

if TYPE_CHECKING:
    from daac.eval.policy import Policy
    from daac.sim.scenario import Scenario


@dataclass(frozen=True)
class Suite:
    """One benchmark suite.

    Attributes:
        name: column name in the table.
        scenario: built-in scenario name or YAML path.
        episodes: runs (listed: repeats cycling through the list; generated: draws).
        seed: noise seed, and the episode seed of generated scenarios.
        trace: also record one episode per policy for pictures.
        noise_std: lidar noise override in metres (None: the scenario's, 0.01 m).
    """

    name: str
    scenario: str
    episodes: int
    seed: int = 0
    trace: bool = False
    noise_std: float | None = None


CLUTTERED_SEED = 100000  # disjoint from training seeds (see the module docstring)

SUITES: dict[str, Suite] = {
    s.name: s
    for s in (
        Suite("open-corner", "open-corner", episodes=10, seed=0, trace=True),
        Suite("three-goals", "three-goals", episodes=10, seed=0, trace=True),
        Suite("turtlebot3-world", "turtlebot3-world", episodes=50, seed=0),
        Suite("cluttered", "cluttered", episodes=200, seed=CLUTTERED_SEED),
        Suite("cluttered-dense", "cluttered-dense", episodes=200, seed=CLUTTERED_SEED),
        Suite("bookstore", "bookstore", episodes=50, seed=0),
    )
}

EXTRA_SUITES: dict[str, Suite] = {
    s.name: s
    for s in (
        Suite("turtlebot3-world-unmapped", "turtlebot3-world-unmapped", episodes=50, seed=0),
        Suite("bookstore-unmapped", "bookstore-unmapped", episodes=50, seed=0),
    )
}
"""Suites ``--suites`` can name that the default run leaves out (bench time): the map
suites' pairs (same seed, same starts and goals) among obstacles the map does not show."""

CI_COLUMNS: tuple[str, ...] = tuple(f"{k}_{end}" for k in CI_KEYS for end in ("lo", "hi"))
"""results.csv spells each ``[lo, hi]`` interval as two columns: success_ci_lo, ..."""
CSV_KEYS: tuple[str, ...] = ("policy", "suite", "scenario", *SUMMARY_KEYS, *CI_COLUMNS)


def _suite_list(suites: Mapping[str, Suite] | Sequence[Suite]) -> list[Suite]:
    return list(suites.values()) if isinstance(suites, Mapping) else list(suites)


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name)


def run_bench(
    policies: Mapping[str, Policy],
    out_dir: str | Path,
    suites: Mapping[str, Suite] | Sequence[Suite] = SUITES,
    batch: int = 64,
    progress: bool = True,
) -> dict[str, dict[str, dict[str, Any]]]:
    """Run every policy on every suite and write the result files to ``out_dir``.

    Args:
        policies: label -> policy (the label names the table row).
        out_dir: folder for results.{json,csv,md}, success.png and traces/.
        suites: the suites to run (default :data:`SUITES`).
        batch: robots stepped together.
        progress: show a rich progress bar (on stderr).

    Returns:
        The table: ``{policy label: {suite name: summary dict}}``.
    """
    check_dir(out_dir)  # a file in the way: refused before the suites are drawn
    suite_list = _suite_list(suites)
    table: dict[str, dict[str, dict[str, Any]]] = {label: {} for label in policies}
    episodes: dict[str, dict[str, list[dict[str, Any]]]] = {label: {} for label in policies}
    traced: dict[str, list[EpisodeResult]] = {}

    # Each suite's episodes are drawn once and shared by every policy.
    scenarios = {
        s.name: with_noise(frozen_episodes(s.scenario, s.episodes, s.seed), s.noise_std)
        for s in suite_list
    }
    _check_planner_rows(policies, scenarios)
    out = ensure_dir(out_dir)
    bar, tick = _progress_bar(progress)
    with bar:
        for label, policy in policies.items():
            for suite in suite_list:
                sc = scenarios[suite.name]
                if getattr(policy, "needs_map", False) and sc.grid is None:
                    continue  # a planner row runs on the suites with a map only
                task_id = bar.add_task(f"{label} / {suite.name}", total=suite.episodes)

                def cb(done: int, total: int, _t: Any = task_id) -> None:
                    tick(_t, done)

                res = run_episodes(
                    sc, policy, episodes=suite.episodes, seed=suite.seed, batch=batch, progress=cb
                )
                res = [_relabel(r, label) for r in res]
                table[label][suite.name] = summarize(res)
                episodes[label][suite.name] = [r.to_dict() for r in res]
                if suite.trace:
                    rec = run_episodes(
                        sc, policy, episodes=1, seed=suite.seed, batch=1, record=True
                    )[0]
                    rec = _relabel(rec, label)
                    save_trace(rec, out / "traces" / f"{_slug(suite.name)}__{_slug(label)}.npz")
                    traced.setdefault(suite.name, []).append(rec)

    from daac.eval.provenance import provenance

    prov = provenance(dict(policies), seed=None, noise_std=None, batch=batch)
    prov["seed"] = prov["noise_std"] = "per suite (see suites)"
    _write_json(out / "results.json", suite_list, table, episodes, prov)
    _write_csv(out / "results.csv", suite_list, table)
    with atomic_open(out / "results.md", "w") as fh:
        fh.write(markdown_table(table, [s.name for s in suite_list]))
    plot_success(table, [s.name for s in suite_list], out / "success.png")
    if traced:
        from daac.viz.trajectories import plot_trajectories

        for name, recs in traced.items():
            plot_trajectories(recs, out / "traces" / f"{_slug(name)}.png", title=name)
    return table


def _check_planner_rows(policies: Mapping[str, Policy], scenarios: Mapping[str, Scenario]) -> None:
    """A row that plans on a map (``ROW+planner``) needs a suite with one: on suites
    without a map it runs nothing, and its whole row would read ``-``."""
    if any(sc.grid is not None for sc in scenarios.values()):
        return
    for label, policy in policies.items():
        if getattr(policy, "needs_map", False):
            raise DaacInputError(
                f"row {label} plans on a map, and none of the suites has one"
                f" ({', '.join(scenarios)}): its every cell would be empty",
                field="--policies",
                expected="a suite with a map in --suites (turtlebot3-world, bookstore, ...)"
                " or a row without +planner",
            )


def _relabel(r: EpisodeResult, label: str) -> EpisodeResult:
    r.policy = label
    if r.trace is not None:
        r.trace.policy = label
    return r


#: Seconds between progress lines when stderr is not a terminal.
LOG_EVERY_S = 10.0


def _progress_bar(enabled: bool) -> tuple[Any, Any]:
    """A rich Progress (or a silent stand-in) and a ``tick(task, completed)`` function."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    bar = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=Console(stderr=True),
        disable=not enabled,
    )

    if enabled and not bar.console.is_terminal:
        # no live bar off a terminal (a log file, CI): a plain line every LOG_EVERY_S seconds
        bar.disable = True
        last = [time.monotonic()]

        def tick_line(task: Any, completed: int) -> None:
            bar.update(task, completed=completed)
            t = bar.tasks[task]
            now = time.monotonic()
            if now - last[0] >= LOG_EVERY_S or completed == t.total:
                last[0] = now
                print(
                    f"bench: {t.description} {completed}/{t.total:g} episodes"
                    f" ({t.elapsed or 0:.0f} s)",
                    file=sys.stderr,
                    flush=True,
                )

        return bar, tick_line

    def tick(task: Any, completed: int) -> None:
        bar.update(task, completed=completed)

    return bar, tick


def _write_json(
    path: Path,
    suites: list[Suite],
    table: dict[str, dict[str, dict[str, Any]]],
    episodes: dict[str, dict[str, list[dict[str, Any]]]],
    provenance: dict[str, Any],
) -> None:
    doc = {
        "suites": {s.name: asdict(s) for s in suites},
        "table": table,
        "episodes": episodes,
        "provenance": provenance,
    }
    with atomic_open(path, "w") as fh:
        json.dump(json_safe(doc), fh, indent=1, allow_nan=False)
        fh.write("\n")


def _write_csv(
    path: Path, suites: list[Suite], table: dict[str, dict[str, dict[str, Any]]]
) -> None:
    with atomic_open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(CSV_KEYS))
        w.writeheader()
        for label, row in table.items():
            for s in suites:
                if s.name not in row:
                    continue  # not run (a planner row on a suite without a map)
                summ = dict(row[s.name])
                for k in CI_KEYS:
                    lo, hi = summ.pop(k, (np.nan, np.nan))
                    summ[f"{k}_lo"], summ[f"{k}_hi"] = lo, hi
                w.writerow({"policy": label, "suite": s.name, "scenario": s.scenario, **summ})


def markdown_table(
    table: Mapping[str, Mapping[str, Mapping[str, Any]]], suites: Sequence[str]
) -> str:
    """One markdown table: a row per policy; success / collision (with their 95% Wilson
    intervals, when the summary has them) / SPL per suite; decision ms."""
    head = ["policy"]
    for s in suites:
        head += [f"{s} success", f"{s} collision", f"{s} SPL"]
    head.append("decision ms")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, row in table.items():
        cells = [label]
        ms, weights = [], []
        for s in suites:
            summ = row.get(s, {})
            cells += [
                format_rate(summ.get("success_rate", np.nan), summ.get("success_ci")),
                format_rate(summ.get("collision_rate", np.nan), summ.get("collision_ci")),
                "-" if not np.isfinite(summ.get("spl", np.nan)) else f"{summ['spl']:.2f}",
            ]
            if np.isfinite(summ.get("mean_decision_ms", np.nan)):
                ms.append(summ["mean_decision_ms"])
                weights.append(summ.get("episodes", 1))
        cells.append(f"{np.average(ms, weights=weights):.3f}" if ms else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_success(
    table: Mapping[str, Mapping[str, Mapping[str, Any]]],
    suites: Sequence[str],
    out_png: str | Path,
) -> Path:
    """Grouped bars of the success rate: one group per suite, one bar per policy."""
    from daac.viz._common import new_figure, save_figure

    labels = list(table)
    fig = new_figure(max(5.0, 1.6 * len(suites) + 2), 3.8)
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(1, len(labels))
    x = np.arange(len(suites))
    for k, label in enumerate(labels):
        vals = [table[label].get(s, {}).get("success_rate", np.nan) for s in suites]
        ax.bar(x + (k - (len(labels) - 1) / 2) * width, vals, width, label=label)
    ax.set_xticks(x)
    ax.set_xticklabels(suites)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.legend(fontsize=8, loc="best")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, out_png)
