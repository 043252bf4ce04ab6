"""Small building blocks shared by the networks: activations by name, initialisers and a plain
MLP (used by the mapping networks and FiLM generators)."""
from __future__ import annotations

import math

import torch
from torch import nn

ACTIVATIONS = ("softplus", "relu", "silu")


def activation(name: str) -> nn.Module:
    """A fresh activation module by name (see ``ACTIVATIONS``)."""
    if name == "softplus":
        # beta 100: a ReLU with a smooth kink (IGR's choice), so second derivatives (the eikonal
        # and gradient losses, the UDF gradients used by extraction) are defined everywhere.
        return nn.Softplus(beta=100.0)
    if name == "relu":
        return nn.ReLU()
    if name == "silu":
        return nn.SiLU()
    raise ValueError(f"unknown activation {name!r}; choose one of {', '.join(ACTIVATIONS)}")


def activation_derivative(name: str, h: torch.Tensor) -> torch.Tensor:
    """d act(h) / dh elementwise, for the networks' analytic input gradients (same shape as h)."""
    if name == "softplus":
        # Softplus(beta=100)', with torch's linear branch above beta h = 20
        return torch.where(100.0 * h > 20.0, torch.ones_like(h), torch.sigmoid(100.0 * h))
    if name == "relu":
        return (h > 0).to(h.dtype)
    if name == "silu":
        s = torch.sigmoid(h)
        return s * (1.0 + h * (1.0 - s))
    raise ValueError(f"unknown activation {name!r}; choose one of {', '.join(ACTIVATIONS)}")


def modulated_linear(layer: nn.Linear, scale: torch.Tensor, shift: torch.Tensor,
                     factor: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
    """FiLM folded into per-object weights: factor (scale (W h + b) + shift) = W_b h + b_b.

    scale, shift (B, 1, H_out) -> W_b (B, H_out, H_in), b_b (B, 1, H_out); apply with
    ``torch.baddbmm(b_b, h, W_b.transpose(1, 2))`` on h (B, N, H_in). One batched product then
    replaces the product and three elementwise passes over every point's activations, and W_b is
    the matrix the analytic input gradient multiplies by.
    """
    weight = (factor * scale.transpose(1, 2)) * layer.weight
    bias = factor * (scale * layer.bias + shift)
    return weight, bias


def full_precision(t: torch.Tensor) -> torch.Tensor:
    """t in float32 at least (float64 stays float64): for the few products kept out of bf16."""
    return t if t.dtype in (torch.float32, torch.float64) else t.float()


def check_activation(name: str) -> None:
    if name not in ACTIVATIONS:
        raise ValueError(f"unknown activation {name!r}; choose one of {', '.join(ACTIVATIONS)}")


def uniform_(weight: torch.Tensor, bound: float) -> None:
    with torch.no_grad():
        weight.uniform_(-bound, bound)


def small_output_(layer: nn.Linear, scale: float) -> None:
    """Scale a freshly initialised layer's weight and zero its bias: a network whose last layer
    starts near zero starts near its identity behaviour (no displacement, unit modulation)."""
    with torch.no_grad():
        layer.weight.mul_(scale)
        layer.bias.zero_()


def mlp(in_features: int, hidden: int, layers: int, out_features: int, act: str) -> nn.Sequential:
    """``layers`` hidden layers of width ``hidden`` with activation ``act``, then a linear output
    (layers = 0: a single linear map)."""
    mods: list[nn.Module] = []
    width = in_features
    for _ in range(layers):
        mods += [nn.Linear(width, hidden), activation(act)]
        width = hidden
    mods.append(nn.Linear(width, out_features))
    return nn.Sequential(*mods)


def siren_bound(fan_in: int, omega: float, first: bool) -> float:
    """SIREN's uniform init bound: 1/n for the first layer, sqrt(6/n)/omega after it, so every
    pre-activation omega (W h + b) stays ~ uniform in [-pi/2, pi/2] x a constant through depth."""
    return 1.0 / fan_in if first else math.sqrt(6.0 / fan_in) / omega
