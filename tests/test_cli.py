"""The ``daac`` command as a user types it (subprocesses)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _design import DESIGN_EPISODE, DESIGN_SUMMARY
from daac.eval.trace import load_trace

DAAC = [sys.executable, "-m", "daac.cli"]


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*DAAC, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def test_help_lists_every_command() -> None:
    out = run("--help")
    assert out.returncode == 0
    for cmd in ("demo", "train", "eval", "bench", "render", "plot", "sweep"):
        assert cmd in out.stdout


def test_eval_writes_the_design_json(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    res = run(
        "eval",
        "three-goals",
        "--policy",
        "dwa",
        "--episodes",
        "2",
        "--json",
        str(out),
        "--record",
        str(tmp_path / "rec"),
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(out.read_text())
    assert set(doc["summary"]) >= DESIGN_SUMMARY | {"mean_decision_ms"}  # issue 4 adds it
    assert doc["summary"]["episodes"] == 2
    ep = doc["episodes"][0]
    assert set(ep) >= DESIGN_EPISODE
    assert ep["outcome"] in ("success", "collision", "timeout")
    traces = sorted((tmp_path / "rec").glob("*.npz"))
    assert len(traces) == 2
    pic = run("render", str(traces[0]), "--out", str(tmp_path / "pics"), "--gif")
    assert pic.returncode == 0, pic.stderr
    assert any(p.suffix == ".gif" and p.stat().st_size > 0 for p in (tmp_path / "pics").iterdir())


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (("eval", "three-goal", "--policy", "dwa"), "did you mean 'three-goals'"),
        (("eval", "three-goals", "--policy", "daacc"), "did you mean 'daac'"),
        (("eval", "three-goals", "--policy", "daac", "--weights", "/nonexistent/w"), "goal"),
        (("eval", "open-corner", "--policy", "dwa", "--episodes", "-1"), "episodes"),
        (("render", "/nonexistent/trace.npz"), "trace.npz"),
        (("train", "goal", "--set", "learning_rat=1e-3"), "did you mean 'learning_rate'"),
        (("train", "goal", "--episodes", "5", "--run-dir", "/nonexistent/r"), "max_env_steps"),
        (("eval", "open-corner", "--policy", "daac", "--setup", "papr"), "did you mean 'paper'"),
        (("eval", "open-corner", "--policy", "qd", "--avoid-weights", "avoid-sek"), "avoid-seek"),
        (("bench", "--policies", "dwa-paper", "--suites", "open-corner"), "NAME-SETUP"),
        (("bench", "--policies", "daac-papr", "--suites", "open-corner"), "--policies daac-papr"),
    ],
)
def test_bad_input_is_one_clear_line_and_exit_2(args: tuple[str, ...], needle: str) -> None:
    res = run(*args)
    assert res.returncode == 2
    assert needle in res.stderr
    assert "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_eval_on_avoid_training_runs_the_avoidance_task(tmp_path: Path) -> None:
    out = tmp_path / "a.json"
    res = run(
        "eval", "avoid-training", "--policy", "avoid", "--setup", "seek", "--episodes", "4",
        "--json", str(out),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(out.read_text())
    assert doc["summary"]["episodes"] == 4
    for ep in doc["episodes"]:
        assert ep["outcome"] in ("success", "collision")  # survived 500 steps, or crashed
        assert ep["steps"] == 500 or ep["outcome"] == "collision"


def test_bad_scenario_file_names_file_and_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: x\nworld: {obstacels: []}\nepisodes: [{start: [0, 0, 0], goals: [[1, 1]]}]\n"
    )
    res = run("eval", str(bad), "--policy", "dwa")
    assert res.returncode == 2
    assert "bad.yaml" in res.stderr and "obstacles" in res.stderr


def test_train_then_plot_a_tiny_goal_run(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    res = run(
        "train",
        "goal",
        "--preset",
        "fast_goal",
        "--episodes",
        "20",
        "--set",
        "learning_starts=100",
        "--quiet",
        "--run-dir",
        str(run_dir),
    )
    assert res.returncode == 0, res.stderr
    assert (run_dir / "model" / "model.safetensors").is_file()
    assert (run_dir / "model" / "model.json").is_file()
    assert (run_dir / "curve.png").stat().st_size > 0
    cfg = json.loads((run_dir / "config.json").read_text())
    assert cfg["config"]["total_episodes"] == 20
    assert cfg["config"]["learning_starts"] == 100
    assert {"torch", "numpy", "gymnasium"} <= set(cfg["versions"])


def test_demo_writes_its_pictures(tmp_path: Path) -> None:
    res = run("demo", "--out", str(tmp_path / "demo"), "--no-gif")
    assert res.returncode == 0, res.stderr
    assert "three-goals" in res.stdout and "open-corner" in res.stdout
    # every DAAC run is shown again behind the shield, with its clearance beside DAAC's
    rows = [ln for ln in res.stdout.splitlines() if " min clearance " in ln]
    # ... and behind the shield with recovery actions (stop, turn in place)
    rec = "daac+shield-spin-stop"
    assert [ln.split()[:2] for ln in rows[:7]] == [
        ["three-goals", "daac"], ["three-goals", "daac+shield"], ["three-goals", rec],
        ["open-corner", "daac"], ["open-corner", "daac+shield"], ["open-corner", rec],
        ["open-corner", "qd"],
    ]  # fmt: skip
    assert [ln.split()[0] for ln in rows[7:11]] == ["daac", "daac+shield", rec, "qd"]  # 10 seeds
    assert "What --shield changed here: three-goals" in res.stdout
    assert f"{rec}: the same shield, which may also stop and turn in place" in res.stdout
    for name in ("daac+shield", rec):
        assert (tmp_path / "demo" / "traces" / f"three-goals__{name}.npz").is_file()
    for name in (
        "three-goals-trajectory.png",
        "three-goals-lambda-timeline.png",
        "open-corner-daac-vs-qd.png",
    ):
        assert (tmp_path / "demo" / name).stat().st_size > 0


def test_eval_setup_and_overrides_reach_the_policy(tmp_path: Path) -> None:
    """--setup paper and a --c-t override change DAAC's decisions (seen in the lambdas)."""
    lams = {}
    for name, extra in (("seek", ()), ("paper", ()), ("paper-ct", ("--c-t", "-5"))):
        rec = tmp_path / name
        setup = name.split("-")[0]
        res = run(
            "eval", "open-corner", "--policy", "daac", "--episodes", "1",
            "--setup", setup, *extra, "--record", str(rec),
        )  # fmt: skip
        assert res.returncode == 0, res.stderr
        lams[name] = np.asarray(load_trace(next(rec.glob("*.npz"))).trace.policy_data["lam"])
    assert not np.array_equal(lams["seek"][:5], lams["paper"][:5])
    # c_T = -5 instead of 1 divides lambda by e^24 wherever D_g does not zero it
    assert lams["paper"][0] > 0
    np.testing.assert_allclose(lams["paper-ct"][:1], lams["paper"][:1] * np.exp(-24.0), rtol=1e-6)


def test_cli_default_setup_is_the_factory_default() -> None:
    """The parser's --setup default, and the help that names it, are the factory's."""
    from daac.cli import _setup_from_args, build_parser
    from daac.eval.factory import DEFAULT_SETUP, SETUPS

    args = build_parser().parse_args(["eval", "three-goals", "--policy", "daac"])
    assert args.setup == DEFAULT_SETUP
    assert _setup_from_args(args) == SETUPS[DEFAULT_SETUP]  # no override laid over it
    res = run("eval", "--help")
    assert f"{DEFAULT_SETUP} (default)" in " ".join(res.stdout.split())  # argparse wraps lines


@pytest.mark.parametrize("cmd", ["eval", "bench", "demo", "export"])
def test_weights_help_names_every_shipped_avoid_network(cmd: str) -> None:
    """--avoid-weights' help is read from the shipped weights, so a new one is never left out."""
    from daac.agents.pretrained import SHIPPED

    res = run(cmd, "--help")
    assert res.returncode == 0, res.stderr
    # argparse wraps the help over lines, breaking after a hyphen too ("avoid-\n margin")
    text = " ".join(re.sub(r"-\n\s+", "-", res.stdout).split())
    for name, kind in SHIPPED.items():
        listed = re.search(rf"(?<![\w-]){re.escape(name)}(?![\w-])", text) is not None
        assert listed or kind != "avoid", f"{cmd} --help omits {name}"
