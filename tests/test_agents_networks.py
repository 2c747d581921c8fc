"""Dueling networks: shapes, the dueling identity (eqs. 9, 11), scaling, specs."""

from __future__ import annotations

import json
import math

import pytest
import torch

from daac.agents.networks import (
    AvoidNet,
    GoalNet,
    MLPNet,
    NavNet,
    build_network,
    dueling_combine,
)
from daac.errors import DaacInputError


def _nets() -> list[tuple[torch.nn.Module, object]]:
    torch.manual_seed(0)
    return [
        (GoalNet(), torch.randn(7, 2) * 3),
        (AvoidNet(), torch.rand(7, 108) * 4),
        (NavNet(), {"scan": torch.rand(7, 108) * 4, "goal": torch.randn(7, 2)}),
        (MLPNet(obs_dim=4, num_actions=3), torch.randn(7, 4)),
    ]


def test_avoid_conv_features_are_27_by_32() -> None:
    net = AvoidNet()
    assert net.feature_shape == (27, 32)
    feats = net.features(net.scale(torch.rand(3, 108) * 4))
    assert feats.shape == (3, 864)
    assert net.value[0].in_features == 864 and net.advantage[0].in_features == 864


@pytest.mark.parametrize("idx", range(4))
def test_q_and_v_shapes_and_dueling_identity(idx: int) -> None:
    net, obs = _nets()[idx]
    q, v = net.q_and_v(obs)
    assert q.shape == (7, net.num_actions) and v.shape == (7,)
    assert torch.equal(net(obs), q)
    # Q = V + A - mean(A): the mean over actions of Q is V.
    torch.testing.assert_close(q.mean(dim=1), v, rtol=0, atol=1e-5)
    h = net.features(net.scale(obs))
    adv = net.advantage(h)
    torch.testing.assert_close(q, v[:, None] + adv - adv.mean(1, keepdim=True))


def test_dueling_combine_numbers() -> None:
    v = torch.tensor([[1.0]])
    a = torch.tensor([[1.0, 2.0, 3.0]])
    assert dueling_combine(v, a).tolist() == [[0.0, 1.0, 2.0]]


def test_scaling_is_inside_the_model() -> None:
    net = GoalNet()
    assert net.obs_scale.tolist() == pytest.approx([5.0, math.pi])
    obs = torch.tensor([[2.5, math.pi / 2]])
    torch.testing.assert_close(net.scale(obs), torch.tensor([[0.5, 0.5]]))
    avoid = AvoidNet()
    torch.testing.assert_close(avoid.scale(torch.full((1, 108), 2.0)), torch.full((1, 108), 0.5))
    assert {"obs_offset", "obs_scale"} <= set(net.state_dict())


@pytest.mark.parametrize("idx", range(4))
def test_spec_is_json_and_rebuilds_the_same_network(idx: int) -> None:
    net, obs = _nets()[idx]
    spec = json.loads(json.dumps(net.spec))
    twin = build_network(spec)
    assert twin.spec == net.spec
    twin.load_state_dict(net.state_dict())
    assert torch.equal(twin(obs), net(obs))


def test_configurable_widths() -> None:
    net = AvoidNet(num_actions=4, beams=64, convs=[[8, 3, 2, 1]], value=[32], advantage=[16, 16])
    assert net.feature_shape == (32, 8)
    assert net(torch.rand(2, 64)).shape == (2, 4)
    g = GoalNet(shared=[16], value=[8], advantage=[8])
    assert g(torch.zeros(1, 2)).shape == (1, 5)


def test_build_network_rejects_bad_specs() -> None:
    with pytest.raises(DaacInputError, match="did you mean 'avoid'"):
        build_network({"kind": "avod"})
    with pytest.raises(DaacInputError, match="did you mean 'value'"):
        build_network({"kind": "goal", "valeu": [3]})
    with pytest.raises(DaacInputError, match="obs_dim must be 2"):
        build_network({"kind": "goal", "obs_dim": 3})
    with pytest.raises(DaacInputError, match="obs_scale needs 108"):
        build_network({"kind": "avoid", "obs_scale": [1.0, 2.0]})


def test_single_observation_gets_a_batch_axis() -> None:
    net = GoalNet()
    assert net(torch.tensor([1.0, 0.2])).shape == (1, 5)


def test_layer_norm_option_keeps_the_paper_layers_and_round_trips() -> None:
    from daac.agents.layernorm import ChannelNorm

    plain = AvoidNet(value=[128], advantage=[128])
    normed = AvoidNet(value=[128], advantage=[128], layer_norm=True)
    assert "layer_norm" not in plain.spec  # specs (and checkpoints) without it are unchanged
    assert normed.spec["layer_norm"] is True
    kinds = [type(m).__name__ for m in normed.modules()]
    assert kinds.count("ChannelNorm") == 2 and kinds.count("LayerNorm") == 4  # 2 in ChannelNorm
    same = [(a.shape) for a in plain.parameters() if a.dim() > 1]
    assert same == [(a.shape) for a in normed.parameters() if a.dim() > 1]  # the same layers
    rebuilt = build_network(normed.spec)
    rebuilt.load_state_dict(normed.state_dict())
    x = torch.rand(7, 108) * 4
    assert torch.equal(rebuilt(x), normed(x))
    # channel norm: each beam position's channels have mean 0, variance 1 (before affine)
    h = torch.randn(3, 16, 54) * 5 + 2
    y = ChannelNorm(16)(h)
    assert torch.allclose(y.mean(dim=1), torch.zeros(3, 54), atol=1e-5)
    assert torch.allclose(y.var(dim=1, correction=0), torch.ones(3, 54), atol=1e-3)
    with pytest.raises(DaacInputError, match="layer_norm"):
        build_network({**normed.spec, "layer_norm": 1})


def test_a_layer_norm_network_exports_a_layer_norm_op_per_norm() -> None:
    from daac.eval.export import network_spec

    spec, arrays = network_spec(AvoidNet(value=[128], advantage=[128], layer_norm=True))
    trunk = [o["op"] for o in spec["layers"]]
    conv_ln_relu = ["conv1d", "layer_norm", "relu"]
    assert trunk == ["scale", *conv_ln_relu, *conv_ln_relu, "flatten"]
    assert [o["op"] for o in spec["value"]] == ["linear", "layer_norm", "relu", "linear"]
    for op in spec["layers"] + spec["value"] + spec["advantage"]:
        if op["op"] == "layer_norm":
            assert op["eps"] == 1e-5 and op["weight"] in arrays and op["bias"] in arrays
    assert arrays[spec["layers"][2]["weight"]].shape == (16,)  # the conv's channels
    plain, _ = network_spec(AvoidNet())  # the plain one exports as before
    assert "layer_norm" not in [o["op"] for o in plain["layers"]]


@pytest.mark.parametrize("kind", ["goal", "mlp"])
def test_goal_and_mlp_nets_take_the_layer_norm_option(kind: str) -> None:
    from daac.eval.export import network_spec

    spec = {"kind": kind, "num_actions": 5} | ({"obs_dim": 3} if kind == "mlp" else {})
    plain, normed = build_network(spec), build_network({**spec, "layer_norm": True})
    assert "layer_norm" not in plain.spec and normed.spec["layer_norm"] is True
    norms = [m for m in normed.modules() if isinstance(m, torch.nn.LayerNorm)]
    assert [n.normalized_shape for n in norms] == [(64,)] * 4  # 2 shared + 1 per stream
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in plain.modules())
    widths = [p.shape for p in plain.parameters() if p.dim() > 1]
    assert widths == [p.shape for p in normed.parameters() if p.dim() > 1]  # the same layers
    rebuilt = build_network(json.loads(json.dumps(normed.spec)))  # through model.json
    rebuilt.load_state_dict(normed.state_dict())
    x = torch.rand(6, 2 if kind == "goal" else 3)
    assert torch.equal(rebuilt(x), normed(x))
    with pytest.raises(RuntimeError, match="Missing key"):  # the plain layout cannot hold it
        plain.load_state_dict(normed.state_dict())
    ops, _ = network_spec(normed)  # the torch-free export runs the norms too
    assert [o["op"] for o in ops["layers"]].count("layer_norm") == 2
    with pytest.raises(DaacInputError, match=r"network\.layer_norm"):
        build_network({**spec, "layer_norm": "yes"})


def test_the_nav_net_takes_the_layer_norm_option_and_its_checkpoint_records_it(
    tmp_path: object,
) -> None:
    """The e2e network: norms before every ReLU of conv, goal, shared layers and streams."""
    from pathlib import Path

    from daac.agents.checkpoint import load_checkpoint, save_checkpoint
    from daac.agents.layernorm import ChannelNorm

    spec = {"kind": "nav", "num_actions": 5, "value": [32], "advantage": [32]}
    torch.manual_seed(3)
    plain, normed = build_network(spec), build_network({**spec, "layer_norm": True})
    assert "layer_norm" not in plain.spec and normed.spec["layer_norm"] is True
    chans = [m.norm.normalized_shape for m in normed.modules() if isinstance(m, ChannelNorm)]
    assert chans == [(16,), (32,)]  # the two convs, over their channels
    flat = [m.normalized_shape for m in normed.modules() if isinstance(m, torch.nn.LayerNorm)]
    assert flat == [(32,), (32,), (16,), (32,), (64,), (256,)]  # value, adv, convs, goal, shared
    widths = [p.shape for p in plain.parameters() if p.dim() > 1]
    assert widths == [p.shape for p in normed.parameters() if p.dim() > 1]  # the same layers
    obs = {"scan": torch.rand(6, 108) * 4, "goal": torch.randn(6, 2)}
    with torch.no_grad():
        for p in normed.parameters():  # non-trivial norm scales, so the norms change Q
            p.add_(0.1 * torch.randn_like(p))
    rebuilt = build_network(json.loads(json.dumps(normed.spec)))
    rebuilt.load_state_dict(normed.state_dict())
    assert torch.equal(rebuilt(obs), normed(obs))
    with pytest.raises(RuntimeError, match="Missing key"):
        plain.load_state_dict(normed.state_dict())
    # model.json records the flag; one whose flag does not fit the weights is refused
    out = Path(str(tmp_path)) / "m"
    save_checkpoint(out, normed)
    model, meta = load_checkpoint(out, expect_kind="nav")
    assert meta["network"]["layer_norm"] is True and torch.equal(model(obs), normed(obs))
    doc = json.loads((out / "model.json").read_text())
    del doc["network"]["layer_norm"]
    (out / "model.json").write_text(json.dumps(doc))
    with pytest.raises(DaacInputError, match=r"model\.safetensors: tensor '.*' is missing"):
        load_checkpoint(out, expect_kind="nav")
    with pytest.raises(DaacInputError, match=r"network\.layer_norm"):
        build_network({**spec, "layer_norm": "yes"})
