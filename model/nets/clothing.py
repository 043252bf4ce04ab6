"""Clothing network: a residual MLP with FiLM conditioning on the clothing code -> a UDF.

    h_0   = W_in [gamma(x), z]
    h_k+1 = h_k + W2_k act(a_k(z) * (W1_k act(h_k)) + c_k(z))      k = 0 .. K-1 (residual blocks)
    f_c   = d_max (1 - sigmoid(w^T act(h_K) + b))                  unsigned distance in (0, d_max)

d_max = 0.1 m is the clip of the training UDF, so far from the garment the network saturates at
the clip instead of extrapolating. FiLM (not conditional batch-norm) keeps every point's output
independent of the rest of its batch, so extraction in chunks gives the same field as training.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from model.nets.encoding import EncodingConfig, PositionalEncoding
from model.nets.layers import activation, check_activation, small_output_


@dataclass(frozen=True, kw_only=True)
class ClothingConfig:
    """Sizes of the clothing UDF network."""

    code_dim: int = 128
    """Length of the clothing latent code z_c."""
    identity_code_dim: int = 0
    """> 0: the network also reads the identity code (that many features, = IdentityConfig
    code_dim); 0: garments depend on their own code alone (they live on the mean body)."""
    hidden: int = 512
    """Width of the residual stream."""
    blocks: int = 5
    """Number K of residual blocks."""
    activation: str = "silu"
    """Activation: silu (default: smooth, so UDF gradients and second derivatives are defined;
    softplus (beta 100) costs ~6x more on a CPU in double backward), relu or softplus."""
    max_distance: float = 0.1
    """d_max (m): the UDF clip; outputs lie in (0, d_max)."""
    encoding: EncodingConfig = field(default_factory=EncodingConfig)
    """Input encoding."""

    def __post_init__(self) -> None:
        check_activation(self.activation)
        if min(self.code_dim, self.hidden, self.blocks) < 1 or self.max_distance <= 0:
            raise ValueError("ClothingConfig: code_dim, hidden, blocks >= 1 and max_distance > 0")


class ClothingUDF(nn.Module):
    """f_c(x, z_c): points (B, N, 3) m, codes (B, D) -> unsigned distances (B, N) m."""

    def __init__(self, cfg: ClothingConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encode = PositionalEncoding(cfg.encoding)
        cond = cfg.code_dim + cfg.identity_code_dim
        self.inp = nn.Linear(self.encode.out_features + cond, cfg.hidden)
        self.first = nn.ModuleList(nn.Linear(cfg.hidden, cfg.hidden) for _ in range(cfg.blocks))
        self.second = nn.ModuleList(nn.Linear(cfg.hidden, cfg.hidden) for _ in range(cfg.blocks))
        self.film = nn.Linear(cond, cfg.blocks * 2 * cfg.hidden)
        self.act = activation(cfg.activation)
        self.out = nn.Linear(cfg.hidden, 1)
        small_output_(self.film, 0.1)  # FiLM starts near a = 1, c = 0
        for lin in self.second:
            small_output_(lin, 0.5)  # residual branches start small: a well-conditioned stream

    def condition(self, code: torch.Tensor, identity: torch.Tensor | None) -> torch.Tensor:
        """(B, D [+ Di]) conditioning vector; identity codes are required iff configured."""
        if self.cfg.identity_code_dim:
            if identity is None:
                raise ValueError("this clothing network reads the identity code: pass it")
            return torch.cat([code, identity], dim=-1)
        return code

    def logit(self, x: torch.Tensor, code: torch.Tensor,
              identity: torch.Tensor | None = None) -> torch.Tensor:
        """The pre-sigmoid output (B, N)."""
        # 1. Encode and concatenate the code at the input.
        cond = self.condition(code, identity)
        feats = self.encode(x)
        h = self.inp(torch.cat([feats, cond[:, None, :].expand(-1, feats.shape[1], -1)], -1))
        # 2. FiLM-modulated residual blocks.
        film = self.film(cond).view(cond.shape[0], self.cfg.blocks, 2, 1, self.cfg.hidden)
        for k in range(self.cfg.blocks):
            inner = (1.0 + film[:, k, 0]) * self.first[k](self.act(h)) + film[:, k, 1]
            h = h + self.second[k](self.act(inner))
        return self.out(self.act(h))[..., 0]

    def forward(self, x: torch.Tensor, code: torch.Tensor,
                identity: torch.Tensor | None = None) -> torch.Tensor:
        return self.cfg.max_distance * (1.0 - torch.sigmoid(self.logit(x, code, identity)))
