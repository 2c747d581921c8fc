"""`daac sweep` on a real local Ray instance: two trials, records and table, kill and resume.

Ray is started by the sweep itself and must be gone when it ends; the test collects the
pids of every process below the sweep while it runs and checks them after (killing any
survivor by pid). The spec checks run without Ray.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from daac.errors import DaacInputError
from daac.sweep.procs import alive, descendants, stop_pids
from daac.sweep.report import markdown
from daac.sweep.spec import load_spec, parse_spec

SPEC = """\
skill: goal
preset: fast_goal
seeds: [0, 1]
max_concurrent: 1
set:
  total_episodes: 240  # long enough that the kill lands while trial 2 trains, on a fast machine too
  max_episode_steps: 30
  learning_starts: 128
  checkpoint_every_updates: 5
eval: {scenario: goal-training, episodes: 4, seed: 3}
"""


def test_spec_errors_name_the_key(tmp_path: Path) -> None:
    f = tmp_path / "s.yaml"
    with pytest.raises(DaacInputError, match=r"s\.yaml: sedes: unknown key.*did you mean 'seeds'"):
        f.write_text("skill: goal\nsedes: [0]\n")
        load_spec(f)
    with pytest.raises(DaacInputError, match=r"grid\.lrr: unknown config key.*'lr'"):
        parse_spec({"skill": "goal", "grid": {"lrr": [1e-3]}}, "s.yaml")
    with pytest.raises(DaacInputError, match=r"eval\.episdes.*did you mean 'episodes'"):
        parse_spec({"skill": "goal", "eval": {"scenario": "goal-training", "episdes": 3}})
    with pytest.raises(DaacInputError, match=r"^s\.yaml: grid\.lr\[1\]: invalid value -1\.0 "):
        parse_spec({"skill": "goal", "grid": {"lr": [1e-3, -1.0]}}, "s.yaml")
    with pytest.raises(DaacInputError, match=r"preset: .*trains daac/ObstacleAvoidance"):
        parse_spec({"skill": "goal", "preset": "fast_avoid"})
    with pytest.raises(DaacInputError, match=r"skill: invalid skill 'gaol'.*'goal'"):
        parse_spec({"skill": "gaol"})
    with pytest.raises(DaacInputError, match=r"reuse_workers: invalid value 'yes please'"):
        parse_spec({"skill": "goal", "reuse_workers": "yes please"})
    assert parse_spec({"skill": "goal"}).reuse_workers is True
    assert parse_spec({"skill": "goal", "reuse_workers": False}).reuse_workers is False


def test_the_spec_file_is_read_as_a_config_file_is(tmp_path: Path) -> None:
    """``lr: [1e-3]`` was the text '1e-3' (YAML 1.1 wants a dot), refused as ``wrong type
    str``; a key written twice kept the last without a word."""
    f = tmp_path / "s.yaml"
    f.write_text("skill: goal\npreset: fast_goal\ngrid: {lr: [1e-3, 3e-4]}\n")
    assert load_spec(f).grid == {"learning_rate": (1e-3, 3e-4)}
    f.write_text("skill: goal\npreset: fast_goal\ngrid: {lr: [1e-3]}\ngrid: {lr: [3e-4]}\n")
    with pytest.raises(DaacInputError, match=r"s\.yaml: invalid YAML at line 4.*duplicate key"):
        load_spec(f)


def test_spec_builds_every_trial_and_checks_the_eval_before_ray(tmp_path: Path) -> None:
    """What used to pass the spec check and fail in every Ray worker after training."""

    def refused(data: dict, pattern: str) -> None:
        with pytest.raises(DaacInputError, match=pattern):
            parse_spec(data, "s.yaml")

    ev = {"scenario": "avoid-training"}
    refused(
        {"skill": "goal", "eval": {"scenario": "goal-training", "policy": "daak"}},
        r"s\.yaml: eval\.policy: unknown policy 'daak'.*did you mean 'daac'",
    )
    refused(
        {"skill": "avoid", "eval": {**ev, "policy": "goal"}},
        r"eval\.policy: policy 'goal' does not run the avoid network.*daac \| qd \| avoid",
    )
    refused(  # d_l clips the Avoidance scan only, as daac eval --d-l
        {"skill": "goal", "eval": {"scenario": "goal-training", "policy": "goal", "d_l": 2}},
        r"s\.yaml: eval\.d_l: d_l with policy 'goal', which runs no Avoidance network",
    )
    refused(
        {
            "skill": "goal",
            "preset": "fast_goal",
            "set": {"network": {"kind": "goal", "sharde": [32]}},
        },
        r"s\.yaml: set\.network\.sharde: unknown key.*'shared'",
    )
    refused(
        {"skill": "goal", "grid": {"network": [{"kind": "goal"}, {"kind": "goal", "shard": [3]}]}},
        r"s\.yaml: grid\.network\[1\]\.shard: unknown key.*'shared'",
    )
    # a conv net over the Goal env's 2 inputs, and an MLP where the goal skill needs Fig. 1's
    refused(
        {"skill": "goal", "preset": "pqn_goal", "set": {"network": {"kind": "avoid"}}},
        r"s\.yaml: set\.network\.kind: invalid value 'avoid' \(expected 'goal' \| 'mlp' for daac",
    )
    refused(
        {"skill": "goal", "grid": {"network": [{"kind": "goal"}, {"kind": "mlp"}]}},
        r"s\.yaml: grid\.network\[1\]\.kind: network kind 'mlp' does not fit the goal skill",
    )
    refused(
        {"skill": "avoid", "set": {"env_kwargs": {"lidar_rnge": 2.0}}},
        r"set\.env_kwargs\.lidar_rnge: unknown option.*did you mean 'lidar_range'",
    )
    # a composed eval of a trained action table no shipped network was trained on
    own = {"env_kwargs": {"action_set": [[0.2, 0.0], [0.1, 0.5], [0.1, -0.5]]}}
    refused(
        {"skill": "goal", "set": own, "eval": {"scenario": "goal-training", "policy": "daac"}},
        r"s\.yaml: eval\.policy: policy 'daac' runs a shipped network beside the trained one.*"
        r"\(expected the trained skill's own policy, or an action set of table1 \| spin-stop\)",
    )
    assert parse_spec({"skill": "goal", "set": own, "eval": {"scenario": "goal-training"}}).eval
    # a spin-stop network drives its own actions (the robot's are Table 1's in every scenario)
    assert parse_spec({"skill": "avoid", "preset": "pqn_avoid_spin", "eval": ev}).eval
    spin_daac = {"skill": "avoid", "preset": "pqn_avoid_spin", "eval": {**ev, "policy": "daac"}}
    assert parse_spec(spin_daac).eval is not None
    narrow = tmp_path / "narrow.yaml"  # a 54-beam lidar: neither 108-beam network takes it
    narrow.write_text("name: narrow\nworld:\n  bounds: [-1, -1, 5, 1]\n"
                      "episodes:\n  - start: [0, 0, 0]\n    goals: [[3, 0]]\n"
                      "lidar: {beams: 54}\n")  # fmt: skip
    refused(
        {"skill": "avoid", "eval": {"scenario": str(narrow)}},
        r"eval\.scenario: .*54 beams but the trained avoid network takes 108",
    )
    refused(
        {"skill": "goal", "eval": {"scenario": str(narrow), "policy": "daac"}},
        r"eval\.scenario: .*54 beams but the shipped avoid network takes 108",
    )
    # the same scenario is fine for a goal network alone, and a composed eval on Table 1
    assert parse_spec({"skill": "goal", "eval": {"scenario": str(narrow)}}).eval is not None
    assert parse_spec({"skill": "avoid", "eval": {**ev, "policy": "daac"}}).eval is not None


def test_spec_expands_grid_times_seeds() -> None:
    spec = parse_spec({"skill": "goal", "preset": "fast_goal", "seeds": [0, 1, 2],
                       "grid": {"lr": [1e-3, 3e-4]}, "set": {"total_episodes": 10}})  # fmt: skip
    trials = spec.trials()
    assert len(trials) == 6 and len({t["key"] for t in trials}) == 6
    assert spec.overrides(trials[4]["grid"], trials[4]["seed"]) == {
        "total_episodes": 10,
        "learning_rate": 3e-4,
        "seed": 1,
    }


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        # two trials of one value shared a run folder (seeds already refused repeats)
        (
            {"grid": {"lr": [1e-3, 1e-3]}},
            "grid.lr: repeated value 0.001 (expected distinct values)",
        ),
        ({"grid": {"lr": [1, 1.0]}}, "grid.lr: repeated value 1.0 (expected distinct values)"),
        (
            {"grid": {"network": [{"kind": "goal"}, {"kind": "goal"}]}},
            'grid.network: repeated value {"kind": "goal"} (expected distinct values)',
        ),
        # an alias beside its field: one of them was dropped without a word
        (
            {"grid": {"lr": [1e-3], "learning_rate": [2e-3]}},
            "grid: lr and learning_rate are the same field (expected one of them)",
        ),
        (
            {"set": {"lr": 1e-3, "learning_rate": 0.5}},
            "set: lr and learning_rate are the same field (expected one of them)",
        ),
        (
            {"grid": {"lr": [1e-3, 2e-3]}, "set": {"learning_rate": 0.5}},
            "set.learning_rate: the same field as grid.lr (expected each key in one of grid and"
            " set)",
        ),
    ],
)
def test_a_grid_value_or_field_given_twice_is_refused(doc: dict, message: str) -> None:
    with pytest.raises(DaacInputError) as err:
        parse_spec({"skill": "goal", "preset": "fast_goal", "seeds": [0, 1], **doc}, "s.yaml")
    assert str(err.value) == f"s.yaml: {message}"


def test_distinct_values_alike_as_folder_names_are_refused(tmp_path: Path) -> None:
    """``a b.yaml`` and ``a_b.yaml`` are two scenarios but one trial key (one run folder)."""
    room = "name: t\nworld: {bounds: [0, 0, 5, 5]}\nepisodes:\n  - start: [1, 1, 0]\n"
    paths = [tmp_path / "a b.yaml", tmp_path / "a_b.yaml"]
    for p in paths:
        p.write_text(room + "    goals: [[4, 4]]\n")
    grid = {"env_kwargs": [{"scenario": str(p)} for p in paths]}
    with pytest.raises(DaacInputError, match=r"^s\.yaml: grid: grid points .* share the run"):
        parse_spec({"skill": "goal", "preset": "fast_goal", "grid": grid}, "s.yaml")


@pytest.mark.parametrize(
    ("doc", "message"),
    [
        ({"grid": {"lr": [1e-3, -1]}}, "grid.lr[1]: invalid value -1 (expected > 0)"),
        ({"grid": {"gamma": [0.9, 1.5]}}, "grid.gamma[1]: invalid value 1.5 (expected in [0, 1])"),
        ({"set": {"total_episodes": -1}}, "set.total_episodes: invalid value -1 (expected >= 1)"),
        ({"set": {"lr": "abc"}}, "set.lr: wrong type str (expected a number)"),
        # a check across fields names the field, and the grid point that broke it
        (
            {"grid": {"batch_size": [64, 20000]}},
            "buffer_size: invalid value 10000 (grid point batch_size=20000) (expected >= "
            "batch_size, num_envs)",
        ),
    ],
)
def test_a_bad_value_names_the_key_as_written_and_the_grid_point(doc: dict, message: str) -> None:
    """It used to name the config field only (``learning_rate: invalid value -1``), where
    docs/SWEEP.md promises the key as written."""
    with pytest.raises(DaacInputError) as err:
        parse_spec({"skill": "goal", "preset": "fast_goal", **doc}, "s.yaml")
    assert str(err.value) == f"s.yaml: {message}"


def test_markdown_groups_seeds_with_intervals() -> None:
    spec = parse_spec(
        {"skill": "goal", "preset": "fast_goal", "seeds": [0, 1, 2], "grid": {"lr": [1e-3]}}
    )
    recs = [
        {"config": {"learning_rate": 1e-3}, "status": "done", "trial": f"t{i}",
         "train": {"mean_return_last100": r, "wall_time": 10.0}, "eval": None}
        for i, r in enumerate((10.0, 12.0))
    ]  # fmt: skip
    recs.append({"config": {"learning_rate": 1e-3}, "status": "failed", "trial": "t2",
                 "error": "boom"})  # fmt: skip
    md = markdown(spec, recs)
    # mean 11, std 1.414, t(1) = 12.706: 11 +- 12.706 * 1.414 / sqrt(2) = 11 +- 12.71
    assert "| learning_rate=0.001 | 2/3 | 1 | 11 ± 1.4 [-1.706, 23.71] | 10 ± 0 [10, 10] |" in md
    assert "`t2`: boom" in md


def _sweep(spec: Path, out: Path) -> subprocess.Popen[bytes]:
    env = dict(os.environ, RAY_DEDUP_LOGS="0", PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "daac.cli", "sweep", str(spec), "--out", str(out), "--quiet"]
    return subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
    )


def _watch(proc: subprocess.Popen[bytes], until: object = None, timeout: float = 900) -> set[int]:
    """Poll until the sweep exits (or ``until()`` holds); the pids seen below it meanwhile."""
    seen: set[int] = set()
    t0 = time.monotonic()
    while proc.poll() is None and time.monotonic() - t0 < timeout:
        seen |= descendants(proc.pid)
        if until is not None and until():  # type: ignore[operator]
            break
        time.sleep(0.05)
    return seen


def test_real_ray_sweep_records_table_kill_and_resume(tmp_path: Path) -> None:
    pytest.importorskip("ray.tune")
    spec = tmp_path / "goal.yaml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    runs = out / "runs"

    def second_trial_checkpointed() -> bool:
        # trial 1 finished, trial 2 has a training-state checkpoint but has not finished
        return (
            (runs / "preset__seed0" / "trial.json").is_file()
            and (runs / "preset__seed1" / "state" / "state.json").is_file()
            and not (runs / "preset__seed1" / "trial.json").is_file()
        )

    first = _sweep(spec, out)
    pids = _watch(first, until=second_trial_checkpointed)
    assert first.poll() is None, first.communicate()[0].decode()[-3000:]
    os.killpg(first.pid, signal.SIGKILL)  # the sweep's whole process group, by its id
    first.wait(timeout=60)
    stop_pids(pids, grace=20)  # Ray processes orphaned by the kill, stopped by pid
    done_before = (runs / "preset__seed0" / "result.json").read_text()
    partial = json.loads((out / "sweep.json").read_text())
    assert [r["status"] for r in partial["trials"]] == ["done", "pending"]

    second = _sweep(spec, out)
    pids = _watch(second)
    log = second.communicate(timeout=60)[0].decode()
    assert second.returncode == 0, log[-3000:]
    for noise in ("Configuration for experiment", "View detailed results", "INFO"):
        assert noise not in log, log[-3000:]  # --quiet: Tune's boxes and Ray's INFO lines
    left = {p for p in pids if alive(p)}
    stop_pids(left, grace=0)
    assert not left, f"Ray processes left after the sweep ended: {sorted(left)}"

    doc = json.loads((out / "sweep.json").read_text())
    recs = doc["trials"]
    assert [(r["seed"], r["status"]) for r in recs] == [(0, "done"), (1, "done")]
    for r in recs:
        assert Path(r["run_dir"]).is_dir() and r["config"] == {}
        assert r["train"]["episodes"] == 240 and r["train"]["stopped_by"] == "episodes"
        assert r["eval"]["episodes"] == 4 and len(r["eval"]["success_ci"]) == 2
        assert (Path(r["run_dir"]) / "model" / "model.safetensors").is_file()
        assert len(r["weights_sha256"]) == 64
    assert doc["provenance"]["daac_version"] and doc["provenance"]["seeds"] == [0, 1]
    # the finished trial was not trained again; the killed one resumed from its checkpoint
    assert (runs / "preset__seed0" / "result.json").read_text() == done_before
    resumed = json.loads((runs / "preset__seed1" / "config.json").read_text())["resumes"]
    assert len(resumed) == 1 and resumed[0]["at_updates"] > 0
    md = (out / "sweep.md").read_text()
    assert "| preset | 2/2 | 0 |" in md and "eval success" in md
    # timing of the second session: only its own trial counts towards the overhead
    t1 = recs[1]
    assert doc["session_started"] <= t1["started"] <= t1["finished"]
    assert t1["finished"] - t1["started"] >= t1["seconds"] > 0
    mine = [r for r in recs if r["started"] >= doc["session_started"]]
    this_session = [r["seconds"] for r in mine]
    assert t1["seconds"] in this_session  # (Tune may re-run the finished first trial: a no-op)
    assert doc["session_trial_seconds"] == pytest.approx(sum(this_session))
    ideal = doc["session_trial_seconds"] / doc["slots"]
    assert doc["overhead"] == pytest.approx(doc["session_wall_time"] / ideal - 1)
    assert 0 < doc["ray_init_seconds"] < doc["session_wall_time"]
    ph = doc["phases"]  # seconds from the session's start, in the order they happen
    order = ["ray_imported", "ray_started", "tune_imported", "first_trial_started"]
    order += ["last_trial_finished", "tune_done", "ray_shutdown", "stopped"]
    assert [ph[k] for k in order] == sorted(ph[k] for k in order), ph
    assert ph["stopped"] == pytest.approx(doc["session_wall_time"])
    assert ph["ray_started"] - ph["ray_imported"] == pytest.approx(doc["ray_init_seconds"])
    warm = doc["session_warm_up_seconds"]  # the worker's imports before its first trial
    assert 0 < warm == pytest.approx(sum(r["warm_up_seconds"] for r in mine))
    assert doc["overhead_without_imports"] == pytest.approx(
        (doc["session_wall_time"] - warm / doc["slots"]) / ideal - 1
    )
    assert (
        recs[1]["eval"] == json.loads((runs / "preset__seed1" / "eval.json").read_text())["summary"]
    )  # the summary kept in trial.json is eval.json's


def test_a_failing_trial_is_recorded_with_its_error(tmp_path: Path) -> None:
    import dataclasses

    from daac.sweep.records import collect, run_and_record

    bad = {"env_kwargs": {"no_such_option": 1}}
    with pytest.raises(DaacInputError, match=r"set\.env_kwargs\.no_such_option"):
        parse_spec({"skill": "goal", "preset": "fast_goal", "set": bad})  # refused up front
    # a trial that fails anyway (here: past the spec check) is recorded, the others go on
    spec = parse_spec({"skill": "goal", "preset": "fast_goal", "seeds": [0, 1]})
    spec = dataclasses.replace(spec, set=bad)
    with pytest.raises(Exception, match="no_such_option"):
        run_and_record(spec, tmp_path, spec.trials()[0])
    recs = collect(spec, tmp_path)
    assert [r["status"] for r in recs] == ["failed", "pending"]
    assert "no_such_option" in recs[0]["error"]
    doc = json.loads((tmp_path / "sweep.json").read_text())
    assert doc["trials"][0]["status"] == "failed"
    assert "Failed trials" in (tmp_path / "sweep.md").read_text()


@pytest.mark.parametrize(
    ("skill", "preset", "policy", "cli"),
    [
        ("goal", "pqn_goal_spin", "goal", ("--setup", "spin")),
        ("goal", "pqn_goal_spin", "daac", ("--setup", "spin")),
        ("avoid", "pqn_avoid_spin", "daac", ("--setup", "spin")),
        ("goal", "pqn_goal", "daac", ("--setup", "seek", "--avoid-weights", "avoid")),  # as before
    ],
)
def test_a_trial_is_evaluated_on_its_own_action_set(
    tmp_path: Path, skill: str, preset: str, policy: str, cli: tuple[str, ...]
) -> None:
    """A spin-stop trial used to be refused: every eval scenario's robot has Table 1's 5
    actions. Here the trial's network is a shipped one (a finished run is not retrained):
    the sweep's evaluation must be `daac eval` of that network on its action set, with the
    shipped network of the same set beside it and that set's constants."""
    import shutil

    from daac.agents.pretrained import weights_path
    from daac.cli import main
    from daac.sweep.records import run_and_record
    from daac.sweep.trial import run_dir_of

    d_l = () if policy == "goal" else ("--d-l", "2")  # it clips the Avoidance scan only
    ev = {"scenario": "goal-training", "episodes": 4, "seed": 200000, "policy": policy}
    ev |= {"d_l": 2.0} if d_l else {}
    spec = parse_spec({"skill": skill, "preset": preset, "eval": ev}, "s.yaml")
    trial = spec.trials()[0]
    run = run_dir_of(tmp_path, trial["key"])
    run.mkdir(parents=True)
    trained = {"pqn_goal_spin": "goal-spin", "pqn_avoid_spin": "avoid-spin", "pqn_goal": "goal"}
    shutil.copytree(weights_path(trained[preset]), run / "model")
    (run / "result.json").write_text("{}")
    got = run_and_record(spec, tmp_path, trial)["eval"]
    want = tmp_path / "want.json"
    args = ["eval", "goal-training", "--policy", policy, "--episodes", "4", "--seed", "200000"]
    assert main([*args, *d_l, *cli, "--json", str(want)]) == 0
    expected = json.loads(want.read_text())["summary"]
    timing = ("mean_decision_ms",)
    assert {k: v for k, v in got.items() if k not in timing} == {
        k: v for k, v in expected.items() if k not in timing
    }
    assert got["episodes"] == 4 and got["goal_rate"] > 0  # it drove to goals
