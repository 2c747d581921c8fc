"""The CLI inputs of issue 11, typed as a user types them: one line `daac: error: ...`, exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from daac.eval.setups import SETUPS

DAAC = [sys.executable, "-m", "daac.cli"]


def run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*DAAC, *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def in_process(capsys: pytest.CaptureFixture[str], *args: str) -> subprocess.CompletedProcess[str]:
    """``daac ARGS`` run by :func:`daac.cli.main` in this process (fast: no interpreter start)."""
    from daac.cli import main

    try:
        rc = main(list(args))
    except SystemExit as e:  # argparse
        rc = int(e.code or 0)
    out = capsys.readouterr()
    return subprocess.CompletedProcess(list(args), rc, out.out, out.err)


def one_line_error(res: subprocess.CompletedProcess[str], *needles: str) -> str:
    """The one ``daac: error:`` line of a refused command (exit 2), holding every needle."""
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("daac: error: "), res.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


EVAL = ("eval", "open-corner", "--episodes", "1")


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        ((*EVAL, "--policy", "goal", "--seed", "-1"), ("--seed", "-1")),
        ((*EVAL, "--policy", "goal", "--noise", "-1"), ("--noise",)),
        ((*EVAL, "--policy", "goal", "--noise", "nan"), ("--noise", "finite")),
        ((*EVAL, "--policy", "fixed", "--lam", "nan"), ("--lam", "finite")),
        ((*EVAL, "--policy", "daac", "--k-d", "nan"), ("--k-d", "finite")),
        ((*EVAL, "--policy", "daac", "--d-g", "-1"), ("--d-g",)),
        (("eval", "open-corner", "--policy", "goal", "--episodes", "0"), ("--episodes",)),
        ((*EVAL, "--policy", "daac", "--avoid-weights", "goal"), ("--avoid-weights", "goal")),
        ((*EVAL, "--policy", "no.such.module:make"), ("--policy", "no.such.module")),
        (("render", "x.npz", "--fps", "0"), ("--fps",)),
        (("plot", "curves", "run", "--window", "0"), ("--window",)),
        (("train", "goal", "--set", "learning_rate=[1"), ("--set learning_rate", "invalid YAML")),
        (("train", "goal", "--set", "seek_extent=.inf"), ("seek_extent", "finite")),
        (("train", "goal", "--set", "network={kind: goal, value: [-3]}"), ("network.value[0]",)),
        (("train", "goal", "--set", "network={kind: avoid}"), ("network.kind", "goal")),
    ],
)
def test_quoted_bad_inputs(
    capsys: pytest.CaptureFixture[str], args: tuple[str, ...], needles: tuple[str, ...]
) -> None:
    one_line_error(in_process(capsys, *args), *needles)


def test_train_config_file_with_a_yaml_error(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("learning_rate: [1\n")
    one_line_error(in_process(capsys, "train", "goal", "--config", str(bad)), "bad.yaml", "line")


def test_train_config_file_with_a_network_the_env_cannot_feed(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A goal config with kind avoid used to train a conv net over (d_g, phi_g)."""
    bad = tmp_path / "net.yaml"
    bad.write_text("network: {kind: avoid}\n")
    for preset in ("pqn_goal", "fast_goal"):
        res = in_process(capsys, "train", "goal", "--preset", preset, "--config", str(bad))
        one_line_error(res, "net.yaml: network.kind: invalid value 'avoid'", "'goal' | 'mlp'")
    bad.write_text("network: {kind: goal}\n")
    res = in_process(capsys, "train", "e2e", "--config", str(bad))
    one_line_error(res, "net.yaml: network.kind", "'nav' for daac/Navigation-v0")


def test_render_refuses_files_that_are_not_traces(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    (tmp_path / "garbage.npz").write_bytes(b"garbage")
    (tmp_path / "s.yaml").write_text("name: x\n")
    for name in ("other.npz", "garbage.npz", "s.yaml"):
        one_line_error(in_process(capsys, "render", str(tmp_path / name)), name, "trace")


def test_plot_curves_on_garbage_writes_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "episodes.csv").write_text("garbage\n")
    one_line_error(in_process(capsys, "plot", "curves", str(tmp_path)), "episodes.csv")
    (tmp_path / "episodes.csv").write_text("episode,return\n")
    one_line_error(in_process(capsys, "plot", "curves", str(tmp_path)), "no episodes")
    assert not (tmp_path / "curve.png").exists()


def test_resume_with_a_corrupt_state(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    (run_dir / "state").mkdir(parents=True)
    (run_dir / "config.json").write_text("{not json")
    (run_dir / "state" / "state.json").write_text("{not json")
    res = in_process(capsys, "train", "goal", "--run-dir", str(run_dir), "--resume")
    one_line_error(res, "config.json", "JSON")


def test_existing_run_hint_names_the_cli_flag(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    (tmp_path / "episodes.csv").write_text("episode,return\n")
    (tmp_path / "state").mkdir()
    (tmp_path / "state" / "state.json").write_text("{}")  # without it: nothing to resume
    res = in_process(capsys, "train", "goal", "--run-dir", str(tmp_path))
    one_line_error(res, "--resume")
    assert "resume=True" not in res.stderr


@pytest.mark.parametrize(
    ("policy", "flag", "skill"),
    [("goal", "--avoid-weights", "Avoidance"), ("avoid", "--goal-weights", "Goal")],
)
def test_one_skill_policy_refuses_the_other_weights(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, policy: str, flag: str, skill: str
) -> None:
    """They would be ignored (the policy loads no such network): one error, not a note."""
    out = tmp_path / "r.json"
    args = ("--policy", policy, "--setup", "seek", flag, "/no/such/net", "--json", str(out))
    res = in_process(capsys, *EVAL, *args)
    one_line_error(res, f"{flag} with --policy {policy}", f"runs no {skill} network")
    assert not out.exists()


def test_eval_policy_module_callable(tmp_path: Path) -> None:
    (tmp_path / "mine.py").write_text(
        "import numpy as np\n"
        "class Straight:\n"
        "    name = 'straight'\n"
        "    def __init__(self):\n"
        "        self.last = {}\n"
        "    def reset(self, num):\n"
        "        pass\n"
        "    def act(self, obs):\n"
        "        return np.zeros(len(obs['goal']), dtype=np.int64)\n"
    )
    out = tmp_path / "r.json"
    res = run(*EVAL, "--policy", "mine:Straight", "--json", str(out), cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads(out.read_text())
    assert doc["episodes"][0]["policy"] == "straight"
    res = run(*EVAL, "--policy", f"{tmp_path / 'mine.py'}:Straight")
    assert res.returncode == 0, res.stderr


def test_eval_json_carries_provenance(tmp_path: Path) -> None:
    out = tmp_path / "r.json"
    res = run(*EVAL, "--policy", "daac", "--setup", "seek", "--json", str(out), "--seed", "3")
    assert res.returncode == 0, res.stderr
    prov = json.loads(out.read_text())["provenance"]
    assert prov["seed"] == 3 and prov["noise_std"] == 0.01 and prov["daac_version"]
    daac = prov["policies"]["daac"]
    assert set(daac["params"]) == {"k_d", "c_t", "d_close", "d_l"}
    assert daac["weights"]["goal"].startswith("goal sha256:")
    assert len(daac["weights"]["avoid"].split("sha256:")[1]) == 64
    assert "success_rate       100%" in res.stdout or "%" in res.stdout


def test_help_lists_real_choices_and_defaults(capsys: pytest.CaptureFixture[str]) -> None:
    bench = in_process(capsys, "bench", "--help").stdout
    assert "cluttered-dense" in bench and "(default: 64)" in bench
    train = in_process(capsys, "train", "--help").stdout
    assert "fast_avoid_seek" in train and "..." not in train


@pytest.mark.parametrize("setup", ["seek", "ensemble"])  # one network; the default's three
def test_a_daac_warning_is_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, setup: str
) -> None:
    """The 360 deg / 30 m lidar warning, as a CLI user sees it (not Python's file:line form),
    once, for one Avoidance network or an ensemble of them."""
    from daac.sim.builtin import SCENARIO_DIR

    text = (SCENARIO_DIR / "open-corner.yaml").read_text()
    wide = tmp_path / "wide.yaml"
    wide.write_text(text + "lidar: {fov_deg: 360, range: [0.06, 30]}\n")
    args = ("--policy", "daac", "--setup", setup, "--episodes", "1")
    res = in_process(capsys, "eval", str(wide), *args)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    avoid = SETUPS[setup].avoid_weights
    assert lines == [
        f"daac: warning: the {avoid} network will see a 360 deg field of view (trained: 270);"
        " its decisions may be poor"
    ], res.stderr


def test_export_help_shows_defaults_and_lam_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    res = in_process(capsys, "export", "--help")
    assert (
        res.returncode == 0
        and "--lam LAM             lambda >= 0 of --rule fixed (default: 1.0)" in res.stdout
    )
    one_line_error(in_process(capsys, "export", "--out", "x", "--lam", "nan"), "--lam", "finite")


def test_shield_actions_rows_and_refusals(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """``bench --shield --shield-actions spin-stop`` adds ROW+shield-spin-stop rows (never a
    second shield on a shielded row); ``--shield-actions`` without ``--shield`` is refused.
    The rows of the seek setup: one Avoidance network, not the default's three."""
    out = tmp_path / "b"
    res = in_process(
        capsys, "bench", "--policies", "daac-seek", "qd-seek+shield", "--suites", "open-corner",
        "--shield", "--shield-actions", "spin-stop", "--out", str(out), "--quiet",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    rows = json.loads((out / "results.json").read_text())["table"]
    assert list(rows) == ["daac-seek", "qd-seek+shield", "daac-seek+shield-spin-stop"]
    bench = ("bench", "--policies", "daac", "--out", str(tmp_path / "c"))
    for cmd in (bench, ("eval", "open-corner", "--policy", "daac")):
        res = in_process(capsys, *cmd, "--shield-actions", "spin-stop")
        one_line_error(res, "--shield-actions", "--shield")
    shield = ("--shield", "--shield-actions", "spin-stp")
    res = in_process(capsys, *EVAL, "--policy", "daac", "--setup", "seek", *shield)
    one_line_error(res, "--shield-actions", "spin-stop")  # the nearest set named


@pytest.mark.parametrize(
    ("args", "hint"),
    [
        (("evl",), "did you mean 'eval'?"),
        (("eval", "three-goals", "--planner", "astr"), "did you mean 'astar'?"),
        (("ensemble", "--out", "x", "--kind", "gaol", "a", "b"), "did you mean 'goal'?"),
        (("plot", "curves", "r", "--x", "wall_tim"), "did you mean 'wall_time'?"),
    ],
)
def test_a_typo_of_a_choice_gets_the_nearest_one(
    capsys: pytest.CaptureFixture[str], args: tuple[str, ...], hint: str
) -> None:
    """argparse's own choices said only 'invalid choice' (session 19's review)."""
    line = one_line_error(in_process(capsys, *args), "invalid choice")
    assert hint in line, line
    far = one_line_error(in_process(capsys, "eval", "three-goals", "--planner", "zzzz"))
    assert "did you mean" not in far, far
