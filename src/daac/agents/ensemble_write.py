"""Write an ensemble folder from existing checkpoints (``daac ensemble``).

Above both :mod:`daac.agents.checkpoint` (which loads each member, as a reader would)
and :mod:`daac.agents.ensemble` (the format), so the members are checked in the user's
own folders before anything is copied.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

from daac._io import atomic_write_json
from daac.agents.checkpoint import load_checkpoint
from daac.agents.ensemble import (
    COMBINE,
    ENSEMBLE_FORMAT_VERSION,
    ENSEMBLE_META,
    combine_members,
)
from daac.errors import DaacInputError


def write_ensemble(
    out: str | Path,
    members: Sequence[str | Path],
    kind: str,
    combine: str = "mean",
    *,
    repeats: bool = False,
) -> Path:
    """Copy the checkpoint folders ``members`` into ``out/m0``, ``out/m1``, ... and write
    ``out/ensemble.json`` last, so a reader never sees an ensemble with missing members.
    ``combine`` is how the members answer together (:data:`COMBINE`).

    ``out`` must not exist yet (the folder is built beside it and moved into place).
    ``repeats``: a network may be listed more than once (it then weighs more in the
    mean); off, a repeat is refused as the slip it usually is.

    Raises:
        DaacInputError: ``out`` exists, a member is no checkpoint folder (or an
            ensemble), members read other observations or drive other actions, a
            network is repeated without ``repeats``, or ``combine`` is unknown.
    """
    if combine not in COMBINE:
        raise DaacInputError(
            f"unknown combine rule {combine!r}", field="combine", expected=" or ".join(COMBINE)
        )
    out = Path(out)
    if out.exists():
        raise DaacInputError("already exists", file=out, expected="a new folder")
    _check_members([Path(m) for m in members], kind, out / ENSEMBLE_META, combine, repeats)
    names = [f"m{i}" for i in range(len(members))]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}-", dir=out.parent))
    try:
        for name, src in zip(names, members, strict=True):
            src = Path(src)
            (tmp / name).mkdir()
            for f in ("model.json", "model.safetensors"):
                shutil.copyfile(src / f, tmp / name / f)
        doc = {"format_version": ENSEMBLE_FORMAT_VERSION, "kind": kind, "combine": combine}
        atomic_write_json(tmp / ENSEMBLE_META, {**doc, "members": names})
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _check_members(
    srcs: Sequence[Path], kind: str, file: Path, combine: str, repeats: bool
) -> None:
    """Each member loads as a ``kind`` checkpoint and reads what the first reads, checked
    on the user's own folders before anything is copied (so an error names them, not a
    copy about to be deleted); an ensemble is no member, nor (unless ``repeats``) is a
    network given twice (it would only weigh double)."""
    seen: dict[str, Path] = {}
    loaded = []
    for src in srcs:
        if (src / ENSEMBLE_META).is_file():
            raise DaacInputError(
                f"is an ensemble ({ENSEMBLE_META}), not one network",
                file=src,
                expected="its member folders (m0, m1, ...) listed one by one",
            )
        if not (src / "model.json").is_file():
            raise DaacInputError(
                "holds no model.json", file=src, expected="a model checkpoint folder"
            )
        net, meta = load_checkpoint(src, expect_kind=kind)
        sha = str((meta.get("weights") or {}).get("sha256"))
        if sha in seen and not repeats:
            raise DaacInputError(
                f"the same weights as {seen[sha]}",
                file=src / "model.json",
                field="weights.sha256",
                expected="different networks (one given twice would only weigh double;"
                " daac.agents.ensemble_write.write_ensemble(..., repeats=True) weighs one on"
                " purpose)",
            )
        seen[sha] = src
        loaded.append((net, meta))
    combine_members(loaded, srcs, file, combine)
