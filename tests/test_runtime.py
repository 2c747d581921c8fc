"""daac.runtime: the exported navigator decides as the torch policy does, without torch."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from _policies import random_obs
from daac.compose import DAAC, AvoidOnly, FixedLambda, GoalOnly, QDecomposition
from daac.compose.rules import MAX_EXPONENT
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import make_policy, setup_named
from daac.runtime import Navigator, RuntimeRule, rule_from_json
from daac.runtime.rules import MAX_EXPONENT as RUNTIME_MAX_EXPONENT

RULES = ("daac", "qd", "goal", "avoid", "fixed")
BACKENDS = ("numpy", "onnxruntime")


@pytest.fixture(scope="module")
def exports(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Path]:
    base = tmp_path_factory.mktemp("exports")
    out = {}
    for setup in ("seek", "paper"):
        for rule in RULES if setup == "seek" else ("daac",):
            out[(setup, rule)] = export_navigator(
                base / f"{setup}-{rule}", setup_named(setup), rule_name=rule, lam=0.5
            )
    return out


def test_import_is_torch_free(exports: dict[tuple[str, str], Path]) -> None:
    code = (
        "import sys, numpy as np\n"
        "from daac.runtime import Navigator\n"
        f"nav = Navigator.load({str(exports[('seek', 'daac')])!r})\n"
        "a = nav.act(np.full(108, 2.0, np.float32), (3.0, 0.5))\n"
        "bad = [m for m in ('torch', 'numba', 'gymnasium') if m in sys.modules]\n"
        "print(nav.backend, a, bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("setup", "rule"), [("seek", r) for r in RULES] + [("paper", "daac")])
def test_same_decisions_as_torch(
    exports: dict[tuple[str, str], Path], setup: str, rule: str, backend: str
) -> None:
    nav = Navigator.load(exports[(setup, rule)], backend=backend)
    assert nav.backend == backend
    torch_policy = make_policy(rule, setup=setup, lam=0.5)
    composer = torch_policy.composer  # type: ignore[attr-defined]
    scan, goal = random_obs(3000)
    want = composer.decide(scan, goal)
    got = nav.decide(scan, goal)
    # The export always holds both networks; the torch policy builds only the skills its
    # rule weighs (goal: no Avoidance network, avoid: no Goal network), so the skill it
    # leaves out is compared with the torch policy that has only that skill.
    assert (composer.avoid is None) == (rule == "goal")
    assert (composer.goal is None) == (rule == "avoid")
    q_o, v_o, q_g = want.q_o, want.v_o, want.q_g
    if composer.avoid is None:
        alone = make_policy("avoid", setup=setup).composer.decide(scan, goal)  # type: ignore[attr-defined]
        q_o, v_o = alone.q_o, alone.v_o
        assert np.isnan(want.q_o).all() and np.isnan(want.v_o).all()
    if composer.goal is None:
        q_g = make_policy("goal", setup=setup).composer.decide(scan, goal).q_g  # type: ignore[attr-defined]
        assert np.isnan(want.q_g).all()
    np.testing.assert_allclose(got.v_o, v_o, atol=1e-4, rtol=1e-5)
    np.testing.assert_allclose(got.q_o, q_o, atol=1e-4, rtol=1e-5)
    np.testing.assert_allclose(got.q_g, q_g, atol=1e-4, rtol=1e-5)
    # lambda = exp(-k_D (V_o - c_T)) turns a float32 rounding of V_o into k_D times it
    np.testing.assert_allclose(got.lam, want.lam, rtol=1e-3)
    scale = np.maximum(1.0, np.abs(want.q).max(axis=1, keepdims=True))
    np.testing.assert_allclose(got.q / scale, want.q / scale, atol=1e-3)
    assert np.mean(got.action == want.action) >= 0.999
    # the one-robot path gives the batched path's action
    for i in range(0, 3000, 150):
        assert nav.act(scan[i], goal[i]) == got.action[i]
    assert nav.act_batch(scan[:7], goal[:7]).tolist() == got.action[:7].tolist()


def test_rules_match_compose() -> None:
    rng = np.random.default_rng(1)
    v_o = np.concatenate([rng.normal(3, 10, 500), [np.nan, 1e9, -1e9, 5.0]])
    d_g = rng.uniform(0, 3, len(v_o))
    assert RUNTIME_MAX_EXPONENT == MAX_EXPONENT
    pairs = [
        (RuntimeRule("daac", k_d=1.0, c_t=5.0, d_close=1.0), DAAC(k_d=1.0, c_t=5.0, d_close=1.0)),
        (RuntimeRule("daac", k_d=4.0, c_t=1.0, d_close=1.5), DAAC()),
        (RuntimeRule("qd"), QDecomposition()),
        (RuntimeRule("goal"), GoalOnly()),
        (RuntimeRule("avoid"), AvoidOnly()),
        (RuntimeRule("fixed", lam=0.3), FixedLambda(0.3)),
    ]
    for ours, theirs in pairs:
        for a, b in zip(ours.weights(v_o, d_g), theirs.weights(v_o, d_g), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12)
        assert rule_from_json(ours.to_json()) == ours
        for i in range(0, len(v_o), 37):
            one = ours.lam_one(float(v_o[i]), float(d_g[i]))
            assert np.allclose(one, [w[i] for w in theirs.weights(v_o, d_g)], rtol=1e-12)


def test_format_is_self_describing(exports: dict[tuple[str, str], Path]) -> None:
    folder = exports[("seek", "daac")]
    meta = json.loads((folder / "navigator.json").read_text())
    assert meta["rule"] == {
        "name": "daac",
        "k_d": 1.0,
        "c_t": 5.0,
        "d_close": 1.0,
        "max_exponent": MAX_EXPONENT,
        "planner_c_t": None,  # seek has none: c_t on a path too
    }
    assert meta["d_l"] == 2.0 and meta["dt"] == 0.2
    assert meta["actions"][0] == [0.4, 0.0] and len(meta["actions"]) == 5
    lidar = meta["lidar"]
    assert lidar["beams"] == 108 and lidar["range_max"] == 2.0
    assert np.isclose(lidar["angle_min"], -np.radians(135))
    assert np.isclose(lidar["angle_increment"], np.radians(270 / 107))
    readme = (folder / "README.md").read_text()
    for word in ("conv1d", "dueling-mean", "angle_increment", "d_close", "networks.onnx"):
        assert word in readme
    # the README's recipe, followed literally on the arrays, gives the network's Q
    from safetensors.numpy import load_file

    arrays = load_file(str(folder / "goal.safetensors"))
    spec = meta["networks"]["goal"]
    x = np.array([[2.5, -0.7]], np.float32)

    def run(ops: list[dict], h: np.ndarray) -> np.ndarray:
        for op in ops:
            if op["op"] == "scale":
                h = (h - arrays[op["offset"]]) / arrays[op["scale"]]
            elif op["op"] == "linear":
                h = h @ arrays[op["weight"]].T + arrays[op["bias"]]
            elif op["op"] == "relu":
                h = np.maximum(h, 0)
        return h

    h = run(spec["layers"], x)
    v, a = run(spec["value"], h), run(spec["advantage"], h)
    q = v + a - a.mean(axis=1, keepdims=True)
    q_nav, _ = Navigator.load(folder, backend="numpy").goal_net.q_and_v(x)
    np.testing.assert_allclose(q, q_nav, atol=1e-5)


def test_export_replaces_only_exports(tmp_path: Path) -> None:
    out = tmp_path / "nav"
    export_navigator(out, setup_named("seek"), rule_name="qd")
    export_navigator(out, setup_named("seek"), rule_name="goal")  # replaces the earlier export
    assert json.loads((out / "navigator.json").read_text())["rule"]["name"] == "goal"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["nav"]  # no temporary folder left
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "keep.txt").write_text("mine")
    with pytest.raises(DaacInputError, match="not an earlier export"):
        export_navigator(tmp_path / "other", setup_named("seek"))
    assert (tmp_path / "other" / "keep.txt").read_text() == "mine"


def test_bad_folders_and_inputs(exports: dict[tuple[str, str], Path], tmp_path: Path) -> None:
    import shutil

    with pytest.raises(DaacInputError, match="no such navigator folder"):
        Navigator.load(tmp_path / "missing")
    bad = tmp_path / "bad"
    shutil.copytree(exports[("seek", "daac")], bad)
    raw = bytearray((bad / "avoid.safetensors").read_bytes())
    raw[-3] ^= 0xFF
    (bad / "avoid.safetensors").write_bytes(bytes(raw))
    with pytest.raises(DaacInputError, match=r"avoid.safetensors: checksum"):
        Navigator.load(bad)
    shutil.copy(exports[("seek", "daac")] / "avoid.safetensors", bad / "avoid.safetensors")
    meta = json.loads((bad / "navigator.json").read_text())
    meta["rule"]["name"] = "dac"
    (bad / "navigator.json").write_text(json.dumps(meta))
    with pytest.raises(
        DaacInputError, match=r"navigator.json: rule.name: unknown rule 'dac'.*daac"
    ):
        Navigator.load(bad)
    meta["rule"]["name"], meta["format_version"] = "daac", 9
    (bad / "navigator.json").write_text(json.dumps(meta))
    with pytest.raises(DaacInputError, match="format_version"):
        Navigator.load(bad)

    nav = Navigator.load(exports[("seek", "daac")])
    with pytest.raises(DaacInputError, match=r"\(1, 108\)"):
        nav.act(np.ones(100, np.float32), (1.0, 0.0))
    scan = np.ones(108, np.float32)
    scan[5] = np.nan
    with pytest.raises(DaacInputError, match="NaN or inf"):
        nav.act(scan, (1.0, 0.0))
    with pytest.raises(DaacInputError, match="NaN or inf"):
        nav.act(np.ones(108), (np.inf, 0.0))
    with pytest.raises(DaacInputError, match="action 5 is out of range"):
        nav.velocity(5)
    assert nav.velocity(1) == (0.2, 0.2)


def test_cli_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from daac.cli import main

    assert main(["export", "--out", str(tmp_path / "nav"), "--rule", "qd", "--setup", "paper"]) == 0
    nav = Navigator.load(tmp_path / "nav")
    assert nav.rule.name == "qd" and nav.meta["source"]["setup"] == "paper"
    assert main(["export", "--out", str(tmp_path / "x"), "--rule", "daak"]) == 2
    assert "--rule: unknown rule 'daak'" in capsys.readouterr().err
    assert main(["export", "--out", str(tmp_path / "y"), "--goal-weights", "nope"]) == 2
    assert "nope: --goal-weights: no such weights folder" in capsys.readouterr().err


def test_cli_export_planner_c_t(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--planner-c-t C: the export's rule.planner_c_t, what the robot decides with on a
    followed path (its c_T unchanged); daac's rule only."""
    from daac.cli import main

    seek = ["--setup", "seek"]
    assert main(["export", "--out", str(tmp_path / "nav"), *seek, "--planner-c-t", "2.5"]) == 0
    nav = Navigator.load(tmp_path / "nav")
    assert nav.rule.planner_c_t == 2.5 and nav.behind_planner().rule.c_t == 2.5
    assert (
        nav.rule.c_t == json.loads((tmp_path / "nav" / "navigator.json").read_text())["rule"]["c_t"]
    )
    assert main(["export", "--out", str(tmp_path / "plain"), *seek]) == 0
    assert Navigator.load(tmp_path / "plain").rule.planner_c_t is None  # seek has none
    bad = ["export", "--out", str(tmp_path / "qd"), "--rule", "qd", "--planner-c-t", "2"]
    capsys.readouterr()
    assert main(bad) == 2
    err = capsys.readouterr().err
    assert "--planner-c-t: a planner c_T with --rule qd" in err and "--rule daac" in err
    assert not (tmp_path / "qd").exists()
    typo = ["export", "--out", str(tmp_path / "t"), "--rule", "daak", "--planner-c-t", "2"]
    assert main(typo) == 2  # the unknown rule is the error, with the nearest name
    err = capsys.readouterr().err
    assert "--rule" in err and "daak" in err and "daac" in err and "planner c_T" not in err
    with pytest.raises(SystemExit):  # argparse's one line
        main(["export", "--out", str(tmp_path / "z"), "--planner-c-t", "x"])
    assert "--planner-c-t: 'x' is not a number" in capsys.readouterr().err


def test_export_takes_run_folders_and_refuses_mixed_action_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--goal/--avoid-weights take what eval takes (a run folder: its model/); the two
    networks must share one action table."""
    import shutil

    from daac.agents.pretrained import weights_path
    from daac.cli import main

    run = tmp_path / "my-goal-run"
    shutil.copytree(weights_path("goal"), run / "model")
    seek = ["--setup", "seek"]  # one Avoidance network, not the default's three
    assert main(["export", "--out", str(tmp_path / "nav"), *seek, "--goal-weights", str(run)]) == 0
    assert Navigator.load(tmp_path / "nav").meta["source"]["goal_weights"] == str(run)
    other = tmp_path / "avoid-other-table"
    shutil.copytree(weights_path("avoid-seek"), other)
    meta = json.loads((other / "model.json").read_text())
    meta["actions"] = meta["actions"][::-1]  # the same five moves in another order
    (other / "model.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert main(["export", "--out", str(tmp_path / "x"), "--avoid-weights", str(other)]) == 2
    err = capsys.readouterr().err
    assert "avoid-other-table/model.json: actions:" in err and "Traceback" not in err


def _layer_norm_nets(seed: int = 0) -> tuple[Any, Any]:
    """A LayerNorm AvoidNet and a GoalNet with random weights; the LNs' scale and shift
    perturbed away from (1, 0) so a runtime that skips the affine part fails."""
    import torch

    from daac.agents.networks import AvoidNet, GoalNet

    torch.manual_seed(seed)
    avoid = AvoidNet(value=[128], advantage=[128], layer_norm=True).eval()
    with torch.no_grad():
        for m in avoid.modules():
            if isinstance(m, torch.nn.LayerNorm):
                m.weight.uniform_(0.5, 1.5)
                m.bias.normal_(0.0, 0.3)
    return avoid, GoalNet().eval()


@pytest.mark.parametrize("batch", [1, 3, 64])
def test_layer_norm_avoid_net_runs_on_numpy_and_onnxruntime(batch: int, tmp_path: Path) -> None:
    """The default preset's network (pqn_avoid_ln: LayerNorm before every ReLU) exports,
    and both backends give torch's Q and V (batch 1 and 3 take the dense first conv)."""
    import torch

    from daac.eval.export import network_spec
    from daac.runtime.nets import compile_network
    from daac.runtime.onnx_graph import OrtNetworks, build_onnx

    avoid, goal = _layer_norm_nets()
    specs, arrays = {}, {}
    for name, net in (("avoid", avoid), ("goal", goal)):
        specs[name], arrays[name] = network_spec(net)
    assert "layer_norm" in [o["op"] for o in specs["avoid"]["layers"]]
    scan, goals = random_obs(max(batch, 4), seed=batch)
    scan, goals = scan[:batch], goals[:batch]
    with torch.no_grad():
        q_t, v_t = (t.numpy() for t in avoid.q_and_v(torch.from_numpy(scan)))
        qg_t = goal(torch.from_numpy(goals)).numpy()
    assert np.abs(v_t).max() > 0.05  # the outputs are not near zero (the test can fail)
    net = compile_network(specs["avoid"], arrays["avoid"], "avoid")
    q, v = net.q_and_v(scan)
    np.testing.assert_allclose(q, q_t, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(v, v_t, atol=1e-5, rtol=1e-5)
    path = tmp_path / "n.onnx"
    path.write_bytes(build_onnx(specs, arrays))
    qg_o, q_o, v_o = OrtNetworks(path).run(scan, goals)
    np.testing.assert_allclose(q_o, q_t, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(v_o, v_t, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(qg_o, qg_t, atol=1e-5, rtol=1e-5)


def test_layer_norm_padding_and_grouped_stream_norm_matter() -> None:
    """The runtime's two LN cases: a conv after a norm pads its own input (the previous
    conv's zero output rows would not stay zero through the norm), and the fused
    streams' norm is per stream (one norm over both would not match torch)."""
    import torch

    from daac.agents.networks import AvoidNet
    from daac.eval.export import network_spec
    from daac.runtime.nets import _Conv1d, _LayerNorm, compile_network

    plain = compile_network(*network_spec(AvoidNet()), "avoid")
    assert [(c.out_pad, c.in_padded) for c in plain.steps if isinstance(c, _Conv1d)] == [
        (1, False),
        (0, True),
    ]  # without a norm the first conv pads for the second
    avoid, _ = _layer_norm_nets(seed=1)
    spec, arrays = network_spec(avoid)
    net = compile_network(spec, arrays, "avoid")
    convs = [(c.out_pad, c.in_padded) for c in net.steps if isinstance(c, _Conv1d)]
    assert convs == [(0, False), (0, False)]
    grouped = [s for s in net.steps if isinstance(s, _LayerNorm) and len(s.sizes) == 2]
    assert len(grouped) == 1 and grouped[0].sizes == [128, 128]
    scan, _ = random_obs(8, seed=5)
    with torch.no_grad():
        q_t = avoid(torch.from_numpy(scan)).numpy()
    grouped[0].sizes, grouped[0].equal = [256], True  # one norm over both streams: wrong
    assert np.abs(net.q_and_v(scan)[0] - q_t).max() > 1e-3


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_layer_norm_checkpoint_exports_and_decides_as_torch(tmp_path: Path, backend: str) -> None:
    """`daac export --avoid-weights <a pqn_avoid_ln model>`: the folder loads on both
    backends and gives the torch network's Q_o and V_o."""
    import torch

    from daac.agents.checkpoint import save_checkpoint
    from daac.sim import constants as C

    avoid, _ = _layer_norm_nets(seed=2)
    model = save_checkpoint(tmp_path / "ln-run" / "model", avoid, {"actions": C.ACTIONS})
    setup = setup_named("seek")
    out = export_navigator(tmp_path / "nav", setup, avoid_weights=str(model), onnx="require")
    nav = Navigator.load(out, backend=backend)
    scan, goal = random_obs(64, seed=3)
    got = nav.decide(scan, goal)
    seen = np.minimum(scan, setup.d_l) if setup.d_l is not None else scan  # eq. (18) clip
    with torch.no_grad():
        q_t, v_t = (t.numpy() for t in avoid.q_and_v(torch.from_numpy(seen)))
    np.testing.assert_allclose(got.v_o, v_t, atol=1e-5, rtol=1e-5)
    np.testing.assert_allclose(got.q_o, q_t, atol=1e-5, rtol=1e-5)


def test_grouped_layer_norm_normalises_each_group_as_torch() -> None:
    """Unequal groups (a value stream narrower than the advantage one) and one group."""
    import torch

    from daac.runtime.nets import _LayerNorm

    rng = np.random.default_rng(4)
    x = (rng.normal(2.0, 5.0, (6, 3 + 5))).astype(np.float32)
    w, b = rng.uniform(0.5, 1.5, 8), rng.normal(0, 0.3, 8)
    got = _LayerNorm(w, b, 1e-5, [3, 5])(x.copy())
    tx, tw, tb = (torch.from_numpy(np.asarray(a, np.float32)) for a in (x, w, b))
    want = torch.cat(
        [
            torch.nn.functional.layer_norm(tx[:, :3], (3,), tw[:3], tb[:3], 1e-5),
            torch.nn.functional.layer_norm(tx[:, 3:], (5,), tw[3:], tb[3:], 1e-5),
        ],
        dim=1,
    )
    np.testing.assert_allclose(got, want.numpy(), atol=1e-5)
    whole = torch.nn.functional.layer_norm(tx, (8,), tw, tb, 1e-5).numpy()
    np.testing.assert_allclose(_LayerNorm(w, b, 1e-5, [8])(x.copy()), whole, atol=1e-5)
    assert np.abs(got - whole).max() > 1e-2  # grouping changes the result


def test_both_backends_return_one_decision_type() -> None:
    """The torch Composer and the torch-free Navigator fill the same Decision (one type)."""
    from daac.compose import Decision as ComposeDecision
    from daac.runtime import Decision as RuntimeDecision
    from daac.runtime.decision import Decision

    assert ComposeDecision is Decision is RuntimeDecision


def test_a_layer_norm_goal_net_runs_on_numpy_and_onnxruntime(tmp_path: Path) -> None:
    """The Goal network's layer_norm option exports: both backends give torch's Q."""
    import torch

    from daac.agents.networks import AvoidNet, GoalNet
    from daac.eval.export import network_spec
    from daac.runtime.nets import compile_network
    from daac.runtime.onnx_graph import OrtNetworks, build_onnx

    torch.manual_seed(4)
    goal = GoalNet(layer_norm=True).eval()
    with torch.no_grad():  # scale and shift away from (1, 0): a runtime skipping them fails
        for m in goal.modules():
            if isinstance(m, torch.nn.LayerNorm):
                m.weight.uniform_(0.5, 1.5)
                m.bias.normal_(0.0, 0.3)
    specs, arrays = {}, {}
    for name, net in (("avoid", AvoidNet().eval()), ("goal", goal)):
        specs[name], arrays[name] = network_spec(net)
    assert [o["op"] for o in specs["goal"]["layers"]].count("layer_norm") == 2
    scan, goals = random_obs(5, seed=9)
    with torch.no_grad():
        qg_t = goal(torch.from_numpy(goals)).numpy()
    q, _ = compile_network(specs["goal"], arrays["goal"], "goal").q_and_v(goals)
    np.testing.assert_allclose(q, qg_t, atol=1e-5, rtol=1e-5)
    path = tmp_path / "n.onnx"
    path.write_bytes(build_onnx(specs, arrays))
    np.testing.assert_allclose(OrtNetworks(path).run(scan, goals)[0], qg_t, atol=1e-5, rtol=1e-5)
