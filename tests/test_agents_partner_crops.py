"""Session 21's default as shipped: `partner-crops`, four networks of the berth recipe with
a third of its training on map crops with unmapped clutter (docs/TRAINING.md "Session 21")."""

from __future__ import annotations

import dataclasses
import json

from daac.agents.checkpoint import load_checkpoint
from daac.agents.config import PRESETS
from daac.agents.ensemble import ENSEMBLE_META
from daac.agents.pretrained import SHIPPED, weights_path
from daac.eval.setups import BENCH_ROWS, DEFAULT_SETUP, PARTNER_CROPS_C_T, setup_named


def test_the_default_is_partner_crops_four_members_by_their_mean() -> None:
    """The default setup is `partner-crops`: `partner-berths`' k_D, d_l and D_g with the
    declared c_T pick (3), and its folder holds seeds 0-3 of the declared preset, trained
    in `partner-crops`, by their mean."""
    assert DEFAULT_SETUP == "partner-crops"
    new, old = setup_named("partner-crops"), setup_named("partner-berths")
    assert new.avoid_weights == "avoid-partner-crops" and SHIPPED["avoid-partner-crops"] == "avoid"
    assert new.c_t == PARTNER_CROPS_C_T == 3.0
    assert (new.k_d, new.d_l, new.d_close, new.goal_weights) == (
        old.k_d,
        old.d_l,
        old.d_close,
        old.goal_weights,
    )
    folder = weights_path("avoid-partner-crops")
    doc = json.loads((folder / ENSEMBLE_META).read_text())
    assert doc["combine"] == "mean" and doc["members"] == [f"m{i}" for i in range(4)]
    preset = dataclasses.asdict(PRESETS["fast_avoid_partner_berth_crops"])
    assert preset["env_kwargs"]["scenario"] == "partner-crops"
    for m, seed in zip(doc["members"], range(4), strict=True):
        config = json.loads((folder / m / "model.json").read_text())["config"]
        assert config == json.loads(json.dumps(preset | {"seed": seed})), m
    net, _meta = load_checkpoint(folder, expect_kind="avoid")
    assert net.combine == "mean" and len(net.members) == 4


def test_the_old_default_keeps_its_bench_rows() -> None:
    for row in (
        "daac-partner-berths",
        "daac-partner-berths+shield-spin-stop",
        "daac-partner-berths+planner+shield-spin-stop",
    ):
        assert row in BENCH_ROWS
