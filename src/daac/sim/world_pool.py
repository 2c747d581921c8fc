"""Worlds drawn ahead: a pool of a generated scenario's episodes, filled in a background thread.

A ``cluttered`` reset draws a room and runs a reachability search (~5-20 ms), the time of
hundreds of batched steps. ``WorldPool`` keeps ``depth`` episodes drawn ahead so that a
reset only takes one that is ready. Episode k of the pool is always
``scenario.episode(k, numpy.random.default_rng([seed, k]))`` (the evaluation runner's
rule), so the worlds do not depend on the depth, on the thread or on when they are taken:
the same seed gives the same worlds with or without drawing ahead.

The numba parts of a draw release the GIL, so the thread overlaps with the learner's
torch calls and the env's kernels when a core is free; on a saturated machine it only
moves the work.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from daac.errors import DaacInputError
from daac.sim.scenario import Episode, Scenario


def poolable(scenario: Scenario) -> bool:
    """A generated scenario whose resets draw one episode at a time (cluttered, ...)."""
    return scenario.num_episodes is None and type(scenario).reset_slots is Scenario.reset_slots


class WorldPool:
    """Episodes ``0, 1, 2, ...`` of ``scenario`` under ``seed``, ``depth`` of them drawn ahead.

    ``depth`` 0 draws each episode when it is taken, in the caller's thread (the same
    episodes, no thread): the reference the pooled path is tested against.
    """

    def __init__(self, scenario: Scenario, seed: int, depth: int) -> None:
        if not poolable(scenario):
            raise DaacInputError(
                f"scenario '{scenario.name}' has no per-episode draws to pool",
                field="world_pool",
                expected="0 for listed scenarios and batched training rooms; "
                "a depth >= 1 for cluttered, cluttered-dense, training-worlds or partner-worlds",
            )
        if depth < 0:
            raise DaacInputError(f"{depth}", field="world_pool", expected="a depth >= 0")
        self.scenario, self.seed, self.depth = scenario, int(seed), int(depth)
        self.taken = 0
        self._queued = 0
        self._futures: deque[Future[Episode]] = deque()
        self._executor = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="daac-worlds") if depth else None
        )
        self._top_up()

    def draw(self, k: int) -> Episode:
        """Episode ``k`` of this pool's stream (what ``take`` returns k-th)."""
        return self.scenario.episode(k, np.random.default_rng([self.seed, k]))

    def _top_up(self) -> None:
        if self._executor is None:
            return
        while len(self._futures) < self.depth:
            self._futures.append(self._executor.submit(self.draw, self._queued))
            self._queued += 1

    def take(self, n: int) -> list[Episode]:
        """The next ``n`` episodes, in order (waits for any not drawn yet)."""
        out: list[Episode] = []
        for _ in range(n):
            if self._executor is None:
                out.append(self.draw(self.taken))
            else:
                out.append(self._futures.popleft().result())
                self._top_up()
            self.taken += 1
        return out

    def close(self) -> None:
        """Stop the thread; episodes drawn ahead are dropped."""
        if self._executor is not None:
            for f in self._futures:
                f.cancel()
            self._executor.shutdown(wait=True)
            self._executor = None
            self._futures.clear()
