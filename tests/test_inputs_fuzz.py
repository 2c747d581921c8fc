"""Fuzz: scenario YAML and model.json fields give a DaacInputError or a valid run, nothing else."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from _policies import Straight
from daac.agents.checkpoint import load_checkpoint
from daac.agents.pretrained import weights_path
from daac.errors import DaacInputError
from daac.eval.runner import run_episodes
from daac.sim.scenario_file import load_scenario_file

# Anything a YAML file can hold, biased towards the edge values that broke things.
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**25), max_value=10**25),
    st.sampled_from([0, 1, -1, 108, 10**8, 1e308, -1e308, 1e23, 5e-2, 0.0, -0.0]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["../../escaped", "/tmp/x", "a\x00b", "..", "open-corner", "1e-3"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)

GOOD: dict[str, Any] = {
    "name": "fuzz",
    "world": {
        "bounds": [-3, -3, 3, 3],
        "obstacles": [{"circle": {"center": [1.5, 1.5], "radius": 0.3}}],
    },
    "episodes": [{"start": [0, 0, 0], "goals": [[1, 0]]}],
    "max_steps_per_goal": 5,
    "robot": {"radius": 0.177, "dt": 0.2},
    "lidar": {"beams": 12, "fov_deg": 270, "range": [0.06, 4.0], "noise_std": 0.0},
}
PATHS = [
    ("name",),
    ("world",),
    ("world", "bounds"),
    ("world", "obstacles"),
    ("world", "obstacles", 0, "circle", "radius"),
    ("world", "map"),
    ("episodes",),
    ("episodes", 0, "start"),
    ("episodes", 0, "goals"),
    ("episodes", 0, "goals", 0),
    ("max_steps_per_goal",),
    ("robot", "dt"),
    ("robot", "radius"),
    ("lidar", "beams"),
    ("lidar", "fov_deg"),
    ("lidar", "range"),
    ("lidar", "noise_std"),
    ("extra_key",),
]


def _set(doc: Any, path: tuple, value: Any) -> Any:
    doc = json.loads(json.dumps(doc))  # deep copy
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return doc


FUZZ = settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,
)


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(PATHS), values), min_size=1, max_size=3))
def test_scenario_yaml_fuzz(changes: list[tuple[tuple, Any]]) -> None:
    doc = GOOD
    for path, value in changes:
        try:
            doc = _set(doc, path, value)
        except (TypeError, KeyError, IndexError):
            continue  # the path no longer exists after an earlier change
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.yaml"
        try:
            path.write_text(yaml.safe_dump(doc, allow_unicode=True))
        except (yaml.YAMLError, UnicodeEncodeError, ValueError):
            return  # not writable as YAML (e.g. a lone surrogate): nothing to load
        try:
            scenario = load_scenario_file(path)
        except DaacInputError:
            return
        results = run_episodes(scenario, Straight(), episodes=1)
        assert len(results) == 1 and results[0].outcome in ("success", "collision", "timeout")


META_PATHS = [
    ("format_version",),
    ("kind",),
    ("input",),
    ("input", "scan"),
    ("actions",),
    ("actions", 0),
    ("network",),
    ("network", "kind"),
    ("network", "num_actions"),
    ("network", "shared"),
    ("network", "shared", 0),
    ("network", "value"),
    ("network", "advantage", 0),
    ("network", "obs_scale"),
    ("network", "obs_offset", 1),
    ("network", "obs_dim"),
    ("weights",),
    ("weights", "sha256"),
    ("config",),
]


@FUZZ
@given(st.lists(st.tuples(st.sampled_from(META_PATHS), values), min_size=1, max_size=3))
def test_model_json_fuzz(changes: list[tuple[tuple, Any]]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "goal"
        shutil.copytree(weights_path("goal"), d)
        meta = json.loads((d / "model.json").read_text())
        for path, value in changes:
            try:
                meta = _set(meta, path, value)
            except (TypeError, KeyError, IndexError):
                continue
        try:
            text = json.dumps(meta)
        except (ValueError, TypeError):
            return
        (d / "model.json").write_text(text)
        try:
            model, _ = load_checkpoint(d, expect_kind="goal")
        except DaacInputError:
            return
        import torch

        q, v = model.q_and_v(torch.zeros(3, 2))
        assert q.shape[0] == 3 and v.shape == (3,)
