"""LayerNorm before every ReLU: the one change PQN needs to learn without a target network.

Gallici et al. 2024 ("Simplifying Deep Temporal Difference Learning", sec. 4) show that
LayerNorm after each hidden layer keeps off-policy TD stable without replay or a target
network. The paper we reproduce has no normalisation (Figs. 1, 2), so this is opt-in
(``network.layer_norm: true``, default off): the layer widths, strides and streams stay
the paper's, with a LayerNorm (its own scale and shift) between each hidden layer and its
ReLU. Conv layers are normalised over their channels at each beam position, as PQN's
convolutional nets do (LayerNorm over the last, channel axis of NHWC maps).
"""

from __future__ import annotations

import torch
from torch import nn


class ChannelNorm(nn.Module):
    """LayerNorm over the channels of a (B, C, L) conv map, at each of the L positions."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(x.transpose(1, 2)).transpose(1, 2)


def with_layer_norm(seq: nn.Sequential) -> nn.Sequential:
    """``seq`` with a LayerNorm (ChannelNorm after a Conv1d) inserted before every ReLU.

    The layers are the same objects; only the Sequential's indices (state-dict keys) change.
    """
    out: list[nn.Module] = []
    last: nn.Module | None = None
    for m in seq:
        if isinstance(m, nn.ReLU):
            if isinstance(last, nn.Conv1d):
                out.append(ChannelNorm(last.out_channels))
            elif isinstance(last, nn.Linear):
                out.append(nn.LayerNorm(last.out_features))
            else:
                raise ValueError(f"no layer to normalise before a ReLU after {last!r}")
        out.append(m)
        last = m
    return nn.Sequential(*out)
