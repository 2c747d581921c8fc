"""An exported ensemble of networks on numpy: the mean (or minimum) of its members' Q and V.

A ``networks.<name>`` entry of navigator.json is either one network (its
``layers`` / ``value`` / ``advantage``, read by :class:`~daac.runtime.nets.CompiledNet`)
or, from format version 2 on, an ensemble::

    {"kind": "avoid", "input_size": 108, "num_actions": 5,
     "combine": "mean", "members": [<network>, <network>, ...], "file": ..., "sha256": ...}

whose members are network entries (without ``file`` / ``sha256``) naming their arrays
``members.<k>.<name>`` in the one safetensors file of the entry. Its Q is the mean
of the members' Q and its V the mean of their V, as ``daac.agents.ensemble.EnsembleNet``
(the mean of dueling networks is again eq. 8, so the rules read V_o from it unchanged).
With ``"combine": "min"`` its Q is the lowest member Q of each action and its V the
lowest member V, as the EnsembleNet of that rule (docs/TRAINING.md, "Session 14").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from daac.errors import DaacInputError, reject_unknown_keys
from daac.runtime.fused import FusedNet, fuse
from daac.runtime.nets import F32, CompiledNet, compile_network, layer_names

COMBINE = ("mean", "min")
ENTRY_KEYS = ("kind", "input_size", "num_actions", "combine", "members", "file", "sha256")


class MeanNet:
    """K compiled networks answered as one: ``q_and_v(x) -> (mean Q (B, A), mean V (B,))``,
    or with ``combine="min"`` the members' lowest Q and V.

    Members of one architecture (every shipped one) run fused as one stream
    (:mod:`daac.runtime.fused`: at batch 1 about 1.6x one network for K = 3 and
    2.1x for K = 5, not K x; docs/PERFORMANCE.md); members
    that differ in architecture run one by one (:meth:`q_and_v_members`), their
    float32 sums divided by K once, as torch's ``stack(...).mean(0)`` does.
    """

    def __init__(self, members: list[CompiledNet], name: str, combine: str = "mean") -> None:
        if combine not in COMBINE:
            raise ValueError(f"unknown combine rule {combine!r}; expected one of {COMBINE}")
        self.name = name
        self.members = members
        self.combine = combine
        self.input_size = members[0].input_size
        self.num_actions = members[0].num_actions
        self._k = F32(len(members))
        self.fused: FusedNet | None = fuse(members, combine)

    def q_and_v(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q (B, A) and V (B,) for raw inputs (B, input_size): the members' means (or minima)."""
        if self.fused is not None:
            return self.fused.q_and_v(x)
        return self.q_and_v_members(x)

    def q_and_v_members(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """As :meth:`q_and_v`, member by member (the path for members that differ)."""
        h = np.asarray(x, dtype=F32)
        q, v = self.members[0].q_and_v(h)
        q, v = q.copy(), v.copy()  # views of the first member's output buffer
        if self.combine == "min":
            for net in self.members[1:]:
                qk, vk = net.q_and_v(h)
                np.minimum(q, qk, out=q)
                np.minimum(v, vk, out=v)
            return q, v
        for net in self.members[1:]:
            qk, vk = net.q_and_v(h)
            q += qk
            v += vk
        q /= self._k
        v /= self._k
        return q, v


Network = CompiledNet | MeanNet


def is_ensemble(entry: Any) -> bool:
    """Whether a ``networks.<name>`` entry is an ensemble (it has ``members``)."""
    return isinstance(entry, Mapping) and "members" in entry


def compile_entry(
    entry: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    name: str,
    array_file: str | None = None,
) -> Network:
    """One network or an ensemble's :class:`MeanNet`, from a ``networks.<name>`` entry.

    Raises:
        DaacInputError: naming the field (``networks.<name>.members[k]...``) of an
            unknown combine rule, an empty member list, members that read other
            inputs or drive other action tables, or any member's bad layer / array
            (an array error names ``array_file``).
    """
    if not is_ensemble(entry):
        return compile_network(entry, arrays, name, array_file)
    where = f"networks.{name}"
    try:
        reject_unknown_keys(entry, ENTRY_KEYS)
    except DaacInputError as e:
        raise DaacInputError(
            e.problem, field=f"{where}.{e.field}", expected=e.expected, hint=e.hint
        ) from None
    if entry.get("combine") not in COMBINE:
        raise DaacInputError(
            f"combine is {entry.get('combine')!r}",
            field=f"{where}.combine",
            expected="mean (the members' mean Q and V) or min (their lowest)",
        )
    members = entry.get("members")
    if not isinstance(members, list) or not members:
        raise DaacInputError(
            "members is not a non-empty list", field=f"{where}.members", expected="network entries"
        )
    nets = []
    used: set[str] = set()
    for k, spec in enumerate(members):
        if not isinstance(spec, Mapping) or is_ensemble(spec):
            raise DaacInputError(
                "a member is not a network entry",
                field=f"{where}.members[{k}]",
                expected='{"layers": [...], "value": [...], "advantage": [...], ...}',
            )
        nets.append(compile_network(spec, arrays, f"{name}.members[{k}]", array_file))
        names = set(layer_names(spec))
        foreign = sorted(n for n in names if not n.startswith(f"members.{k}."))
        if foreign:  # each member reads its own arrays: none counted twice, none left out
            raise DaacInputError(
                f"member {k} reads array {foreign[0]!r}, not one of its own",
                field=f"{where}.members[{k}]",
                expected=f"arrays named members.{k}.*",
            )
        used |= names
    unread = sorted(set(arrays) - used)
    if unread:
        raise DaacInputError(
            f"no member reads {len(unread)} of the network file's arrays ({unread[0]!r}, ...):"
            " a member is missing from navigator.json",
            file=array_file,
            field=f"{where}.members",
            expected="one entry per member the file holds",
        )
    for k, net in enumerate(nets):
        got = (net.input_size, net.num_actions)
        want = (entry.get("input_size"), entry.get("num_actions"))
        if got != want:
            raise DaacInputError(
                f"member {k} reads {got[0]} inputs and gives {got[1]} Q-values",
                field=f"{where}.members[{k}]",
                expected=f"the entry's input_size {want[0]} and num_actions {want[1]}",
            )
    return MeanNet(nets, name, str(entry["combine"]))
