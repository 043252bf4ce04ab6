"""The fast training step (analytic spatial gradients, bf16, torch.compile) against the eager
fp32 step with autograd's double backward, the reference it replaces.

Tolerances (stated per test):
- fp32 analytic vs eager: loss terms to 1e-5 relative, parameter gradients to 1e-4 relative
  (global norm of the difference over the norm), parameters after 3 Adam steps to 1e-5 m-units
  absolute (Adam's first steps move every parameter by ~lr = 1e-3);
- bf16 autocast vs fp32: loss terms to 3% relative, gradient directions with cosine >= 0.99;
- compiled fp32 vs eager fp32 (slow, CPU inductor): as fp32 analytic.
"""
from __future__ import annotations

import dataclasses

import pytest
import torch

from model.nets.model import FourSpaceModel
from model.train.config import TrainConfig
from model.train.losses import stage_loss
from model.train.small import small_model_config
from model.train.trainer import make_optimizer, stage_parameters

STAGES = ("identity", "clothing")


def _batch(stage: str, b: int = 2, n: int = 512) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(5)
    pts = (torch.rand(b, n, 3, generator=g) - 0.5) * torch.tensor([0.8, 0.5, 1.6])
    unit = torch.nn.functional.normalize(torch.randn(b, n, 3, generator=g), dim=-1)
    if stage == "identity":
        return {"object": torch.arange(b), "points": pts, "sdf": torch.randn(b, n, generator=g) * 0.05,
                "normals": unit}
    return {"object": torch.arange(b), "points": pts, "udf": torch.rand(b, n, generator=g) * 0.1, "grad": unit}


def _model() -> FourSpaceModel:
    torch.manual_seed(0)
    return FourSpaceModel(small_model_config(), ["a", "b"], ["c", "d"])


def _stage_cfg(stage: str, analytic: bool):
    return dataclasses.replace(TrainConfig().stage(stage), analytic_gradient=analytic)


def _terms_and_grads(stage: str, analytic: bool, *, bf16: bool = False, compiled: bool = False, device: str = "cpu"):
    model = _model().to(device)
    nets, codes = stage_parameters(model, stage)
    batch = {k: v.to(device) for k, v in _batch(stage).items()}
    total, terms = stage_loss(stage, _stage_cfg(stage, analytic), bf16=bf16, compiled=compiled)(model, batch)
    total.backward()
    grads = torch.cat([p.grad.flatten() for p in nets + codes if p.grad is not None])
    return {k: float(v) for k, v in terms.items()}, grads


def _relative(a: torch.Tensor, b: torch.Tensor) -> float:
    return float((a - b).norm() / b.norm())


@pytest.mark.parametrize("stage", STAGES)
def test_analytic_fp32_step_is_the_eager_step(stage):
    terms, grads = _terms_and_grads(stage, analytic=True)
    ref_terms, ref_grads = _terms_and_grads(stage, analytic=False)
    assert terms.keys() == ref_terms.keys() and len(terms) >= 3
    for k, v in ref_terms.items():
        assert abs(terms[k] - v) <= 1e-5 * abs(v) + 1e-9, k
    assert grads.shape == ref_grads.shape and ref_grads.norm() > 0
    assert _relative(grads, ref_grads) < 1e-4


@pytest.mark.parametrize("stage", STAGES)
def test_analytic_fp32_steps_train_like_the_eager_steps(stage):
    """Three Adam steps each way from the same initialisation end at the same parameters."""
    finals = []
    for analytic in (True, False):
        model = _model()
        nets, codes = stage_parameters(model, stage)
        opt = make_optimizer([{"params": nets + codes, "lr": 1e-3}], torch.device("cpu"))
        loss = stage_loss(stage, _stage_cfg(stage, analytic))
        start = torch.cat([p.detach().flatten().clone() for p in nets + codes])
        for _ in range(3):
            total, _ = loss(model, _batch(stage))
            opt.zero_grad(set_to_none=True)
            total.backward()
            opt.step()
        finals.append(torch.cat([p.detach().flatten() for p in nets + codes]))
    assert (finals[0] - start).abs().max() > 1e-3  # the steps moved the parameters
    assert (finals[0] - finals[1]).abs().max() < 1e-5


@pytest.mark.parametrize("stage", STAGES)
def test_bf16_analytic_step_tracks_the_fp32_eager_step(stage):
    terms, grads = _terms_and_grads(stage, analytic=True, bf16=True)
    ref_terms, ref_grads = _terms_and_grads(stage, analytic=False)
    for k, v in ref_terms.items():
        assert abs(terms[k] - v) <= 0.03 * abs(v) + 1e-6, (k, terms[k], v)
    assert float(torch.nn.functional.cosine_similarity(grads, ref_grads, dim=0)) >= 0.99


@pytest.mark.slow
@pytest.mark.parametrize("stage", STAGES)
def test_compiled_step_is_the_eager_step(stage):
    """torch.compile (inductor on the CPU, ~30-50 s of compilation per stage)."""
    terms, grads = _terms_and_grads(stage, analytic=True, compiled=True)
    ref_terms, ref_grads = _terms_and_grads(stage, analytic=False)
    for k, v in ref_terms.items():
        assert abs(terms[k] - v) <= 1e-5 * abs(v) + 1e-9, k
    assert _relative(grads, ref_grads) < 1e-4


@pytest.mark.gpu
@pytest.mark.parametrize("stage", STAGES)
def test_compiled_bf16_cuda_step_tracks_the_fp32_eager_step(stage):
    """The trainer's CUDA default (compiled, bf16 autocast) against the eager fp32 reference on
    the same card."""
    if not torch.cuda.is_available():
        pytest.skip("needs CUDA")
    torch.backends.cuda.matmul.allow_tf32 = False
    ref_terms, ref_grads = _terms_and_grads(stage, analytic=False, device="cuda")
    torch.backends.cuda.matmul.allow_tf32 = True  # as the trainer sets it with amp
    try:
        terms, grads = _terms_and_grads(stage, analytic=True, bf16=True, compiled=True, device="cuda")
    finally:
        torch.backends.cuda.matmul.allow_tf32 = False
    for k, v in ref_terms.items():
        assert abs(terms[k] - v) <= 0.03 * abs(v) + 1e-6, (k, terms[k], v)
    assert float(torch.nn.functional.cosine_similarity(grads, ref_grads, dim=0)) >= 0.99
