"""Clothing network: a residual MLP with FiLM conditioning on the clothing code -> a UDF.

    h_0   = W_in [gamma(x), z]
    h_k+1 = h_k + W2_k act(a_k(z) * (W1_k act(h_k)) + c_k(z))      k = 0 .. K-1 (residual blocks)
                                  (FiLM folded into per-object weights W1_k,z)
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
from model.nets.layers import (
    activation,
    activation_derivative,
    check_activation,
    full_precision,
    modulated_linear,
    small_output_,
)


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

    def _stream(self, x: torch.Tensor, code: torch.Tensor, identity: torch.Tensor | None, keep: bool
                ) -> tuple[torch.Tensor, torch.Tensor, list[tuple[torch.Tensor, ...]]]:
        """The residual stream h_K (B, N, H), the logit (B, N) and, with keep, what the input
        gradient needs: per block (h_k, W1_b, inner_k), then (h_K, W_in's point columns)."""
        # 1. Input layer, split into its point columns and its code columns: the code part is one
        # bias per object (no (B, N, D) broadcast of the code through a 3x wider product). Kept in
        # float32 under autocast: the encoding's top octave 2^9 pi is beyond bf16's 8 bits.
        cond = self.condition(code, identity)
        feats = self.encode(x)
        n_feat = feats.shape[-1]
        w_point, w_code = self.inp.weight[:, :n_feat], self.inp.weight[:, n_feat:]
        bias = (cond @ w_code.T.to(cond.dtype) + self.inp.bias)[:, None, :]
        with torch.autocast(x.device.type, enabled=False):
            h = torch.baddbmm(full_precision(bias), full_precision(feats),
                              full_precision(w_point).T.expand(feats.shape[0], -1, -1))
        # 2. FiLM-modulated residual blocks, FiLM folded into per-object weights.
        film = self.film(cond).view(cond.shape[0], self.cfg.blocks, 2, 1, self.cfg.hidden)
        kept: list[tuple[torch.Tensor, ...]] = []
        for k in range(self.cfg.blocks):
            weight, bias = modulated_linear(self.first[k], 1.0 + film[:, k, 0], film[:, k, 1])
            inner = torch.baddbmm(bias, self.act(h), weight.transpose(1, 2))
            if keep:
                kept.append((h, weight, inner))
            h = h + self.second[k](self.act(inner))
        if keep:
            kept.append((h, w_point))
        return h, self.out(self.act(h))[..., 0], kept

    def logit(self, x: torch.Tensor, code: torch.Tensor,
              identity: torch.Tensor | None = None) -> torch.Tensor:
        """The pre-sigmoid output (B, N)."""
        return self._stream(x, code, identity, keep=False)[1]

    def forward(self, x: torch.Tensor, code: torch.Tensor,
                identity: torch.Tensor | None = None) -> torch.Tensor:
        return self.cfg.max_distance * (1.0 - torch.sigmoid(self.logit(x, code, identity)))

    def value_and_gradient(self, x: torch.Tensor, code: torch.Tensor, identity: torch.Tensor | None = None
                           ) -> tuple[torch.Tensor, torch.Tensor]:
        """f_c (B, N) m and its spatial gradient df_c/dx (B, N, 3), both float32.

        The chain rule written out in plain differentiable ops, from the read-out down through the
        residual blocks (g <- g + ((g W2_k) act'(inner_k) W1_b,k) act'(h_k)) and the input layer:
        a loss on the gradient trains the network with one ordinary backward (no double
        backward), and the step can go through torch.compile. Equal to autograd's to rounding.
        """
        name = self.cfg.activation
        _, logit, kept = self._stream(x, code, identity, keep=True)
        h_last, w_point = kept.pop()
        sig = torch.sigmoid(full_precision(logit))
        f = self.cfg.max_distance * (1.0 - sig)
        # df/dlogit, then back through the read-out act(h_K).
        g = (-self.cfg.max_distance * sig * (1.0 - sig))[..., None] * self.out.weight[0]
        g = g * activation_derivative(name, h_last)
        for (h, weight, inner), second in zip(reversed(kept), reversed(self.second)):
            inner_grad = (g @ second.weight.to(g.dtype)) * activation_derivative(name, inner)
            g = g + torch.bmm(inner_grad, weight) * activation_derivative(name, h)
        with torch.autocast(x.device.type, enabled=False):
            g_feats = full_precision(g) @ full_precision(w_point)
        return f, self.encode.vjp(x, g_feats)
