"""The networks' building blocks: input types and scales, the dueling combination, layer stacks.

What every dueling network of :mod:`daac.agents.networks` is made of (FC stacks, the
scan's 1-D conv stack, eq. (8)'s combination) and the input scales they default to;
kept apart from the networks themselves so each file stays one subject.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import nn

from daac.sim import constants as C

Obs = torch.Tensor | Mapping[str, torch.Tensor]
ObsShape = tuple[int, ...] | dict[str, tuple[int, ...]]  # per-env shape; a dict for Dict spaces

# Input scales (not in the paper; chosen so typical inputs land in about [-1, 1]).
GOAL_DIST_SCALE: float = 5.0  # metres; sec. 4.1 goals lie in a 10 x 10 m square around the start
GOAL_ANGLE_SCALE: float = math.pi  # radians; phi_g in [-pi, pi]
SCAN_SCALE: float = C.LIDAR_RANGE_MAX  # metres; sec. 4.1 range [0.06, 4.0] m

# (out_channels, kernel, stride, padding) per Conv1d: 108 -> 54 -> 27 beams, 32 channels.
DEFAULT_CONVS: tuple[tuple[int, int, int, int], ...] = ((16, 5, 2, 2), (32, 3, 2, 1))


def dueling_combine(value: torch.Tensor, advantage: torch.Tensor) -> torch.Tensor:
    """``Q = V + (A - mean_a A)`` (eqs. 8, 9, 11); value (B, 1), advantage (B, A)."""
    return value + advantage - advantage.mean(dim=1, keepdim=True)


def mlp(in_dim: int, widths: Sequence[int], out_dim: int | None) -> tuple[nn.Sequential, int]:
    """FC + ReLU layers of ``widths``, then an optional linear output; returns (net, out width)."""
    layers: list[nn.Module] = []
    d = in_dim
    for w in widths:
        layers += [nn.Linear(d, int(w)), nn.ReLU()]
        d = int(w)
    if out_dim is not None:
        layers.append(nn.Linear(d, out_dim))
        d = out_dim
    return nn.Sequential(*layers), d


def conv_stack(beams: int, convs: Sequence[Sequence[int]]) -> tuple[nn.Sequential, int, int]:
    """1-D conv + ReLU layers over a (B, 1, beams) scan; returns (net, channels, length)."""
    layers: list[nn.Module] = []
    ch, length = 1, beams
    for spec in convs:
        out, k, s, p = (int(x) for x in spec)
        layers += [nn.Conv1d(ch, out, kernel_size=k, stride=s, padding=p), nn.ReLU()]
        length = (length + 2 * p - k) // s + 1
        if length < 1:
            raise ValueError(f"conv stack {list(convs)} shrinks {beams} beams to nothing")
        ch = out
    return nn.Sequential(*layers), ch, length


def floats(values: Any, n: int, name: str) -> list[float]:
    """``values`` as a list of ``n`` floats (a scalar is broadcast)."""
    if isinstance(values, (int, float)):
        return [float(values)] * n
    out = [float(v) for v in values]
    if len(out) != n:
        raise ValueError(f"{name} needs {n} values, got {len(out)}")
    return out


class ScanConv(nn.Module):
    """Shared 1-D conv stack of the Avoidance and Nav networks: (B, beams) -> (B, C * L)."""

    def __init__(self, beams: int, convs: Sequence[Sequence[int]]) -> None:
        super().__init__()
        self.net, self.channels, self.length = conv_stack(beams, convs)
        self.out_dim = self.channels * self.length

    def forward(self, scan: torch.Tensor) -> torch.Tensor:
        return self.net(scan.unsqueeze(1)).flatten(1)
