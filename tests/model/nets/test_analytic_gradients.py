"""The networks' written-out spatial gradients (``value_and_gradient``) against autograd, and the
FiLM-folded layers against the formulas of the module docstrings written out here independently.

Tolerances: in float64 the analytic and autograd gradients are the same products in the same
order, so they agree to 1e-12 m/m (the finite-difference check, 1e-7, guards against both being
wrong the same way). The folded layers reassociate the FiLM products, so values agree to 1e-12 m
in float64.
"""
from __future__ import annotations

import pytest
import torch

from model.nets.clothing import ClothingConfig, ClothingUDF
from model.nets.encoding import EncodingConfig
from model.nets.siren import IdentityConfig, IdentitySDF

IDENTITY_CONFIGS = {
    "raw point": IdentityConfig(hidden=48, layers=3, code_dim=16, mapping_hidden=32),
    "encoded": IdentityConfig(hidden=48, layers=3, code_dim=16, mapping_hidden=32, first_omega=3.0,
                              encoding=EncodingConfig(frequencies=4, center=(0.0, 0.0, 0.05), half_extent=1.2)),
}


def _points(b: int = 2, n: int = 40) -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    return (torch.rand(b, n, 3, generator=g, dtype=torch.float64) - 0.5) * torch.tensor([0.8, 0.5, 1.6], dtype=torch.float64)


def _perturbed(net: torch.nn.Module, film: torch.nn.Module) -> torch.nn.Module:
    """Modulations far from the identity (a trained network's), so FiLM matters in the checks."""
    torch.manual_seed(3)
    net = net.double()
    with torch.no_grad():
        for p in film.parameters():
            p.normal_(0.0, 0.3)
    return net


def _autograd(net, x, *args):
    x = x.clone().requires_grad_(True)
    f = net(x, *args)
    (g,) = torch.autograd.grad(f.sum(), x)
    return f, g


def _finite_differences(net, x, *args, eps=1e-7):
    eye = torch.eye(3, dtype=x.dtype)
    return torch.stack([(net(x + eps * e, *args) - net(x - eps * e, *args)) / (2 * eps) for e in eye], -1)


@pytest.mark.parametrize("name", list(IDENTITY_CONFIGS))
def test_identity_gradient_is_autograds(name):
    net = IdentitySDF(IDENTITY_CONFIGS[name])
    net = _perturbed(net, net.mapping[-1])
    x, z = _points(), torch.randn(2, 16, dtype=torch.float64) * 0.5
    f, g = net.value_and_gradient(x, z)
    f_ref, g_ref = _autograd(net, x, z)
    assert g.shape == x.shape and f.shape == x.shape[:2]
    assert (f - f_ref).abs().max() < 1e-12
    assert (g - g_ref).abs().max() < 1e-12
    assert (g - _finite_differences(net, x, z)).abs().max() < 1e-7
    assert g.abs().max() > 0.1  # a real gradient, not zeros on both sides


@pytest.mark.parametrize("name", list(IDENTITY_CONFIGS))
def test_identity_folded_layers_are_the_docstring_formula(name):
    net = IdentitySDF(IDENTITY_CONFIGS[name])
    net = _perturbed(net, net.mapping[-1])
    x, z = _points(), torch.randn(2, 16, dtype=torch.float64) * 0.5
    # h_{k+1} = sin(omega_k (a_k(z) * (W_k h_k + b_k) + c_k(z))), f = w^T h_L + b
    mod = net.mapping(z).view(2, net.cfg.layers, 2, 1, net.cfg.hidden)
    h = net.encode(x)
    for k, (lin, omega) in enumerate(zip(net.linears, net.omegas)):
        h = torch.sin(omega * ((1.0 + mod[:, k, 0]) * lin(h) + mod[:, k, 1]))
    assert (net(x, z) - net.out(h)[..., 0]).abs().max() < 1e-12


CLOTHING_CASES = [("silu", 0), ("silu", 8), ("softplus", 0), ("relu", 8)]


def _clothing(activation: str, identity_dim: int) -> ClothingUDF:
    net = ClothingUDF(ClothingConfig(hidden=32, blocks=2, code_dim=16, identity_code_dim=identity_dim,
                                     activation=activation))
    return _perturbed(net, net.film)


@pytest.mark.parametrize(("activation", "identity_dim"), CLOTHING_CASES)
def test_clothing_gradient_is_autograds(activation, identity_dim):
    net = _clothing(activation, identity_dim)
    x = _points()
    args = (torch.randn(2, 16, dtype=torch.float64) * 0.5,
            torch.randn(2, identity_dim, dtype=torch.float64) if identity_dim else None)
    f, g = net.value_and_gradient(x, *args)
    f_ref, g_ref = _autograd(net, x, *args)
    assert (f - f_ref).abs().max() < 1e-12
    assert (g - g_ref).abs().max() < 1e-12
    if activation != "relu":  # a ReLU kink between the +-eps samples would spoil the differences
        assert (g - _finite_differences(net, x, *args)).abs().max() < 1e-6
    assert g.abs().max() > 1e-3


@pytest.mark.parametrize(("activation", "identity_dim"), CLOTHING_CASES[:2])
def test_clothing_folded_layers_are_the_docstring_formula(activation, identity_dim):
    net = _clothing(activation, identity_dim)
    x = _points()
    code = torch.randn(2, 16, dtype=torch.float64) * 0.5
    identity = torch.randn(2, identity_dim, dtype=torch.float64) if identity_dim else None
    # h_0 = W_in [gamma(x), z]; h_k+1 = h_k + W2_k act(a_k * (W1_k act(h_k)) + c_k); d_max (1 - sigmoid(.))
    cond = code if identity is None else torch.cat([code, identity], -1)
    feats = net.encode(x)
    h = net.inp(torch.cat([feats, cond[:, None].expand(-1, feats.shape[1], -1)], -1))
    film = net.film(cond).view(2, net.cfg.blocks, 2, 1, net.cfg.hidden)
    for k in range(net.cfg.blocks):
        inner = (1.0 + film[:, k, 0]) * net.first[k](net.act(h)) + film[:, k, 1]
        h = h + net.second[k](net.act(inner))
    ref = net.cfg.max_distance * (1.0 - torch.sigmoid(net.out(net.act(h))[..., 0]))
    assert (net(x, code, identity) - ref).abs().max() < 1e-12


def test_first_layer_stays_float32_under_bf16_autocast():
    """Under bf16 autocast the first sine layer still sees float32 coordinates: bf16's 8 bits
    resolve a coordinate near 0.8 m only to ~4 mm, and omega_0 = 30 would turn that into a
    visibly stepped surface. Two points 1 mm apart keep distinct first-layer activations."""
    net = IdentitySDF(IdentityConfig(hidden=64, layers=2, code_dim=8, mapping_hidden=16))
    x = torch.tensor([[[0.0, 0.0, 0.8], [0.0, 0.0, 0.801]]])
    assert x.bfloat16()[0, 0, 2] == x.bfloat16()[0, 1, 2]  # what bf16 would have fed it
    z = torch.zeros(1, 8)
    with torch.autocast("cpu", dtype=torch.bfloat16):
        _, kept = net._sine_layers(x, z, keep=True)
        f, g = net.value_and_gradient(x, z)
    first_cos = kept[0][1]
    assert first_cos.dtype == torch.float32
    assert (first_cos[0, 0] - first_cos[0, 1]).abs().max() > 1e-3
    assert g.dtype == torch.float32 and f.dtype == torch.float32 and torch.isfinite(g).all()
