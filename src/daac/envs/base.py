"""Shared machinery of the single daac Gymnasium envs (one robot, one TaskCore)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from daac.envs import _kernel as K
from daac.envs.config import TaskConfig
from daac.envs.core import TaskCore
from daac.errors import DaacInputError, reject_misspelt_keys
from daac.runtime.inputs import real_number
from daac.sim.action_sets import action_table
from daac.sim.builtin import load_scenario
from daac.sim.scenario import Scenario

LIDAR_OPTIONS: dict[str, str] = {
    "noise_std": "a number >= 0 m",
    "lidar_range": "a number of metres",
}
"""The envs' lidar options and what each takes (None: the scenario's)."""


def resolve_scenario(
    scenario: str | Path | Scenario,
    noise_std: float | None,
    lidar_range: float | None = None,
    action_set: str | Sequence[Sequence[float]] | None = None,
) -> Scenario:
    """A Scenario from a name, path or instance, with optional lidar / action overrides.

    ``lidar_range`` shortens the lidar's maximum range (metres): beams read at
    most that, as the scan the Avoidance network sees under eq. (18)'s clip.
    ``action_set`` replaces the robot's action table (a name of
    :data:`daac.sim.action_sets.ACTION_SETS` or (v, w) pairs). A ``noise_std`` or
    ``lidar_range`` that is not a number (text, a bool) is one DaacInputError naming it.
    """
    for name, value in (("noise_std", noise_std), ("lidar_range", lidar_range)):
        if value is not None and not real_number(value):  # "0.1" / True met a comparison
            raise DaacInputError(f"got {value!r}", field=name, expected=LIDAR_OPTIONS[name])
    sc = load_scenario(scenario)
    if action_set is not None:
        robot = dataclasses.replace(sc.robot, actions=action_table(action_set))
        sc = dataclasses.replace(sc, robot=robot)
    lidar = sc.lidar
    if noise_std is not None:
        lidar = dataclasses.replace(lidar, noise_std=noise_std)
    if lidar_range is not None:
        if not lidar.range_min < lidar_range <= lidar.range_max:
            raise DaacInputError(
                f"invalid value {lidar_range!r}",
                field="lidar_range",
                expected=f"in ({lidar.range_min}, {lidar.range_max}] metres",
            )
        lidar = dataclasses.replace(lidar, range_max=float(lidar_range))
    return sc if lidar is sc.lidar else dataclasses.replace(sc, lidar=lidar)


def describe_inputs(mode: int, task: TaskConfig, scenario: Scenario) -> dict[str, Any]:
    """What a task's observation holds, for model.json: the task constants, the robot whose
    steps it learned (radius, decision period), the goal fields (goal and nav tasks) and
    the lidar layout (avoid and nav tasks)."""
    robot = scenario.robot
    spec: dict[str, Any] = {
        "task": dataclasses.asdict(task),
        "robot": {"radius": float(robot.radius), "dt": float(robot.dt), "units": "m; s"},
    }
    if mode in (K.MODE_GOAL, K.MODE_NAV):
        spec["goal"] = {"fields": ["d_g", "phi_g"], "units": ["m", "rad"]}
    if mode in (K.MODE_AVOID, K.MODE_NAV):
        lidar = scenario.lidar
        scan: dict[str, Any] = {
            f: getattr(lidar, f) for f in ("beams", "fov", "range_min", "range_max", "noise_std")
        }
        scan["source"] = "environment lidar config"
        scan["units"] = "m; fov in rad"
        scan["range_clip"] = float(lidar.range_max)  # ranges seen in training lie below this
        spec["scan"] = scan
    return spec


#: The env's own step cap when gymnasium's TimeLimit wrapper is the cap (never reached).
UNCAPPED_STEPS = 10**9


class ResetNeeded(DaacInputError, gym.error.ResetNeeded):
    """``step()`` before ``reset()`` (Gymnasium's ResetNeeded, and a DaacInputError)."""

    def __init__(self, problem: str) -> None:
        DaacInputError.__init__(self, problem, field="step", hint="call env.reset() first")


def check_action(action: Any, n: int) -> int:
    """One discrete action as an int in [0, n); anything else is a DaacInputError."""
    a = action
    if isinstance(a, np.ndarray) and a.shape in ((), (1,)):
        a = a.reshape(()).item()
    elif isinstance(a, np.generic):
        a = a.item()
    if isinstance(a, float) and a.is_integer():
        a = int(a)  # 3.0 is action 3
    ok = isinstance(a, int) and not isinstance(a, bool) and 0 <= a < n
    if not ok:
        shown = f"an array of shape {action.shape}" if isinstance(action, np.ndarray) else repr(a)
        raise DaacInputError(f"got {shown}", field="action", expected=f"an integer in [0, {n})")
    return int(a)


def episode_option(
    options: object, scenario: Scenario, num: int | None = None
) -> np.ndarray | None:
    """The listed episodes ``reset(options=...)`` picks, as int64 (1,) or (num,), or None.

    The single env reads ``{"episode": k}``, the vector env (``num`` robots)
    ``{"episodes": [k0, ..., k(num-1)]}``. One DaacInputError for what would run
    another episode than asked without a word: options that are not a mapping, a
    misspelt key (``episdoe``; the other env's key), an index that is not a whole
    number in [0, number of listed episodes) (a listed scenario wrapped it round, a
    float was cut), the wrong count, or a generated scenario, which lists none to pick.
    Other keys pass, as Gymnasium's envs ignore options they do not know.
    """
    key = "episode" if num is None else "episodes"
    if options is None:
        return None
    if not isinstance(options, Mapping):
        raise DaacInputError(
            f"got {type(options).__name__} {options!r}",
            field="options",
            expected=f"a dict such as {{'{key}': 0}}, or None",
        )
    reject_misspelt_keys(options, (key,), prefix="options.")
    if key not in options:
        return None
    value = options[key]
    n, count = scenario.num_episodes, 1 if num is None else num
    what = "a whole number" if num is None else f"{count} whole numbers"
    if not n:
        raise DaacInputError(
            f"scenario '{scenario.name}' draws each episode; it lists none to pick",
            field=f"options.{key}",
            expected="a file scenario's episode index (docs/scenarios.md), or no such option",
        )
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):  # a ragged list
        a = np.zeros(0)
    if num is None:
        a = a.reshape(1) if a.shape == () else a
    if a.dtype.kind not in "iu" or a.shape != (count,) or a.min() < 0 or a.max() >= n:
        raise DaacInputError(
            f"got {value!r}",
            field=f"options.{key}",
            expected=f"{what} in [0, {n}): scenario '{scenario.name}' lists {n} episode(s)",
        )
    return a.astype(np.int64)


class DaacEnv(gym.Env):
    """One robot doing one task in one scenario. Subclasses set the mode and spaces."""

    # gym.Env declares metadata an instance attribute; every env shares this one dict.
    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 5}  # noqa: RUF012
    mode: ClassVar[int]
    default_scenario: ClassVar[str]

    def __init__(
        self,
        scenario: str | Path | Scenario | None = None,
        render_mode: str | None = None,
        noise_std: float | None = None,
        lidar_range: float | None = None,
        action_set: str | Sequence[Sequence[float]] | None = None,
        **task_kwargs: Any,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.scenario = resolve_scenario(
            self.default_scenario if scenario is None else scenario,
            noise_std,
            lidar_range,
            action_set,
        )
        capped_outside = bool(task_kwargs.pop("time_limit_wrapper", False))
        own = ("scenario", "noise_std", "lidar_range", "action_set")  # named in a typo's hint
        self.task = TaskConfig.from_kwargs(own, **{**self._task_defaults(), **task_kwargs})
        core_task = self.task
        if capped_outside:
            # gymnasium.make's TimeLimit is the cap (see daac.envs._registered); self.task keeps
            # the task's own cap, which is what model.json records
            core_task = dataclasses.replace(self.task, max_episode_steps=UNCAPPED_STEPS)
        self.core = TaskCore(self.scenario, 1, self.mode, core_task)
        self.action_space = gym.spaces.Discrete(len(self.core.sim.action_table))
        self.observation_space = self._make_space()
        self.render_mode = render_mode
        self._renderer: Any = None
        self._trail: list[np.ndarray] = []
        self._idx0 = np.zeros(1, dtype=np.int64)
        self._act = np.zeros(1, dtype=np.int64)
        self._needs_reset = True
        self._reset_problem = "step() called before reset()"

    def _task_defaults(self) -> dict[str, Any]:
        return {}

    @property
    def action_table(self) -> np.ndarray:
        """(A, 2) table of (v m/s, w rad/s) per discrete action (Table 1 by default)."""
        return np.asarray(self.scenario.robot.action_array, dtype=np.float64)

    def input_spec(self) -> dict[str, Any]:
        """What the observation holds (task constants, goal fields, lidar), for model.json."""
        return describe_inputs(self.mode, self.task, self.scenario)

    def _make_space(self) -> gym.Space:
        raise NotImplementedError

    def _obs(self) -> Any:
        raise NotImplementedError

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """New episode. ``options={"episode": k}`` picks listed episode k of a file scenario."""
        ep = episode_option(options, self.scenario)  # before the seed: an error changes nothing
        super().reset(seed=seed)
        if seed is not None:
            self.core.sim.seed_noise(self.np_random)
        self.core.reset(self._idx0, self.np_random, ep)
        self._needs_reset = False
        self._trail = [self.core.sim.pose[0].copy()]
        if self.render_mode == "human":
            self.render()
        return self._obs(), self.core.info(0)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        core = self.core
        if self._needs_reset:
            raise ResetNeeded(self._reset_problem)
        self._act[0] = check_action(action, core.n_actions)
        core.step(self._act, self.np_random)
        if self.render_mode is not None:
            self._trail.append(core.sim.pose[0].copy())
        out = int(core.out.outcome[0])
        terminated = out == K.SUCCESS or out == K.COLLISION
        truncated = out == K.TIMEOUT
        if terminated or truncated:  # stepping on drove through the wall, -10 a step
            self._needs_reset = True
            self._reset_problem = "step() called after the episode ended (terminated or truncated)"
        if self.render_mode == "human":
            self.render()
        return self._obs(), float(core.out.reward[0]), terminated, truncated, core.info(0)

    def render(self) -> np.ndarray | None:
        from daac.envs.render import Renderer

        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        if self._renderer is None:
            self._renderer = Renderer(self.scenario, human=self.render_mode == "human")
        frame = self._renderer.draw(self.core, 0, np.asarray(self._trail))
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
