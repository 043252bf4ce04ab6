"""What a fit produces and the geometry its objectives share: the fitted parameters
(`FitResult`), the fitted meshes in the input's frame (`fit_meshes`), and nearest-point pairs
with differentiable distances (`nearest`), used by the point and the silhouette terms alike.

    meshes = fit_meshes(model, body, result, resolution=128)   # compose.ClothedBody, the input's frame
    d, index = nearest(a, b)                                   # a (N, D) to b (M, D)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from model.extract.grid import GridConfig
from model.generate import compose
from model.nets.model import FourSpaceModel


@dataclass
class FitResult:
    """The fitted parameters (world = scale * R_z(yaw) @ posed + translation) and the loss history."""

    z_i: torch.Tensor  # (1, Di)
    z_c: torch.Tensor  # (1, Dc)
    beta_s: np.ndarray  # (6,)
    theta: np.ndarray  # (20, 3) rad
    yaw: float  # rad, about our Z
    translation: np.ndarray  # (3,) m
    scale: float
    history: dict[str, list[float]]
    clothing_start: dict = field(default_factory=dict)
    """The design the clothed stage started from and every design's score (`FitConfig.design_start`)."""
    placement_start: dict = field(default_factory=dict)
    """The start the fit went on from (yaw rad, pose name) and every start's losses (rigid, and
    the body-stage probe for each yaw's best)."""

    def to_world(self, points: np.ndarray) -> np.ndarray:
        """Posed model points (N, 3) -> the input's frame (N, 3)."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return self.scale * np.asarray(points, np.float64) @ rot.T + self.translation


def nearest(a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Distance (N,) from each point of a (N, 3) to its nearest point of b (M, 3), and its index.
    The pairs are found without autograd and only their distances are differentiated: the same
    values and gradients as min over cdist, without back-propagating through the (N, M) matrix
    (which took 60% of a fit's time). On the GPU the pairs come from that matrix, on the CPU
    from a k-d tree."""
    with torch.no_grad():
        if a.device.type == "cpu":  # a k-d tree: ~10x faster than the (N, M) matrix on a CPU
            from scipy.spatial import cKDTree

            i = torch.as_tensor(cKDTree(b.numpy()).query(a.numpy())[1], dtype=torch.int64)
        else:
            i = torch.cdist(a, b).argmin(1)
    return (a - b[i]).norm(dim=1), i


def fit_meshes(model: FourSpaceModel, body, result: FitResult, resolution: int = 128,
               clothing: bool = True, canonical_body: tuple[np.ndarray, np.ndarray] | None = None
               ) -> compose.ClothedBody:
    """The fitted body and garment (collision fix included) in the input's frame; canonical_body:
    the identity's canonical body mesh at `resolution`, when the caller has it already (several
    garments on one body)."""
    beta = result.beta_s
    joints = body.rest_joints(torch.as_tensor(beta[None], dtype=torch.float32)).detach().numpy()[0]
    grid = GridConfig(resolution=resolution)
    garment = compose.garment_mesh(model, result.z_c, grid, result.z_i) if clothing else (np.zeros((0, 3)), np.zeros((0, 3), np.int64))
    if canonical_body is None:
        canonical_body = compose.body_mesh(model, result.z_i, grid)
    sample = compose.clothed_body(model, result.z_i, result.z_c, beta, result.theta, joints, grid,
                                  canonical=(canonical_body, garment))
    sample.body = (result.to_world(sample.body[0]).astype(np.float32), sample.body[1])
    sample.garment = (result.to_world(sample.garment[0]).astype(np.float32), sample.garment[1])
    return sample
