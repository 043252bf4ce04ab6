"""Identity network: a conditional SIREN whose sine layers are FiLM-modulated by the identity code.

    h_0     = gamma(x)                                     positional encoding (63-D)
    h_{k+1} = sin(omega_k (a_k(z) * (W_k h_k + b_k) + c_k(z)))     k = 0 .. L-1
            = sin(W_k,z h_k + b_k,z)      (FiLM and omega folded into per-object weights)
    f_i(x)  = w^T h_L + b                                  signed distance (m), < 0 inside

The mapping network turns the code z into the per-layer scales a_k = 1 + da_k and shifts c_k.
Each modulated activation h_{k+1} is the input of the next layer (the released Neural-ABC code
computes the modulated activation but feeds the unmodulated one forward; we do not).

Input encoding: the paper feeds the 63-D positional encoding to every network. Under a SIREN
that multiplies frequencies: octaves up to 2^9 pi times omega_0 = 30 give a field that varies on a
sub-millimetre scale, and a small SIREN trained on an Anny body then extracts as noise. So the
identity network defaults to the raw (unit-box) point, SIREN's own design; ``encoding`` can
switch the octaves back on (then lower ``first_omega`` to ~1-3).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from model.nets.encoding import EncodingConfig, PositionalEncoding
from model.nets.layers import full_precision, mlp, modulated_linear, siren_bound, small_output_, uniform_


@dataclass(frozen=True, kw_only=True)
class IdentityConfig:
    """Sizes of the identity SDF network."""

    code_dim: int = 128
    """Length of the identity latent code z_i."""
    hidden: int = 512
    """Width of every sine layer."""
    layers: int = 5
    """Number L of modulated sine layers."""
    first_omega: float = 30.0
    """Frequency factor omega_0 of the first sine layer (SIREN)."""
    hidden_omega: float = 30.0
    """Frequency factor of the later sine layers."""
    mapping_hidden: int = 256
    """Width of the mapping network code -> modulations."""
    mapping_layers: int = 2
    """Hidden layers of the mapping network."""
    modulation_scale: float = 0.1
    """Initial size of the mapping network's output (modulations start near a = 1, c = 0, so
    the network starts as a plain SIREN)."""
    encoding: EncodingConfig = field(default_factory=lambda: EncodingConfig(frequencies=0))
    """Input encoding. Default: the normalised point alone, because the first sine layer is
    already a Fourier feature map (omega_0 = 30); stacking the 10-octave encoding under it made
    a 3 x 128 SIREN fit an Anny body as noise (chamfer 9 cm after 300 steps, against 5 mm with
    the raw point and 6 mm with 6 octaves under omega_0 = 3; see the module docstring)."""

    def __post_init__(self) -> None:
        if min(self.code_dim, self.hidden, self.layers, self.mapping_hidden) < 1:
            raise ValueError("IdentityConfig: code_dim, hidden, layers and mapping_hidden must be >= 1")


class IdentitySDF(nn.Module):
    """f_i(x, z_i): points (B, N, 3) m and codes (B, D) -> signed distances (B, N) m."""

    def __init__(self, cfg: IdentityConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encode = PositionalEncoding(cfg.encoding)
        widths = [self.encode.out_features] + [cfg.hidden] * cfg.layers
        self.linears = nn.ModuleList(nn.Linear(widths[k], widths[k + 1]) for k in range(cfg.layers))
        self.omegas = [cfg.first_omega] + [cfg.hidden_omega] * (cfg.layers - 1)
        self.out = nn.Linear(cfg.hidden, 1)
        # One mapping network emits every layer's scale and shift: (B, L, 2, H).
        self.mapping = mlp(cfg.code_dim, cfg.mapping_hidden, cfg.mapping_layers,
                           cfg.layers * 2 * cfg.hidden, "relu")
        self._init()

    def _init(self) -> None:
        for k, (lin, omega) in enumerate(zip(self.linears, self.omegas)):
            uniform_(lin.weight, siren_bound(lin.in_features, omega, first=k == 0))
            uniform_(lin.bias, siren_bound(lin.in_features, omega, first=k == 0))
        uniform_(self.out.weight, siren_bound(self.cfg.hidden, self.cfg.hidden_omega, first=False))
        nn.init.zeros_(self.out.bias)
        small_output_(self.mapping[-1], self.cfg.modulation_scale)

    def modulations(self, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-layer scales a (B, L, 1, H) and shifts c (B, L, 1, H) of codes (B, D)."""
        mod = self.mapping(code).view(code.shape[0], self.cfg.layers, 2, 1, self.cfg.hidden)
        return 1.0 + mod[:, :, 0], mod[:, :, 1]

    def _sine_layers(self, x: torch.Tensor, code: torch.Tensor, keep: bool
                     ) -> tuple[torch.Tensor, list[tuple[torch.Tensor, torch.Tensor]]]:
        """h_L (B, N, H) and, with keep, each layer's (W_b, cos(pre)) for the input gradient."""
        # 1. Encode the points; modulations once per object, folded with omega into per-object
        # weights and biases (model.nets.layers.modulated_linear).
        h = self.encode(x)
        scale, shift = self.modulations(code)
        kept = []
        for k, (lin, omega) in enumerate(zip(self.linears, self.omegas)):
            weight, bias = modulated_linear(lin, scale[:, k], shift[:, k], omega)
            if k == 0:
                # 2. The first layer in float32 even under autocast: omega_0 = 30 times a bf16
                # coordinate (8 bits) would place points only to ~4 mm. It is a 3-wide product.
                with torch.autocast(h.device.type, enabled=False):
                    pre = torch.baddbmm(full_precision(bias), full_precision(h), full_precision(weight).transpose(1, 2))
            else:
                pre = torch.baddbmm(bias, h, weight.transpose(1, 2))
            # 3. Each layer's modulated output is the next layer's input.
            h = torch.sin(pre)
            if keep:
                kept.append((weight, torch.cos(pre)))
        return h, kept

    def forward(self, x: torch.Tensor, code: torch.Tensor) -> torch.Tensor:
        h, _ = self._sine_layers(x, code, keep=False)
        # 4. Linear read-out of the distance.
        return self.out(h)[..., 0]

    def value_and_gradient(self, x: torch.Tensor, code: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """f_i (B, N) m and its spatial gradient df_i/dx (B, N, 3), both float32.

        The gradient is the chain rule written out (g <- (g * cos(pre_k)) W_b,k from the read-out
        down), in plain differentiable ops: a loss on it trains the network with one ordinary
        backward instead of autograd.grad(create_graph=True)'s double backward, and the whole step
        can go through torch.compile. Equal to the autograd gradient to float rounding (tested).
        """
        h, kept = self._sine_layers(x, code, keep=True)
        f = self.out(h)[..., 0]
        g = self.out.weight.expand(*h.shape[:-1], -1)
        for k in range(len(kept) - 1, 0, -1):
            weight, cos = kept[k]
            g = torch.bmm(g * cos, weight)
        weight, cos = kept[0]
        with torch.autocast(g.device.type, enabled=False):  # the 3-wide product in float32, as above
            g = torch.bmm(full_precision(g * cos), full_precision(weight))
        return full_precision(f), self.encode.vjp(x, g)
