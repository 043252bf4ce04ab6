"""Latent codes of unseen objects, fitted with the networks frozen (DeepSDF's auto-decoder
inference): a code z minimising |clamp(f(x, z)) - clamp(d)| + prior ||z||^2 over distance
samples (x, d) of the object.

    z_i = fit_code(lambda x, z: model.body_sdf(x, z), points, sdf, init=mean_code, cfg=FitConfig())

The budget is a step count (a result is a function of its inputs and seed, never of the
machine's speed); every step draws `points` samples with a seeded generator.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import torch

Decoder = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
"""(1, N, 3) points m, (1, D) code -> (1, N) distances m."""


@dataclass(frozen=True, kw_only=True)
class FitConfig:
    """Code fitting settings (Adam with a cosine decay)."""

    steps: int = 300
    """Optimiser steps."""
    points: int = 8192
    """Samples per step (drawn from the object's samples)."""
    lr: float = 1e-2
    """Peak learning rate of the code."""
    prior_weight: float = 1e-4
    """Weight of ||z||^2 (the training codes' Gaussian prior)."""
    clamp: float = 0.1
    """Distances are compared clamped to +- this (m): DeepSDF's delta / the UDF clip."""
    seed: int = 0
    """Seed of the per-step sample draws."""

    def __post_init__(self) -> None:
        if self.steps < 0 or self.points < 1 or self.lr <= 0 or self.clamp <= 0 or self.prior_weight < 0:
            raise ValueError("FitConfig: steps >= 0, points >= 1, lr > 0, clamp > 0 and prior_weight >= 0")


def fit_code(decode: Decoder, points: torch.Tensor, distance: torch.Tensor, init: torch.Tensor,
             cfg: FitConfig = FitConfig()) -> tuple[torch.Tensor, list[float]]:
    """Fit one code to an object's distance samples.

    Args:
        decode: the frozen field; points (N, 3) m and distance (N,) m: the samples (on the
            decoder's device); init: (1, D) starting code (e.g. the mean training code).
    Returns: the code (1, D) (detached) and the loss after each step.
    """
    z = init.detach().clone().to(points.device).requires_grad_(True)
    opt = torch.optim.Adam([z], lr=cfg.lr)
    gen = torch.Generator().manual_seed(cfg.seed)
    c, losses = cfg.clamp, []
    for step in range(cfg.steps):
        for g in opt.param_groups:  # cosine decay to 10% of the peak
            g["lr"] = cfg.lr * (0.1 + 0.45 * (1 + math.cos(math.pi * step / max(cfg.steps, 1))))
        pick = torch.randint(len(points), (min(cfg.points, len(points)),), generator=gen).to(points.device)
        pred = decode(points[pick][None], z)[0].float()
        loss = (pred.clamp(-c, c) - distance[pick].clamp(-c, c)).abs().mean() + cfg.prior_weight * (z ** 2).sum()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return z.detach(), losses
