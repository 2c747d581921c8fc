"""Dueling Q-networks on numpy, compiled from the layer lists of an exported folder.

The layer list (``navigator.json``, ``networks.<name>``) is read once and
turned into a few float32 matrix products, with every constant folded in at
load time, so a decision costs a handful of numpy calls:

* ``scale`` before a ``linear`` is folded into its weights and bias;
* ``conv1d`` runs as one gather (im2col) and one matrix product on a
  channels-last array; ``flatten`` (channel-major, as torch's) becomes a column
  permutation of the next ``linear``;
* ``layer_norm`` normalises the last axis: the features of a (B, D) array,
  the channels at each position of a channels-last (B, L, C) conv map; after
  one, the next conv pads its own input (the previous conv's output padding
  holds only through a relu: padding rows must stay zero after the norm);
* the value and advantage streams run as one stream (stacked, then
  block-diagonal weights; a layer norm there normalises each stream's half on
  its own), and the dueling combination ``Q = V + A - mean(A)``
  (eqs. 8, 9, 11), being linear, is folded into the last layer, whose outputs
  are ``[V, Q_1 .. Q_A]``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from daac.errors import DaacInputError, nearest

F32 = np.float32
Step = Callable[[np.ndarray], np.ndarray]
OPS = ("scale", "linear", "layer_norm", "relu", "conv1d", "flatten")
DENSE_MAX = 8  # robots: up to this batch a small first conv runs as one dense product
DENSE_LIMIT = 200_000  # entries of that dense matrix (0.8 MB in float32)


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=x)


class _LayerNorm:
    """LayerNorm over the last axis in groups of ``sizes`` units (one group: plain LN).

    Groups are the value and advantage halves of the fused streams, each normalised
    on its own, as torch normalises each stream. float32, biased variance (as torch).
    """

    def __init__(self, w: np.ndarray, b: np.ndarray, eps: float, sizes: Sequence[int]) -> None:
        if sum(sizes) != w.shape[0] or w.shape != b.shape or w.ndim != 1:
            raise ValueError(f"layer_norm weight {w.shape} / bias {b.shape} vs units {sizes}")
        self.w = np.ascontiguousarray(w, dtype=F32)
        self.b = np.ascontiguousarray(b, dtype=F32)
        self.eps = F32(eps)
        self.sizes = [int(n) for n in sizes]
        self.equal = len(set(self.sizes)) == 1

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self.equal:  # one reshape normalises every group at once
            y = self._norm(x.reshape(*x.shape[:-1], len(self.sizes), self.sizes[0]))
            y = y.reshape(x.shape)
        else:
            bounds = itertools.pairwise(np.cumsum([0, *self.sizes]))
            y = np.concatenate([self._norm(x[..., a:b]) for a, b in bounds], axis=-1)
        y *= self.w
        y += self.b
        return y

    def _norm(self, g: np.ndarray) -> np.ndarray:
        return normalize(g, self.eps)


def normalize(g: np.ndarray, eps: np.floating[Any] | np.ndarray) -> np.ndarray:
    """(g - mean) / sqrt(var + eps) over the last axis, a new float32 array; ``eps`` a scalar
    or an array broadcasting against the (..., 1) variance (sums: no np.mean overhead,
    which is most of the cost at batch 1)."""
    inv_n = F32(1.0 / g.shape[-1])
    mean = g.sum(axis=-1, keepdims=True)
    mean *= inv_n
    xc = g - mean
    var = np.square(xc).sum(axis=-1, keepdims=True)
    var *= inv_n
    var += eps
    np.sqrt(var, out=var)
    xc /= var
    return xc


def _layer_norm_arrays(
    op: Mapping[str, Any], arrays: Mapping[str, np.ndarray], where: str, units: int
) -> tuple[np.ndarray, np.ndarray, float]:
    eps = op.get("eps")
    if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not eps > 0:
        raise DaacInputError(
            f"{where}: eps is {eps!r}", field=f"{where}.eps", expected="a number > 0"
        )
    w = _get(arrays, op.get("weight"), f"{where}.weight", (units,))
    return w, _get(arrays, op.get("bias"), f"{where}.bias", (units,)), float(eps)


class _Flatten:
    """(B, L, C) -> (B, L * C): a view, no copy."""

    def __init__(self, size: int) -> None:
        self.size = size

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return x.reshape(x.shape[0], self.size)


class _Linear:
    """``x @ W + b`` with W stored (in, out), float32."""

    def __init__(self, w_in_out: np.ndarray, b: np.ndarray) -> None:
        self.w = np.ascontiguousarray(w_in_out, dtype=F32)
        self.b = np.ascontiguousarray(b, dtype=F32)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        y = x @ self.w
        y += self.b
        return y


class _Conv1d:
    """1-D convolution with zero padding on a channels-last (B, L, C) array.

    Batches of at most ``DENSE_MAX`` robots run a small first conv as one
    dense matrix product (a scale before it folded in); larger ones gather
    patches (im2col) and multiply. With ``out_pad`` the output carries the
    next conv's zero padding already, so that conv reads it as it is.
    """

    def __init__(
        self,
        w: np.ndarray,
        b: np.ndarray,
        length: int,
        stride: int,
        pad: int,
        affine: tuple[np.ndarray, np.ndarray] | None,
        in_padded: bool,
    ) -> None:
        out_ch, in_ch, k = w.shape
        self.length, self.pad, self.in_ch, self.out_ch = length, pad, in_ch, out_ch
        self.in_padded = in_padded
        self.out_len = (length + 2 * pad - k) // stride + 1
        if self.out_len < 1:
            raise ValueError(f"conv1d shrinks {length} positions to nothing")
        self.idx = (np.arange(self.out_len) * stride)[:, None] + np.arange(k)[None, :]
        self.w64, self.b64, self.stride = w, b, stride
        self.w = np.ascontiguousarray(w.transpose(2, 1, 0).reshape(k * in_ch, out_ch), dtype=F32)
        self.b = np.ascontiguousarray(b, dtype=F32)
        self.affine = None
        if affine is not None:
            self.affine = tuple(a.astype(F32) for a in affine)
        self.out_pad = 0
        self.dense: tuple[np.ndarray, np.ndarray] | None = None

    def finish(self, out_pad: int) -> None:
        """Fix the output padding and build the dense form if it is small."""
        self.out_pad = out_pad
        rows = self.out_len + 2 * out_pad
        if self.in_padded or self.length * self.in_ch * rows * self.out_ch > DENSE_LIMIT:
            return
        # y[r, o] = b[o] + sum_{j, c} x_scaled[idx[r, j] - pad, c] * w[o, c, j]
        mat = np.zeros((self.length, self.in_ch, rows, self.out_ch))
        for r in range(self.out_len):
            for j, src in enumerate(self.idx[r] - self.pad):
                if 0 <= src < self.length:
                    mat[src, :, r + out_pad, :] += self.w64[:, :, j].T
        mat = mat.reshape(self.length * self.in_ch, rows * self.out_ch)
        bias = np.zeros((rows, self.out_ch))
        bias[out_pad : out_pad + self.out_len] = self.b64
        bias = bias.reshape(-1)
        if self.affine is not None:  # x_scaled = x * mul + add, per input element
            mul = np.repeat(self.affine[0].astype(np.float64), self.in_ch)[:, None]
            add = np.repeat(self.affine[1].astype(np.float64), self.in_ch)
            bias = bias + add @ mat
            mat = mat * mul
        self.dense = (np.ascontiguousarray(mat, dtype=F32), np.ascontiguousarray(bias, dtype=F32))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        n = x.shape[0]
        rows = self.out_len + 2 * self.out_pad
        if self.dense is not None and n <= DENSE_MAX:
            y = x.reshape(n, -1) @ self.dense[0]
            y += self.dense[1]
            return y.reshape(n, rows, self.out_ch)
        if self.affine is not None:
            x = x * self.affine[0] + self.affine[1]
        if self.in_padded:
            xp = x
        else:
            xp = np.zeros((n, self.length + 2 * self.pad, self.in_ch), dtype=F32)
            xp[:, self.pad : self.pad + self.length] = x.reshape(n, self.length, self.in_ch)
        y = xp[:, self.idx].reshape(n, self.out_len, -1) @ self.w
        y += self.b
        if self.out_pad:
            yp = np.zeros((n, rows, self.out_ch), dtype=F32)
            yp[:, self.out_pad : self.out_pad + self.out_len] = y
            return yp
        return y


class ArrayError(DaacInputError):
    """An array a layer names is missing from the network's file or has the wrong shape
    (:func:`compile_network` names that file)."""


def _get(
    arrays: Mapping[str, np.ndarray], name: Any, where: str, shape: Sequence[int | None] = ()
) -> np.ndarray:
    """Array ``name`` in float64; ``shape`` (None = any size) is checked when given."""
    if not isinstance(name, str) or name not in arrays:
        near = nearest(name, arrays) if isinstance(name, str) else None
        raise ArrayError(
            f"names array {name!r}, which the network file does not hold",
            field=where,
            expected=f"one of its {len(arrays)} arrays",
            hint=f"nearest: {near!r}" if near else None,
        )
    arr = np.asarray(arrays[name], dtype=np.float64)
    if shape and (
        arr.ndim != len(shape)
        or any(n is not None and n != m for n, m in zip(shape, arr.shape, strict=True))
    ):
        want = ", ".join("*" if n is None else str(n) for n in shape)
        raise ArrayError(
            f"array {name!r} has shape {tuple(arr.shape)}", field=where, expected=f"({want})"
        )
    return arr


def _whole(value: Any, field: str, lo: int, hi: int) -> int:
    """A layer's whole-number field in [lo, hi]: int() would take "2" or 2.5 without a word,
    a stride of 0 divides by zero, and a padding of 1e9 allocates that many rows."""
    if type(value) is not int or not lo <= value <= hi:
        expected = f"a whole number in {lo}..{hi}"
        raise DaacInputError(f"got {value!r}", field=field, expected=expected)
    return value


def _check_op(op: Any, where: str) -> str:
    kind = op.get("op") if isinstance(op, dict) else None
    if kind not in OPS:
        raise DaacInputError(f"{where}: unknown op {kind!r}", expected=" | ".join(OPS))
    return str(kind)


class CompiledNet:
    """One exported dueling network: ``q_and_v(x (B, D)) -> (Q (B, A), V (B,))`` in float32.

    Args:
        spec: the ``networks.<name>`` entry: ``layers`` (trunk), ``value`` and
            ``advantage`` (streams), ``combine`` ("dueling-mean"), ``input_size``.
        arrays: the network's arrays by name.
        name: for error messages.
    """

    def __init__(
        self, spec: Mapping[str, Any], arrays: Mapping[str, np.ndarray], name: str
    ) -> None:
        self.name = name
        if spec.get("combine") != "dueling-mean":
            raise DaacInputError(
                f"combine is {spec.get('combine')!r}",
                field=f"networks.{name}.combine",
                expected="dueling-mean (Q = V + A - mean_a A)",
            )
        self.input_size = int(spec["input_size"])
        self.steps: list[Step] = []
        # What the trunk's output looks like: ("flat", D) or ("seq", L, C) channels-last.
        shape: tuple[int, ...] = ("flat", self.input_size)  # type: ignore[assignment]
        affine: tuple[np.ndarray, np.ndarray] | None = None  # pending x * mul + add
        perm: np.ndarray | None = None  # pending column order of a flatten
        where = f"networks.{name}.layers"
        prev_conv: _Conv1d | None = None
        only_relu_since = False
        for i, op in enumerate(spec.get("layers", [])):
            kind = _check_op(op, f"{where}[{i}]")
            if kind not in ("relu", "conv1d"):  # e.g. a layer_norm: no padding ahead
                if prev_conv is not None:
                    prev_conv.finish(out_pad=0)
                    prev_conv = None
                only_relu_since = False
            if kind == "scale":
                size = (int(shape[-1]),) if shape[0] == "flat" else (None, None)
                scale = _get(arrays, op.get("scale"), f"{where}[{i}].scale", size)
                offset = _get(arrays, op.get("offset"), f"{where}[{i}].offset", size)
                affine = (1.0 / scale, -offset / scale)
            elif kind == "linear":
                if shape[0] != "flat":
                    raise DaacInputError(
                        "a linear reads a conv map",
                        field=f"{where}[{i}]",
                        expected="a flatten first",
                    )
                w, b = self._linear_arrays(op, arrays, f"{where}[{i}]", affine, perm, int(shape[1]))
                affine = perm = None
                self.steps.append(_Linear(w, b))
                shape = ("flat", w.shape[1])  # type: ignore[assignment]
            elif kind == "layer_norm":
                self._flush(affine)
                affine = None
                units = int(shape[-1])  # the channels of a (B, L, C) map, or the features
                w, b, eps = _layer_norm_arrays(op, arrays, f"{where}[{i}]", units)
                self.steps.append(_LayerNorm(w, b, eps, [units]))
            elif kind == "relu":
                self._flush(affine)
                affine = None
                self.steps.append(_relu)
            elif kind == "conv1d":
                in_ch = int(shape[2]) if shape[0] == "seq" else 1  # (B, L): one channel
                w = _get(arrays, op.get("weight"), f"{where}[{i}].weight", (None, in_ch, None))
                b = _get(arrays, op.get("bias"), f"{where}[{i}].bias", (w.shape[0],))
                length = int(shape[1])
                pad = _whole(op.get("padding"), f"{where}[{i}].padding", 0, length)
                stride = _whole(op.get("stride"), f"{where}[{i}].stride", 1, length)
                # the previous conv (through a relu) may already pad for this one
                padded = prev_conv is not None and only_relu_since and pad > 0
                if prev_conv is not None:
                    prev_conv.finish(out_pad=pad if padded else 0)
                conv = _Conv1d(w, b, length, stride, pad, affine, padded)
                affine = None
                self.steps.append(conv)
                shape = ("seq", conv.out_len, conv.out_ch)  # type: ignore[assignment]
                prev_conv, only_relu_since = conv, True
                continue
            else:  # flatten
                if shape[0] == "seq":
                    length, ch = shape[1], shape[2]
                    ll, cc = np.meshgrid(np.arange(length), np.arange(ch), indexing="ij")
                    perm = (cc * length + ll).reshape(-1)  # ours (l, c) -> torch's (c, l)
                    n_flat = length * ch
                    self.steps.append(_Flatten(n_flat))
                    shape = ("flat", n_flat)  # type: ignore[assignment]
        if prev_conv is not None:
            prev_conv.finish(out_pad=0)
        self._flush(affine)
        if shape[0] != "flat":
            raise DaacInputError("the trunk ends in a conv map", field=where, expected="a flatten")
        self.head = self._fuse_heads(spec, arrays, perm, int(shape[1]))
        self.num_actions = self.head.w.shape[1] - 1

    # -- building ------------------------------------------------------------------
    def _flush(self, affine: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Apply a pending scale explicitly (nothing to fold it into)."""
        if affine is None:
            return
        mul, add = (a.astype(F32) for a in affine)
        if np.any(add != 0):
            self.steps.append(lambda x: x * mul + add)
        else:
            self.steps.append(lambda x: x * mul)

    @staticmethod
    def _linear_arrays(
        op: Mapping[str, Any],
        arrays: Mapping[str, np.ndarray],
        where: str,
        affine: tuple[np.ndarray, np.ndarray] | None,
        perm: np.ndarray | None,
        fan_in: int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(W (in, out), b) in float64 with a pending scale and flatten order folded in;
        the weight must read ``fan_in`` features."""
        w = _get(arrays, op.get("weight"), f"{where}.weight", (None, fan_in))  # (out, in)
        b = _get(arrays, op.get("bias"), f"{where}.bias", (w.shape[0],))
        if perm is not None:
            w = w[:, perm]
        if affine is not None:
            mul, add = affine
            b = b + w @ add
            w = w * mul[None, :]
        return w.T, b

    def _fuse_heads(
        self,
        spec: Mapping[str, Any],
        arrays: Mapping[str, np.ndarray],
        perm: np.ndarray | None,
        features: int,
    ) -> _Linear:
        """Value and advantage streams (reading the trunk's ``features``) as one stream
        whose last layer gives [V, Q]."""
        streams = []
        for key in ("value", "advantage"):
            ops = spec.get(key, [])
            kinds = [_check_op(op, f"networks.{self.name}.{key}[{i}]") for i, op in enumerate(ops)]
            if not kinds or kinds[-1] != "linear" or set(kinds) - {"linear", "layer_norm", "relu"}:
                raise DaacInputError(
                    f"the {key} stream must be linear/layer_norm/relu layers ending in a linear",
                    field=f"networks.{self.name}.{key}",
                )
            streams.append(ops)
        value, adv = streams
        if [o["op"] for o in value] != [o["op"] for o in adv]:
            raise DaacInputError(
                "value and advantage streams of different shapes are not supported",
                field=f"networks.{self.name}",
            )
        layers: list[tuple[np.ndarray, np.ndarray] | Step] = []
        halves: list[int] = []  # units of the value and advantage streams at this point
        where_v, where_a = f"networks.{self.name}.value", f"networks.{self.name}.advantage"
        for j, (ov, oa) in enumerate(zip(value, adv, strict=True)):
            if ov["op"] == "relu":
                layers.append(_relu)
                continue
            if ov["op"] == "layer_norm":
                if not halves:
                    raise DaacInputError(
                        "a stream cannot start with a layer_norm", field=f"networks.{self.name}"
                    )
                wv, bv, ev = _layer_norm_arrays(ov, arrays, f"{where_v}[{j}]", halves[0])
                wa, ba, ea = _layer_norm_arrays(oa, arrays, f"{where_a}[{j}]", halves[1])
                if ev != ea:  # one eps per step keeps the fused norm one call
                    raise DaacInputError(
                        f"value and advantage layer_norm eps differ ({ev} vs {ea})",
                        field=f"networks.{self.name}",
                    )
                w_ln, b_ln = np.concatenate([wv, wa]), np.concatenate([bv, ba])
                layers.append(_LayerNorm(w_ln, b_ln, ev, halves))
                continue
            first = not halves  # the first linear reads the trunk's features
            p = perm if first else None
            fan_v, fan_a = halves or [features, features]
            wv, bv = self._linear_arrays(ov, arrays, f"{where_v}[{j}]", None, p, fan_v)
            wa, ba = self._linear_arrays(oa, arrays, f"{where_a}[{j}]", None, p, fan_a)
            if first:
                w = np.concatenate([wv, wa], axis=1)  # both read the trunk's features
            else:
                w = np.zeros((wv.shape[0] + wa.shape[0], wv.shape[1] + wa.shape[1]))
                w[: wv.shape[0], : wv.shape[1]] = wv
                w[wv.shape[0] :, wv.shape[1] :] = wa
            layers.append((w, np.concatenate([bv, ba])))
            halves = [wv.shape[1], wa.shape[1]]
        last = layers[-1]
        assert isinstance(last, tuple)  # the streams end in a linear (checked above)
        w_last, b_last = last
        n_act = halves[1]
        if halves[0] != 1 or n_act < 1:
            raise DaacInputError(
                f"the streams end in {halves[0]} and {halves[1]} outputs",
                field=f"networks.{self.name}",
                expected="1 (value) and the action count (advantage)",
            )
        mix = np.zeros((n_act + 1, n_act + 1))  # [V, A] @ mix = [V, V + A - mean A]
        mix[0, :] = 1.0
        mix[1:, 1:] = np.eye(n_act) - 1.0 / n_act
        for layer in layers[:-1]:
            self.steps.append(_Linear(*layer) if isinstance(layer, tuple) else layer)
        return _Linear(w_last @ mix, b_last @ mix)

    # -- running -------------------------------------------------------------------
    def q_and_v(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q (B, A) and V (B,) for raw inputs (B, input_size)."""
        h = np.asarray(x, dtype=F32)
        for step in self.steps:
            h = step(h)
        out = self.head(h)
        return out[:, 1:], out[:, 0]


def compile_network(
    spec: Mapping[str, Any],
    arrays: Mapping[str, np.ndarray],
    name: str,
    array_file: str | None = None,
) -> CompiledNet:
    """A :class:`CompiledNet`; a layer list it cannot read is one DaacInputError.

    An array that is missing or of the wrong shape is reported against
    ``array_file`` (the network's safetensors file) when given.
    """
    try:
        return CompiledNet(spec, arrays, name)
    except ArrayError as exc:
        if array_file is None:
            raise
        raise ArrayError(
            exc.problem, file=array_file, field=exc.field, expected=exc.expected, hint=exc.hint
        ) from None
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        if isinstance(exc, DaacInputError):
            raise
        raise DaacInputError(
            f"cannot build the {name} network: {exc}", field=f"networks.{name}"
        ) from None


ARRAY_KEYS = ("weight", "bias", "scale", "offset")
"""The keys of an op whose values name arrays of the network's file."""


def layer_names(spec: Mapping[str, Any]) -> Sequence[str]:
    """Every array name a network spec refers to (for checks and docs)."""
    names: list[str] = []
    for key in ("layers", "value", "advantage"):
        for op in spec.get(key, []):
            names += [op[k] for k in ARRAY_KEYS if k in op]
    return names
