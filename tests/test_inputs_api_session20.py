"""Python API, session 20: what an adversarial review of the envs and policies found.

Each test is a snippet of REVIEW.md's: bad input to a policy or an env is one
DaacInputError naming the argument, never a wrong result without a word.
"""

from __future__ import annotations

import numpy as np
import pytest

from daac.errors import DaacInputError
from daac.eval.factory import make_policy

GOOD_SCAN = np.full((2, 108), 2.0)
GOOD_GOAL = np.array([[3.0, 0.1], [2.0, 0.5]])


# -- the e2e policy checks its observations as the composer does ----------------------------


@pytest.mark.parametrize(
    ("scan", "goal", "match"),
    [
        (np.full((2, 108), np.nan), GOOD_GOAL, "finite"),  # was action 0, silently
        (np.full((2, 108), -1.0), GOOD_GOAL, "beam 0 reads -1"),
        (GOOD_SCAN, np.array([[1.0, 10.0], [1.0, 0.0]]), "phi_g 10 rad"),  # degrees?
        ("x", GOOD_GOAL, "not real numbers"),  # was numpy's ValueError
        (np.full((2, 50), 2.0), GOOD_GOAL, r"shape \(N, 108\)"),  # was a torch RuntimeError
        (GOOD_SCAN, np.ones((3, 2)), r"shape \(2, 2\)"),
    ],
)
def test_e2e_act_refuses_what_the_composer_refuses(scan: object, goal: object, match: str) -> None:
    policy = make_policy("e2e")
    policy.reset(2)
    with pytest.raises(DaacInputError, match=match):
        policy.act({"scan": scan, "goal": goal})  # type: ignore[dict-item]


def test_e2e_act_on_good_observations_is_unchanged() -> None:
    policy = make_policy("e2e")
    policy.reset(2)
    a = policy.act({"scan": GOOD_SCAN, "goal": GOOD_GOAL})
    assert a.dtype == np.int64 and a.shape == (2,)
    one = policy.act({"scan": GOOD_SCAN[0], "goal": GOOD_GOAL[0]})  # one row (k,) is promoted
    assert one.tolist() == a[:1].tolist()
