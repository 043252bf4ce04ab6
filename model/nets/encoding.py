"""Input encoding shared by every network: a fixed normalisation of metres to the unit box, then
a NeRF-style positional encoding.

    gamma(x) = (x, sin(2^0 pi x), cos(2^0 pi x), ..., sin(2^(L-1) pi x), cos(2^(L-1) pi x))

With L = 10 frequencies a 3-D point becomes 3 + 3 * 2 * 10 = 63 features (the paper's 63-D input).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True, kw_only=True)
class EncodingConfig:
    """How query points (metres, body frame: Z up, pelvis near the origin) enter a network."""

    frequencies: int = 10
    """Number L of octaves 2^0 .. 2^(L-1) (times pi); 0 feeds the normalised point alone."""
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Point (m) mapped to the origin: Anny's rest pelvis sits near (0, 0, 0.05)."""
    half_extent: float = 1.0
    """Half size (m) of the box mapped to [-1, 1]^3; 1 m covers a standing body (feet ~ -0.85 m,
    crown ~ +0.9 m) with room for garments and poses."""

    @property
    def out_features(self) -> int:
        return 3 + 6 * self.frequencies


class PositionalEncoding(nn.Module):
    """(..., 3) points in metres -> (..., 3 + 6 L) features; no parameters."""

    def __init__(self, cfg: EncodingConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.register_buffer("center", torch.tensor(cfg.center, dtype=torch.float32),
                             persistent=False)
        # 2^k pi, k = 0..L-1; kept as a buffer so .to(device) moves it.
        bands = math.pi * 2.0 ** torch.arange(cfg.frequencies, dtype=torch.float32)
        self.register_buffer("bands", bands, persistent=False)

    @property
    def out_features(self) -> int:
        return self.cfg.out_features

    def normalise(self, x: torch.Tensor) -> torch.Tensor:
        """(..., 3) metres -> (..., 3) unit-box coordinates."""
        return (x - self.center.to(x.dtype)) / self.cfg.half_extent

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # 1. Unit-box coordinates.
        u = self.normalise(x)
        if self.cfg.frequencies == 0:
            return u
        # 2. Every coordinate times every band: (..., 3, L) -> (..., 3 L), then sin and cos.
        scaled = (u[..., :, None] * self.bands.to(u.dtype)).flatten(-2)
        return torch.cat([u, torch.sin(scaled), torch.cos(scaled)], dim=-1)

    def vjp(self, x: torch.Tensor, grad_features: torch.Tensor) -> torch.Tensor:
        """The chain rule back through the encoding: d/dx of sum(grad_features * gamma(x)).

        x (..., 3) m and grad_features (..., 3 + 6 L) -> (..., 3) in 1/m units of the features'
        gradient. Plain differentiable ops, so a loss on the result trains what made
        grad_features (the networks' analytic input gradients use it).
        """
        g = grad_features if grad_features.dtype == torch.float64 else grad_features.float()
        g_u = g[..., :3]
        if self.cfg.frequencies:
            L = self.cfg.frequencies
            bands = self.bands.to(g.dtype)
            scaled = self.normalise(x.to(g.dtype))[..., :, None] * bands  # (..., 3, L)
            g_sin = g[..., 3:3 + 3 * L].unflatten(-1, (3, L))
            g_cos = g[..., 3 + 3 * L:].unflatten(-1, (3, L))
            # d sin(b u)/du = b cos(b u), d cos(b u)/du = -b sin(b u)
            g_u = g_u + ((g_sin * torch.cos(scaled) - g_cos * torch.sin(scaled)) * bands).sum(-1)
        return g_u / self.cfg.half_extent
