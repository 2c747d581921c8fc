"""The two networks of an exported folder as one ONNX graph, and running it on onnxruntime.

The graph is built from the same layer lists and arrays as the numpy networks
(:mod:`daac.runtime.nets`), op for op, so either backend reads one folder:

    inputs  scan (B, beams) float32 -- already clipped to d_l --, goal (B, 2) float32
    outputs q_g (B, A), q_o (B, A), v_o (B,)

An ensemble entry (``members``, :mod:`daac.runtime.ensemble`) becomes one stream
for all members (:mod:`daac.runtime.onnx_fused`: stacked and grouped weights, the
mean folded into the last layer) or, for members it cannot stack, one subgraph per
member on the same input and ONNX ``Mean`` nodes over their Q and V.

Building needs the ``onnx`` package (``daac export`` only); running needs
``onnxruntime``. Neither is needed by the numpy backend.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from daac.errors import DaacInputError
from daac.runtime.onnx_fused import fused_members

ONNX_FILE = "networks.onnx"
OPSET = 17


def build_onnx(
    specs: Mapping[str, Mapping[str, Any]],
    arrays: Mapping[str, Mapping[str, np.ndarray]],
    fuse_members: bool = True,
) -> bytes:
    """Serialized ONNX model of the goal and avoid networks (see the module docstring).

    ``fuse_members=False`` keeps an ensemble as one subgraph per member and ``Mean``
    nodes even where :func:`~daac.runtime.onnx_fused.fused_members` could stack them
    (for comparisons: benchmarks/runtime_speed.py).
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    nodes: list[Any] = []
    inits: list[Any] = []
    counter = [0]

    def fresh(stem: str) -> str:
        counter[0] += 1
        return f"{stem}_{counter[0]}"

    def const(net: str, name: str) -> str:
        key = f"{net}/{name}"
        if key not in {i.name for i in inits}:
            inits.append(numpy_helper.from_array(np.asarray(arrays[net][name], np.float32), key))
        return key

    def literal(value: np.ndarray, stem: str) -> str:
        name = fresh(stem)
        inits.append(numpy_helper.from_array(value, name))
        return name

    def run(net: str, ops: list[Mapping[str, Any]], x: str) -> str:
        for op in ops:
            kind = op["op"]
            y = fresh(f"{net}_{kind}")
            if kind == "scale":
                t = fresh(f"{net}_sub")
                nodes.append(helper.make_node("Sub", [x, const(net, op["offset"])], [t]))
                nodes.append(helper.make_node("Div", [t, const(net, op["scale"])], [y]))
            elif kind == "linear":
                nodes.append(
                    helper.make_node(
                        "Gemm", [x, const(net, op["weight"]), const(net, op["bias"])], [y], transB=1
                    )
                )
            elif kind == "layer_norm":  # opset 17 LayerNormalization over the last axis
                ln = [const(net, op["weight"]), const(net, op["bias"])]
                eps = float(op["eps"])
                if conv_map[0]:  # (B, C, L): normalise the channels at each position
                    t, u = fresh(f"{net}_nlc"), fresh(f"{net}_ln")
                    nodes.append(helper.make_node("Transpose", [x], [t], perm=[0, 2, 1]))
                    nodes.append(
                        helper.make_node("LayerNormalization", [t, *ln], [u], axis=-1, epsilon=eps)
                    )
                    nodes.append(helper.make_node("Transpose", [u], [y], perm=[0, 2, 1]))
                else:
                    nodes.append(
                        helper.make_node("LayerNormalization", [x, *ln], [y], axis=-1, epsilon=eps)
                    )
            elif kind == "relu":
                nodes.append(helper.make_node("Relu", [x], [y]))
            elif kind == "conv1d":
                src = x
                if not conv_input[0]:  # (B, L) -> (B, 1, L)
                    src = fresh(f"{net}_unsq")
                    axes = literal(np.array([1], np.int64), "axes")
                    nodes.append(helper.make_node("Unsqueeze", [x, axes], [src]))
                    conv_input[0] = True
                conv_map[0] = True
                p, s = int(op["padding"]), int(op["stride"])
                w = np.asarray(arrays[net][op["weight"]])
                nodes.append(
                    helper.make_node(
                        "Conv",
                        [src, const(net, op["weight"]), const(net, op["bias"])],
                        [y],
                        pads=[p, p],
                        strides=[s],
                        kernel_shape=[w.shape[2]],
                    )
                )
            elif kind == "flatten":
                nodes.append(helper.make_node("Flatten", [x], [y], axis=1))
                conv_map[0] = False
            else:
                raise ValueError(f"op {kind!r} has no ONNX form")
            x = y
        return x

    conv_input = [False]  # the current tensor already has a channel axis
    conv_map = [False]  # the current tensor is a (B, C, L) conv map

    def dueling(net: str, spec: Mapping[str, Any], x: str, q: str) -> str:
        """Q = V + A - mean A into ``q``, eqs. (8), (9), (11); returns V's (B, 1) name."""
        conv_input[0] = conv_map[0] = False
        h = run(net, list(spec["layers"]), x)
        v = run(net, list(spec["value"]), h)
        a = run(net, list(spec["advantage"]), h)
        mean, centred = fresh(f"{net}_mean"), fresh(f"{net}_centred")
        nodes.append(helper.make_node("ReduceMean", [a], [mean], axes=[1], keepdims=1))
        nodes.append(helper.make_node("Sub", [a, mean], [centred]))
        nodes.append(helper.make_node("Add", [v, centred], [q]))
        return v

    for net, x in (("goal", "goal"), ("avoid", "scan")):
        spec = specs[net]
        q = "q_g" if net == "goal" else "q_o"
        members = spec.get("members")
        fused = None
        pooling = {"mean": "Mean", "min": "Min"}.get(str(spec.get("combine")), "")
        if members and not pooling:  # compile_entry refuses it first; never a silent Mean
            raise ValueError(f"networks.{net}.combine {spec.get('combine')!r} is not mean or min")
        if members and fuse_members and pooling == "Mean":  # one stream (onnx_fused)
            fused = fused_members(nodes, inits, fresh, net, members, arrays[net], x, q)
        if fused is not None:
            v = fused
        elif members:  # one subgraph per member: the mean (or min) of their Q and of their V
            qs = [fresh(f"{net}_q") for _ in members]
            vs = [dueling(net, m, x, qk) for m, qk in zip(members, qs, strict=True)]
            v = fresh(f"{net}_v")
            nodes.append(helper.make_node(pooling, qs, [q]))
            nodes.append(helper.make_node(pooling, vs, [v]))
        else:
            v = dueling(net, spec, x, q)
        if net == "avoid":
            axes = literal(np.array([1], np.int64), "axes")
            nodes.append(helper.make_node("Squeeze", [v, axes], ["v_o"]))
    beams = int(specs["avoid"]["input_size"])
    n_act = int(specs["goal"]["num_actions"])
    graph = helper.make_graph(
        nodes,
        "daac_navigator",
        [
            helper.make_tensor_value_info("scan", TensorProto.FLOAT, ["B", beams]),
            helper.make_tensor_value_info("goal", TensorProto.FLOAT, ["B", 2]),
        ],
        [
            helper.make_tensor_value_info("q_g", TensorProto.FLOAT, ["B", n_act]),
            helper.make_tensor_value_info("q_o", TensorProto.FLOAT, ["B", n_act]),
            helper.make_tensor_value_info("v_o", TensorProto.FLOAT, ["B"]),
        ],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model.SerializeToString()


class OrtNetworks:
    """Both networks in one onnxruntime session, one thread (decisions are tiny)."""

    def __init__(self, path: str | Path) -> None:
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        opts.inter_op_num_threads = 1
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own types (InvalidProtobuf, Fail, ...)
            first = (str(exc).splitlines() or [type(exc).__name__])[0]  # may be empty
            raise DaacInputError(
                f"onnxruntime cannot load it: {first[:160]}",
                file=path,
                hint="re-export it with `daac export`, or use backend='numpy'",
            ) from None

    def run(
        self, scans: np.ndarray, goals: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_g, q_o, v_o) for float32 scans (B, beams), already clipped, and goals (B, 2)."""
        q_g, q_o, v_o = self.session.run(None, {"scan": scans, "goal": goals})
        return q_g, q_o, v_o
