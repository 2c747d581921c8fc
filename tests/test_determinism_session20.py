"""Session 20's seed review: what one seed fixes, and what the batch size changes."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from daac.cli.parser import build_parser
from daac.eval.factory import make_policy
from daac.eval.runner import EpisodeResult, run_episodes


def outcomes(results: list[EpisodeResult]) -> list[dict[str, Any]]:
    """Each episode's result without its wall-clock fields (decision_ms)."""
    return [
        {k: v for k, v in dataclasses.asdict(r).items() if not k.endswith("_ms")} for r in results
    ]


def run(policy: str, batch: int, noise: float | None, **kw: Any) -> list[dict[str, Any]]:
    """Eight cluttered episodes of seed 5 at ``batch`` (``noise``: the std override)."""
    pol = make_policy(policy, **kw)
    res = run_episodes("cluttered", pol, episodes=8, seed=5, batch=batch, noise_std=noise)
    return outcomes(res)


@pytest.mark.parametrize("kw", [{}, {"shield": True}])
def test_noise_off_episodes_do_not_depend_on_the_batch(kw: dict[str, Any]) -> None:
    assert run("daac", 1, 0.0, **kw) == run("daac", 3, 0.0, **kw) == run("daac", 8, 0.0, **kw)


def test_noise_on_same_seed_and_batch_repeat_but_the_batch_changes_them() -> None:
    """The documented limit (docs/design.md, RESULTS.md): one noise Generator per batch."""
    a = run("daac", 3, None)
    assert a == run("daac", 3, None)
    assert a != run("daac", 1, None)  # if this fails, the noise became per robot: fix the docs


@pytest.mark.parametrize("command", ["eval", "bench"])
def test_batch_help_says_the_noise_depends_on_it(command: str) -> None:
    sub = build_parser()._subparsers._group_actions[0].choices[command]  # type: ignore[union-attr]
    (batch,) = [a for a in sub._actions if "--batch" in a.option_strings]
    assert "noise" in (batch.help or "")
