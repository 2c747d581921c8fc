"""K compiled networks of one architecture run as one stream on numpy (the ensemble's
mean, or its minimum for ``combine: min``).

:class:`~daac.runtime.ensemble.MeanNet` answers K members; asked one by one they
cost ~K networks at batch 1, where most of a network's time is numpy's per-call
overhead, not arithmetic. Here the members, each already compiled by
:class:`~daac.runtime.nets.CompiledNet` (every array read, checked and folded),
are fused step by step at load time:

* the first step reads the input all members share: a linear's weights, or a
  small first conv's dense form (scale folded in), concatenated along outputs:
  one product for all members (a first conv of more members: the patches gathered
  once, the members' kernels side by side);
* later steps run on a member axis first, ``(K, B, ...)``: a linear as stacked
  ``(K, in, out)`` weights and one batched ``np.matmul``; a conv as one gather
  (im2col) and one batched product; a layer norm per member (stacked weights);
  relu and flatten as they are;
* the head: ``[V, Q]`` is linear in the last hidden units, so the mean over
  members is one product of their hidden units side by side ``(B, K * H)`` with
  their head weights stacked and divided by K (``combine: min``: the members' heads
  as one batched product ``(K, B, H) @ (K, H, 1 + A)``, then the minimum over members).

:func:`fuse` returns None when the members' steps are not all of one
architecture (different widths, an unfolded scale): MeanNet then runs them
member by member.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np

from daac.runtime.nets import (
    DENSE_LIMIT,
    DENSE_MAX,
    F32,
    CompiledNet,
    _Conv1d,
    _Flatten,
    _LayerNorm,
    _Linear,
    _relu,
    normalize,
)

Step = Callable[[np.ndarray], np.ndarray]


def _members_first(y: np.ndarray, k: int, tail: tuple[int, ...]) -> np.ndarray:
    """(B, K * prod(tail)) member-major columns -> (K, B, *tail)."""
    n = y.shape[0]
    if n == 1:  # the same memory: a reshape, no copy
        return y.reshape(k, 1, *tail)
    return np.ascontiguousarray(np.moveaxis(y.reshape(n, k, *tail), 1, 0))


class _Expand:
    """The shared input (B, ...) as K members' inputs (K, B, ...): a copy (a relu next
    works in place)."""

    def __init__(self, k: int) -> None:
        self.k = k

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return np.repeat(x[None], self.k, axis=0)


class _FirstLinear:
    """K linears on the shared input as one product: (B, n) -> (K, B, m)."""

    def __init__(self, lins: Sequence[_Linear]) -> None:
        self.k, self.m = len(lins), lins[0].w.shape[1]
        self.w = np.ascontiguousarray(np.concatenate([s.w for s in lins], axis=1))
        self.b = np.concatenate([s.b for s in lins])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x @ self.w
        y += self.b
        return _members_first(y, self.k, (self.m,))


class _StackedLinear:
    """K linears, one per member: (K, B, n) @ (K, n, m) as one batched matmul."""

    def __init__(self, lins: Sequence[_Linear]) -> None:
        self.w = np.ascontiguousarray(np.stack([s.w for s in lins]))
        self.b = np.stack([s.b for s in lins])[:, None, :]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = np.matmul(x, self.w)
        y += self.b
        return y


class _StackedConv:
    """K convs of one geometry on (K, B, L, C) channels-last maps (one per member).

    As :class:`~daac.runtime.nets._Conv1d`: small batches run a dense form when
    every member has one, larger ones gather patches once for all members and run
    one batched product; the output carries the next conv's padding when asked.
    """

    def __init__(self, convs: Sequence[_Conv1d]) -> None:
        c = convs[0]
        self.k = len(convs)
        self.length, self.pad, self.in_ch, self.out_ch = c.length, c.pad, c.in_ch, c.out_ch
        self.out_len, self.out_pad, self.in_padded, self.idx = (
            c.out_len,
            c.out_pad,
            c.in_padded,
            c.idx,
        )
        self.w = np.ascontiguousarray(np.stack([s.w for s in convs]))  # (K, k * in, out)
        self.b = np.stack([s.b for s in convs])[:, None, :]
        self.affine: tuple[np.ndarray, np.ndarray] | None = None
        if c.affine is not None:
            mul = np.stack([s.affine[0] for s in convs if s.affine is not None])
            add = np.stack([s.affine[1] for s in convs if s.affine is not None])
            self.affine = (mul[:, None], add[:, None])  # (K, 1, ...) against (K, B, ...)
        self.dense: tuple[np.ndarray, np.ndarray] | None = None
        dense = [s.dense for s in convs if s.dense is not None]
        if len(dense) == self.k:
            self.dense = (
                np.ascontiguousarray(np.stack([d[0] for d in dense])),
                np.stack([d[1] for d in dense])[:, None, :],
            )

    def __call__(self, x: np.ndarray) -> np.ndarray:
        k, n = x.shape[0], x.shape[1]
        rows = self.out_len + 2 * self.out_pad
        if self.dense is not None and n <= DENSE_MAX:
            y = np.matmul(x.reshape(k, n, -1), self.dense[0])
            y += self.dense[1]
            return y.reshape(k, n, rows, self.out_ch)
        if self.affine is not None:
            x = x * self.affine[0] + self.affine[1]
        if self.in_padded:
            xp = x
        else:
            xp = np.zeros((k, n, self.length + 2 * self.pad, self.in_ch), dtype=F32)
            xp[:, :, self.pad : self.pad + self.length] = x.reshape(k, n, self.length, self.in_ch)
        y = np.matmul(xp[:, :, self.idx].reshape(k, n * self.out_len, -1), self.w)
        y += self.b
        y = y.reshape(k, n, self.out_len, self.out_ch)
        if self.out_pad:
            yp = np.zeros((k, n, rows, self.out_ch), dtype=F32)
            yp[:, :, self.out_pad : self.out_pad + self.out_len] = y
            return yp
        return y


class _FirstConv:
    """K first convs on the shared input.

    At small batches, while their dense forms side by side stay small
    (``nets.DENSE_LIMIT`` entries: K <= 2 for Fig. 2's first conv; a dense form is
    mostly zeros and its cost grows with K), one product of those. Else, when the
    members scale their input alike (the shipped ones do), the patches are gathered
    once and multiplied by all members' kernels side by side; else the input per
    member and a :class:`_StackedConv`.
    """

    def __init__(self, convs: Sequence[_Conv1d]) -> None:
        c = convs[0]
        self.k = len(convs)
        self.stacked = _StackedConv(convs)
        self.rows = c.out_len + 2 * c.out_pad
        self.tail = (self.rows, c.out_ch)
        self.dense: tuple[np.ndarray, np.ndarray] | None = None
        size = sum(s.dense[0].size for s in convs if s.dense is not None)
        if self.stacked.dense is not None and size <= DENSE_LIMIT:
            dense = [s.dense for s in convs if s.dense is not None]
            self.dense = (
                np.ascontiguousarray(np.concatenate([d[0] for d in dense], axis=1)),
                np.concatenate([d[1] for d in dense]),
            )
        same_scale = all(
            (s.affine is None and c.affine is None)
            or (
                s.affine is not None
                and c.affine is not None
                and all(np.array_equal(a, b) for a, b in zip(s.affine, c.affine, strict=True))
            )
            for s in convs
        )
        self.shared = same_scale and not c.in_padded
        self.affine = c.affine
        self.w = np.ascontiguousarray(np.concatenate([s.w for s in convs], axis=1))
        self.b = np.concatenate([s.b for s in convs])
        self.c = c

    def __call__(self, x: np.ndarray) -> np.ndarray:
        n = x.shape[0]
        if self.dense is not None and n <= DENSE_MAX:
            y = x.reshape(n, -1) @ self.dense[0]
            y += self.dense[1]
            return _members_first(y, self.k, self.tail)
        if not self.shared:
            return self.stacked(np.broadcast_to(x, (self.k, *x.shape)))
        c = self.c
        if self.affine is not None:
            x = x * self.affine[0] + self.affine[1]
        xp = np.zeros((n, c.length + 2 * c.pad, c.in_ch), dtype=F32)
        xp[:, c.pad : c.pad + c.length] = x.reshape(n, c.length, c.in_ch)
        y = xp[:, c.idx].reshape(n * c.out_len, -1) @ self.w  # (B * L', K * out)
        y += self.b
        y4 = y.reshape(n, c.out_len, self.k, c.out_ch).transpose(2, 0, 1, 3)
        out = np.zeros((self.k, n, self.rows, c.out_ch), dtype=F32)
        out[:, :, c.out_pad : c.out_pad + c.out_len] = y4
        return out


class _StackedLayerNorm:
    """K layer norms (one per member, each its own weights and eps) over the last axis of
    (K, B, D) features or (K, B, L, C) conv maps, in the members' groups of units."""

    def __init__(self, norms: Sequence[_LayerNorm], ndim: int) -> None:
        k, units = len(norms), norms[0].w.shape[0]
        ones = (1,) * (ndim - 2)
        self.w = np.stack([s.w for s in norms]).reshape(k, *ones, units)
        self.b = np.stack([s.b for s in norms]).reshape(k, *ones, units)
        self.eps = np.array([s.eps for s in norms], dtype=F32).reshape(k, *ones, 1)
        self.sizes, self.equal = norms[0].sizes, norms[0].equal

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.equal:
            g = x.reshape(*x.shape[:-1], len(self.sizes), self.sizes[0])
            y = normalize(g, self.eps[..., None]).reshape(x.shape)
        else:
            bounds = itertools.pairwise(np.cumsum([0, *self.sizes]))
            y = np.concatenate([normalize(x[..., a:b], self.eps) for a, b in bounds], axis=-1)
        y *= self.w
        y += self.b
        return y


class _StackedFlatten:
    """(K, B, L, C) -> (K, B, L * C): a view."""

    def __init__(self, size: int) -> None:
        self.size = size

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return x.reshape(x.shape[0], x.shape[1], self.size)


class _MeanHead:
    """The members' last layers and their mean as one product: (K, B, H) -> (B, 1 + A)."""

    def __init__(self, heads: Sequence[_Linear], shared_input: bool) -> None:
        k = len(heads)
        w64 = [s.w.astype(np.float64) for s in heads]
        self.shared = shared_input  # no step before the head: all read the same (B, H)
        w = np.sum(w64, axis=0) if shared_input else np.concatenate(w64, axis=0)
        self.w = np.ascontiguousarray(w / k, dtype=F32)
        self.b = (np.sum([s.b.astype(np.float64) for s in heads], axis=0) / k).astype(F32)
        self.k, self.h = k, heads[0].w.shape[0]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self.shared:
            n = x.shape[1]
            x = x.reshape(1, -1) if n == 1 else np.moveaxis(x, 0, 1).reshape(n, self.k * self.h)
        y = x @ self.w
        y += self.b
        return y


class _MinHead:
    """The members' last layers and, per output, their minimum (``combine: min``):
    (K, B, H) -> (B, 1 + A), one batched product then a min over members (a minimum
    does not fold into one product as the mean does)."""

    def __init__(self, heads: Sequence[_Linear], shared_input: bool) -> None:
        self.shared = shared_input  # no step before the head: all read the same (B, H)
        self.w = np.ascontiguousarray(np.stack([s.w for s in heads]), dtype=F32)  # (K, H, O)
        self.b = np.stack([s.b for s in heads])[:, None, :].astype(F32)  # (K, 1, O)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = np.matmul(x[None] if self.shared else x, self.w)
        y += self.b
        return y.min(axis=0)


def _same(values: Sequence[object]) -> bool:
    return all(v == values[0] for v in values[1:])


def _conv_geometry(c: _Conv1d) -> tuple[object, ...]:
    return (
        c.w.shape,
        c.length,
        c.stride,
        c.pad,
        c.out_pad,
        c.in_padded,
        c.affine is None,
        None if c.affine is None else tuple(a.shape for a in c.affine),
        c.dense is None,
    )


class FusedNet:
    """K members' mean (or minimum) Q (B, A) and V (B,) as one stream: ``q_and_v`` as
    CompiledNet's."""

    def __init__(self, steps: list[Step], head: _MeanHead | _MinHead) -> None:
        self.steps, self.head = steps, head

    def q_and_v(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h = np.asarray(x, dtype=F32)
        for step in self.steps:
            h = step(h)
        out = self.head(h)
        return out[:, 1:], out[:, 0]


def fuse(members: Sequence[CompiledNet], combine: str = "mean") -> FusedNet | None:
    """The members as one :class:`FusedNet` answering their mean (``combine="min"``:
    their minimum), or None when they differ in architecture (step kinds or shapes) or
    hold a step it does not know (e.g. an unfolded scale)."""
    nets = list(members)
    if not nets or not _same([len(m.steps) for m in nets]):
        return None
    if not _same([m.head.w.shape for m in nets]):
        return None
    k = len(nets)
    steps: list[Step] = []
    ndim = 2  # of the current tensor: (B, D) shared, then (K, B, D) or (K, B, L, C)
    for column in zip(*(m.steps for m in nets), strict=True):
        first = not steps
        s0 = column[0]
        if not _same([type(s) for s in column]):
            return None
        if s0 is _relu:
            if any(s is not _relu for s in column):
                return None
            if first:
                steps.append(_Expand(k))
                ndim += 1
            steps.append(_relu)
        elif isinstance(s0, _Linear):
            lins = [s for s in column if isinstance(s, _Linear)]
            if not _same([s.w.shape for s in lins]):
                return None
            steps.append(_FirstLinear(lins) if first else _StackedLinear(lins))
            ndim = 3
        elif isinstance(s0, _Conv1d):
            convs = [s for s in column if isinstance(s, _Conv1d)]
            if not _same([_conv_geometry(c) for c in convs]):
                return None
            steps.append(_FirstConv(convs) if first else _StackedConv(convs))
            ndim = 4
        elif isinstance(s0, _LayerNorm):
            norms = [s for s in column if isinstance(s, _LayerNorm)]
            if not _same([(s.w.shape, s.sizes) for s in norms]):
                return None
            if first:
                steps.append(_Expand(k))
                ndim += 1
            steps.append(_StackedLayerNorm(norms, ndim))
        elif isinstance(s0, _Flatten):
            flats = [s for s in column if isinstance(s, _Flatten)]
            if first or not _same([s.size for s in flats]):
                return None
            steps.append(_StackedFlatten(s0.size))
            ndim = 3
        else:  # a pending scale applied on its own (a closure): not fused
            return None
    head = _MinHead if combine == "min" else _MeanHead
    return FusedNet(steps, head([m.head for m in nets], shared_input=not steps))
