"""The trained weights shipped inside the package (goal, avoid, e2e).

Each lives in ``daac/data/weights/<name>/`` as ``model.safetensors`` +
``model.json`` (written by ``daac train``), with ``TRAINING.md`` beside it
giving the command, seed and final metrics that produced it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from daac.agents.checkpoint import load_checkpoint
from daac.agents.networks import DuelingNet
from daac.errors import DaacInputError, unknown_choice

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "data" / "weights"
# shipped name -> network kind stored in its model.json
SHIPPED: dict[str, str] = {
    "goal": "goal",
    "avoid": "avoid",
    "avoid-margin": "avoid",
    "avoid-seek": "avoid",
    "e2e": "nav",
}


def weights_path(name: str, weights_dir: str | Path | None = None) -> Path:
    """Folder of the ``name`` weights: ``weights_dir/name`` if given, else the shipped ones."""
    if name not in SHIPPED:
        raise unknown_choice("weights", name, SHIPPED, field="weights")
    base = Path(weights_dir) if weights_dir is not None else WEIGHTS_DIR
    return base / name


def load_weights(
    name: str, weights_dir: str | Path | None = None, *, expect_actions: Any = None
) -> tuple[DuelingNet, dict[str, Any]]:
    """Load and validate the ``name`` network (goal, avoid or e2e); one clear error if absent.

    ``expect_actions``: the env's (K, 2) action table; a checkpoint trained on
    another is refused (:func:`daac.agents.checkpoint.check_action_table`).
    """
    path = weights_path(name, weights_dir)
    if not path.exists():
        raise DaacInputError(
            "no such weights folder",
            file=path,
            expected=f"a folder holding model.safetensors + model.json for the {name} network",
            hint="train one with `daac train " + name + "` or omit --weights for the shipped ones",
        )
    return load_checkpoint(path, expect_kind=SHIPPED[name], expect_actions=expect_actions)
