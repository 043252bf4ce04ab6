"""Pose kinematics in plain torch: Rodrigues, forward kinematics over the 20 pose joints and LBS.

These follow ``model.body.lbs`` exactly (same conventions: rotations relative to the parent in
world-aligned rest axes; T_j = G_j [I | -J_j]); tests/model/nets checks the match. They are
re-stated here, not imported, because ``model.body.lbs`` imports ``roma`` and the GPU machine
has only torch and numpy: the networks must not pull in the body model's dependencies.
"""
from __future__ import annotations

from typing import Sequence

import torch

from model.body.spaces import JOINT_PARENTS


def axis_angle_to_matrix(theta: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) of axis-angles (..., 3) radians (Rodrigues)."""
    # 1. Angle, with the small-angle series for sin(a)/a and (1 - cos a)/a^2 (no 0/0).
    a2 = (theta * theta).sum(-1, keepdim=True)[..., None]  # (..., 1, 1)
    small = a2 < 1e-8
    a = a2.clamp_min(1e-8).sqrt()
    s = torch.where(small, 1.0 - a2 / 6.0, torch.sin(a) / a)
    c = torch.where(small, 0.5 - a2 / 24.0, (1.0 - torch.cos(a)) / a2.clamp_min(1e-8))
    # 2. R = I + s K + c K^2 with K the cross-product matrix of theta.
    x, y, z = theta.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).view(*theta.shape[:-1], 3, 3)
    eye = torch.eye(3, dtype=theta.dtype, device=theta.device)
    return eye + s * k + c * (k @ k)


def joint_transforms(theta: torch.Tensor, rest_joints: torch.Tensor,
                     parents: Sequence[int] = JOINT_PARENTS) -> torch.Tensor:
    """Skinning transforms (B, J, 4, 4) rest -> posed.

    Args:
        theta: (B, J, 3) axis-angles (rad) of the pose joints (model.body.spaces.POSE_JOINTS).
        rest_joints: (B, J, 3) rest joint positions (m) of the body shape being posed.
        parents: J parent indices, the root first (-1).
    """
    rot = axis_angle_to_matrix(theta)
    # 1. Offsets from each parent at rest; chain world rotations and posed positions.
    offsets = torch.cat([rest_joints[:, :1], rest_joints[:, 1:] - rest_joints[:, list(parents[1:])]], 1)
    world_rot, world_pos = [rot[:, 0]], [offsets[:, 0]]
    for j in range(1, len(parents)):
        p = parents[j]
        world_rot.append(world_rot[p] @ rot[:, j])
        world_pos.append(world_pos[p] + (world_rot[p] @ offsets[:, j, :, None])[..., 0])
    g = torch.stack(world_rot, 1)
    pos = torch.stack(world_pos, 1)
    # 2. x -> G_j (x - J_j) + p_j as a homogeneous matrix.
    t = pos - (g @ rest_joints[..., None])[..., 0]
    top = torch.cat([g, t[..., None]], -1)
    bottom = torch.zeros_like(top[..., :1, :])
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], -2)


def skin(points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Linear blend skinning: posed points (B, N, 3) of rest points (B, N, 3) with per-point
    weights (B, N, J) (rows summing to 1) and transforms (B, J, 4, 4)."""
    # 1. Blend the 3x4 affine blocks per point, then apply: x' = M x + t.
    blended = torch.einsum("bnj,bjrc->bnrc", weights, transforms[:, :, :3, :])
    return (blended[..., :3] @ points[..., None])[..., 0] + blended[..., 3]
