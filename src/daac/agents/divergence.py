"""A run whose loss or weights stop being finite stops there, as one error (both trainers).

A learning rate far too large (``--set learning_rate=1e10``) makes the TD loss NaN within a
few updates; from then on every weight is NaN. Such a run used to go on to its budget,
save its NaN weights as the state checkpoint (so ``--resume`` carried on from NaN) and as
``model/``, which every loader refuses, and report ``stopped_by: episodes``. Now the
trainer stops at the first non-finite loss (checked on the loss value each update already
hands back as a float: no extra work per update) or weights (checked before every
training-state checkpoint, evaluation and the final model: ``torch.isfinite`` over the
parameters, cheap next to writing them). It writes no ``model/`` and no ``result.json``
and leaves the run folder as it was: its logs, and the last training state it saved, all
of whose weights were finite (the checkpoint was checked before it was written).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import torch

from daac.errors import DaacInputError


class TrainingDiverged(DaacInputError):
    """The loss or the weights of a training run stopped being finite (a bad constant in
    the config, most often the learning rate); the CLI prints it and exits 2."""


def finite_loss(loss: float) -> bool:
    """Whether one logged loss value is a finite number."""
    return math.isfinite(loss)


def finite_weights(model: torch.nn.Module) -> bool:
    """Whether every parameter of ``model`` is finite."""
    with torch.no_grad():
        return all(bool(torch.isfinite(p).all()) for p in model.parameters())


def _kept_updates(state_dir: Path) -> int | None:
    """The update count of the training state in ``state_dir`` (None: none was saved)."""
    try:
        doc = json.loads((state_dir / "state.json").read_text(encoding="utf-8"))
        updates = doc["counters"]["updates"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return updates if isinstance(updates, int) else None


def diverged(what: str, update: int, learning_rate: float, run_dir: Path) -> TrainingDiverged:
    """The error of a run whose ``what`` (``the loss is nan``) went bad at ``update``: names
    the run folder, suggests a lower learning rate and says what the folder keeps."""
    kept = _kept_updates(run_dir / "state")
    if kept is None:
        saved = "and no training state (none was saved before it)"
    else:
        saved = (
            f"and its last training state, of update {kept}, whose weights are finite"
            " (resumed with this learning_rate it diverges again)"
        )
    return TrainingDiverged(
        f"training diverged: {what} at update {update}",
        file=run_dir,
        field="learning_rate",
        expected=f"a finite loss: a learning_rate below {learning_rate:g}, in a new run",
        hint=f"no model/ was written; the folder keeps the run's logs {saved}",
    )
