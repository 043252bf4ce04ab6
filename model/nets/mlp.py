"""A conditioned coordinate MLP with skip connections (DeepSDF / IGR layout): the input
[gamma(x), condition] re-enters at the skip layers. Used by the shape, pose and skinning fields."""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from model.nets.encoding import EncodingConfig, PositionalEncoding
from model.nets.layers import activation, check_activation, small_output_


@dataclass(frozen=True, kw_only=True)
class MLPConfig:
    """Sizes of a coordinate MLP."""

    hidden: int = 256
    """Width of the hidden layers."""
    layers: int = 8
    """Number of hidden layers."""
    skips: tuple[int, ...] = (4,)
    """Hidden layers (0-based) whose input is [previous output, network input]."""
    activation: str = "silu"
    """Activation: silu (default: smooth, so UDF gradients and second derivatives are defined;
    softplus (beta 100) costs ~6x more on a CPU in double backward), relu or softplus."""
    encoding: EncodingConfig = field(default_factory=EncodingConfig)
    """Input encoding of the points."""

    def __post_init__(self) -> None:
        check_activation(self.activation)
        if self.hidden < 1 or self.layers < 1:
            raise ValueError("MLPConfig: hidden and layers must be >= 1")
        if any(not 0 < s < self.layers for s in self.skips):
            raise ValueError(f"MLPConfig: skips {self.skips} must lie in 1 .. layers-1")


class ConditionedMLP(nn.Module):
    """g(x, c): points (B, N, 3) m and conditions (B, C) (or None when C = 0) -> (B, N, out)."""

    def __init__(self, cfg: MLPConfig, cond_features: int, out_features: int,
                 output_scale: float = 1.0) -> None:
        super().__init__()
        self.cfg = cfg
        self.cond_features = cond_features
        self.encode = PositionalEncoding(cfg.encoding)
        width_in = self.encode.out_features + cond_features
        self.linears = nn.ModuleList()
        width = width_in
        for k in range(cfg.layers):
            extra = width_in if k in cfg.skips else 0
            self.linears.append(nn.Linear(width + extra, cfg.hidden))
            width = cfg.hidden
        self.act = activation(cfg.activation)
        self.out = nn.Linear(cfg.hidden, out_features)
        small_output_(self.out, output_scale)

    def forward(self, x: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        # 1. Input = [gamma(x), condition broadcast over the N points].
        feats = self.encode(x)
        if self.cond_features:
            if cond is None or cond.shape[-1] != self.cond_features:
                raise ValueError(f"condition must be (B, {self.cond_features})")
            feats = torch.cat([feats, cond[:, None, :].expand(-1, feats.shape[1], -1)], -1)
        # 2. Hidden layers; the input re-enters at the skip layers.
        h = feats
        for k, lin in enumerate(self.linears):
            if k in self.cfg.skips:
                h = torch.cat([h, feats], dim=-1)
            h = self.act(lin(h))
        return self.out(h)
