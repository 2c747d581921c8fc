"""An ensemble of same-kind dueling networks: the mean (or the minimum) of their Q and V.

Several training seeds of one recipe make networks whose values differ most
where each extrapolates, i.e. in states its training never reached (docs/TRAINING.md,
"An ensemble of Avoidance networks"). The mean of K dueling networks is again
eq. (8): V = mean_k V_k and A = mean_k (A_k - mean_a A_k), so Q = V + A is the mean
of the members' Q, and a composition reads V_o from it unchanged (eqs. 14-18).

``combine: min`` answers as the most pessimistic member instead: each action's Q is
the lowest member Q, and V the lowest member V. An action then counts as safe only
if every member says so, and eq. (16)'s lambda rises where any member sees danger
(docs/TRAINING.md, "Session 14"). The result is no longer a dueling network (Q - V
need not average to 0 over actions), but the rules read only Q and V.

On disk an ensemble is a folder holding ``ensemble.json``::

    {"format_version": 1, "kind": "avoid", "combine": "mean", "members": ["m0", "m1"]}

where each member is a model checkpoint folder (``model.json`` +
``model.safetensors``), a path relative to the ensemble's folder.
:func:`daac.agents.checkpoint.load_checkpoint` loads it like any checkpoint;
:func:`daac.agents.ensemble_write.write_ensemble` makes one from existing checkpoints.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn

from daac.agents.action_table import recorded_table, same_table, table_text
from daac.agents.networks import NETWORKS, DuelingNet, Obs
from daac.errors import DaacInputError, reject_unknown_keys, unknown_choice

ENSEMBLE_META = "ensemble.json"
ENSEMBLE_FORMAT_VERSION = 1
COMBINE = ("mean", "min")
_KEYS = ("format_version", "kind", "combine", "members")


class EnsembleNet(DuelingNet):
    """K dueling networks of one kind and action table, answered as their mean or minimum.

    A DuelingNet to every caller (``q_and_v``, ``forward``, ``kind``,
    ``num_actions``); it has no layers of its own, so it skips the base's
    constructor and keeps the members in ``members``.
    """

    def __init__(self, members: Sequence[DuelingNet], combine: str = "mean") -> None:
        nn.Module.__init__(self)
        if not members:
            raise ValueError("an ensemble needs at least one member")
        if combine not in COMBINE:
            raise ValueError(f"unknown combine rule {combine!r}; expected one of {COMBINE}")
        self.combine = combine
        kinds = {m.kind for m in members}
        actions = {m.num_actions for m in members}
        if len(kinds) > 1 or len(actions) > 1:
            raise ValueError(f"members differ: kinds {kinds}, action counts {actions}")
        self.members = nn.ModuleList(members)
        self._nets: list[DuelingNet] = list(members)  # the same modules, typed
        # member 0's input scaling, as plain attributes (not state): what callers read to
        # check an observation's width (daac.compose.composer); members share the input
        self.obs_offset = members[0].obs_offset
        self.obs_scale = members[0].obs_scale
        self.kind = members[0].kind
        self.num_actions = members[0].num_actions
        self.layer_norm = any(m.layer_norm for m in members)

    def q_and_v(self, obs: Obs) -> tuple[torch.Tensor, torch.Tensor]:
        """The members' mean (``combine: min``: lowest) Q (B, A) and V (B,)."""
        qs, vs = zip(*(m.q_and_v(obs) for m in self._nets), strict=True)
        q, v = torch.stack(qs), torch.stack(vs)
        if self.combine == "min":
            return q.amin(0), v.amin(0)
        return q.mean(0), v.mean(0)

    @property
    def spec(self) -> dict[str, Any]:
        spec = {"kind": self.kind, "ensemble": [m.spec for m in self._nets]}
        return spec if self.combine == "mean" else {**spec, "combine": self.combine}


def member_paths(doc: Mapping[str, Any], file: Path) -> tuple[str, str, list[Path]]:
    """The kind, the combine rule and the member folders an ``ensemble.json`` names.

    Raises:
        DaacInputError: naming ``file`` and the field (unknown keys, a wrong
            version, an unknown network kind or combine rule, no members, a member that
            is no folder).
    """
    reject_unknown_keys(doc, _KEYS, file=file)
    version = doc.get("format_version")
    if type(version) is not int or version != ENSEMBLE_FORMAT_VERSION:
        raise DaacInputError(
            f"unsupported format_version {doc.get('format_version')!r}",
            file=file,
            field="format_version",
            expected=str(ENSEMBLE_FORMAT_VERSION),
        )
    kind = doc.get("kind")
    if not isinstance(kind, str):
        raise DaacInputError("no network kind", file=file, field="kind", expected="e.g. avoid")
    if kind not in NETWORKS:  # else each member would be blamed for not being of this kind
        raise unknown_choice("network kind", kind, NETWORKS, field="kind", file=file)
    combine = doc.get("combine", "mean")
    if combine not in COMBINE:
        raise DaacInputError(
            f"unknown combine rule {combine!r}",
            file=file,
            field="combine",
            expected=" or ".join(COMBINE),
        )
    members = doc.get("members")
    if not isinstance(members, list) or not members or not all(isinstance(m, str) for m in members):
        raise DaacInputError(
            "members is not a non-empty list of folder names",
            file=file,
            field="members",
            expected='e.g. ["m0", "m1"]: checkpoint folders beside ensemble.json',
        )
    where = "checkpoint folders (model.json + model.safetensors) inside the ensemble's folder"
    for m in members:
        p = Path(m)
        problem = (
            "is not a folder inside the ensemble's"
            if p.is_absolute() or ".." in p.parts or not m.strip()
            else "is listed twice"
            if members.count(m) > 1
            else "is not a folder"
            if not (file.parent / p).is_dir()
            else "is an ensemble itself"
            if (file.parent / p / ENSEMBLE_META).exists()
            else None
        )
        if problem:
            raise DaacInputError(
                f"member {m!r} {problem}", file=file, field="members", expected=where
            )
    return kind, combine, [file.parent / m for m in members]


def combine_members(
    loaded: Sequence[tuple[DuelingNet, dict[str, Any]]],
    paths: Sequence[Path],
    file: Path,
    combine: str = "mean",
) -> tuple[EnsembleNet, dict[str, Any]]:
    """The ensemble of loaded members and its meta: member 0's, plus ``ensemble``.

    Every member must read the same observations (``input``, its training ``task``
    constants aside) and drive the same action table (``actions`` null: the env's
    default, Table 1), so the meta's ``input`` / ``actions`` (what eval and export
    check) hold for all.
    ``weights.sha256`` is the SHA-256 of the members' weight hashes in order, and of
    the combine rule where it is not the mean (one id per ensemble for provenance).

    Raises:
        DaacInputError: naming the member whose input or actions differ from member 0's
            (for actions, both tables).
    """
    nets = [net for net, _ in loaded]
    metas = [meta for _, meta in loaded]
    first = metas[0]
    table = recorded_table(first)
    for path, meta in zip(paths[1:], metas[1:], strict=True):
        if _read(meta) != _read(first):
            where, here, there = _first_difference(_read(meta), _read(first), "input")
            raise DaacInputError(
                f"{here} here, {there} in the first member ({paths[0].name})",
                file=path / "model.json",
                field=where,
                expected="members trained on the same observations and action table",
            )
        own = recorded_table(meta)
        if not same_table(own, table):
            raise DaacInputError(
                f"this member's action table {table_text(own)} differs from the first"
                f" member's ({paths[0].name}) {table_text(table)}",
                file=path / "model.json",
                field="actions",
                expected="members trained on the same observations and action table",
            )
    robot = _one_robot(paths, metas)
    try:
        net = EnsembleNet(nets, combine)
    except ValueError as exc:
        raise DaacInputError(str(exc), file=file, field="members") from None
    shas = [str((m.get("weights") or {}).get("sha256")) for m in metas]
    meta = dict(first)
    if robot is not None and isinstance(first.get("input"), Mapping):
        meta["input"] = {**first["input"], "robot": robot}  # a member's record stands for all
    meta["ensemble"] = {
        "members": [p.name for p in paths],
        "sha256": shas,
        "metrics": [m.get("metrics") for m in metas],
        "combine": combine,
    }
    ident = "\n".join(shas if combine == "mean" else [*shas, f"combine {combine}"])
    meta["weights"] = {
        "file": ENSEMBLE_META,
        "sha256": hashlib.sha256(ident.encode()).hexdigest(),
    }
    net.eval()
    return net, meta


def _one_robot(paths: Sequence[Path], metas: Sequence[Mapping[str, Any]]) -> Any:
    """The robot the members that record one (``input.robot``, from session 22) learned on;
    members without the record are taken to agree. Two records that differ are one error
    naming the later member and the field."""
    seen: tuple[Path, Any] | None = None
    for path, meta in zip(paths, metas, strict=True):
        robot = (meta.get("input") or {}).get("robot")
        if robot is None:
            continue
        if seen is not None and robot != seen[1]:
            where, here, there = _first_difference(robot, seen[1], "input.robot")
            raise DaacInputError(
                f"{here} here, {there} in member {seen[0].name}",
                file=path / "model.json",
                field=where,
                expected="members trained on one robot",
            )
        seen = seen or (path, robot)
    return None if seen is None else seen[1]


def _first_difference(a: Any, b: Any, where: str) -> tuple[str, str, str]:
    """The first field path (``input.scan.range_max``) where ``a`` and ``b`` differ, with
    each side's value as text (``missing`` for a key only the other has)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        for k in [*a, *(k for k in b if k not in a)]:
            if k not in a or k not in b:
                return f"{where}.{k}", repr(a.get(k, "missing")), repr(b.get(k, "missing"))
            if a[k] != b[k]:
                return _first_difference(a[k], b[k], f"{where}.{k}")
    return where, repr(a), repr(b)


def _read(meta: Mapping[str, Any]) -> Any:
    """What a network reads: ``input`` without its training ``task`` constants (they
    shape the rewards, not the observation) and its ``robot`` (checked apart by
    :func:`_one_robot`: checkpoints before session 22 do not record it)."""
    value = meta.get("input")
    if isinstance(value, Mapping):
        return {k: v for k, v in value.items() if k not in ("task", "robot")}
    return value
