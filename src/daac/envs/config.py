"""Task configuration: reward constants and episode caps (paper defaults)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np

from daac.errors import DaacInputError, did_you_mean
from daac.runtime.inputs import real_number
from daac.sim import constants as C


@dataclass(frozen=True)
class TaskConfig:
    """Reward constants and caps of the three tasks (section 4.1, Table 2).

    Attributes:
        c_reach: goal-reached distance, metres (eq. 10).
        r_reach: reward for reaching a goal (eq. 10).
        c_p: progress scale (eq. 10).
        c_t_goal: time penalty per step of the goal task (eq. 10).
        r_crash: reward of a crash (eq. 12).
        c_t_avoid: time penalty per step of the avoidance task (eq. 12).
        motion_weight: weight of eq. (12)'s motion term v cos(w) dt (the paper's is 1,
            the default). Not in the paper: with stop in the action set, eq. (12)
            prices standing still only c_t + (1 - gamma) V below the best action, so
            a larger weight makes driving worth more than waiting (docs/TRAINING.md).
        c_danger: "danger" distance in metres; listed in 4.1 but used by no
            equation. Reported as ``info["danger"] = min_range < c_danger``; our
            reading of it for training is ``crash_range`` (see docs/design.md).
        crash_range: also end the episode as a crash (R_crash) when any beam's
            true range is below this, metres; 0 = only the disc touching counts
            (the default, and always the rule of evaluation). The way gym-gazebo
            Turtlebot envs detect crashes; ``fast_avoid`` trains with c_danger.
            Beyond the lidar's range_max it is refused (every step would crash).
        max_episode_steps: step cap of the goal/avoid tasks (Table 2: 250 / 500);
            None takes the scenario's ``max_steps_per_goal``. The navigation
            task always caps each goal at the scenario's ``max_steps_per_goal``, and
            its TaskCore refuses any other value than None.
    """

    c_reach: float = C.C_REACH
    r_reach: float = C.R_REACH
    c_p: float = C.C_P
    c_t_goal: float = C.C_T_GOAL
    r_crash: float = C.R_CRASH
    c_t_avoid: float = C.C_T_AVOID
    motion_weight: float = C.MOTION_WEIGHT
    c_danger: float = C.C_DANGER
    crash_range: float = 0.0
    max_episode_steps: int | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "max_episode_steps":
                continue
            value = getattr(self, f.name)
            if not real_number(value):  # np.int64(1) is a number too
                raise DaacInputError(f"got {value!r}", field=f.name, expected="a number")
            if not math.isfinite(value):
                raise DaacInputError(
                    f"{value!r} is not a finite number", field=f.name, expected="a finite number"
                )
        if self.c_reach <= 0:
            raise DaacInputError(f"must be > 0 m, got {self.c_reach}", field="c_reach")
        if not self.motion_weight > 0:
            raise DaacInputError(
                f"must be > 0, got {self.motion_weight}",
                field="motion_weight",
                expected="a weight > 0 of eq. (12)'s motion term (1 = the paper's)",
            )
        if not self.crash_range >= 0:
            raise DaacInputError(f"must be >= 0 m, got {self.crash_range}", field="crash_range")
        if not self.c_danger >= 0:
            raise DaacInputError(f"must be >= 0 m, got {self.c_danger}", field="c_danger")
        steps = self.max_episode_steps
        if steps is not None and (
            isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1
        ):
            raise DaacInputError(
                f"got {steps!r}", field="max_episode_steps", expected="a whole number >= 1, or None"
            )

    @classmethod
    def from_kwargs(cls, env_options: Sequence[str] = (), /, **kwargs: object) -> TaskConfig:
        """Build from keyword arguments; an unknown key names the nearest valid one among
        these fields and ``env_options`` (the calling env's own keywords, e.g. lidar_range)."""
        names = [*env_options, *(f.name for f in fields(cls))]
        for k in kwargs:
            if k not in names:
                raise DaacInputError(
                    f"unknown option '{k}'",
                    field=k,
                    expected=f"one of {', '.join(names)}",
                    hint=did_you_mean(k, names),
                )
        return cls(**kwargs)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, object]:
        return asdict(self)
