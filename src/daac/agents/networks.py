"""Dueling Q-networks: Goal (Fig. 1), Avoidance (Fig. 2), end-to-end Nav, generic MLP.

Every network:

* returns ``Q`` of shape (B, A) from ``forward(obs)`` and ``(Q, V)`` from
  ``q_and_v(obs)``; ``V`` (B,) is the value-stream output, which DAAC needs on
  its own (eqs. 15-16);
* combines the streams as ``Q = V + (A - mean_a A)``, eqs. (8), (9), (11);
* owns its input scaling: buffers ``obs_offset`` and ``obs_scale`` (saved with
  the weights) map raw observations (metres, radians) to ``(obs - offset) /
  scale`` inside ``forward``, so a checkpoint is used exactly as trained;
* describes itself with ``spec``, a JSON-able dict that
  :func:`build_network` turns back into the same architecture.

The blocks they are built of (and the input scales, ``Obs``, ``dueling_combine``) live in
:mod:`daac.agents.network_blocks`; they are importable from here as before.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from typing import Any

import torch
from torch import nn

from daac.agents.layernorm import with_layer_norm
from daac.agents.network_blocks import (
    DEFAULT_CONVS,
    GOAL_ANGLE_SCALE,
    GOAL_DIST_SCALE,
    SCAN_SCALE,
    Obs,
    ObsShape,
    ScanConv,
    dueling_combine,
    floats,
    mlp,
)
from daac.agents.network_sizes import check_sizes
from daac.errors import DaacInputError, did_you_mean
from daac.sim import constants as C


class DuelingNet(nn.Module):
    """Base: scaling buffers, two dueling streams over ``features(x)``, Q/V outputs."""

    kind: str = "base"
    layer_norm: bool = False
    obs_offset: torch.Tensor  # buffers (register_buffer), typed for the checker
    obs_scale: torch.Tensor

    def __init__(
        self,
        feature_dim: int,
        num_actions: int,
        value: Sequence[int],
        advantage: Sequence[int],
        obs_offset: Sequence[float],
        obs_scale: Sequence[float],
    ) -> None:
        super().__init__()
        if num_actions < 1:
            raise ValueError(f"num_actions must be >= 1, got {num_actions}")
        scale = torch.tensor(list(obs_scale), dtype=torch.float32)
        if not bool(torch.all(scale != 0)):
            raise ValueError("obs_scale must be non-zero")
        self.num_actions = int(num_actions)
        self.value_widths = [int(w) for w in value]
        self.advantage_widths = [int(w) for w in advantage]
        self.register_buffer("obs_offset", torch.tensor(list(obs_offset), dtype=torch.float32))
        self.register_buffer("obs_scale", scale)
        self.value, _ = mlp(feature_dim, self.value_widths, 1)
        self.advantage, _ = mlp(feature_dim, self.advantage_widths, self.num_actions)

    # -- to be provided by subclasses ---------------------------------------------
    def flat_input(self, obs: Obs) -> torch.Tensor:
        """The raw observation as one (B, D) float tensor (D = len(obs_scale))."""
        assert isinstance(obs, torch.Tensor)
        return obs.reshape(obs.shape[0], -1) if obs.dim() > 1 else obs.reshape(1, -1)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Shared layers over the scaled (B, D) input -> (B, feature_dim)."""
        raise NotImplementedError

    @property
    def spec(self) -> dict[str, Any]:
        """A JSON-able description; ``build_network(spec)`` rebuilds this architecture."""
        raise NotImplementedError

    @classmethod
    def env_fields(cls, obs_shape: ObsShape, num_actions: int) -> dict[str, Any]:
        """The spec entries an env with this observation shape fixes (input size, actions).

        Raises:
            DaacInputError: this network cannot read such observations.
        """
        return {"num_actions": int(num_actions)}

    # -- shared ---------------------------------------------------------------------
    def scale(self, obs: Obs) -> torch.Tensor:
        """Raw observation -> scaled (B, D) network input, ``(obs - offset) / scale``."""
        x = self.flat_input(obs).to(self.obs_scale.dtype)
        return (x - self.obs_offset) / self.obs_scale

    def q_and_v(self, obs: Obs) -> tuple[torch.Tensor, torch.Tensor]:
        """Q (B, A) and the value-stream output V (B,) for raw observations."""
        h = self.features(self.scale(obs))
        v = self.value(h)
        q = dueling_combine(v, self.advantage(h))
        return q, v.squeeze(1)

    def forward(self, obs: Obs) -> torch.Tensor:
        """Q-values (B, A) for raw observations."""
        return self.q_and_v(obs)[0]

    def _normalise(self, *trunks: tuple[nn.Module, str]) -> None:
        """LayerNorm before every ReLU of both streams and of each ``owner.name`` in
        ``trunks`` (off by default, not in the paper; ``daac.agents.layernorm``: what PQN
        needs without a target network). The layers stay the same; the spec records it."""
        self.layer_norm = True
        for mod, name in ((self, "value"), (self, "advantage"), *trunks):
            setattr(mod, name, with_layer_norm(getattr(mod, name)))

    def _with_norm(self, spec: dict[str, Any]) -> dict[str, Any]:
        """``spec`` + ``layer_norm: true`` if set (specs and checkpoints without it unchanged)."""
        return {**spec, "layer_norm": True} if self.layer_norm else spec

    def _common_spec(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "num_actions": self.num_actions,
            "value": list(self.value_widths),
            "advantage": list(self.advantage_widths),
            "obs_offset": [float(v) for v in self.obs_offset.tolist()],
            "obs_scale": [float(v) for v in self.obs_scale.tolist()],
        }


class MLPNet(DuelingNet):
    """Generic dueling MLP over a flat vector observation (tests, CartPole, ...).

    Shared FC layers ``shared`` (ReLU), then value/advantage FC streams.
    Scaling defaults to identity. ``layer_norm`` (off by default) puts a LayerNorm before
    every ReLU, as the Avoidance network's option does.
    """

    kind = "mlp"

    def __init__(
        self,
        obs_dim: int,
        num_actions: int,
        shared: Sequence[int] = (64, 64),
        value: Sequence[int] = (64,),
        advantage: Sequence[int] = (64,),
        obs_offset: Sequence[float] | float = 0.0,
        obs_scale: Sequence[float] | float = 1.0,
        layer_norm: bool = False,
    ) -> None:
        self.obs_dim = int(obs_dim)
        self.shared_widths = [int(w) for w in shared]
        body, feat = mlp(self.obs_dim, self.shared_widths, None)
        super().__init__(
            feature_dim=feat,
            num_actions=num_actions,
            value=value,
            advantage=advantage,
            obs_offset=floats(obs_offset, self.obs_dim, "obs_offset"),
            obs_scale=floats(obs_scale, self.obs_dim, "obs_scale"),
        )
        self.shared = body
        if layer_norm:
            self._normalise((self, "shared"))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Shared FC layers."""
        return self.shared(x)

    @property
    def spec(self) -> dict[str, Any]:
        """JSON-able architecture description."""
        spec = {**self._common_spec(), "obs_dim": self.obs_dim, "shared": list(self.shared_widths)}
        return self._with_norm(spec)

    @classmethod
    def env_fields(cls, obs_shape: ObsShape, num_actions: int) -> dict[str, Any]:
        """Action count and ``obs_dim``, the flattened observation size."""
        shape = _flat_shape(obs_shape, cls.kind)
        return {"num_actions": int(num_actions), "obs_dim": math.prod(shape)}


class GoalNet(MLPNet):
    """Goal network (Fig. 1, eq. 9): input (d_g [m], phi_g [rad]) -> Q over the actions.

    Shared FC [64, 64] (ReLU), value stream FC [64] -> 1, advantage stream
    FC [64] -> A (widths are not in the paper; all configurable). Inputs are
    scaled to (d_g / 5 m, phi_g / pi). ``layer_norm``: as :class:`MLPNet`'s (default off).
    """

    kind = "goal"

    def __init__(
        self,
        num_actions: int = C.NUM_ACTIONS,  # Table 1
        shared: Sequence[int] = (64, 64),
        value: Sequence[int] = (64,),
        advantage: Sequence[int] = (64,),
        obs_offset: Sequence[float] | float = 0.0,
        obs_scale: Sequence[float] | float = (GOAL_DIST_SCALE, GOAL_ANGLE_SCALE),
        obs_dim: int = 2,
        layer_norm: bool = False,
    ) -> None:
        if int(obs_dim) != 2:
            raise ValueError(f"GoalNet takes (d_g, phi_g): obs_dim must be 2, got {obs_dim}")
        super().__init__(
            2, num_actions, shared, value, advantage, obs_offset, obs_scale, layer_norm
        )

    @classmethod
    def env_fields(cls, obs_shape: ObsShape, num_actions: int) -> dict[str, Any]:
        """Action count; the observation must be (d_g, phi_g)."""
        if obs_shape != (2,):
            raise DaacInputError(
                f"a goal network needs a (2,) observation, the env gives {obs_shape}",
                field="network.kind",
            )
        return {"num_actions": int(num_actions)}


class AvoidNet(DuelingNet):
    """Avoidance network (Fig. 2, eq. 11): 108-beam scan [m] -> Q over the actions.

    Default layers (kernel sizes/strides are not in the paper; chosen to give
    its 27 x 32 feature map):

    * Conv1d(1, 16, kernel 5, stride 2, padding 2) + ReLU: 108 -> 54 beams
    * Conv1d(16, 32, kernel 3, stride 2, padding 1) + ReLU: 54 -> 27 beams
    * flatten 27 x 32 = 864
    * value stream FC [256] -> 1, advantage stream FC [256] -> A

    Ranges are scaled by 1 / 4 m (the lidar's range_max) inside ``forward``.
    ``layer_norm`` (off by default, not in the paper) puts a LayerNorm before every ReLU
    (``DuelingNet._normalise``).
    """

    kind = "avoid"

    def __init__(
        self,
        num_actions: int = C.NUM_ACTIONS,  # Table 1
        beams: int = C.LIDAR_BEAMS,  # sec. 4.1
        convs: Sequence[Sequence[int]] = DEFAULT_CONVS,
        value: Sequence[int] = (256,),
        advantage: Sequence[int] = (256,),
        obs_offset: Sequence[float] | float = 0.0,
        obs_scale: Sequence[float] | float = SCAN_SCALE,
        layer_norm: bool = False,
    ) -> None:
        self.beams = int(beams)
        self.convs = [[int(x) for x in c] for c in convs]
        conv = ScanConv(self.beams, self.convs)
        super().__init__(
            feature_dim=conv.out_dim,
            num_actions=num_actions,
            value=value,
            advantage=advantage,
            obs_offset=floats(obs_offset, self.beams, "obs_offset"),
            obs_scale=floats(obs_scale, self.beams, "obs_scale"),
        )
        self.conv = conv
        if layer_norm:
            self._normalise((conv, "net"))

    @property
    def feature_shape(self) -> tuple[int, int]:
        """(length, channels) of the conv output, 27 x 32 with the defaults."""
        return self.conv.length, self.conv.channels

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Conv stack, flattened."""
        return self.conv(x)

    @property
    def spec(self) -> dict[str, Any]:
        """JSON-able architecture description."""
        spec = {**self._common_spec(), "beams": self.beams, "convs": [list(c) for c in self.convs]}
        return self._with_norm(spec)

    @classmethod
    def env_fields(cls, obs_shape: ObsShape, num_actions: int) -> dict[str, Any]:
        """Action count and ``beams``, the scan length."""
        return {"num_actions": int(num_actions), "beams": int(_flat_shape(obs_shape, cls.kind)[0])}


class NavNet(DuelingNet):
    """End-to-end navigation network over ``{"scan": (B, beams), "goal": (B, 2)}``.

    The scan goes through the Avoidance conv stack (default 864 features), the
    goal (d_g, phi_g) through FC ``goal_layers`` (default [64]); the two are
    concatenated, passed through FC ``shared`` (default [256]) and then the
    value/advantage streams (default [256] each). ``obs_offset``/``obs_scale``
    cover the concatenation ``[scan..., d_g, phi_g]`` (scan / 4 m, d_g / 5 m,
    phi_g / pi by default). Used by the end-to-end baseline, not by DAAC. ``layer_norm``
    (off by default, not in the paper): a LayerNorm before every ReLU of the conv stack,
    the goal layers, the shared layers and both streams, as the Avoidance network's option.
    """

    kind = "nav"

    def __init__(
        self,
        num_actions: int = C.NUM_ACTIONS,  # Table 1
        beams: int = C.LIDAR_BEAMS,  # sec. 4.1
        convs: Sequence[Sequence[int]] = DEFAULT_CONVS,
        goal_layers: Sequence[int] = (64,),
        shared: Sequence[int] = (256,),
        value: Sequence[int] = (256,),
        advantage: Sequence[int] = (256,),
        obs_offset: Sequence[float] | float = 0.0,
        obs_scale: Sequence[float] | float | None = None,
        layer_norm: bool = False,
    ) -> None:
        self.beams = int(beams)
        self.convs = [[int(x) for x in c] for c in convs]
        self.goal_widths = [int(w) for w in goal_layers]
        self.shared_widths = [int(w) for w in shared]
        conv = ScanConv(self.beams, self.convs)
        goal_net, goal_dim = mlp(2, self.goal_widths, None)
        shared_net, feat = mlp(conv.out_dim + goal_dim, self.shared_widths, None)
        if obs_scale is None:
            obs_scale = [SCAN_SCALE] * self.beams + [GOAL_DIST_SCALE, GOAL_ANGLE_SCALE]
        n = self.beams + 2
        super().__init__(
            feature_dim=feat,
            num_actions=num_actions,
            value=value,
            advantage=advantage,
            obs_offset=floats(obs_offset, n, "obs_offset"),
            obs_scale=floats(obs_scale, n, "obs_scale"),
        )
        self.conv = conv
        self.goal_net = goal_net
        self.shared = shared_net
        if layer_norm:
            self._normalise((conv, "net"), (self, "goal_net"), (self, "shared"))

    def flat_input(self, obs: Obs) -> torch.Tensor:
        """``[scan, goal]`` concatenated to (B, beams + 2)."""
        if not isinstance(obs, Mapping):
            raise TypeError('NavNet takes a dict {"scan": (B, beams), "goal": (B, 2)}')
        scan, goal = obs["scan"], obs["goal"]
        if scan.dim() == 1:
            scan, goal = scan.unsqueeze(0), goal.unsqueeze(0)
        return torch.cat([scan.to(torch.float32), goal.to(torch.float32)], dim=1)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Conv over the scan part, FC over the goal part, concatenated, shared FC."""
        scan, goal = x[:, : self.beams], x[:, self.beams :]
        return self.shared(torch.cat([self.conv(scan), self.goal_net(goal)], dim=1))

    @property
    def spec(self) -> dict[str, Any]:
        """JSON-able architecture description."""
        spec = {
            **self._common_spec(),
            "beams": self.beams,
            "convs": [list(c) for c in self.convs],
            "goal_layers": list(self.goal_widths),
            "shared": list(self.shared_widths),
        }
        return self._with_norm(spec)

    @classmethod
    def env_fields(cls, obs_shape: ObsShape, num_actions: int) -> dict[str, Any]:
        """Action count and ``beams``; the observation must be Dict(scan, goal)."""
        if not isinstance(obs_shape, dict) or set(obs_shape) != {"scan", "goal"}:
            raise DaacInputError(
                f"a nav network needs a Dict(scan, goal) observation, the env gives {obs_shape}",
                field="network.kind",
            )
        return {"num_actions": int(num_actions), "beams": int(obs_shape["scan"][0])}


NETWORKS: dict[str, type[DuelingNet]] = {
    "goal": GoalNet,
    "avoid": AvoidNet,
    "nav": NavNet,
    "mlp": MLPNet,
}


def _flat_shape(obs_shape: ObsShape, kind: str) -> tuple[int, ...]:
    if isinstance(obs_shape, dict):
        raise DaacInputError(
            f"a {kind} network needs an array observation, the env gives {obs_shape}",
            field="network.kind",
        )
    return obs_shape


def network_spec_for(
    network: Mapping[str, Any], obs_shape: ObsShape, num_actions: int
) -> dict[str, Any]:
    """Complete a config's partial network spec with what the env fixes (its class says what).

    Raises:
        DaacInputError: the spec contradicts the env (input size, action count).
    """
    spec = dict(network)
    cls = NETWORKS.get(str(spec.get("kind")), DuelingNet)  # build_network reports unknown kinds
    fixed = cls.env_fields(obs_shape, num_actions)
    for key, value in fixed.items():
        if key in spec and spec[key] != value:
            raise DaacInputError(
                f"network.{key} = {spec[key]!r} but the environment needs {value!r}",
                field=f"network.{key}",
            )
        spec[key] = value
    return spec


def build_network(spec: Mapping[str, Any]) -> DuelingNet:
    """Rebuild a network from its ``spec`` dict (as written by ``net.spec`` / model.json).

    Raises:
        DaacInputError: unknown kind or key (with a did-you-mean hint), or
            values the constructor rejects.
    """
    spec = dict(spec)
    kind = spec.pop("kind", None)
    if kind not in NETWORKS:
        raise DaacInputError(
            f"unknown network kind {kind!r}",
            field="network.kind",
            expected=" | ".join(NETWORKS),
            hint=did_you_mean(str(kind), NETWORKS),
        )
    cls = NETWORKS[kind]

    params = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    for key in spec:
        if key not in params:
            raise DaacInputError(
                f"unknown key {key!r} for a {kind!r} network",
                field=f"network.{key}",
                expected=", ".join(params),
                hint=did_you_mean(key, params),
            )
    check_sizes(spec)
    try:
        return cls(**spec)
    except (TypeError, ValueError) as exc:
        raise DaacInputError(f"invalid {kind!r} network spec: {exc}", field="network") from exc
