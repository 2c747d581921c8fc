"""What a finished DQN run leaves in ``run_dir``: the model checkpoint and ``result.json``.

The checkpoint (:mod:`daac.agents.checkpoint`) carries, besides the weights, what a
user of the network needs: the input it expects, the (v, w) action table, the config,
the run's figures, versions and the git commit. Apart from :mod:`daac.agents.dqn` so
the loop's file stays one subject.
"""

from __future__ import annotations

from gymnasium.vector import VectorEnv

from daac.agents.checkpoint import atomic_write_json, save_checkpoint
from daac.agents.config import DQNConfig
from daac.agents.networks import DuelingNet
from daac.agents.runlog import TrainResult, git_commit, versions
from daac.agents.vecenv import action_table, input_spec


def write_outputs(
    result: TrainResult, model: DuelingNet, envs: VectorEnv, num_actions: int, config: DQNConfig
) -> None:
    """``result.model_dir`` (the final model and its metadata), then ``run_dir/result.json``."""
    metrics = result.to_dict()
    del metrics["run_dir"], metrics["model_dir"]
    net = model.spec
    inputs = input_spec(envs, net["obs_offset"], net["obs_scale"], config.env_id)
    save_checkpoint(
        result.model_dir,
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
    atomic_write_json(result.run_dir / "result.json", result.to_dict())
