"""Dueling DQN agents: networks (Figs. 1-2), replay, the DQN trainer and safe checkpoints.

Layering: imports ``daac.sim`` and ``daac.envs`` only (never compose/eval/cli).
"""

from daac.agents.checkpoint import load_checkpoint, save_checkpoint
from daac.agents.config import PRESETS, DQNConfig, config_from_dict, to_dict
from daac.agents.dqn import TrainProgress, TrainResult, train
from daac.agents.networks import AvoidNet, GoalNet, MLPNet, NavNet, build_network
from daac.agents.replay import ReplayBuffer

__all__ = [
    "PRESETS",
    "AvoidNet",
    "DQNConfig",
    "GoalNet",
    "MLPNet",
    "NavNet",
    "ReplayBuffer",
    "TrainProgress",
    "TrainResult",
    "build_network",
    "config_from_dict",
    "load_checkpoint",
    "save_checkpoint",
    "to_dict",
    "train",
]
