"""``daac export``: a composed policy as one torch-free folder for :mod:`daac.runtime`.

The torch networks are walked layer by layer into plain lists of ops
(``scale``, ``linear``, ``layer_norm``, ``relu``, ``conv1d``, ``flatten``) whose arrays go to
safetensors; the composition rule, the action table, the lidar layout the
Avoidance network was trained on and the task constants go to
``navigator.json``. README.md (:data:`FORMAT_README`) explains every field.
An ensemble (:class:`~daac.agents.ensemble.EnsembleNet`) is written as its members'
layer lists under ``members`` (format version 2, :mod:`daac.runtime.ensemble`).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from daac import __version__
from daac.agents.ensemble import EnsembleNet
from daac.agents.layernorm import ChannelNorm
from daac.agents.networks import AvoidNet, DuelingNet, MLPNet
from daac.agents.pretrained import load_weights_ref
from daac.errors import DaacInputError, unknown_choice
from daac.eval.factory import Setup, composition_rule
from daac.runtime.bundle import FORMAT_NAME, format_version, write_bundle
from daac.runtime.nets import ARRAY_KEYS
from daac.runtime.onnx_graph import ONNX_FILE, build_onnx
from daac.runtime.rules import MAX_EXPONENT, RULE_NAMES
from daac.sim import constants as C
from daac.sim.config import LidarConfig


def _layer_norm_op(norm: nn.LayerNorm, where: str) -> dict[str, Any]:
    """A ``layer_norm`` op over the last (channel / feature) axis; ``where`` prefixes the keys."""
    if len(norm.normalized_shape) != 1 or norm.weight is None or norm.bias is None:
        raise ValueError(f"{where}: only a 1-D LayerNorm with weight and bias is exported")
    return {
        "op": "layer_norm",
        "weight": f"{where}.weight",
        "bias": f"{where}.bias",
        "eps": float(norm.eps),
    }


def _sequential_ops(seq: nn.Sequential, prefix: str) -> list[dict[str, Any]]:
    """The ops of an nn.Sequential of Linear / ReLU / Conv1d / LayerNorm / ChannelNorm layers."""
    ops: list[dict[str, Any]] = []
    for i, m in enumerate(seq):
        names = {"weight": f"{prefix}.{i}.weight", "bias": f"{prefix}.{i}.bias"}
        if isinstance(m, ChannelNorm):  # LayerNorm over the channels at each beam position
            ops.append(_layer_norm_op(m.norm, f"{prefix}.{i}.norm"))
        elif isinstance(m, nn.LayerNorm):
            ops.append(_layer_norm_op(m, f"{prefix}.{i}"))
        elif isinstance(m, nn.Linear):
            ops.append({"op": "linear", **names})
        elif isinstance(m, nn.ReLU):
            ops.append({"op": "relu"})
        elif isinstance(m, nn.Conv1d):
            if m.groups != 1 or m.dilation != (1,) or m.padding_mode != "zeros":
                raise ValueError(f"{prefix}.{i}: only plain zero-padded Conv1d is exported")
            ops.append(
                {"op": "conv1d", **names, "stride": m.stride[0], "padding": int(m.padding[0])}
            )
        else:
            raise ValueError(f"{prefix}.{i}: cannot export a {type(m).__name__} layer")
    return ops


def network_spec(net: DuelingNet) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The ``networks.<name>`` entry of navigator.json and the arrays it names.

    An ensemble's entry is ``{"combine": "mean" | "min", "members": [entry, ...], ...}`` whose
    member ``k`` names its arrays ``members.<k>.<name>`` (the EnsembleNet's own
    state-dict names), all in one file.
    """
    if isinstance(net, EnsembleNet):
        members, arrays = [], {}
        for k, member in enumerate(net.members):
            if isinstance(member, EnsembleNet) or not isinstance(member, DuelingNet):
                raise DaacInputError(
                    "an ensemble of ensembles cannot be exported", expected="plain members"
                )
            spec, own = _single_spec(member)
            prefix = f"members.{k}."
            members.append(_prefixed(spec, prefix))
            arrays.update({prefix + key: arr for key, arr in own.items()})
        entry = {
            "kind": net.kind,
            "input_size": members[0]["input_size"],
            "num_actions": net.num_actions,
            "combine": net.combine,
            "members": members,
        }
        return entry, arrays
    return _single_spec(net)


def _prefixed(spec: dict[str, Any], prefix: str) -> dict[str, Any]:
    """``spec`` with every array name its ops hold prefixed by ``prefix``."""
    out = dict(spec)
    for key in ("layers", "value", "advantage"):
        out[key] = [
            {k: prefix + v if k in ARRAY_KEYS else v for k, v in op.items()} for op in spec[key]
        ]
    return out


def _single_spec(net: DuelingNet) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """One network's entry and arrays."""
    trunk: list[dict[str, Any]] = [{"op": "scale", "offset": "obs_offset", "scale": "obs_scale"}]
    if isinstance(net, AvoidNet):
        trunk += [*_sequential_ops(net.conv.net, "conv.net"), {"op": "flatten"}]
        size = net.beams
    elif isinstance(net, MLPNet):
        trunk += _sequential_ops(net.shared, "shared")
        size = net.obs_dim
    else:
        raise DaacInputError(
            f"a {net.kind!r} network cannot be exported", expected="a goal or avoid network"
        )
    spec = {
        "kind": net.kind,
        "input_size": size,
        "layers": trunk,
        "value": _sequential_ops(net.value, "value"),
        "advantage": _sequential_ops(net.advantage, "advantage"),
        "combine": "dueling-mean",
        "num_actions": net.num_actions,
    }
    arrays = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in net.state_dict().items()}
    return spec, arrays


def _members(meta: dict[str, Any]) -> list[dict[str, Any]] | None:
    ens = meta.get("ensemble")
    if not isinstance(ens, dict):
        return None
    return [{"name": n, "sha256": h} for n, h in zip(ens["members"], ens["sha256"], strict=True)]


def _load(
    which: str, ref: str, weights_dir: str | Path | None, actions: Any = None
) -> tuple[DuelingNet, dict[str, Any]]:
    """A network by shipped name, model folder or training run folder (as eval takes them)."""
    return load_weights_ref(
        ref, kind=which, weights_dir=weights_dir, field=f"--{which}-weights", expect_actions=actions
    )


def _trained_robot(gmeta: dict, goal_ref: str, ameta: dict, avoid_ref: str) -> dict[str, float]:
    """The robot both networks learned on (model.json ``input.robot``; the Turtlebot2 of
    eq. (1) and Table 1's 0.2 s step where a checkpoint does not record it): its radius
    and decision period go into the export. Two networks that recorded different ones
    are one error naming both."""
    out = {"radius": float(C.ROBOT_RADIUS), "dt": float(C.DT)}
    seen: dict[str, tuple[float, str]] = {}
    for ref, meta in ((goal_ref, gmeta), (avoid_ref, ameta)):
        rec = (meta.get("input") or {}).get("robot") or {}
        for key in out:
            if rec.get(key) is None:
                continue
            value = float(rec[key])
            if key in seen and abs(seen[key][0] - value) > 1e-9:
                raise DaacInputError(
                    f"the networks were trained for different robots: {seen[key][1]} with"
                    f" {key} {seen[key][0]:g}, {ref} with {value:g}",
                    field=f"input.robot.{key}",
                    expected="a Goal and an Avoidance network trained on one robot",
                )
            seen[key] = (value, ref)
            out[key] = value
    return out


def export_navigator(
    out: str | Path,
    setup: Setup,
    *,
    rule_name: str = "daac",
    lam: float = 1.0,
    goal_weights: str | None = None,
    avoid_weights: str | None = None,
    weights_dir: str | Path | None = None,
    setup_name: str | None = None,
    onnx: bool | str = True,
) -> Path:
    """Write the navigator folder of ``rule_name`` with ``setup``'s constants to ``out``.

    Args:
        out: destination folder (written atomically).
        setup: Avoidance network and eqs. (15), (16), (18) constants.
        rule_name: daac | qd | goal | avoid | fixed.
        lam: lambda of ``fixed``.
        goal_weights / avoid_weights: a shipped network name or a checkpoint
            folder (default: the setup's two networks).
        weights_dir: folder the shipped names are looked up in (default: the package's).
        setup_name: recorded in ``source``.
        onnx: also write networks.onnx if the onnx package is there (True),
            insist on it ("require") or not (False).
    """
    if rule_name not in RULE_NAMES:
        raise unknown_choice("rule", rule_name, RULE_NAMES, field="--rule")
    if setup.hold_turn:
        raise DaacInputError(
            "this setup keeps the direction of in-place turns (hold_turn), a memory the"
            " runtime Navigator does not have",
            field="--setup",
            expected="a setup with hold_turn False",
        )
    goal_weights = goal_weights or setup.goal_weights
    goal, gmeta = _load("goal", goal_weights, weights_dir)
    avoid_ref = avoid_weights or setup.avoid_weights
    actions = gmeta.get("actions") or C.ACTIONS  # both skills must share one action table
    try:
        avoid, ameta = _load("avoid", avoid_ref, weights_dir, np.asarray(actions, np.float64))
    except DaacInputError as exc:
        if (
            exc.field != "actions"
            or avoid_weights is not None
            or goal_weights == setup.goal_weights
        ):
            raise
        raise DaacInputError(  # the user's Goal network set the table: it is the odd one
            f"{goal_weights} drives {len(actions)} actions, the setup's Avoidance network"
            f" {avoid_ref} another table",
            field="--goal-weights",
            expected="a Goal and an Avoidance network of one action table: --avoid-weights"
            " of the same set",
        ) from None
    rule = composition_rule(rule_name, setup, lam=lam)
    if rule_name == "daac":
        rule_json: dict[str, Any] = {
            "name": "daac",
            "k_d": setup.k_d,
            "c_t": setup.c_t,
            "d_close": setup.d_close,
            "max_exponent": MAX_EXPONENT,
            # c_T while a global planner's path leads (NavBridge.on_path); null: c_t
            "planner_c_t": setup.planner_c_t,
        }
    elif rule_name == "fixed":
        rule_json = {"name": "fixed", "lam": float(lam)}
    else:
        w_g, w_o = rule.weights(np.zeros(1), np.zeros(1))
        rule_json = {"name": rule_name, "w_g": float(w_g[0]), "w_o": float(w_o[0])}
    scan_nets = list(avoid.members) if isinstance(avoid, EnsembleNet) else [avoid]
    beams = {n.beams for n in scan_nets if isinstance(n, AvoidNet)}
    if len(beams) != 1 or not all(isinstance(n, AvoidNet) for n in scan_nets):
        raise DaacInputError(
            f"'{avoid_ref}' is a {avoid.kind} network"
            + (" (or an ensemble of other networks)" if len(scan_nets) > 1 else ""),
            field="--avoid-weights",
            expected="avoid networks reading one scan layout",
        )
    scan = (ameta.get("input") or {}).get("scan") or {}
    lidar = LidarConfig(
        beams=beams.pop(),
        fov=float(scan.get("fov", C.LIDAR_FOV)),
        range_min=float(scan.get("range_min", C.LIDAR_RANGE_MIN)),
        range_max=float(scan.get("range_max", C.LIDAR_RANGE_MAX)),
    )
    angles = lidar.angles
    task = (gmeta.get("input") or {}).get("task") or {}
    robot = _trained_robot(gmeta, goal_weights, ameta, avoid_ref)
    g_spec, g_arrays = network_spec(goal)
    a_spec, a_arrays = network_spec(avoid)
    meta: dict[str, Any] = {
        "format": FORMAT_NAME,
        "format_version": format_version({"goal": g_spec, "avoid": a_spec}),
        "rule": rule_json,
        "d_l": setup.d_l,
        "actions": np.asarray(actions).tolist(),
        # actions eq. (17) never picks (a setup with may_stop False: the set's stop)
        "exclude_actions": [
            i for i, (v, w) in enumerate(actions) if not setup.may_stop and v == 0.0 and w == 0.0
        ],
        "dt": robot["dt"],
        "lidar": {
            "beams": lidar.beams,
            "fov": lidar.fov,
            "angle_min": float(angles[0]),
            "angle_max": float(angles[-1]),
            "angle_increment": float(angles[1] - angles[0]),
            "range_min": lidar.range_min,
            "range_max": lidar.range_max,
            "frame": "robot frame, radians, counter-clockwise, 0 = ahead; beam 0 rightmost",
        },
        "goal": {
            "fields": ["d_g", "phi_g"],
            "units": ["m", "rad"],
            "phi_g": "bearing of the goal in the robot frame, counter-clockwise, in (-pi, pi]",
        },
        "task": {
            "c_reach": float(task.get("c_reach", C.C_REACH)),
            "robot_radius": robot["radius"],
        },
        "networks": {"goal": g_spec, "avoid": a_spec},
        "source": {
            "daac_version": __version__,
            "setup": setup_name,
            "goal_weights": goal_weights,
            "goal_sha256": (gmeta.get("weights") or {}).get("sha256"),
            "avoid_weights": avoid_ref,
            "avoid_sha256": (ameta.get("weights") or {}).get("sha256"),
        },
    }
    if isinstance(avoid, EnsembleNet):  # its members' folder names and weight hashes, in order
        meta["source"]["avoid_members"] = _members(ameta)
    if setup.d_l is not None and not math.isfinite(setup.d_l):
        meta["d_l"] = None
    arrays = {"goal": g_arrays, "avoid": a_arrays}
    extra: dict[str, bytes] = {}
    meta["onnx"] = None
    if onnx:
        try:
            raw = build_onnx(meta["networks"], arrays)
        except ImportError:
            if onnx == "require":
                raise DaacInputError(
                    "the onnx package is not installed", field="--onnx", hint="pip install onnx"
                ) from None
        else:
            extra[ONNX_FILE] = raw
            meta["onnx"] = {"file": ONNX_FILE, "sha256": hashlib.sha256(raw).hexdigest()}
    return write_bundle(out, meta, arrays, FORMAT_README, extra)


FORMAT_README = """\
# A DAAC navigator (format `daac-navigator`, versions 1 and 2)

Written by `daac export`; read by `daac.runtime.Navigator.load` (numpy only),
or by any tool that follows this page.

`format_version` is 1 when each network is one network, and 2 when one of them
is an ensemble (`members`, below); nothing else differs. A reader that knows only
version 1 must refuse a version-2 folder (it would run one member, or none).

Keys added later with a default do not change the version: a reader ignores
keys it does not know, and a folder without such a key reads as its default.
(This reader refuses one key it does not know: a near-spelling of a known key
the folder lacks, such as `D_L` or `planner_ct`, named with the nearest key; a
typo would otherwise read as the key's default without a word.)
So far that is `rule.planner_c_t` (null when absent), which only a reader that
follows a global planner's path uses; one that does not would drive exactly as
it did, so it need not refuse the folder. A change that an older reader would
run wrongly (as it would an ensemble's members) takes a new version.

## Files

* `navigator.json`: everything below.
* `goal.safetensors`, `avoid.safetensors`: the arrays of each network, float32,
  named as in `networks.<name>` (their SHA-256 is in `networks.<name>.sha256`);
  an ensemble's members all keep theirs in its one file.
* `networks.onnx` (when `onnx` is not null): both networks as one ONNX graph
  (opset 17) built from the same arrays: inputs `scan` (B, beams) -- already
  clipped to `d_l` -- and `goal` (B, 2), outputs `q_g`, `q_o` (B, A) and `v_o` (B,)
  (of an ensemble: its members' means, as one stream where the members share an
  architecture, else one subgraph per member and `Mean` nodes).
  The rule below is not in the graph.

## Inputs

* Goal network: `(d_g, phi_g)`: distance to the goal in metres and its bearing
  in the robot frame in radians, counter-clockwise from ahead, in (-pi, pi].
* Avoidance network: `lidar.beams` ranges in metres at the angles
  `lidar.angle_min + i * lidar.angle_increment` (robot frame, counter-clockwise,
  0 = ahead; beam 0 is the rightmost). It was trained on ranges in
  `[lidar.range_min, lidar.range_max]`, a beam with no return reading
  `range_max`. Before the network sees it, the scan is clipped to `d_l` metres
  (eq. 18 of the paper; `null` = not clipped).

## Networks (`networks.goal`, `networks.avoid`)

`x` is the input, shape (B, input_size). The `layers` run in order, then the
`value` stream gives V (B, 1) and the `advantage` stream A (B, A), both from
the last layer's output, and `combine: dueling-mean` gives
`Q = V + A - mean over actions of A`. Ops:

* `scale`: `x = (x - arrays[offset]) / arrays[scale]` (per input element);
* `linear`: `x = x @ arrays[weight].T + arrays[bias]`, weight shape (out, in);
* `layer_norm`: LayerNorm over the channels with its own scale and shift:
  `y = (x - mean) / sqrt(var + eps) * arrays[weight] + arrays[bias]`, mean and
  (biased) variance over the last axis of a (B, D) input, and over the channel
  axis, at each of the L positions, of a (B, C, L) conv map;
* `relu`: `x = max(x, 0)`;
* `conv1d`: 1-D cross-correlation with zero padding `padding` and step `stride`,
  weight (out_channels, in_channels, kernel), bias (out_channels); a (B, L)
  input is read as one channel (B, 1, L); output (B, out_channels, L_out);
* `flatten`: (B, C, L) -> (B, C * L), channel-major (element `c * L + l`).

These are exactly torch's `nn.Linear`, `nn.LayerNorm` (on a conv map: applied to
its (B, L, C) transpose), `nn.ReLU`, `nn.Conv1d` and `flatten(1)`.

## Ensembles (`format_version` 2)

A `networks.<name>` entry with `members` is an ensemble of K networks reading
the same input and giving Q-values for the same actions:

    {"kind": "avoid", "input_size": 108, "num_actions": 5, "combine": "mean",
     "members": [<network>, ..., <network>], "file": "avoid.safetensors", "sha256": ...}

Each member is a network entry as above (`layers`, `value`, `advantage`,
`combine: dueling-mean`, ...; no `file` of its own) whose arrays are named
`members.<k>.<name>` (k = 0 .. K-1) in the entry's file. `combine: mean`:
run every member on the input, then `Q = (Q_0 + ... + Q_{K-1}) / K` and
`V = (V_0 + ... + V_{K-1}) / K` (the mean of dueling networks is again
dueling, eq. 8). `combine: min`: `Q[a] = min_k Q_k[a]` for each action and
`V = min_k V_k` (the most pessimistic member; a reader that knows only `mean`
refuses it). The rule below reads `V_o` and `Q_o` from these.
`source.avoid_members` lists the members' checkpoint folders and weight hashes.

## Decision (`rule`, eqs. 14-17)

`V_o` is the Avoidance network's V; `Q = w_g * Q_g + w_o * Q_o`; the action is
the argmax of Q (lowest index on a tie) over the actions not listed in
`exclude_actions` (a setup that never stands still leaves its stop out).

* `daac`: `w_g = 1`; `w_o = 0` if `d_g <= d_close`, else
  `exp(clip(-k_d * (V_o - c_t), -max_exponent, max_exponent))`;
  `planner_c_t` (a number, or null / absent: `c_t`) replaces `c_t` while
  the robot follows a global planner's path (the point `lookahead` ahead on
  it is then the goal; `daac.bridge.NavBridge.on_path`);
* `qd`, `goal`, `avoid`: the constants `w_g`, `w_o` given;
* `fixed`: `w_g = 1`, `w_o = lam`.

## Acting

`actions[a] = [v, w]`: linear (m/s) and angular (rad/s, counter-clockwise)
velocity of action `a`, held for `dt` seconds, after which the next decision is
made. `dt` and `task.robot_radius` (metres) are those of the robot the networks
learned on (their model.json `input.robot`; a Turtlebot2's 0.2 s and 0.177 m where it
is not recorded). `task.c_reach` (metres) is the distance at which a goal counts as
reached. `source` says which weights and constants the folder came from.
"""
