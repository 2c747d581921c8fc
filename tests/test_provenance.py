"""Provenance of bench rows: a wrapped policy (+shield, +planner) names its setup and networks."""

from __future__ import annotations

import pytest

from daac.eval.factory import policy_for_row
from daac.eval.provenance import policy_provenance, provenance
from daac.eval.setups import DEFAULT_SETUP


@pytest.mark.parametrize(
    ("row", "base", "setup"),
    [
        ("daac+shield", "daac", DEFAULT_SETUP),
        ("qd+shield", "qd", DEFAULT_SETUP),
        ("daac-paper+shield", "daac-paper", "paper"),
        ("daac-seek+shield", "daac-seek", "seek"),
        ("daac+planner+shield", "daac", DEFAULT_SETUP),
    ],
)
def test_wrapped_rows_carry_the_setup_and_weights_of_the_policy_they_wrap(
    row: str, base: str, setup: str
) -> None:
    inner = policy_provenance(policy_for_row(base))
    doc = provenance({row: policy_for_row(row)}, seed=1, noise_std=0.0)["policies"][row]
    assert doc["name"] == row and doc["setup"] == setup == inner["setup"]
    assert doc["weights"] == inner["weights"] and set(doc["weights"]) == {"goal", "avoid"}
    assert all(
        " sha256:" in w and len(w.split("sha256:")[1]) == 64 for w in doc["weights"].values()
    )
    if row.endswith("+shield"):
        assert doc["params"]["shield_lead"] > 0 and doc["params"]["d_l"] == inner["params"]["d_l"]
        assert doc["params"]["shield_polyline"] == 1.0


def test_a_policy_without_networks_has_no_weights_field() -> None:
    doc = policy_provenance(policy_for_row("dwa+shield"))
    assert "weights" not in doc and "setup" not in doc and doc["name"] == "dwa+shield"
