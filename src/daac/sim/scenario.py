"""Scenarios: a world (or a world generator) plus the episodes to run in it.

A scenario hands episodes to a :class:`~daac.sim.batch.BatchSim`: it writes the
world into the robot's slot, places the robot and returns the goals. File
scenarios (``daac.sim.scenario_file``) list their episodes; generated ones
(``daac.sim.builtin``) draw each episode from the caller's numpy Generator.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from daac.sim.batch import BatchSim
from daac.sim.config import LidarConfig, RobotConfig
from daac.sim.occupancy import OccupancyGrid
from daac.sim.world import World


@dataclass(frozen=True)
class Episode:
    """One episode: a world, a start pose (x, y, yaw) and goals reached in order.

    ``world`` is what the lidar sees and the robot can hit. ``known_world`` is
    what a map-based global planner knows of it (``--planner astar``): the
    world without the obstacles that are not on its map (people, boxes,
    chairs). None means the planner knows the whole world.
    """

    world: World
    start: tuple[float, float, float]
    goals: tuple[tuple[float, float], ...]
    known_world: World | None = None

    @property
    def planner_world(self) -> World:
        """The world a map-based planner plans on: ``known_world``, else ``world``."""
        return self.world if self.known_world is None else self.known_world


@dataclass
class Scenario(ABC):
    """Base of every scenario.

    Attributes:
        name: how the CLI and the benchmark call it.
        max_steps_per_goal: step budget for each goal (the counter restarts on a reach).
        robot / lidar: the robot this scenario is meant for.
        grid: the occupancy grid every episode shares, if any.
        max_goals: the most goals any episode has (sizes the env's goal arrays).
        bounds_hint: a rectangle that frames every episode, for pictures.
        description: one line saying what the scenario tests.
    """

    name: str
    max_steps_per_goal: int = 500
    robot: RobotConfig = field(default_factory=RobotConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    grid: OccupancyGrid | None = None
    max_goals: int = 1
    bounds_hint: tuple[float, float, float, float] | None = None
    description: str | None = None

    @property
    def num_episodes(self) -> int | None:
        """How many listed episodes a file scenario has; None for generated ones."""
        return None

    @abstractmethod
    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        """Episode ``index`` (listed scenarios) or a fresh draw from ``rng`` (generated)."""

    def reset_slots(
        self,
        sim: BatchSim,
        idx: np.ndarray,
        rng: np.random.Generator,
        episode_index: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Start a new episode in each slot of ``idx``: world, pose and goals.

        Returns goals (len(idx), max_goals, 2) and the goal count of each. The
        caller re-scans the slots afterwards. Generated scenarios override this
        with a batched kernel; this default goes one episode at a time.
        """
        goals = np.zeros((len(idx), self.max_goals, 2))
        ngoals = np.zeros(len(idx), dtype=np.int64)
        for j, i in enumerate(idx):
            k = int(episode_index[j]) if episode_index is not None else self.pick_index(rng)
            ep = self.episode(k, rng)
            sim.set_world(int(i), ep.world)
            sim.pose[i] = ep.start
            g = np.asarray(ep.goals, dtype=np.float64).reshape(-1, 2)
            goals[j, : len(g)] = g
            ngoals[j] = len(g)
        return goals, ngoals

    def pick_index(self, rng: np.random.Generator) -> int:
        """Which listed episode a training reset uses: uniform over the list."""
        n = self.num_episodes
        return int(rng.integers(n)) if n else 0

    def make_sim(self, num: int) -> BatchSim:
        """A BatchSim sized for this scenario's robot, lidar and map."""
        return BatchSim(num, self.robot, self.lidar, grid=self.grid)


@dataclass
class ListedScenario(Scenario):
    """A fixed world with a fixed list of episodes (what scenario files load into)."""

    world: World = field(default_factory=World)
    episodes: tuple[Episode, ...] = ()
    source: str | None = None

    @property
    def num_episodes(self) -> int | None:
        return len(self.episodes)

    def episode(self, index: int, rng: np.random.Generator) -> Episode:
        return self.episodes[index % len(self.episodes)]
