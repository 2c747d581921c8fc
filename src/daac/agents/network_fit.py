"""Which network kinds can read each daac env's observations, and which env waypoint seeking
fits, checked when a config (either trainer's) is built.

Without this check a Goal-env config with ``network.kind: avoid`` trains a conv net over
the two goal inputs (a "2-beam scan"), and nothing says so; an Avoidance-env config with
``kind: nav`` fails only once the env is built, deep in the trainer. Envs that are not
daac's (CartPole, the tests' toy envs) are not checked here: their shape check is
``network_spec_for``'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from daac.envs import AVOID_ENV_ID, GOAL_ENV_ID, NAV_ENV_ID
from daac.errors import DaacInputError

ENV_NETWORKS: dict[str, tuple[str, ...]] = {
    GOAL_ENV_ID: ("goal", "mlp"),  # (d_g, phi_g): Fig. 1's net, or a generic MLP
    AVOID_ENV_ID: ("avoid", "mlp"),  # a 1-D scan: Fig. 2's conv net, or a generic MLP
    NAV_ENV_ID: ("nav",),  # Dict(scan, goal): only the end-to-end net reads it
}
"""The network kinds (``daac.agents.networks.NETWORKS``) each daac env's observation fits."""


def kind_misfit(env_id: str, network: Mapping[str, Any]) -> str | None:
    """What ``network.kind`` should be for ``env_id`` (``'goal' | 'mlp'``), or None if it fits."""
    kinds = ENV_NETWORKS.get(env_id)
    if kinds is None or network.get("kind") in kinds:
        return None
    return " | ".join(repr(k) for k in kinds) + f" for {env_id}"


SEEK_ENV_ID = AVOID_ENV_ID
"""The one env waypoint seeking (``seek_prob`` > 0, :mod:`daac.agents.seeker`) trains in: it
mixes a shipped Goal network into the behaviour, so in the Goal or Navigation env it would
drive the task being learned with a network already trained on it."""


def seek_misfit(env_id: str, seek_prob: float) -> str | None:
    """What ``seek_prob`` should be for ``env_id`` (``0 off daac/ObstacleAvoidance-v0``), or
    None if it fits. Both trainers' configs check it."""
    if seek_prob > 0 and env_id != SEEK_ENV_ID:
        return f"0 off {SEEK_ENV_ID}"
    return None


def env_misfit(env_id: str, kind: Any) -> str | None:
    """The daac env(s) a ``kind`` network reads, if ``env_id`` is a daac env it cannot read.

    The inverse of :data:`ENV_NETWORKS`, for a checkpoint's ``input.env_id``: a goal
    network's model.json edited to ``daac/ObstacleAvoidance-v0`` (or to a daac id that
    does not exist) gets ``'daac/GoalReaching-v0'``. Env ids outside ``daac/`` (CartPole,
    the tests' toy envs) and kinds no daac env reads are not checked, as above.
    """
    fits = [env for env, kinds in ENV_NETWORKS.items() if kind in kinds]
    if not env_id.startswith("daac/") or not fits or env_id in fits:
        return None
    return " | ".join(fits)


def check_env_id(env_id: Any, kind: Any, file: str | Path) -> None:
    """One error if a checkpoint's ``input.env_id`` (None: not recorded) is not a string or
    is a daac env a ``kind`` network cannot read (:func:`env_misfit`)."""
    if env_id is None:
        return
    fits = env_misfit(env_id, kind) if isinstance(env_id, str) else "a string"
    if fits is not None:
        raise DaacInputError(
            f"{env_id!r} is not an env a {kind!r} network reads",
            file=file,
            field="input.env_id",
            expected=fits,
        )
