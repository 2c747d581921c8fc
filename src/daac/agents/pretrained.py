"""The trained weights shipped inside the package (goal, avoid, e2e).

Each lives in ``daac/data/weights/<name>/`` as ``model.safetensors`` +
``model.json`` (written by ``daac train``), with ``TRAINING.md`` beside it
giving the command, seed and final metrics that produced it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from daac.agents.checkpoint import load_checkpoint
from daac.agents.ensemble import ENSEMBLE_META
from daac.agents.networks import DuelingNet
from daac.errors import DaacInputError, did_you_mean, unknown_choice
from daac.sim import constants as C

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "data" / "weights"
# shipped name -> network kind stored in its model.json
SHIPPED: dict[str, str] = {
    "goal": "goal",
    "avoid": "avoid",
    "avoid-margin": "avoid",
    "avoid-seek": "avoid",
    "avoid-robust": "avoid",  # the `robust` setup's skill (training-worlds)
    # the `ensemble` setup's skill, the default's in sessions 8-10: avoid-seek's recipe over
    # three seeds, their mean (ensemble.json)
    "avoid-seek-ensemble": "avoid",
    "avoid-seek-ensemble5": "avoid",  # `ensemble5`: five seeds (the default in session 7)
    "e2e": "nav",
    "goal-spin": "goal",  # the spin-stop action set's skills (setup `spin`)
    "avoid-spin": "avoid",
    "avoid-spin-pqn": "avoid",  # pqn_avoid_spin_move: wins the skill rule, not the composed one
    # `pqn-seek` (session 9): pqn_avoid_seek over the three of six seeds that pass the
    # member test; shipped by the declared rule, a poor partner (docs/TRAINING.md)
    "avoid-pqn-seek-ensemble": "avoid",
    # the `partner` setup's skill, the default's in sessions 11-13: fast_avoid_partner (values
    # learned as DAAC's partner, seek_target: composed) over four seeds, their mean
    "avoid-partner-ensemble": "avoid",
    # the `partner-min` setup's skill, the default's in sessions 14-15: the same four
    # networks answered by their most pessimistic member (ensemble.json combine: min)
    "avoid-partner-min": "avoid",
    # the `partner-berth` setup's skill, the default's in sessions 16-17: fast_avoid_partner
    # trained to keep a 5 cm berth (crash_range = radius + BERTH_MARGIN), seeds 1-3 (the
    # three that pass the member test), their mean
    "avoid-partner-berth": "avoid",
    # the `partner-berths` setup's skill, the default's in sessions 18-20: the same recipe's
    # seven networks that pass the member test (seeds 1-7), their mean
    "avoid-partner-berths": "avoid",
    # the `partner-crops` setup's skill, the default's since session 21: the berth recipe
    # with a third of its episodes on map crops with unmapped clutter
    # (fast_avoid_partner_berth_crops), seeds 0-3 (all pass the member test), their mean
    "avoid-partner-crops": "avoid",
}


SHIPPED_ROBOT: dict[str, float] = {"radius": C.ROBOT_RADIUS, "dt": C.DT}
"""The robot every shipped network learned on, which their model.json (written before
session 22) does not record: the Turtlebot2 of eq. (1), 0.177 m, at Table 1's 0.2 s step
(no training scenario of theirs sets another; tests/test_trained_robot.py checks)."""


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
    another is refused (:func:`daac.agents.action_table.check_action_table`).
    """
    path = weights_path(name, weights_dir)
    if not path.exists():
        raise DaacInputError(
            "no such weights folder",
            file=path,
            expected=f"a folder holding model.safetensors + model.json for the {name} network",
            hint=f"train one with `daac train {SHIPPED[name].replace('nav', 'e2e')}`"
            " or omit --weights for the shipped ones",
        )
    return load_checkpoint(path, expect_kind=SHIPPED[name], expect_actions=expect_actions)


def resolve_weights(
    ref: str | Path,
    *,
    kind: str,
    weights_dir: str | Path | None = None,
    field: str = "weights",
) -> Path:
    """The checkpoint folder ``ref`` names: a shipped name, a model folder or a run folder.

    Args:
        ref: a shipped name (``goal``, ``avoid-seek``, ...; under ``weights_dir`` if
            given), a folder holding model.json + model.safetensors (or an
            ensemble's ensemble.json), or a
            ``daac train`` run folder (its ``model/`` is used).
        kind: the network kind the caller needs (goal, avoid, nav); a shipped name
            of another kind is refused here, a folder's kind when it loads.
        field: the option named in errors (``--avoid-weights``).
    """
    text = str(ref)
    if text in SHIPPED and not Path(text).exists():
        if SHIPPED[text] != kind:
            shipped = [n for n, k in SHIPPED.items() if k == kind]
            have, want = (f"{'an' if k[0] in 'aeiou' else 'a'} {k}" for k in (SHIPPED[text], kind))
            raise DaacInputError(
                f"'{text}' is {have} network, not {want} one",
                field=field,
                expected=" | ".join(shipped) + ", a model folder or a training run folder",
            )
        return weights_path(text, weights_dir)
    p = Path(text).expanduser()
    if p.name in ("model.json", ENSEMBLE_META):  # the folder's own file named instead
        p = p.parent
    for candidate in (p, p / "model"):
        if (candidate / "model.json").is_file() or (candidate / ENSEMBLE_META).is_file():
            return candidate
    shipped = [n for n, k in SHIPPED.items() if k == kind]
    problem = "no such weights folder" if not p.exists() else "holds no model.json (nor model/)"
    bare = not p.exists() and len(p.parts) == 1  # a name, not a path: a misspelt shipped one?
    raise DaacInputError(
        problem,
        file=p,
        field=field,
        expected=f"a shipped {kind} network ({' | '.join(shipped)}), a model folder"
        " (model.json + model.safetensors), an ensemble folder (ensemble.json)"
        " or a `daac train` run folder",
        hint=did_you_mean(text, shipped) if bare else None,
    )


def load_weights_ref(
    ref: str | Path,
    *,
    kind: str,
    weights_dir: str | Path | None = None,
    field: str = "weights",
    expect_actions: Any = None,
) -> tuple[DuelingNet, dict[str, Any]]:
    """Load what :func:`resolve_weights` names, checking it is a ``kind`` network."""
    path = resolve_weights(ref, kind=kind, weights_dir=weights_dir, field=field)
    if not path.exists():
        return load_weights(str(ref), weights_dir)  # the shipped-name error, with its hint
    try:
        return load_checkpoint(path, expect_kind=kind, expect_actions=expect_actions)
    except DaacInputError as e:
        if e.field != "kind":
            raise
        raise DaacInputError(
            e.problem, file=e.file, field=f"kind ({field})", expected=e.expected
        ) from None
