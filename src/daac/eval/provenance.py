"""Provenance of a result file: which code, which weights, which constants, which seed.

Every result JSON (``daac eval --json``, ``daac bench``'s results.json) carries
a ``provenance`` block, so a number can be traced to what produced it:
the package version, the git commit of the source tree where known, each
policy's constants (the setup's k_D, c_T, D_g, d_l) and the SHA-256 of every
network's weights file, the seed and the lidar noise.
"""

from __future__ import annotations

import importlib.metadata
import platform
from collections.abc import Mapping
from typing import Any

from daac.eval.policy import Policy


def package_version() -> str | None:
    """The installed daac version, or None when it is not installed."""
    try:
        return importlib.metadata.version("daac")
    except importlib.metadata.PackageNotFoundError:
        return None


def _wrapped(policy: object, attr: str) -> Any:
    """``policy.attr``, else that of the policy it wraps (``inner``: the shield, the planner)."""
    seen: set[int] = set()
    while policy is not None and id(policy) not in seen:
        seen.add(id(policy))
        value = getattr(policy, attr, None)
        if value is not None:
            return value
        policy = getattr(policy, "inner", None)
    return None


def policy_provenance(policy: Policy) -> dict[str, Any]:
    """A policy's name, constants (``params``), networks (``weights``: name -> sha256) and setup.

    A wrapper (``+shield``, ``+planner``) has no networks or setup of its own:
    those of the policy it wraps are its (``inner``, followed down).
    """
    out: dict[str, Any] = {"name": policy.name}
    params = getattr(policy, "params", None)
    if isinstance(params, Mapping):
        out["params"] = dict(params)
    weights = _wrapped(policy, "weights")
    if isinstance(weights, Mapping):
        out["weights"] = dict(weights)
    setup = _wrapped(policy, "setup")
    if setup is not None:
        out["setup"] = setup
    return out


def provenance(
    policies: Mapping[str, Policy] | Policy,
    *,
    seed: int | None,
    noise_std: float | None,
    **extra: Any,
) -> dict[str, Any]:
    """The provenance block of a result file (``extra``: more fields, e.g. the scenario)."""
    from daac.agents.runlog import git_commit

    if not isinstance(policies, Mapping):
        policies = {policies.name: policies}
    return {
        "daac_version": package_version(),
        "git_commit": git_commit(),
        "python": platform.python_version(),
        "seed": seed,
        "noise_std": noise_std,
        **extra,
        "policies": {k: policy_provenance(p) for k, p in policies.items()},
    }
