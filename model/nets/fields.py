"""The deformation and skinning fields on the canonical (mean-shape, rest-pose) space.

- Shape  dx_s(x, beta_s): displacement (m) taking a mean-shape point to the body shape beta_s.
- Pose   dx_p(x, z_i, z_c, beta_s, theta): non-rigid, pose-dependent displacement (m) applied in
  the canonical space before shaping and skinning (wrinkles, garment swing).
- Skinning W(x): softmax weights over the 20 pose joints, a function of the canonical point only
  (a point keeps its weights whatever the shape: Anny's vertex weights do not change with shape).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from model.body.spaces import POSE_JOINTS, SHAPE_LABELS
from model.nets.mlp import ConditionedMLP, MLPConfig

N_JOINTS = len(POSE_JOINTS)
N_SHAPE = len(SHAPE_LABELS)


@dataclass(frozen=True, kw_only=True)
class ShapeConfig:
    """The shape deformation field dx_s(x, beta_s)."""

    mlp: MLPConfig = field(default_factory=MLPConfig)
    """Network sizes (8 x 256, skip at 4)."""
    center_shape: bool = True
    """Feed beta_s - 0.5 (the mean shape at 0)."""
    zero_at_mean: bool = True
    """dx_s(x, beta) = g(x, beta) - g(x, mean): exactly no displacement at the mean shape, the
    canonical space by definition (else shape data without the mean shape leaves g(x, mean)
    free, measured 16 cm off after a small CPU run). Costs a second forward pass."""


@dataclass(frozen=True, kw_only=True)
class PoseConfig:
    """The non-rigid pose displacement dx_p(x, z_i, z_c, beta_s, theta)."""

    mlp: MLPConfig = field(default_factory=MLPConfig)
    """Network sizes (8 x 256, skip at 4)."""


@dataclass(frozen=True, kw_only=True)
class SkinningConfig:
    """The neural skinning field W(x)."""

    mlp: MLPConfig = field(default_factory=MLPConfig)
    """Network sizes (8 x 256, skip at 4)."""


class ShapeField(nn.Module):
    """dx_s: points (B, N, 3) m, shapes beta_s (B, 6) in [0, 1] -> displacements (B, N, 3) m."""

    def __init__(self, cfg: ShapeConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.net = ConditionedMLP(cfg.mlp, N_SHAPE, 3, output_scale=0.0)

    def forward(self, x: torch.Tensor, beta_s: torch.Tensor) -> torch.Tensor:
        cond = beta_s - 0.5 if self.cfg.center_shape else beta_s
        dx = self.net(x, cond)
        if self.cfg.zero_at_mean:
            mean = torch.zeros_like(cond) if self.cfg.center_shape else torch.full_like(cond, 0.5)
            dx = dx - self.net(x, mean)
        return dx


class PoseField(nn.Module):
    """dx_p: points (B, N, 3) m, identity codes (B, Di), clothing codes (B, Dc), shapes (B, 6),
    poses theta (B, 20, 3) rad -> displacements (B, N, 3) m (zero at initialisation)."""

    def __init__(self, cfg: PoseConfig, identity_dim: int, clothing_dim: int) -> None:
        super().__init__()
        self.cfg = cfg
        self.net = ConditionedMLP(cfg.mlp, identity_dim + clothing_dim + N_SHAPE + 3 * N_JOINTS, 3,
                                  output_scale=0.0)

    def forward(self, x: torch.Tensor, z_i: torch.Tensor, z_c: torch.Tensor, beta_s: torch.Tensor,
                theta: torch.Tensor) -> torch.Tensor:
        cond = torch.cat([z_i, z_c, beta_s - 0.5, theta.flatten(1)], dim=-1)
        return self.net(x, cond)


class SkinningField(nn.Module):
    """W: canonical points (B, N, 3) m -> weights (B, N, 20), rows summing to 1."""

    def __init__(self, cfg: SkinningConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.net = ConditionedMLP(cfg.mlp, 0, N_JOINTS)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # float32 softmax even under autocast: weights must sum to 1 to keep LBS affine-exact.
        return torch.softmax(self.net(x).float(), dim=-1)

    def log_weights(self, x: torch.Tensor) -> torch.Tensor:
        """log W(x): (B, N, 20), in float32 (the training loss's stable form, `losses.skinning_terms`)."""
        return torch.log_softmax(self.net(x).float(), dim=-1)
