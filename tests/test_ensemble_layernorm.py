"""An ensemble of LayerNorm Avoidance networks (pqn_avoid_ln) through every path a shipped
ensemble takes: `daac ensemble`, composition with the recovery shield (`daac eval`,
make_policy), `daac export` on numpy and onnxruntime, and the ROS nodes' bridge.

The members are trained here by the fast trainer itself (pqn_avoid_ln, a few hundred env
steps each), so they are what `daac train avoid --preset pqn_avoid_ln` writes.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from _policies import random_obs
from daac.agents.checkpoint import load_checkpoint
from daac.agents.ensemble import EnsembleNet
from daac.agents.pretrained import weights_path
from daac.cli import main
from daac.compose import Composer
from daac.errors import DaacInputError
from daac.eval.export import export_navigator
from daac.eval.factory import DEFAULT_SETUP, Setup, make_policy, setup_named
from daac.eval.policy import ComposedPolicy
from daac.runtime import Navigator
from daac.runtime.ensemble import MeanNet
from daac.safety.navigator import ShieldedNavigator
from daac.safety.policy import ShieldedPolicy
from test_runtime_ensemble import BACKENDS, _assert_same

TINY = {  # tests/test_agents_pqn.py's tiny run, on the Avoidance preset
    "num_envs": 8,
    "rollout_steps": 8,
    "minibatches": 2,
    "max_env_steps": 256,
    "eval_every": 10**9,  # no evaluation: the bar is not what these tests are about
    "max_episode_steps": 40,
    "checkpoint_every": 10,
}
K = 3
SHIELD = ("--shield", "--shield-actions", "spin-stop")


@pytest.fixture(scope="module")
def ln(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Three pqn_avoid_ln members (seeds 0-2), their `daac ensemble` and its `daac export`."""
    from daac.agents.launch import build_config, run_training

    base = tmp_path_factory.mktemp("ln")
    out: dict[str, Path] = {}
    for s in range(K):
        cfg = build_config("avoid", "pqn_avoid_ln", {**TINY, "seed": s})
        out[f"m{s}"] = Path(run_training(cfg, base / f"run{s}", progress=False)["model_dir"])
    members = [str(out[f"m{s}"]) for s in range(K)]
    assert main(["ensemble", "--out", str(base / "ens"), *members]) == 0
    out["ens"] = base / "ens"
    assert main(["export", "--out", str(base / "nav"), "--avoid-weights", str(out["ens"])]) == 0
    out["nav"] = base / "nav"
    return out


def _composer(setup: Setup) -> Composer:
    """The composer ``make_policy`` builds for ``setup`` (what the export must match)."""
    policy = make_policy("daac", setup=setup)
    assert isinstance(policy, ComposedPolicy)
    return policy.composer


def _ln_count(net: torch.nn.Module) -> int:
    return sum(isinstance(m, torch.nn.LayerNorm) for m in net.modules())


def test_daac_ensemble_of_layer_norm_members_is_their_mean(ln: dict[str, Path]) -> None:
    net, meta = load_checkpoint(ln["ens"], expect_kind="avoid")
    assert isinstance(net, EnsembleNet) and len(net.members) == K
    assert meta["network"]["layer_norm"] is True and meta["ensemble"]["members"] == [
        "m0",
        "m1",
        "m2",
    ]
    alone = [load_checkpoint(ln[f"m{s}"])[0] for s in range(K)]
    assert all(
        _ln_count(m) == 4 and _ln_count(a) == 4 for m, a in zip(net.members, alone, strict=True)
    )
    x = torch.from_numpy(random_obs(64, seed=1)[0])
    with torch.no_grad():
        q, v = net.q_and_v(x)
        qs, vs = zip(*(a.q_and_v(x) for a in alone), strict=True)
    assert (qs[0] - qs[1]).abs().max() > 1e-2  # the members differ: a wrong mean would show
    torch.testing.assert_close(q, torch.stack(qs).mean(0))
    torch.testing.assert_close(v, torch.stack(vs).mean(0))


def test_a_mix_of_layer_norm_and_plain_members_is_the_mean_everywhere(tmp_path: Path) -> None:
    """Supported: each member runs its own layers (torch, numpy one by one, one ONNX
    subgraph each), so a plain and a LayerNorm member average like any two."""
    plain, normed = weights_path("avoid-spin"), weights_path("avoid-spin-pqn")
    assert main(["ensemble", "--out", str(tmp_path / "mix"), str(plain), str(normed)]) == 0
    net, _ = load_checkpoint(tmp_path / "mix")
    assert isinstance(net, EnsembleNet)
    assert [_ln_count(m) for m in net.members] == [0, 4]
    setup = dataclasses.replace(
        setup_named("spin"), avoid_weights=str(tmp_path / "mix"), hold_turn=False
    )  # the runtime keeps no turn memory; the networks are what this test reads
    nav_dir = export_navigator(tmp_path / "nav", setup, onnx="require")
    scan, goal = random_obs(300, seed=2)
    with torch.no_grad():
        seen = torch.from_numpy(np.minimum(scan, np.float32(setup.d_l)))
        qs, vs = zip(*(load_checkpoint(p)[0].q_and_v(seen) for p in (plain, normed)), strict=True)
    assert (vs[0] - vs[1]).abs().max() > 0.5
    with torch.no_grad():
        q_e, v_e = net.q_and_v(seen)
    torch.testing.assert_close(q_e, (qs[0] + qs[1]) / 2)
    torch.testing.assert_close(v_e, (vs[0] + vs[1]) / 2)
    for backend in BACKENDS:
        d = Navigator.load(nav_dir, backend=backend).decide(scan, goal)
        np.testing.assert_allclose(d.v_o, ((vs[0] + vs[1]) / 2).numpy(), atol=1e-4, rtol=1e-5)
        np.testing.assert_allclose(d.q_o, ((qs[0] + qs[1]) / 2).numpy(), atol=1e-4, rtol=1e-5)


def test_members_that_read_other_scans_are_one_error_naming_both(
    ln: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """pqn_avoid_ln reads a 4 m scan, avoid-seek a 2 m one: refused, nothing left behind."""
    capsys.readouterr()
    assert main(["ensemble", "--out", str(tmp_path / "e"), "avoid-seek", str(ln["m0"])]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert f"{ln['m0']}/model.json: input" in err and "first member (avoid-seek)" in err, err
    assert not (tmp_path / "e").exists()


def test_daac_eval_composes_the_ensemble_behind_the_recovery_shield(
    ln: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import json

    args = ["eval", "cluttered", "--policy", "daac", "--avoid-weights", str(ln["ens"])]
    capsys.readouterr()
    assert main([*args, *SHIELD, "--episodes", "1", "--json", str(tmp_path / "e.json")]) == 0
    assert "daac+shield-spin-stop on cluttered" in capsys.readouterr().out
    ran = json.loads((tmp_path / "e.json").read_text())["provenance"]["policies"]
    ens_sha = load_checkpoint(ln["ens"])[1]["weights"]["sha256"]  # the members' hashes' hash
    assert ran["daac+shield-spin-stop"]["weights"]["avoid"] == f"{ln['ens']} sha256:{ens_sha}"
    assert ran["daac+shield-spin-stop"]["params"]["shield_recovery"] == 3.0
    policy = make_policy(
        "daac", avoid_weights=str(ln["ens"]), shield=True, shield_actions="spin-stop"
    )
    assert isinstance(policy, ShieldedPolicy)
    assert len(policy.actions) == 8  # Table 1 and the shield's stop and in-place turns
    scan, goal = random_obs(50, seed=3)
    policy.reset(len(scan))
    policy.act({"scan": scan, "goal": goal})
    with torch.no_grad():  # V_o of eqs. (15)-(16): the members' mean on the eq. (18) clip
        seen = torch.from_numpy(np.minimum(scan, np.float32(setup_named("ensemble").d_l)))
        v = torch.stack([load_checkpoint(ln[f"m{s}"])[0].q_and_v(seen)[1] for s in range(K)])
    np.testing.assert_allclose(policy.last["v_o"], v.mean(0).numpy(), atol=1e-5, rtol=1e-5)


def _cluttered_scans(n: int, beams: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Close clutter (so the shield acts) and walls 3 cm off the disc (so it recovers)."""
    rng = np.random.default_rng(seed)
    scans = rng.uniform(0.15, 2.0, (n, beams)).astype(np.float32)
    scans[rng.random((n, beams)) < 0.5] = 2.0
    scans[::3] = np.minimum(scans[::3], 0.21)
    goals = np.stack([rng.uniform(0.3, 5, n), rng.uniform(-np.pi, np.pi, n)], 1)
    return scans, goals.astype(np.float32)


@pytest.mark.parametrize("route", ["cli", "setup"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_the_export_decides_as_torch(
    ln: dict[str, Path], tmp_path: Path, backend: str, route: str
) -> None:
    """`daac export --avoid-weights ENS` and a Setup naming ENS: both backends give the
    torch composition's V_o, Q, lambda and actions, and behind the spin-stop shield the
    torch eval policy's actions (recovery actions among them)."""
    # `daac export --avoid-weights ENS` keeps the default setup's constants
    setup = dataclasses.replace(setup_named(DEFAULT_SETUP), avoid_weights=str(ln["ens"]))
    nav_dir = ln["nav"] if route == "cli" else export_navigator(tmp_path / "nav", setup)
    nav = Navigator.load(nav_dir, backend=backend)
    assert isinstance(nav.avoid_net, MeanNet) and nav.avoid_members == K
    scan, goal = random_obs(2000, seed=4)
    _assert_same(nav.decide(scan, goal), _composer(setup).decide(scan, goal))
    shielded = ShieldedNavigator(nav, actions="spin-stop")
    scans, goals = _cluttered_scans(300, nav.lidar.beams, seed=5)
    _, got = shielded.decide(scans, goals)
    policy = make_policy("daac", setup=setup, shield=True, shield_actions="spin-stop")
    policy.reset(len(scans))
    want = policy.act({"scan": scans, "goal": goals})
    assert np.isin(got, [6, 7]).any() and got.max() < 8
    for i in range(0, len(scans), 10):  # the one-robot path (the ROS nodes' batch of 1)
        shielded.reset()
        assert shielded.act(scans[i], goals[i]) == got[i]
    assert np.mean(got == want) > 0.99


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_robot_bridge_with_the_recovery_shield_decides_as_torch(
    ln: dict[str, Path], backend: str
) -> None:
    """The ROS nodes' decision path (Navigator.load of the export, daac.bridge.NavBridge,
    daac.ros.shielded.bridge_shield with shield_actions spin-stop) drives the simulated
    robot; at every step the torch eval policy, fed the bridge's scan and goal, picks the
    command's action."""
    from daac.bridge import NavBridge
    from daac.ros.shielded import bridge_shield
    from daac.ros.sim_robot import SimRobot
    from test_bridge import _feed

    nav = Navigator.load(ln["nav"], backend=backend)
    bridge = NavBridge(nav, shield=bridge_shield(nav, True, "spin-stop"))
    policy = make_policy(
        "daac", avoid_weights=str(ln["ens"]), shield=True, shield_actions="spin-stop"
    )
    policy.reset(1)
    robot = SimRobot("open-corner", seed=0)
    for g in robot.goals:
        bridge.add_goal(*g)
    t, actions, agree = 0.0, list[int](), 0
    for _ in range(400):
        _feed(bridge, robot, t)
        cmd = bridge.decide(t)
        if cmd.reason != "drive":
            break
        assert bridge.scan is not None
        obs = {"scan": bridge.scan[None], "goal": np.array([[cmd.d_g, cmd.phi_g]], np.float32)}
        assert cmd.action is not None  # driving
        agree += int(policy.act(obs)[0]) == cmd.action
        actions.append(cmd.action)
        robot.step(cmd.v, cmd.w, nav.dt)
        t += nav.dt
    assert len(actions) > 50 and not robot.collided
    assert max(actions) >= nav.num_actions  # the shield's own actions ran too
    assert agree == len(actions)


def test_an_ensemble_member_of_another_layer_layout_is_refused(
    ln: dict[str, Path], tmp_path: Path
) -> None:
    """A member whose model.json drops layer_norm no longer fits its weights: the ensemble
    is refused with the member's file and a tensor named (not a silent plain network)."""
    import json
    import shutil

    ens = tmp_path / "ens"
    shutil.copytree(ln["ens"], ens)
    path = ens / "m1" / "model.json"
    doc = json.loads(path.read_text())
    del doc["network"]["layer_norm"]
    path.write_text(json.dumps(doc))
    with pytest.raises(DaacInputError, match=r"m1/model\.safetensors: tensor"):
        load_checkpoint(ens)


def test_the_ros_nodes_default_export_follows_the_default_setup(
    ln: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without a `navigator` parameter the ROS nodes export the default setup once into a
    cache folder; a default whose networks or constants change (a new ensemble shipped
    under the same setup name) is exported anew, not driven from the old cache."""
    import tempfile

    from daac.eval import setups
    from daac.ros.cache import default_navigator

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # the cache's home for this test
    first = default_navigator()
    assert default_navigator() == first  # cached: exported once
    old = Navigator.load(first, backend="numpy")
    new_setup = dataclasses.replace(
        setups.setup_named(setups.DEFAULT_SETUP), avoid_weights=str(ln["ens"])
    )
    monkeypatch.setitem(setups.SETUPS, setups.DEFAULT_SETUP, new_setup)
    second = default_navigator()
    nav = Navigator.load(second, backend="numpy")
    assert second != first and nav.avoid_members == K
    scan, goal = random_obs(200, seed=8)
    assert np.abs(nav.decide(scan, goal).v_o - old.decide(scan, goal).v_o).max() > 1e-2
    _assert_same(nav.decide(scan, goal), _composer(new_setup).decide(scan, goal))
    monkeypatch.setitem(
        setups.SETUPS, setups.DEFAULT_SETUP, dataclasses.replace(new_setup, c_t=new_setup.c_t + 1)
    )
    assert default_navigator() not in (first, second)  # new constants: a new export


def test_the_ros_nodes_default_export_follows_new_weights_in_the_same_folder(
    ln: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """New weights shipped under the same name and folder, the setup unchanged: the
    digest reads the networks' JSON files (their weights' SHA-256), so a new export."""
    import shutil
    import tempfile

    from daac.eval import setups
    from daac.ros.cache import default_navigator

    (tmp_path / "cache").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "cache"))
    weights = tmp_path / "avoid"
    shutil.copytree(ln["m0"], weights)
    setup = dataclasses.replace(
        setups.setup_named(setups.DEFAULT_SETUP), avoid_weights=str(weights)
    )
    monkeypatch.setitem(setups.SETUPS, setups.DEFAULT_SETUP, setup)
    first = default_navigator()
    old = Navigator.load(first, backend="numpy")
    shutil.rmtree(weights)
    shutil.copytree(ln["ens"], weights)  # the same folder, other weights
    second = default_navigator()
    home = tmp_path / "cache" / f"daac-{os.getuid()}"  # the cache's private folder
    assert second != first and len(list(home.iterdir())) == 2
    nav = Navigator.load(second, backend="numpy")
    assert nav.avoid_members == K
    scan, goal = random_obs(200, seed=9)
    assert np.abs(nav.decide(scan, goal).v_o - old.decide(scan, goal).v_o).max() > 1e-2
    _assert_same(nav.decide(scan, goal), _composer(setup).decide(scan, goal))


def test_the_ros_cache_digest_follows_the_export_code(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A change to the export code during development (daac's version unchanged) gives
    the default export a new cache folder."""
    import shutil

    from daac.ros import cache

    setup = setup_named("spin")
    before = cache.setup_digest(setup)
    for rel in cache.EXPORT_CODE:
        src, dst = cache.CODE_ROOT / rel, tmp_path / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        (shutil.copytree if src.is_dir() else shutil.copy)(src, dst)
    monkeypatch.setattr(cache, "CODE_ROOT", tmp_path)
    assert cache.setup_digest(setup) == before  # the same code: the same digest
    with (tmp_path / "eval" / "export.py").open("a") as fh:
        fh.write("\n# changed\n")
    changed = cache.setup_digest(setup)
    (tmp_path / "eval" / "export.py").write_bytes((cache.CODE_ROOT / "eval/export.py").read_bytes())
    with (tmp_path / "runtime" / "bundle.py").open("a") as fh:
        fh.write("\n# changed\n")
    assert len({before, changed, cache.setup_digest(setup)}) == 3
