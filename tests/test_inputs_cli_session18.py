"""Review 18's bad CLI inputs: each one line ``daac: error: ...`` (exit 2), before any work.

A file where a folder is expected (--run-dir, render's and sweep's --out), seeds out of
range in configs and sweep specs, a replay larger than the machine, a run stopped before
its first checkpoint, and options that do nothing for the chosen policy.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from daac.errors import DaacInputError
from test_inputs_cli import in_process, one_line_error

SEED_RANGE = "(expected a seed in 0..9223372036854775807)"


@pytest.fixture
def afile(tmp_path: Path) -> Path:
    """A plain file where a folder is expected."""
    f = tmp_path / "afile.txt"
    f.write_text("x\n")
    return f


@pytest.fixture
def no_ray(monkeypatch: pytest.MonkeyPatch) -> None:
    """``import ray`` fails: a check that is not reached before Ray would not start it."""
    monkeypatch.setitem(sys.modules, "ray", None)


# -- item 2: a file where a folder is expected -------------------------------------------


@pytest.mark.parametrize("sub", [False, True])
def test_train_run_dir_onto_a_file(
    capsys: pytest.CaptureFixture[str], afile: Path, sub: bool
) -> None:
    run_dir = afile / "sub" if sub else afile
    args = ("train", "goal", "--preset", "fast_goal", "--run-dir", str(run_dir), "--episodes", "1")
    line = one_line_error(in_process(capsys, *args, "--quiet", "--no-plot"), str(run_dir))
    assert ("a parent is a file" if sub else "is a file, not an --run-dir folder") in line
    assert afile.read_text() == "x\n"


def test_train_run_dir_onto_a_file_with_resume(
    capsys: pytest.CaptureFixture[str], afile: Path
) -> None:
    """Not 'nothing to resume' under a file: the file is the problem."""
    res = in_process(capsys, "train", "goal", "--run-dir", str(afile), "--resume")
    one_line_error(res, f"{afile}: is a file, not an --run-dir folder (expected a folder)")


@pytest.mark.parametrize("sub", [False, True])
def test_render_out_onto_a_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, afile: Path, sub: bool
) -> None:
    out = afile / "sub" if sub else afile
    res = in_process(capsys, "render", str(tmp_path / "none.npz"), "--out", str(out))
    line = one_line_error(res, str(out))  # before the traces are read
    assert ("a parent is a file" if sub else "is a file, not an --out folder") in line


def test_sweep_out_onto_a_file_is_refused_before_the_spec_and_ray(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, afile: Path, no_ray: None
) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text("skill: goal\npreset: fast_goal\nseeds: [0]\n")
    for out in (afile, afile / "sub"):
        one_line_error(in_process(capsys, "sweep", str(spec), "--out", str(out)), str(out))


@pytest.mark.parametrize("sub", [False, True])
def test_run_sweep_out_onto_a_file_before_ray(afile: Path, no_ray: None, sub: bool) -> None:
    """The function the CLI calls refuses it too, before ``import ray`` (blocked here)."""
    from daac.sweep.ray_runner import run_sweep
    from daac.sweep.spec import SweepSpec

    spec = SweepSpec(skill="goal", preset="fast_goal", seeds=(0,))
    with pytest.raises(DaacInputError, match="a parent is a file" if sub else "is a file"):
        run_sweep(spec, afile / "sub" if sub else afile)
    assert afile.read_text() == "x\n"


# -- item 3: seeds out of range in configs and sweep specs -------------------------------


# a budget of a few steps: were the seed not refused, the run would stop at once
BUDGET = {"fast_goal": ("--episodes", "1"), "pqn_goal": ("--set", "max_env_steps=1")}


@pytest.mark.parametrize("preset", ["fast_goal", "pqn_goal"])
@pytest.mark.parametrize("seed", ["-5", str(2**63)])
def test_train_set_seed_out_of_range(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str, seed: str
) -> None:
    run_dir = tmp_path / "runs" / "p5"
    args = ("train", "goal", "--preset", preset, "--set", f"seed={seed}", "--run-dir", str(run_dir))
    res = in_process(capsys, *args, *BUDGET[preset], "--quiet", "--no-plot")
    one_line_error(res, f"seed: {seed} is out of range {SEED_RANGE}")
    assert not (tmp_path / "runs").exists()  # refused at load: no run folder is left behind


@pytest.mark.parametrize("preset", ["fast_goal", "pqn_goal"])
def test_train_config_file_seed_out_of_range(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, preset: str
) -> None:
    cfg = tmp_path / "seed.yaml"
    cfg.write_text("seed: -5\n")
    run_dir = tmp_path / "run"
    args = ("train", "goal", "--preset", preset, "--config", str(cfg), "--run-dir", str(run_dir))
    res = in_process(capsys, *args, *BUDGET[preset], "--quiet", "--no-plot")
    one_line_error(res, f"{cfg}: seed: -5 is out of range {SEED_RANGE}")
    assert not run_dir.exists()


def test_config_seed_range_is_the_cli_one() -> None:
    """The largest seed the CLI takes is accepted by both trainers' configs."""
    from daac.agents.config import config_from_dict
    from daac.agents.pqn_config import pqn_config_from_dict

    for load in (config_from_dict, pqn_config_from_dict):
        assert load({"seed": 2**63 - 1}).seed == 2**63 - 1
        with pytest.raises(DaacInputError, match=r"^c.yaml: seed: -1 is out of range"):
            load({"seed": -1}, file="c.yaml")


@pytest.mark.parametrize(
    ("doc", "field", "value"),
    [
        ({"seeds": [0, -1]}, "seeds[1]", "-1"),
        ({"seeds": [2**63]}, "seeds[0]", str(2**63)),
        ({"eval": {"scenario": "goal-training", "episodes": 5, "seed": -3}}, "eval.seed", "-3"),
    ],
)
def test_sweep_spec_seed_out_of_range(
    tmp_path: Path, no_ray: None, doc: dict, field: str, value: str
) -> None:
    from daac.sweep.spec import load_spec

    spec = tmp_path / "s.yaml"
    spec.write_text(repr({"skill": "goal", "preset": "fast_goal", **doc}).replace("'", '"'))
    with pytest.raises(DaacInputError) as err:
        load_spec(spec)
    assert str(err.value) == f"{spec}: {field}: {value} is out of range {SEED_RANGE}"


# -- item 4: a replay larger than the machine; more torch threads than CPUs ---------------


def test_replay_bytes_and_the_limit_in_gb(tmp_path: Path) -> None:
    from daac.agents.replay import check_replay_fits, memory_total, replay_bytes

    assert replay_bytes(10, (2,)) == 10 * (2 * 4 * 2 + 20)  # obs, next_obs; a, r, d, discount
    assert replay_bytes(1, {"scan": (108,), "q": (5,)}) == 2 * 4 * 113 + 20
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:        2000000 kB\nMemFree:  1 kB\n")
    assert memory_total(meminfo) == 2_048_000_000
    check_replay_fits(10_000, (108,), total=2_048_000_000)  # 8.8 MB: fits
    with pytest.raises(DaacInputError) as err:
        check_replay_fits(10**9, (108,), total=2_048_000_000)
    assert str(err.value) == (
        "buffer_size: 1000000000 rows of (108,) observations need 884.0 GB of replay memory,"
        " more than this machine's 2.0 GB (expected <= 2316742 rows on this machine); the"
        " replay is preallocated, all of it at the start"
    )


def test_a_replay_larger_than_any_machine_is_refused_before_numpy_allocates() -> None:
    from daac.agents.replay import ReplayBuffer

    with pytest.raises(DaacInputError, match=r"^buffer_size: 100000000000000 rows .* GB"):
        ReplayBuffer(10**14, (2,))


def test_train_with_a_huge_buffer_is_one_error_and_leaves_no_folder(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    cfg = tmp_path / "bufhuge.yaml"
    cfg.write_text("buffer_size: 100000000000000\n")
    run_dir = tmp_path / "runs" / "x"
    args = ("train", "goal", "--preset", "fast_goal", "--config", str(cfg), "--run-dir")
    res = in_process(capsys, *args, str(run_dir), "--episodes", "1", "--quiet", "--no-plot")
    one_line_error(
        res, "bufhuge.yaml: buffer_size: 100000000000000 rows", "GB of replay", "machine's"
    )
    assert not (tmp_path / "runs").exists()


def test_sweep_check_refuses_a_replay_larger_than_the_machine(no_ray: None) -> None:
    from daac.sweep.spec import parse_spec

    doc = {"skill": "goal", "preset": "fast_goal", "set": {"buffer_size": 10**14}}
    with pytest.raises(DaacInputError, match=r"^s.yaml: set.buffer_size: .* GB of replay memory"):
        parse_spec(doc, "s.yaml")


def test_more_torch_threads_than_cpus_is_refused_at_load(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    import os

    cpus = os.cpu_count() or 1
    run_dir = tmp_path / "run"
    for preset, budget in BUDGET.items():
        args = ("train", "goal", "--preset", preset, "--set", f"torch_threads={cpus + 1}")
        res = in_process(capsys, *args, *budget, "--run-dir", str(run_dir), "--quiet", "--no-plot")
        one_line_error(res, f"torch_threads: {cpus + 1} is more than this machine's {cpus} CPUs")
        assert not run_dir.exists()


# -- item 6: a run stopped before its first checkpoint ------------------------------------


def _killed_run(run_dir: Path) -> Path:
    """What a run killed before its first training checkpoint leaves: logs, no state/."""
    (run_dir / "tb").mkdir(parents=True)
    (run_dir / "config.json").write_text("{}")
    (run_dir / "episodes.csv").write_text("episode,return\n0,1.0\n")
    (run_dir / "updates.csv").write_text("update,loss\n")
    return run_dir


@pytest.mark.parametrize("resume", [False, True])
def test_a_run_without_a_checkpoint_gets_one_way_out(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, resume: bool
) -> None:
    """--resume and a fresh start used to send the user to each other."""
    run_dir = _killed_run(tmp_path / "thr")
    args = ("train", "goal", "--preset", "fast_goal", "--run-dir", str(run_dir), "--episodes", "1")
    res = in_process(capsys, *args, *(("--resume",) if resume else ()), "--quiet", "--no-plot")
    line = one_line_error(res)
    assert line == (
        f"daac: error: {run_dir}: holds a run with no training checkpoint (stopped before its"
        " first one): nothing to resume; delete it or choose a new --run-dir"
    )
    assert sorted(p.name for p in run_dir.iterdir()) == [
        "config.json", "episodes.csv", "tb", "updates.csv"
    ]  # fmt: skip


def test_resume_and_continue_advice_keep_the_preset(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    run_dir = tmp_path / "run"
    (run_dir / "state").mkdir(parents=True)
    (run_dir / "state" / "state.json").write_text("{}")
    args = ("train", "goal", "--preset", "fast_goal", "--run-dir", str(run_dir))
    one_line_error(
        in_process(capsys, *args),
        f"continue it with `daac train goal --preset fast_goal --run-dir {run_dir} --resume`",
    )
    empty = tmp_path / "empty"
    res = in_process(
        capsys, "train", "goal", "--preset", "fast_goal", "--run-dir", str(empty), "--resume"
    )
    one_line_error(
        res, f"start the run with `daac train goal --preset fast_goal --run-dir {empty}`"
    )


# -- item 7: options that do nothing for the chosen policy --------------------------------

EVAL = ("eval", "three-goals", "--episodes", "1")
COMPOSED = "daac | qd | goal | avoid | fixed"


@pytest.mark.parametrize(
    ("args", "head", "rest"),
    [
        (("--policy", "daac", "--lam", "0.5"), "--lam: --lam with --policy daac", "fixed"),
        (("--policy", "goal", "--lam", "1"), "--lam: --lam with --policy goal", "fixed"),
        (("--policy", "dwa", "--d-l", "2"), "--d-l: --d-l with --policy dwa", COMPOSED),
        (("--policy", "dwa", "--setup", "paper"), "--setup: --setup with --policy dwa", COMPOSED),
        (("--policy", "dwa", "--goal-weights", "goal"), "--goal-weights with --policy", COMPOSED),
        (("--policy", "dwa", "--avoid-weights", "adir"), "--avoid-weights with --policy", COMPOSED),
        (("--policy", "e2e", "--setup", "seek"), "--setup: --setup with --policy e2e", COMPOSED),
        (("--policy", "e2e", "--setup", "partner-berths"), "--setup with --policy e2e", "Goal or"),
        (("--policy", "e2e", "--avoid-weights", "avoid"), "--avoid-weights with", COMPOSED),
        (("--policy", "goal", "--avoid-weights", "adir"), "--avoid-weights with --policy goal",
         "--policy goal runs no Avoidance network"),
        (("--policy", "avoid", "--goal-weights", "goal"), "--goal-weights with --policy avoid",
         "--policy avoid runs no Goal network"),
        (("--policy", "fixed", "--lam", "0", "--avoid-weights", "adir"),
         "--avoid-weights with --policy fixed --lam 0", "runs no Avoidance network"),
        (("--policy", "goal", "--d-l", "2"), "--d-l: --d-l with --policy goal",
         "--policy goal runs no Avoidance network"),  # d_l clips the Avoidance scan only
    ],
)  # fmt: skip
def test_eval_refuses_options_the_policy_does_not_use(
    capsys: pytest.CaptureFixture[str], args: tuple[str, ...], head: str, rest: str
) -> None:
    one_line_error(in_process(capsys, *EVAL, *args), head, rest)


def test_eval_options_the_policy_uses_still_run(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """--lam for fixed, --setup for goal, --d-l for avoid, the default --setup left out for
    dwa."""
    import json

    from daac.cli import build_parser

    assert build_parser().parse_args([*EVAL, "--policy", "fixed"]).lam is None
    out = tmp_path / "r.json"
    for args in (
        ("--policy", "fixed", "--lam", "0.5", "--goal-weights", "goal"),
        ("--policy", "fixed"),  # lambda 1.0 when --lam is not given, as before
        ("--policy", "goal", "--setup", "seek"),
        ("--policy", "avoid", "--d-l", "2"),
        ("--policy", "dwa"),
    ):
        res = in_process(capsys, *EVAL, *args, "--json", str(out))
        assert res.returncode == 0, (args, res.stderr)
    fixed = in_process(capsys, *EVAL, "--policy", "fixed", "--json", str(out))
    assert fixed.returncode == 0 and "fixed1 on three-goals" in fixed.stdout
    assert json.loads(out.read_text())["summary"]["episodes"] == 1


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (("--rule", "fixed", "--lam", "-3"), ("--lam", "-3 is out of range (expected >= 0)")),
        (("--rule", "daac", "--lam", "0.5"), ("--lam: --lam with --rule daac", "--rule fixed")),
        (("--lam", "0.5"), ("--lam with --rule daac",)),  # the default rule
        (("--rule", "fixd", "--lam", "0.5"), ("--rule", "did you mean 'fixed'")),
    ],
)
def test_export_lam_is_eval_s_range_and_for_the_fixed_rule_only(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, args: tuple[str, ...], needles: tuple
) -> None:
    out = tmp_path / "nav"
    one_line_error(in_process(capsys, "export", "--out", str(out), *args), *needles)
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (("--rule", "goal", "--avoid-weights", "avoid-seek"),
         ("--avoid-weights with --rule goal", "--rule goal runs no Avoidance network")),
        (("--rule", "fixed", "--lam", "0", "--avoid-weights", "avoid-seek"),
         ("--avoid-weights with --rule fixed --lam 0",)),
        (("--rule", "avoid", "--goal-weights", "goal"), ("--goal-weights with --rule avoid",)),
        # the user's Goal network of another action set is the one named, not the setup's
        (("--goal-weights", "goal-spin"),
         ("--goal-weights: goal-spin drives 8 actions", "avoid-partner-crops another table")),
    ],
)  # fmt: skip
def test_export_refuses_weights_its_rule_does_not_run_as_eval_does(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, args: tuple[str, ...], needles: tuple
) -> None:
    """Session 19: export took them (rc 0), and blamed the setup's avoid model.json when the
    user's --goal-weights had another action table."""
    out = tmp_path / "nav"
    one_line_error(in_process(capsys, "export", "--out", str(out), *args), *needles)
    assert not out.exists()


def test_eval_and_export_lam_are_one_range(capsys: pytest.CaptureFixture[str]) -> None:
    """Both take a finite weight >= 0 (argtypes.LAM, as FixedLambda and a navigator.json's
    rule.lam) and default to None (not given: lambda 1.0)."""
    from daac.cli import build_parser

    parser = build_parser()
    commands = (("eval", "open-corner", "--policy", "fixed"), ("export", "--out", "x"))
    for cmd in commands:
        assert parser.parse_args(cmd).lam is None
        assert parser.parse_args([*cmd, "--lam", "1"]).lam == 1.0
        assert parser.parse_args([*cmd, "--lam", "12.5"]).lam == 12.5  # eq. (14) has no bound
    errors = [one_line_error(in_process(capsys, *cmd, "--lam", "-0.5")) for cmd in commands]
    errors += [one_line_error(in_process(capsys, *cmd, "--lam", "inf")) for cmd in commands]
    assert [e.split(" (see ")[0] for e in errors] == [
        "daac: error: --lam: -0.5 is out of range (expected >= 0)"
    ] * 2 + ["daac: error: --lam: inf is not a finite number"] * 2


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One recorded DAAC episode (a trace holding lam, v_o, q_g, ...)."""
    from daac.cli import main

    rec = tmp_path_factory.mktemp("rec")
    assert (
        main(["eval", "open-corner", "--policy", "daac", "--episodes", "1", "--record", str(rec)])
        == 0
    )
    return next(rec.glob("*.npz"))


def test_render_color_names_an_array_of_the_trace(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, trace: Path
) -> None:
    out = tmp_path / "rout"
    res = in_process(capsys, "render", str(trace), "--out", str(out), "--color", "lamm")
    line = one_line_error(res, f"{trace}: --color: the trace has no array 'lamm'")
    assert "(expected one of lam," in line and ", none)" in line
    assert line.endswith("did you mean 'lam'?")
    assert not out.exists()  # refused before the output folder is made
    other = tmp_path / "other.npz"  # two traces: their names must differ
    other.write_bytes(trace.read_bytes())
    res = in_process(capsys, "render", str(trace), str(other), "--out", str(out), "--color", "qq")
    one_line_error(res, "--color: no trace has an array 'qq'")
    for color in ("v_o", "none", None):
        extra = ("--color", color) if color else ()
        res = in_process(capsys, "render", str(trace), "--out", str(out), "--no-timeline", *extra)
        assert res.returncode == 0, res.stderr
