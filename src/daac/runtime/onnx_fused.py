"""An ensemble's K members as one stream of ONNX nodes (what :mod:`daac.runtime.fused`
does on numpy), so the graph's node count, and onnxruntime's per-node cost at batch 1,
does not grow with K.

Tensors along the way, for input ``x`` (B, D) shared by all members:

* ``rows`` (B, K, D): each member's scaled input (a stacked ``Sub`` / ``Div``);
* ``map`` (B, K * C, L): the members' conv maps side by side, convs as one ``Conv``
  with ``group = K`` (a shared one-channel input: one Conv, weights concatenated);
  a layer norm transposes to (B, K, L, C), normalises, then each member's weights;
* ``flat`` (K, B, F): after a flatten (per member channel-major, as torch's), linears as
  one batched ``MatMul`` with stacked (K, in, out) weights; value and advantage
  streams run as one (side by side, then block-diagonal) as in nets.py;
* the head: the members' last layers with the dueling combination (eq. 8) and the
  1/K of the mean folded in, as one ``Gemm`` of (B, K * H) -> (B, 1 + A) = [V, Q].

:func:`fused_members` returns None for members it cannot stack (architectures that
differ, layers of different widths or kernels, value and advantage streams of
different widths under a layer norm, a scale that is not first): the graph then
keeps one subgraph per member and ``Mean``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

Spec = Mapping[str, Any]


def _kinds(ops: Sequence[Mapping[str, Any]]) -> list[str]:
    return [str(op["op"]) for op in ops]


def _shapes(member: Spec, arrays: Mapping[str, np.ndarray]) -> list[Any]:
    """Each op's kind, numeric attributes and the shapes of the arrays it names, in order:
    members with equal lists stack into one stream, others cannot."""
    out: list[Any] = []
    for part in ("layers", "value", "advantage"):
        for op in member[part]:
            for key in sorted(op):
                v = op[key]
                if isinstance(v, str) and key != "op" and v in arrays:
                    out.append((part, key, tuple(np.shape(arrays[v]))))
                else:
                    out.append((part, key, repr(v) if key != "eps" else "eps"))
    return out


def _block(blocks: Sequence[np.ndarray]) -> np.ndarray:
    """Block-diagonal matrix of 2-D ``blocks``."""
    out = np.zeros((sum(b.shape[0] for b in blocks), sum(b.shape[1] for b in blocks)))
    r = c = 0
    for b in blocks:
        out[r : r + b.shape[0], c : c + b.shape[1]] = b
        r, c = r + b.shape[0], c + b.shape[1]
    return out


def fused_members(
    nodes: list[Any],
    inits: list[Any],
    fresh: Callable[[str], str],
    net: str,
    members: Sequence[Spec],
    arrays: Mapping[str, np.ndarray],
    x: str,
    q_out: str,
) -> str | None:
    """Append the members' mean as one stream reading ``x``; its Q (B, A) is ``q_out``.

    Returns the name of the mean V (B, 1), or None (nothing appended) when the
    members cannot be stacked.
    """
    from onnx import helper, numpy_helper

    k = len(members)
    trunk = _kinds(members[0]["layers"])
    vk, ak = _kinds(members[0]["value"]), _kinds(members[0]["advantage"])
    for m in members:
        if _kinds(m["layers"]) != trunk or _kinds(m["value"]) != vk or _kinds(m["advantage"]) != ak:
            return None
    first = _shapes(members[0], arrays)
    if any(_shapes(m, arrays) != first for m in members[1:]):  # widths, kernels, padding
        return None
    if vk != ak or not vk or vk[-1] != "linear" or "scale" in trunk[1:]:
        return None
    new_nodes: list[Any] = []
    new_inits: list[Any] = []

    def get(name: str) -> np.ndarray:
        return np.asarray(arrays[name], dtype=np.float64)

    def const(value: np.ndarray, stem: str, dtype: Any = np.float32) -> str:
        name = fresh(f"{net}_{stem}")
        new_inits.append(numpy_helper.from_array(np.ascontiguousarray(value, dtype=dtype), name))
        return name

    def ints(*values: int) -> str:
        return const(np.array(values), "shape", np.int64)

    def node(op: str, ins: list[str], out: str | None = None, **attrs: Any) -> str:
        y = out or fresh(f"{net}_{op.lower()}")
        new_nodes.append(helper.make_node(op, ins, [y], **attrs))
        return y

    def norm(t: str, units: int, eps: float, w: np.ndarray, b: np.ndarray) -> str:
        """LayerNormalization over the last axis, then the members' own affine (w, b)."""
        ln = [const(np.ones(units), "ln_one"), const(np.zeros(units), "ln_zero")]
        t = node("LayerNormalization", [t, *ln], axis=-1, epsilon=eps)
        return node("Add", [node("Mul", [t, const(w, "ln_w")]), const(b, "ln_b")])

    def eps_of(ops: Sequence[Mapping[str, Any]]) -> float | None:
        values = {float(op["eps"]) for op in ops}
        return values.pop() if len(values) == 1 else None

    form, ch = "shared", 1  # see the module docstring; ch: channels per member of a map
    for i, kind in enumerate(trunk):
        ops = [m["layers"][i] for m in members]
        if kind == "scale":
            off = np.stack([get(op["offset"]) for op in ops])
            sc = np.stack([get(op["scale"]) for op in ops])
            t = node("Unsqueeze", [x, ints(1)])
            x = node("Div", [node("Sub", [t, const(off, "offset")]), const(sc, "scale")])
            form = "rows"
        elif kind == "conv1d":
            geometry = {(int(op["padding"]), int(op["stride"])) for op in ops}
            if len(geometry) != 1 or form == "flat":
                return None
            ((p, s),) = geometry
            w = np.concatenate([get(op["weight"]) for op in ops])  # (K * out, in, k)
            b = np.concatenate([get(op["bias"]) for op in ops])
            if form == "shared":  # (B, L) -> (B, 1, L): one channel all members read
                x, group = node("Unsqueeze", [x, ints(1)]), 1
            else:  # rows (B, K, L) are K one-channel maps; a map is K maps of ch channels
                group = k
            x = node(
                "Conv",
                [x, const(w, "conv_w"), const(b, "conv_b")],
                group=group,
                pads=[p, p],
                strides=[s],
                kernel_shape=[w.shape[2]],
            )
            form, ch = "map", w.shape[0] // k
        elif kind == "relu":
            x = node("Relu", [x])
        elif kind == "layer_norm":
            eps = eps_of(ops)
            if eps is None or form == "shared":
                return None
            w, b = (
                np.stack([get(op["weight"]) for op in ops]),
                np.stack([get(op["bias"]) for op in ops]),
            )
            units = w.shape[1]
            if form == "map":
                t = node("Transpose", [node("Reshape", [x, ints(0, k, ch, -1)])], perm=[0, 1, 3, 2])
                t = norm(t, units, eps, w[:, None, :], b[:, None, :])
                x = node(
                    "Reshape", [node("Transpose", [t], perm=[0, 1, 3, 2]), ints(0, k * ch, -1)]
                )
            elif form == "rows":
                x = norm(x, units, eps, w[None], b[None])
            else:
                x = norm(x, units, eps, w[:, None, :], b[:, None, :])
        elif kind == "flatten":
            if form != "map":
                return None
            x = node("Transpose", [node("Reshape", [x, ints(0, k, -1)])], perm=[1, 0, 2])
            form = "flat"
        else:  # linear
            w = np.stack([get(op["weight"]).T for op in ops])  # (K, in, out)
            b = np.stack([get(op["bias"]) for op in ops])
            if form == "map":
                return None
            if form == "shared":
                t = node(
                    "Gemm",
                    [x, const(np.concatenate(list(w), axis=1), "w"), const(b.reshape(-1), "b")],
                )
                x = node("Transpose", [node("Reshape", [t, ints(0, k, -1)])], perm=[1, 0, 2])
            else:
                if form == "rows":
                    x = node("Transpose", [x], perm=[1, 0, 2])
                x = node("Add", [node("MatMul", [x, const(w, "w")]), const(b[:, None, :], "b")])
            form = "flat"
    if form == "rows":
        x = node("Transpose", [x], perm=[1, 0, 2])
    elif form != "flat":
        return None
    # value and advantage streams side by side, per member: (K, B, Hv + Ha)
    halves: list[int] = []
    n_layers = len(vk)
    for j, kind in enumerate(vk):
        ov = [m["value"][j] for m in members]
        oa = [m["advantage"][j] for m in members]
        if kind == "relu":
            x = node("Relu", [x])
            continue
        if kind == "layer_norm":
            eps = eps_of([*ov, *oa])
            if eps is None or not halves or halves[0] != halves[1]:
                return None
            h = halves[0]
            w = np.stack(
                [
                    np.concatenate([get(a["weight"]), get(c["weight"])])
                    for a, c in zip(ov, oa, strict=True)
                ]
            )
            b = np.stack(
                [
                    np.concatenate([get(a["bias"]), get(c["bias"])])
                    for a, c in zip(ov, oa, strict=True)
                ]
            )
            t = node("Reshape", [x, ints(0, 0, 2, h)])
            ln = [const(np.ones(h), "ln_one"), const(np.zeros(h), "ln_zero")]
            t = node("LayerNormalization", [t, *ln], axis=-1, epsilon=eps)
            t = node("Reshape", [t, ints(0, 0, 2 * h)])
            x = node(
                "Add",
                [node("Mul", [t, const(w[:, None, :], "ln_w")]), const(b[:, None, :], "ln_b")],
            )
            continue
        ws, bs = [], []
        for a, c in zip(ov, oa, strict=True):
            wv, wa = get(a["weight"]).T, get(c["weight"]).T
            if halves:
                ws.append(_block([wv, wa]))
            else:  # both read the trunk's features
                ws.append(np.concatenate([wv, wa], axis=1))
            bs.append(np.concatenate([get(a["bias"]), get(c["bias"])]))
            out = [wv.shape[1], wa.shape[1]]
        halves = out
        if j < n_layers - 1:
            w3, b3 = np.stack(ws), np.stack(bs)[:, None, :]
            x = node("Add", [node("MatMul", [x, const(w3, "w")]), const(b3, "b")])
            continue
        n_act = halves[1]
        if halves[0] != 1:
            return None
        mix = np.zeros((n_act + 1, n_act + 1))  # [V, A] @ mix = [V, V + A - mean A]
        mix[0, :] = 1.0
        mix[1:, 1:] = np.eye(n_act) - 1.0 / n_act
        w_head = np.concatenate([w @ mix for w in ws], axis=0) / k  # (K * H, 1 + A)
        b_head = np.sum([b @ mix for b in bs], axis=0) / k
        hidden = ws[0].shape[0]
        t = node("Reshape", [node("Transpose", [x], perm=[1, 0, 2]), ints(0, k * hidden)])
        x = node("Gemm", [t, const(w_head, "head_w"), const(np.asarray(b_head), "head_b")])
    axis = ints(1)
    node("Slice", [x, ints(1), ints(n_act + 1), axis], out=q_out)
    v = node("Slice", [x, ints(0), ints(1), axis])
    nodes.extend(new_nodes)
    inits.extend(new_inits)
    return v
