"""One way in for every training front end (``daac train``, ``daac sweep``): a preset name,
config overrides and a run folder in, a finished run out.

Keeps the command line and the sweep from knowing which trainer a preset uses.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from daac.agents.config import FIELD_NAMES, PRESETS, DQNConfig, config_from_dict
from daac.errors import DaacInputError

SKILL_ENVS: dict[str, str] = {"goal": GOAL_ENV_ID, "avoid": AVOID_ENV_ID, "e2e": NAV_ENV_ID}
"""The env each skill trains on; a preset of another env is refused."""


def preset_names() -> list[str]:
    """Every training preset."""
    return list(PRESETS)


def config_fields() -> tuple[str, ...]:
    """Every key a preset can be overridden with."""
    return FIELD_NAMES


def default_preset(skill: str) -> str:
    """The preset ``daac train SKILL`` uses without ``--preset``."""
    return f"fast_{skill}"


def build_config(
    skill: str,
    preset: str | None,
    overrides: Mapping[str, Any],
    *,
    file: str | Path | None = None,
) -> DQNConfig:
    """The config of ``preset`` (default: the skill's) with ``overrides`` laid over it.

    Raises:
        DaacInputError: unknown preset or key, a bad value, or a preset for another env.
    """
    name = preset or default_preset(skill)
    config = config_from_dict(dict(overrides), base=name, file=file)
    want = SKILL_ENVS[skill]
    if config.env_id != want:
        raise DaacInputError(
            f"preset '{name}' trains {config.env_id}, not the {skill} skill",
            file=file,
            field="preset",
            expected=", ".join(sorted(PRESETS)),
        )
    return config


def run_training(
    config: DQNConfig, run_dir: str | Path, *, resume: bool = False, progress: bool = True
) -> dict[str, Any]:
    """Train ``config`` into ``run_dir`` (resuming it if asked); the run's result as a dict."""
    from daac.agents.dqn import train

    return train(config, run_dir, resume=resume, progress=progress).to_dict()
