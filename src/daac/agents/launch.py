"""One way in for every training front end (``daac train``, ``daac sweep``): a preset name,
config overrides and a run folder in, a finished run out.

Two trainers sit behind the presets: the DQN + replay trainer (``daac.agents.dqn``; the
paper's Table 2 presets and the earlier fast_* ones) and the fast Q(lambda) trainer
(``daac.agents.pqn``; the pqn_* presets). Front ends never need to know which.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Collection, Iterator, Mapping
from pathlib import Path
from typing import Any

from daac.agents.config import FIELD_NAMES, PRESETS, DQNConfig, config_from_dict
from daac.agents.pqn_config import FIELD_NAMES as PQN_FIELDS
from daac.agents.pqn_config import PQN_PRESETS, PQNConfig, pqn_config_from_dict
from daac.envs import AVOID_ENV_ID, GOAL_ENV_ID, NAV_ENV_ID
from daac.errors import DaacInputError, did_you_mean, unknown_choice

SKILL_ENVS: dict[str, str] = {"goal": GOAL_ENV_ID, "avoid": AVOID_ENV_ID, "e2e": NAV_ENV_ID}
"""The env each skill trains on; a preset of another env is refused."""
SKILL_NETWORKS: dict[str, str] = {"goal": "goal", "avoid": "avoid", "e2e": "nav"}
"""The network kind each skill trains (what eval, compose and export load it as)."""

DEFAULT_PRESETS: dict[str, str] = {"goal": "pqn_goal", "avoid": "pqn_avoid_ln", "e2e": "fast_e2e"}
"""What ``daac train SKILL`` uses without ``--preset`` (docs/TRAINING.md, "Fast presets")."""

TrainConfig = DQNConfig | PQNConfig


def preset_names() -> list[str]:
    """Every training preset."""
    return [*PRESETS, *PQN_PRESETS]


def skill_presets(skill: str) -> list[str]:
    """The presets that train ``skill``'s env, sorted."""
    configs: dict[str, TrainConfig] = {**PRESETS, **PQN_PRESETS}
    return sorted(name for name, c in configs.items() if c.env_id == SKILL_ENVS[skill])


def config_fields(preset: str | None = None) -> tuple[str, ...]:
    """Every key ``preset`` can be overridden with (all trainers' keys without a preset)."""
    if preset in PQN_PRESETS:
        return PQN_FIELDS
    if preset in PRESETS:
        return FIELD_NAMES
    return tuple(dict.fromkeys((*FIELD_NAMES, *PQN_FIELDS)))


def default_preset(skill: str) -> str:
    """The preset ``daac train SKILL`` uses without ``--preset``."""
    return DEFAULT_PRESETS[skill]


RESUME_PRESETS: dict[str, dict[str, str]] = {
    "dqn": {"goal": "fast_goal", "avoid": "fast_avoid", "e2e": "fast_e2e"},
    "pqn": {"goal": "pqn_goal", "avoid": "pqn_avoid"},
}
"""A preset of each trainer per skill: what resumes a run when --preset is not given
(its saved config is laid over the preset whole, so only the trainer matters)."""


def resume_preset(skill: str, saved: Mapping[str, Any], preset: str | None, file: Path) -> str:
    """The preset that resumes a run whose saved config is ``saved`` (``--preset`` if given).

    Raises:
        DaacInputError: ``preset`` belongs to the other trainer.
    """
    trainer = "pqn" if saved.get("trainer") == "pqn" else "dqn"
    if preset is None:
        if skill not in RESUME_PRESETS[trainer]:
            raise DaacInputError(
                f"the run was trained by the {trainer} trainer, which has no {skill} preset",
                file=file,
                field="config.trainer",
            )
        return RESUME_PRESETS[trainer][skill]
    theirs = "pqn" if preset in PQN_PRESETS else "dqn"
    if theirs != trainer:
        raise DaacInputError(
            f"the run was trained by the {trainer} trainer, but preset '{preset}' is a"
            f" {theirs} one",
            file=file,
            field="--preset",
            expected=f"a {trainer} preset, or no --preset (the run's own trainer)",
        )
    return preset


def build_config(
    skill: str,
    preset: str | None,
    overrides: Mapping[str, Any],
    *,
    file: str | Path | None = None,
    origin: str | None = None,
    given: Collection[str] | None = None,
) -> TrainConfig:
    """The config of ``preset`` (default: the skill's) with ``overrides`` laid over it.

    ``origin`` names the base in errors (default ``preset 'NAME'``; a resumed run's folder).
    ``given``: the keys of ``overrides`` the user wrote (--config, --set), so a wrong
    ``env_id`` among them is named as theirs, not blamed on the base (None: not known).

    Raises:
        DaacInputError: unknown preset or key, a bad value, a preset for another env, a
            network kind the skill does not train (``network.kind``), or more
            ``torch_threads`` than this machine has CPUs.
    """
    name = preset or default_preset(skill)
    want = SKILL_ENVS[skill]
    env_id = overrides.get("env_id", want)
    if "env_id" in (given or ()) and env_id != want:  # before the network is checked on it
        raise env_id_error(str(env_id), skill, file)
    config: TrainConfig
    if name in PQN_PRESETS:
        config = pqn_config_from_dict(dict(overrides), base=name, file=file)
    elif name in PRESETS:
        config = config_from_dict(dict(overrides), base=name, file=file)
    else:
        raise unknown_choice("preset", name, preset_names(), field="preset")
    if config.env_id != want:
        raise DaacInputError(
            f"{origin or f'preset {name!r}'} trains {config.env_id}, not the {skill} skill",
            file=file,
            field="preset",
            expected="a preset of the skill: " + ", ".join(skill_presets(skill)),
        )
    cpus = os.cpu_count()
    if cpus is not None and config.torch_threads > cpus:  # a saved run resumes with --set
        raise DaacInputError(
            f"{config.torch_threads} is more than this machine's {cpus} CPUs",
            file=file,
            field="torch_threads",
            expected=f"1..{cpus}: more threads than cores only slow the updates",
        )
    kind = config.network.get("kind")
    if kind != SKILL_NETWORKS[skill]:
        raise DaacInputError(
            f"network kind {kind!r} does not fit the {skill} skill ({want})",
            file=file,
            field="network.kind",
            expected=repr(SKILL_NETWORKS[skill]),
        )
    return config


def env_id_error(env_id: str, skill: str, file: str | Path | None) -> DaacInputError:
    """The error for a config's ``env_id`` that is not ``skill``'s env."""
    want = SKILL_ENVS[skill]
    others = {env: name for name, env in SKILL_ENVS.items()}
    if env_id in others:
        problem = f"{env_id} is the {others[env_id]} skill's env, not the {skill} skill's"
    elif _registered(env_id):
        problem = f"{env_id} is not the env of a daac skill"
    else:
        problem = f"unknown env {env_id!r}"
    return DaacInputError(
        problem,
        file=file,
        field="env_id",
        expected=f"{want} for the {skill} skill",
        hint=None if env_id in others else did_you_mean(env_id, [want]),  # the only right one
    )


def _registered(env_id: str) -> bool:
    """Whether ``env_id`` is a Gymnasium env (the daac ones registered first)."""
    import gymnasium

    import daac.envs  # noqa: F401  # registers the daac/* ids

    return env_id in gymnasium.envs.registry


Refuse = Callable[[str, Exception], DaacInputError]
"""How a build before training names what it refuses: (the config field being built,
``env_kwargs`` or ``network``, and the error raised) -> the error to raise instead."""

_BUILD_ERRORS = (DaacInputError, TypeError, ValueError)  # what an env or a layer raises


@contextlib.contextmanager
def one_sub_env(config: TrainConfig, refuse: Refuse) -> Iterator[tuple[Any, Any, int, Any]]:
    """``config``'s env with one sub-env, built as training builds it first and closed on
    exit: (the envs, their one-env config, the action count, the observation shape). What
    building it refuses is raised as ``refuse("env_kwargs", exc)``. ``daac train`` checks a
    config with it before a run folder is made, the sweep's check before Ray starts."""
    import dataclasses

    import gymnasium

    from daac.agents.pqn import env_config
    from daac.agents.vecenv import make_vector_env, obs_shape

    one = (
        dataclasses.replace(config, num_envs=1)
        if isinstance(config, DQNConfig)
        else env_config(config, 1)
    )
    try:
        envs = make_vector_env(one)
    except _BUILD_ERRORS as exc:
        raise refuse("env_kwargs", exc) from None
    try:
        space = envs.single_action_space
        assert isinstance(space, gymnasium.spaces.Discrete)  # make_vector_env refuses any other
        yield envs, one, int(space.n), obs_shape(envs.single_observation_space)
    finally:
        envs.close()


def config_network(config: TrainConfig, shape: Any, actions: int, refuse: Refuse) -> Any:
    """``config.network`` built for observations of ``shape`` and ``actions`` outputs; what
    it refuses is raised as ``refuse("network", exc)``."""
    from daac.agents.networks import build_network, network_spec_for

    try:
        return build_network(network_spec_for(config.network, shape, actions))
    except _BUILD_ERRORS as exc:
        raise refuse("network", exc) from None


def config_replay(config: TrainConfig, shape: Any, actions: int, refuse: Refuse) -> None:
    """A DQN config's replay must fit in this machine's memory (it is preallocated, all
    of it at the start); one that does not is raised as ``refuse("buffer_size", exc)``.
    The Q(lambda) trainer keeps no replay."""
    from daac.agents.partner import stored_shape
    from daac.agents.replay import check_replay_fits

    if not isinstance(config, DQNConfig):
        return
    composed = config.seek_target == "composed" and isinstance(shape, tuple)
    stored = stored_shape(shape, actions) if composed else shape  # what its rows hold
    try:
        check_replay_fits(config.buffer_size, stored)
    except DaacInputError as exc:
        raise refuse("buffer_size", exc) from None


def check_buildable(config: TrainConfig, *, file: str | Path | None = None) -> None:
    """Build ``config``'s env (one sub-env) and network once, as training would first.

    Run before a run folder is made; what the env or the network refuses, and a replay
    too large for this machine, is one error naming ``file`` (the --config file) and the
    key as written there: ``env_kwargs.KEY``, ``network.KEY`` or ``buffer_size``.

    Raises:
        DaacInputError: an ``env_kwargs`` entry the env refuses, a ``network`` entry
            the network refuses (an error naming a file of its own, such as a
            scenario file, is passed on unchanged), or a ``buffer_size`` too large.
    """

    def refuse(top: str, exc: Exception) -> DaacInputError:
        return _under(top, exc, getattr(config, top), file)

    with one_sub_env(config, refuse) as (_envs, _one, actions, shape):
        config_replay(config, shape, actions, refuse)
        config_network(config, shape, actions, refuse)


def _under(
    top: str, exc: Exception, given: Mapping[str, Any], file: str | Path | None
) -> DaacInputError:
    """``exc``, raised building the config field ``top``, at the key the user wrote under it:
    the env's ``lidar.noise_std`` is ``env_kwargs.noise_std``; ``network.hiden`` stays."""
    if not isinstance(given, Mapping):  # a scalar field (buffer_size): the field itself
        given = {}
    if not isinstance(exc, DaacInputError):  # an env or layer that checks no types itself
        what = "the env" if top == "env_kwargs" else "the network"
        return DaacInputError(f"refused by {what}: {exc}", file=file, field=top)
    if exc.file is not None:  # the error of a file named there (a scenario file)
        return exc
    field = exc.field or ""
    parts = field.split(".")
    key = next((k for k in (field, parts[-1], parts[0]) if k in given), None)
    if key is not None:
        field = f"{top}.{key}"
    elif field in FIELD_NAMES or field in PQN_FIELDS:  # from another config field
        pass
    elif not (field == top or field.startswith((f"{top}.", f"{top}["))):
        field = f"{top}.{field}" if field else top
    return DaacInputError(exc.problem, file=file, field=field, expected=exc.expected, hint=exc.hint)


def run_training(
    config: TrainConfig, run_dir: str | Path, *, resume: bool = False, progress: bool = True
) -> dict[str, Any]:
    """Train ``config`` into ``run_dir`` (resuming it if asked); the run's result as a dict."""
    if isinstance(config, PQNConfig):
        from daac.agents.pqn import train_pqn

        return train_pqn(config, run_dir, resume=resume, progress=progress)
    from daac.agents.dqn import train

    return train(config, run_dir, resume=resume, progress=progress).to_dict()
