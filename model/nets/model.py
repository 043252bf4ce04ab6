"""The four-space model: identity SDF, clothing UDF, shape and pose deformations and the
skinning field, plus the auto-decoder latent tables of the training identities and garments.

Spaces and frames: every implicit field lives in the canonical space (Anny's rest A-pose, mean
shape, metres, Z up). A canonical point x reaches a posed, shaped body by

    x_d = x + dx_p(x, z_i, z_c, beta_s, theta)       non-rigid pose displacement (canonical)
    x_s = x_d + dx_s(x_d, beta_s)                    to the body shape
    x_p = LBS(x_s, W(x_d), T(theta, J(beta_s)))      skinning with the body's joint transforms

with J(beta_s) the rest joints of that shape (model.body.BodyModel.rest_joints) and T the
forward kinematics of theta over model.body.spaces.POSE_JOINTS.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from model.nets.clothing import ClothingConfig, ClothingUDF
from model.nets.fields import (PoseConfig, PoseField, ShapeConfig, ShapeField, SkinningConfig,
                               SkinningField)
from model.nets.kinematics import joint_transforms, skin
from model.nets.siren import IdentityConfig, IdentitySDF


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """All network sizes of the four-space model."""

    identity: IdentityConfig = field(default_factory=IdentityConfig)
    """Identity SDF network (conditional SIREN)."""
    clothing: ClothingConfig = field(default_factory=ClothingConfig)
    """Clothing UDF network (FiLM residual MLP)."""
    shape: ShapeConfig = field(default_factory=ShapeConfig)
    """Shape deformation field."""
    pose: PoseConfig = field(default_factory=PoseConfig)
    """Non-rigid pose displacement field."""
    skinning: SkinningConfig = field(default_factory=SkinningConfig)
    """Neural skinning field."""
    code_init_std: float = 0.01
    """Std of the Gaussian initialisation of every latent code (DeepSDF's auto-decoder)."""

    def __post_init__(self) -> None:
        d = self.clothing.identity_code_dim
        if d and d != self.identity.code_dim:
            raise ValueError(f"clothing.identity_code_dim {d} must be 0 or identity.code_dim "
                             f"{self.identity.code_dim}")


class LatentTable(nn.Module):
    """One learned code per training object (auto-decoder), with the objects' names."""

    def __init__(self, names: list[str], dim: int, std: float) -> None:
        super().__init__()
        self.names = list(names)
        self.codes = nn.Parameter(torch.randn(len(names), dim) * std)

    def __len__(self) -> int:
        return len(self.names)

    def forward(self, index: torch.Tensor) -> torch.Tensor:
        """Codes (B, D) of object indices (B,)."""
        return self.codes[index]


class FourSpaceModel(nn.Module):
    """The networks and code tables; every method is batched over B objects of N points."""

    def __init__(self, cfg: ModelConfig, identity_names: list[str], garment_names: list[str]) -> None:
        super().__init__()
        self.cfg = cfg
        self.identity = IdentitySDF(cfg.identity)
        self.clothing = ClothingUDF(cfg.clothing)
        self.shape = ShapeField(cfg.shape)
        self.pose = PoseField(cfg.pose, cfg.identity.code_dim, cfg.clothing.code_dim)
        self.skinning = SkinningField(cfg.skinning)
        self.identity_codes = LatentTable(identity_names, cfg.identity.code_dim, cfg.code_init_std)
        self.garment_codes = LatentTable(garment_names, cfg.clothing.code_dim, cfg.code_init_std)

    @property
    def device(self) -> torch.device:
        return self.identity_codes.codes.device

    # --- implicit fields (canonical space) ---------------------------------------------------
    def body_sdf(self, x: torch.Tensor, z_i: torch.Tensor) -> torch.Tensor:
        """f_i: (B, N, 3) m, (B, Di) -> (B, N) signed distance (m) of the body skin."""
        return self.identity(x, z_i)

    def garment_udf(self, x: torch.Tensor, z_c: torch.Tensor,
                    z_i: torch.Tensor | None = None) -> torch.Tensor:
        """f_c: (B, N, 3) m, (B, Dc) [, (B, Di)] -> (B, N) unsigned distance (m) to the garment."""
        return self.clothing(x, z_c, z_i)

    def unified_udf(self, x: torch.Tensor, z_i: torch.Tensor, z_c: torch.Tensor) -> torch.Tensor:
        """min(|f_i|, f_c): (B, N) unsigned distance (m) to the clothed body."""
        return torch.minimum(self.body_sdf(x, z_i).abs(), self.garment_udf(x, z_c, z_i))

    # --- deformation ---------------------------------------------------------------------------
    def deform(self, x: torch.Tensor, z_i: torch.Tensor, z_c: torch.Tensor, beta_s: torch.Tensor,
               theta: torch.Tensor | None, rest_joints: torch.Tensor | None,
               pose_displacement: bool = True, weights: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        """Canonical points to the posed, shaped body (see the module docstring).

        Args:
            x: (B, N, 3) canonical points (m); z_i (B, Di), z_c (B, Dc) codes; beta_s (B, 6).
            theta: (B, 20, 3) rad, or None for the rest pose (no pose displacement, no LBS).
            rest_joints: (B, 20, 3) rest joints (m) of the shapes beta_s (needed with theta).
            pose_displacement: False skips dx_p (pure LBS of the shaped point).
            weights: (B, N, 20) skinning weights of x_d computed before (with pose_displacement
                False, x_d = x: a fit whose samples stay put reuses them across its steps).
        Returns dict: dx_p, x_d, dx_s, x_s (B, N, 3), weights (B, N, 20), transforms
        (B, 20, 4, 4) (when posed) and x_p (B, N, 3) posed points (= x_s at rest).
        """
        out: dict[str, torch.Tensor] = {}
        # 1. Pose-dependent displacement in the canonical space.
        if theta is not None and pose_displacement:
            out["dx_p"] = self.pose(x, z_i, z_c, beta_s, theta)
        else:
            out["dx_p"] = torch.zeros_like(x)
        out["x_d"] = x + out["dx_p"]
        # 2. Shape.
        out["dx_s"] = self.shape(out["x_d"], beta_s)
        out["x_s"] = out["x_d"] + out["dx_s"]
        # 3. Skinning with the body's joint transforms at (beta_s, theta).
        out["weights"] = self.skinning(out["x_d"]) if weights is None else weights
        if theta is None:
            out["x_p"] = out["x_s"]
            return out
        if rest_joints is None:
            raise ValueError("posing needs the rest joints (B, 20, 3) of the shapes beta_s")
        out["transforms"] = joint_transforms(theta.float(), rest_joints.float())
        out["x_p"] = skin(out["x_s"].float(), out["weights"], out["transforms"])
        return out

    def codes(self, identity: torch.Tensor, garment: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Codes (B, Di), (B, Dc) of training object indices (B,), (B,)."""
        return self.identity_codes(identity), self.garment_codes(garment)
