"""What a finished run leaves in ``run_dir``: the model checkpoint and ``result.json``.

The checkpoint (:mod:`daac.agents.checkpoint`) carries, besides the weights, what a
user of the network needs: the input it expects, the (v, w) action table, the config,
the run's figures, versions and the git commit. One writer for both trainers (the DQN's
:class:`TrainResult`, the PQN's result dict), apart from their loops so each loop's file
stays one subject and the two checkpoints cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from gymnasium.vector import VectorEnv

from daac.agents.checkpoint import atomic_write_json, save_checkpoint
from daac.agents.config import DQNConfig
from daac.agents.networks import DuelingNet
from daac.agents.pqn_config import PQNConfig
from daac.agents.runlog import TrainResult, git_commit, versions
from daac.agents.vecenv import action_table, input_spec


def write_outputs(
    result: TrainResult | Mapping[str, Any],
    model: DuelingNet,
    envs: VectorEnv,
    num_actions: int,
    config: DQNConfig | PQNConfig,
) -> None:
    """``model_dir`` (the final model and its metadata), then ``run_dir/result.json``.

    ``result`` is the DQN's :class:`TrainResult` or the PQN's JSON-able result dict;
    either way it holds ``run_dir`` and ``model_dir``, which the checkpoint's ``metrics``
    leave out and result.json keeps.
    """
    doc = result.to_dict() if isinstance(result, TrainResult) else dict(result)
    metrics = {k: v for k, v in doc.items() if k not in ("run_dir", "model_dir")}
    net = model.spec
    inputs = input_spec(envs, net["obs_offset"], net["obs_scale"], config.env_id)
    save_checkpoint(
        Path(doc["model_dir"]),
        model,
        {
            "input": inputs,
            "actions": action_table(envs, num_actions),
            "config": config.to_dict(),
            "metrics": metrics,
            "versions": versions(),
            "git_commit": git_commit(),
        },
    )
    atomic_write_json(Path(doc["run_dir"]) / "result.json", doc)
