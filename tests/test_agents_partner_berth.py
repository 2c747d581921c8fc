"""Session 15's berth preset (docs/TRAINING.md "Session 15"): the partner recipe whose
training counts a beam under the robot radius + 5 cm as a crash; session 17's, + 10 cm."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import yaml

from daac.agents.config import BERTH_MARGIN, PRESETS, WIDE_BERTH_MARGIN
from daac.envs import ObstacleAvoidanceEnv
from daac.sim import constants as C

# The near face of a wall across the robot's path, metres ahead. Table 1's straight
# action moves 8 cm a step: 0.99 puts one step's end 0.27 m from the wall (the wide berth
# ends there, 9.3 cm clear) and the next 0.19 m (the 5 cm berth ends there, 1.3 cm clear).
WALL_X = 0.99


def _wall(tmp_path: Path) -> Path:
    spec = {
        "name": "wall-ahead",
        "world": {
            "obstacles": [
                {"polygon": {"points": [[WALL_X, -1.0], [1.2, -1.0], [1.2, 1.0], [WALL_X, 1.0]]}}
            ]
        },
        "episodes": [{"start": [0.0, 0.0, 0.0], "goals": [[-3.0, 0.0]]}],
    }
    path = tmp_path / "wall.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def _drive_straight(env: ObstacleAvoidanceEnv) -> tuple[dict, float]:
    """Table 1's straight action until the episode ends: the last info, min beam seen."""
    env.reset(seed=0)
    while True:
        obs, _, terminated, truncated, info = env.step(0)
        if terminated or truncated:
            return info, float(np.min(obs))


def test_the_berth_preset_is_the_partner_with_a_crash_range() -> None:
    base, berth = PRESETS["fast_avoid_partner"], PRESETS["fast_avoid_partner_berth"]
    assert BERTH_MARGIN == 0.05
    assert berth.env_kwargs == {**base.env_kwargs, "crash_range": C.ROBOT_RADIUS + 0.05}
    assert dataclasses.replace(berth, env_kwargs=base.env_kwargs) == base


def test_the_wide_berth_preset_is_the_berth_preset_with_twice_the_margin() -> None:
    berth, wide = PRESETS["fast_avoid_partner_berth"], PRESETS["fast_avoid_partner_wide_berth"]
    assert WIDE_BERTH_MARGIN == 0.10
    assert wide.env_kwargs == {**berth.env_kwargs, "crash_range": C.ROBOT_RADIUS + 0.10}
    assert dataclasses.replace(wide, env_kwargs=berth.env_kwargs) == berth


def test_the_berth_ends_an_episode_before_the_disc_touches(tmp_path: Path) -> None:
    """Head-on at a wall: the berth preset's env ends it as a crash with the disc still
    clear of the wall; the partner's own env only when the disc reaches it."""
    kept = ("crash_range",)  # the scripted wall, not the preset's rooms
    world = _wall(tmp_path)
    runs = {}
    for name in ("fast_avoid_partner", "fast_avoid_partner_berth", "fast_avoid_partner_wide_berth"):
        kw = {k: v for k, v in PRESETS[name].env_kwargs.items() if k in kept}
        env = ObstacleAvoidanceEnv(world, noise_std=0.0, **kw)
        runs[name] = _drive_straight(env)
    info, _ = runs["fast_avoid_partner"]
    assert info["outcome"] == "collision" and info["pose"][0] + C.ROBOT_RADIUS >= WALL_X - 1e-9
    info, _ = runs["fast_avoid_partner_berth"]
    gap = WALL_X - (info["pose"][0] + C.ROBOT_RADIUS)  # the disc's distance to the wall
    assert info["outcome"] == "collision" and info["reward_crash"] == C.R_CRASH
    assert 0.0 < gap < BERTH_MARGIN
    info, _ = runs["fast_avoid_partner_wide_berth"]
    wide_gap = WALL_X - (info["pose"][0] + C.ROBOT_RADIUS)
    assert info["outcome"] == "collision" and BERTH_MARGIN <= wide_gap < WIDE_BERTH_MARGIN
    assert info["pose"][0] < runs["fast_avoid_partner_berth"][0]["pose"][0]  # a step sooner


def test_partner_berth_is_the_berth_members_by_their_mean() -> None:
    """Session 16's verdict as shipped (the default in sessions 16-17): `partner-berth` has
    `partner`'s constants but its own c_T, and its folder holds three members by their
    mean, each trained by the berth preset as declared (seeds 1-3; seed 0 failed the
    member test)."""
    import json

    from daac.agents.checkpoint import load_checkpoint
    from daac.agents.ensemble import ENSEMBLE_META
    from daac.agents.pretrained import weights_path
    from daac.eval.setups import PARTNER_BERTH_C_T, PARTNER_D_G, setup_named

    new, old = setup_named("partner-berth"), setup_named("partner-min")
    assert new.avoid_weights == "avoid-partner-berth" and new.c_t == PARTNER_BERTH_C_T == 3.0
    assert (new.k_d, new.d_l, new.d_close) == (old.k_d, old.d_l, old.d_close)
    assert new.d_close == PARTNER_D_G and new.planner_c_t is None
    folder = weights_path("avoid-partner-berth")
    doc = json.loads((folder / ENSEMBLE_META).read_text())
    assert doc["combine"] == "mean" and doc["members"] == ["m0", "m1", "m2"]
    preset = dataclasses.asdict(PRESETS["fast_avoid_partner_berth"])
    for m, seed in zip(doc["members"], (1, 2, 3), strict=True):
        config = json.loads((folder / m / "model.json").read_text())["config"]
        assert config == json.loads(json.dumps(preset | {"seed": seed})), m
    net, _meta = load_checkpoint(folder, expect_kind="avoid")
    assert net.combine == "mean" and len(net.members) == 3


def test_partner_berths_is_seven_berth_members_by_their_mean() -> None:
    """Session 18's verdict as shipped (the default in sessions 18-20): `partner-berths`
    has `partner-berth`'s constants, and its folder holds `partner-berth`'s three members
    byte for byte and seeds 4-7 of the same preset, as declared, by their mean."""
    import json

    from daac.agents.checkpoint import load_checkpoint
    from daac.agents.ensemble import ENSEMBLE_META
    from daac.agents.pretrained import weights_path
    from daac.eval.setups import PARTNER_BERTHS_C_T, PARTNER_BERTHS_PLANNER_C_T, setup_named

    new, old = setup_named("partner-berths"), setup_named("partner-berth")
    assert new.avoid_weights == "avoid-partner-berths" and new.c_t == PARTNER_BERTHS_C_T == 3.0
    assert new.planner_c_t == PARTNER_BERTHS_PLANNER_C_T == 2.0  # session 10's rule on it
    assert dataclasses.replace(new, avoid_weights=old.avoid_weights, planner_c_t=None) == old
    folder, three = weights_path("avoid-partner-berths"), weights_path("avoid-partner-berth")
    doc = json.loads((folder / ENSEMBLE_META).read_text())
    assert doc["combine"] == "mean" and doc["members"] == [f"m{i}" for i in range(7)]
    for m in ("m0", "m1", "m2"):
        for f in ("model.json", "model.safetensors"):
            assert (folder / m / f).read_bytes() == (three / m / f).read_bytes(), (m, f)
    preset = dataclasses.asdict(PRESETS["fast_avoid_partner_berth"])
    for m, seed in zip(doc["members"], range(1, 8), strict=True):
        config = json.loads((folder / m / "model.json").read_text())["config"]
        assert config == json.loads(json.dumps(preset | {"seed": seed})), m
    net, _meta = load_checkpoint(folder, expect_kind="avoid")
    assert net.combine == "mean" and len(net.members) == 7
