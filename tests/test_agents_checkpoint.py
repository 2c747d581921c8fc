"""Model checkpoints: round trip, atomic writes, and one clear error per broken input."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from typing import Any

import pytest
import safetensors.torch
import torch

from daac.agents.checkpoint import (
    MAX_ABS_WEIGHT,
    MODEL_META,
    MODEL_WEIGHTS,
    atomic_write_bytes,
    flatten_optimizer_state,
    load_checkpoint,
    save_checkpoint,
    unflatten_optimizer_state,
)
from daac.agents.networks import AvoidNet, GoalNet, MLPNet, NavNet
from daac.agents.pretrained import weights_path
from daac.envs import AVOID_ENV_ID, GOAL_ENV_ID, NAV_ENV_ID
from daac.errors import DaacInputError

TABLE1 = [[0.4, 0.0], [0.2, 0.2], [0.2, -0.2], [0.1, 0.3], [0.1, -0.3]]  # one pair per output
META = {"input": {"beams": 108}, "actions": TABLE1, "config": {"lr": 1e-5}, "metrics": {}}


def _saved(tmp_path: Path, net: torch.nn.Module | None = None) -> Path:
    torch.manual_seed(0)
    return save_checkpoint(tmp_path / "ckpt", net or AvoidNet(), META)


def _edit_meta(d: Path, fn: Any) -> None:
    meta = json.loads((d / MODEL_META).read_text())
    fn(meta)
    (d / MODEL_META).write_text(json.dumps(meta))


def test_round_trip_gives_identical_q_and_keeps_scaling(tmp_path: Path) -> None:
    torch.manual_seed(1)
    net = AvoidNet(obs_scale=[3.0] * 108, obs_offset=0.5)
    d = save_checkpoint(tmp_path / "a", net, META)
    loaded, meta = load_checkpoint(d, expect_kind="avoid")
    assert torch.equal(loaded.obs_scale, net.obs_scale)
    assert torch.equal(loaded.obs_offset, net.obs_offset)
    obs = torch.rand(5, 108) * 4
    q0, v0 = net.q_and_v(obs)
    q1, v1 = loaded.q_and_v(obs)
    assert torch.equal(q0, q1) and torch.equal(v0, v1)
    assert meta["kind"] == "avoid" and meta["input"] == {"beams": 108}
    assert meta["network"] == net.spec
    assert not loaded.training


@pytest.mark.parametrize("which", [MODEL_META, MODEL_WEIGHTS])
def test_load_accepts_either_file(tmp_path: Path, which: str) -> None:
    d = _saved(tmp_path, GoalNet())
    model, _ = load_checkpoint(d / which)
    assert isinstance(model, GoalNet)


def test_nav_round_trip(tmp_path: Path) -> None:
    torch.manual_seed(2)
    net = NavNet()
    model, _ = load_checkpoint(save_checkpoint(tmp_path / "n", net, {}), expect_kind="nav")
    obs = {"scan": torch.rand(2, 108), "goal": torch.rand(2, 2)}
    assert torch.equal(model(obs), net(obs))


def test_atomic_write_leaves_no_temp_files(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    save_checkpoint(d, AvoidNet(), META)  # overwrite in place
    assert sorted(p.name for p in d.iterdir()) == [MODEL_META, MODEL_WEIGHTS]

    target = tmp_path / "x.bin"
    target.write_bytes(b"old")
    with pytest.raises(TypeError):
        atomic_write_bytes(target, "not bytes")  # type: ignore[arg-type]
    assert target.read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt", "x.bin"]


def test_no_pickle_anywhere() -> None:
    src = Path(__file__).resolve().parents[1] / "src" / "daac" / "agents"
    for f in src.glob("*.py"):
        text = f.read_text().replace("safetensors.torch.load(", "")
        for bad in ("torch.load(", "import pickle", "pickle.load", "allow_pickle=True"):
            assert bad not in text, (f, bad)


def _expect(d: Path, file: str, match: str, **kw: Any) -> None:
    with pytest.raises(DaacInputError, match=match) as info:
        load_checkpoint(d, **kw)
    assert file in str(info.value)


def test_missing_directory(tmp_path: Path) -> None:
    _expect(tmp_path / "nope", "nope", "no such checkpoint")


def test_missing_files(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    (d / MODEL_WEIGHTS).unlink()
    _expect(d, MODEL_WEIGHTS, "missing checkpoint weights")
    (d / MODEL_META).unlink()
    _expect(d, MODEL_META, "missing checkpoint metadata")


def test_corrupt_json(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    (d / MODEL_META).write_text('{"format_version": 1,')
    _expect(d, MODEL_META, "invalid JSON at line 1")
    (d / MODEL_META).write_text("[1, 2]")
    _expect(d, MODEL_META, "top level is a JSON list")


def test_missing_keys(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    _edit_meta(d, lambda m: m.pop("network"))
    _expect(d, MODEL_META, "missing key.*'network'")


def test_wrong_format_version(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    _edit_meta(d, lambda m: m.update(format_version=99))
    _expect(d, MODEL_META, "unsupported format_version 99 .written by a newer daac")


def test_wrong_kind(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    _expect(d, MODEL_META, "this is a 'avoid' checkpoint.*expected goal", expect_kind="goal")


def test_corrupt_safetensors(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    raw = bytearray((d / MODEL_WEIGHTS).read_bytes())
    (d / MODEL_WEIGHTS).write_bytes(bytes(raw[:40]))
    _expect(d, MODEL_WEIGHTS, "not a valid safetensors file")
    (d / MODEL_WEIGHTS).write_bytes(b"\x00" * 7)
    _expect(d, MODEL_WEIGHTS, "not a valid safetensors file")


def test_checksum_mismatch_between_the_two_files(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    torch.manual_seed(5)
    other = AvoidNet()
    (d / MODEL_WEIGHTS).write_bytes(
        safetensors.torch.save({k: v.contiguous() for k, v in other.state_dict().items()})
    )
    _expect(d, MODEL_WEIGHTS, "checksum does not match")


def _rewrite_weights(d: Path, tensors: dict[str, torch.Tensor]) -> None:
    """Replace the weights and fix up the checksum, so only the content is wrong."""
    raw = safetensors.torch.save(tensors)
    (d / MODEL_WEIGHTS).write_bytes(raw)
    _edit_meta(d, lambda m: m["weights"].update(sha256=hashlib.sha256(raw).hexdigest()))


def test_shape_mismatch_names_tensor_and_both_shapes(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    tensors = {k: v.contiguous() for k, v in AvoidNet(value=[128]).state_dict().items()}
    _rewrite_weights(d, tensors)
    _expect(d, MODEL_WEIGHTS, r"'value.0.weight' has shape \(128, 864\).*needs \(256, 864\)")


def test_missing_and_extra_tensors(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    tensors = {k: v.contiguous() for k, v in AvoidNet().state_dict().items()}
    del tensors["obs_scale"]
    _rewrite_weights(d, tensors)
    _expect(d, MODEL_WEIGHTS, "tensor 'obs_scale' is missing")
    tensors["obs_scale"] = torch.ones(108)
    tensors["extra"] = torch.zeros(3)
    _rewrite_weights(d, tensors)
    _expect(d, MODEL_WEIGHTS, "unexpected tensor 'extra'")


def test_nan_weights_and_scaling_disagreement(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    tensors = {k: v.clone().contiguous() for k, v in AvoidNet().state_dict().items()}
    tensors["value.0.bias"][0] = float("nan")
    _rewrite_weights(d, tensors)
    _expect(d, MODEL_WEIGHTS, "'value.0.bias' holds NaN")
    tensors["value.0.bias"][0] = 0.0
    tensors["obs_scale"] = torch.full((108,), 2.0)
    _rewrite_weights(d, tensors)
    _expect(d, MODEL_WEIGHTS, "'obs_scale' disagrees with network.obs_scale")


def test_bad_network_spec(tmp_path: Path) -> None:
    d = _saved(tmp_path)
    _edit_meta(d, lambda m: m["network"].update(valu=[3]))
    _expect(d, MODEL_META, "unknown key 'valu'")


@pytest.mark.parametrize("name", ["../../../etc/passwd", "other.safetensors", "/tmp/x", None])
def test_weights_file_must_be_model_safetensors(tmp_path: Path, name: str | None) -> None:
    """weights.file is checked, not followed: even a valid file of that name is not read."""
    d = _saved(tmp_path)
    (d / "other.safetensors").write_bytes((d / MODEL_WEIGHTS).read_bytes())
    _edit_meta(d, lambda m: m["weights"].update(file=name))
    with pytest.raises(DaacInputError) as info:
        load_checkpoint(d)
    msg = str(info.value)
    assert msg == (
        f"{d / MODEL_META}: weights.file: got {name!r} "
        f"(expected 'model.safetensors', the weights file beside {MODEL_META})"
    ), msg


def _rename(meta: dict[str, Any], old: str, new: str) -> None:
    meta[new] = meta.pop(old, None)


@pytest.mark.parametrize(
    ("old", "typo"),
    [
        ("metrics", "metircs"),
        ("kind", "Kind"),
        ("git_commit", "git_comit"),
        ("versions", "version"),
    ],
)
def test_misspelt_top_level_key_gets_did_you_mean(tmp_path: Path, old: str, typo: str) -> None:
    """Required (else "missing key") and optional (else silently dropped) keys alike."""
    d = _saved(tmp_path)
    _edit_meta(d, lambda m: _rename(m, old, typo))
    with pytest.raises(DaacInputError) as info:
        load_checkpoint(d)
    msg = str(info.value)
    assert msg.startswith(f"{d / MODEL_META}: {typo}: unknown key {typo!r} (expected one of "), msg
    assert msg.endswith(f"; did you mean '{old}'?"), msg


def test_top_level_key_unlike_any_known_one_is_ignored(tmp_path: Path) -> None:
    """model.json is open like navigator.json: save_checkpoint stores a caller's extra keys."""
    d = save_checkpoint(tmp_path / "x", AvoidNet(), {**META, "notes": "by hand"})
    _edit_meta(d, lambda m: m.update(foo=1))
    _, meta = load_checkpoint(d)
    assert meta["notes"] == "by hand" and meta["foo"] == 1


def _set_env_id(meta: dict[str, Any], env_id: Any) -> None:
    meta["input"] = {**(meta["input"] or {}), "env_id": env_id}


@pytest.mark.parametrize(
    ("env_id", "expected"),
    [
        ("daac/Avoidance-v0", GOAL_ENV_ID),  # no such daac env
        (AVOID_ENV_ID, GOAL_ENV_ID),  # another skill's env
        (NAV_ENV_ID, GOAL_ENV_ID),
        (5, "a string"),
    ],
)
def test_shipped_goal_checkpoint_with_another_env_id(
    tmp_path: Path, env_id: Any, expected: str
) -> None:
    d = tmp_path / "goal"
    shutil.copytree(weights_path("goal"), d)
    _edit_meta(d, lambda m: _set_env_id(m, env_id))
    with pytest.raises(DaacInputError) as info:
        load_checkpoint(d, expect_kind="goal")
    msg = str(info.value)
    assert msg == (
        f"{d / MODEL_META}: input.env_id: {env_id!r} is not an env a 'goal' network reads "
        f"(expected {expected})"
    ), msg


@pytest.mark.parametrize(
    ("net", "env_id", "ok"),
    [
        (AvoidNet(), GOAL_ENV_ID, False),
        (NavNet(), AVOID_ENV_ID, False),
        (MLPNet(obs_dim=2, num_actions=5), NAV_ENV_ID, False),
        (AvoidNet(), AVOID_ENV_ID, True),
        (NavNet(), NAV_ENV_ID, True),
        (MLPNet(obs_dim=2, num_actions=5), GOAL_ENV_ID, True),
        (NavNet(), "daac_test/VecCorridor-v0", True),  # envs outside daac/ are not checked
        (GoalNet(), "CartPole-v1", True),
    ],
    ids=lambda v: getattr(v, "kind", v),
)
def test_env_id_must_be_one_the_kind_reads(
    tmp_path: Path, net: torch.nn.Module, env_id: str, ok: bool
) -> None:
    d = save_checkpoint(tmp_path / "c", net, {"input": {"env_id": env_id}})
    if ok:
        assert load_checkpoint(d)[1]["input"]["env_id"] == env_id
    else:
        _expect(d, MODEL_META, f"input.env_id: '{env_id}' is not an env a '{net.kind}'")


@pytest.mark.parametrize(
    ("name", "value", "ok"),
    [
        ("value.2.bias", 1e38, False),  # the review's case: finite, yet goal rate 100% -> 0%
        ("advantage.0.weight", -2e6, False),
        ("obs_scale", 1e7, False),  # buffers too
        ("value.2.bias", MAX_ABS_WEIGHT, True),
    ],
)
def test_weights_beyond_the_bound_are_refused(
    tmp_path: Path, name: str, value: float, ok: bool
) -> None:
    d = tmp_path / "goal"
    shutil.copytree(weights_path("goal"), d)
    tensors = safetensors.torch.load((d / MODEL_WEIGHTS).read_bytes())
    tensors[name].view(-1)[0] = value
    if name == "obs_scale":  # keep network.obs_scale agreeing, so only the size is wrong
        _edit_meta(d, lambda m: m["network"]["obs_scale"].__setitem__(0, value))
    _rewrite_weights(d, tensors)
    if ok:
        load_checkpoint(d, expect_kind="goal")
        return
    with pytest.raises(DaacInputError) as info:
        load_checkpoint(d, expect_kind="goal")
    msg = str(info.value)
    assert msg == (
        f"{d / MODEL_WEIGHTS}: tensor {name!r} holds a value of size {abs(value):g} "
        "(expected |w| <= 1e+06; trained weights are O(1))"
    ), msg


def test_shipped_weights_are_far_inside_the_bound() -> None:
    """The bound leaves >= 1e5 headroom over every shipped tensor (ensemble members too)."""
    files = sorted(weights_path("goal").parent.rglob(MODEL_WEIGHTS))
    assert len(files) > 10
    for f in files:
        for name, t in safetensors.torch.load(f.read_bytes()).items():
            assert float(t.abs().max()) * 1e5 < MAX_ABS_WEIGHT, (f, name)


def test_optimizer_state_round_trip() -> None:
    net = GoalNet()
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    net(torch.randn(4, 2)).sum().backward()
    opt.step()
    tensors, doc = flatten_optimizer_state(opt.state_dict())
    doc = json.loads(json.dumps(doc))
    opt2 = torch.optim.Adam(GoalNet().parameters(), lr=1e-3)
    opt2.load_state_dict(unflatten_optimizer_state(tensors, doc))
    a, b = opt.state_dict(), opt2.state_dict()
    assert a["param_groups"] == b["param_groups"]
    for pid in a["state"]:
        for key, value in a["state"][pid].items():
            assert torch.equal(value, b["state"][pid][key])
