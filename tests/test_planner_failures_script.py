"""benchmarks/planner_failures.py judges each failure on its own episode's world."""

from __future__ import annotations

import numpy as np

from _scripts import load_script
from daac.eval.runner import frozen_episodes
from daac.planning import CostmapCache, PlannerConfig


def test_each_unmapped_episode_is_judged_on_its_own_clutter() -> None:
    mod = load_script("planner_failures")
    sc = frozen_episodes("turtlebot3-world-unmapped", 2, 123)
    a, b = sc.episodes
    assert a.world is not b.world
    cache = CostmapCache(PlannerConfig())
    cm_a, cm_b = mod.true_costmap(a.world, cache), mod.true_costmap(b.world, cache)
    assert mod.true_costmap(a.world, cache) is cm_a  # built once per world
    # each episode's clutter is lethal in its own costmap, so the two differ
    assert not np.array_equal(cm_a.cost, cm_b.cost)
    plain = frozen_episodes("turtlebot3-world", 2, 123)
    one = CostmapCache(PlannerConfig())
    first = mod.true_costmap(plain.episodes[0].world, one)
    assert mod.true_costmap(plain.episodes[1].world, one) is first  # a map suite shares one
