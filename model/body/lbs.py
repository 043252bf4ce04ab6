"""Kinematics and linear blend skinning (pure torch functions, batched, differentiable).

Conventions: a pose is one rotation per joint, relative to its parent, in world-aligned axes of the
rest pose (so the rest pose is all identities and the skinning transforms do not depend on any
bone orientation). Transforms are homogeneous (..., 4, 4) and map rest space to posed space.
"""
from __future__ import annotations

from typing import Sequence

import roma
import torch


def axis_angle_to_matrix(theta: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) from axis-angles (..., 3) in radians (Rodrigues)."""
    return roma.rotvec_to_rotmat(theta)


def _homogeneous(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """(..., 4, 4) from rotation (..., 3, 3) and translation (..., 3)."""
    top = torch.cat([rotation, translation[..., None]], dim=-1)
    bottom = torch.zeros_like(top[..., :1, :])
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], dim=-2)


def forward_kinematics(
    rotations: torch.Tensor,
    rest_joints: torch.Tensor,
    parents: Sequence[int],
    translation: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Posed joints and skinning transforms of a kinematic tree.

    Args:
        rotations: (B, J, 3, 3) local rotations R_j (world-aligned axes), joints in an order
            where every parent comes before its children.
        rest_joints: (B, J, 3) rest joint positions (m).
        parents: J parent indices, -1 for the root (index 0).
        translation: optional (B, 3) global translation added after posing (m).
    Returns:
        posed_joints (B, J, 3) and transforms (B, J, 4, 4), T_j = G_j [I | -J_j], which maps a
        rest point rigidly attached to joint j to its posed position.
    """
    # 1. Offsets of each joint from its parent at rest (the root's offset is its position).
    if parents[0] >= 0 or min(parents[1:], default=0) < 0:
        raise ValueError("parents must have the single root at index 0 (parents[0] == -1)")
    offsets = torch.cat(
        [rest_joints[:, :1], rest_joints[:, 1:] - rest_joints[:, list(parents[1:])]], dim=1)
    # 2. Chain world rotations G_j = G_p R_j and posed positions p_j = p_p + G_p offset_j.
    world_rot, world_pos = [rotations[:, 0]], [offsets[:, 0]]
    for j in range(1, len(parents)):
        p = parents[j]
        world_rot.append(world_rot[p] @ rotations[:, j])
        world_pos.append(world_pos[p] + (world_rot[p] @ offsets[:, j, :, None])[..., 0])
    rot = torch.stack(world_rot, dim=1)
    pos = torch.stack(world_pos, dim=1)
    if translation is not None:
        pos = pos + translation[:, None, :]
    # 3. Skinning transforms: x -> G_j (x - J_j) + p_j.
    trans = pos - (rot @ rest_joints[..., None])[..., 0]
    return pos, _homogeneous(rot, trans)


def blend_transforms(weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Per-point blended transforms (B, N, 4, 4) from weights (N, J) or (B, N, J) and
    transforms (B, J, 4, 4)."""
    spec = "nj,bjrc->bnrc" if weights.dim() == 2 else "bnj,bjrc->bnrc"
    return torch.einsum(spec, weights.to(transforms.dtype), transforms)


def lbs(points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor) -> torch.Tensor:
    """Linear blend skinning: posed points (B, N, 3).

    Args:
        points: (B, N, 3) rest-space points (m).
        weights: (N, J) or (B, N, J) skinning weights, rows summing to 1.
        transforms: (B, J, 4, 4) skinning transforms (forward_kinematics).
    """
    # 1. Blend only the 3x4 top block (an affine blend keeps the bottom row (0, 0, 0, 1)), laid
    #    out column-major (B, N, 4, 3) so each column below is a contiguous 3-vector.
    b, j = transforms.shape[:2]
    cols = transforms[:, :, :3, :].transpose(-1, -2).reshape(b, j, 12)
    w = weights.to(transforms.dtype)
    blended = (w @ cols).view(b, -1, 4, 3)  # (N, J) @ (B, J, 12) broadcasts over B
    # 2. x_posed = M x + t as three multiply-adds: elementwise beats batched 3x3 matmuls here.
    out = blended[:, :, 3] + blended[:, :, 0] * points[..., 0:1]
    out = out + blended[:, :, 1] * points[..., 1:2]
    return out + blended[:, :, 2] * points[..., 2:3]


def inverse_lbs(points: torch.Tensor, weights: torch.Tensor, transforms: torch.Tensor,
                dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """Inverse LBS: rest-space points (B, N, 3) from posed points and the weights they were posed
    with, by inverting each point's blended transform (exact for LBS, whatever the pose).

    Args:
        points: (B, N, 3) posed points (m).
        weights: (N, J) or (B, N, J) the rest points' skinning weights.
        transforms: (B, J, 4, 4) the pose's skinning transforms.
        dtype: working precision (float64 by default: blended matrices can be poorly conditioned
            where opposite rotations are averaged, e.g. a deeply bent knee).
    Returns points in the input dtype.
    """
    # 1. Blended affine maps x_p = M x_r + t, in working precision.
    spec = "nj,bjrc->bnrc" if weights.dim() == 2 else "bnj,bjrc->bnrc"
    blended = torch.einsum(spec, weights.to(dtype), transforms[:, :, :3, :].to(dtype))
    m, t = blended[..., :3], blended[..., 3]
    # 2. Solve M x_r = x_p - t per point (solve, not inv: cheaper and better conditioned).
    rhs = (points.to(dtype) - t)[..., None]
    return torch.linalg.solve(m, rhs)[..., 0].to(points.dtype)
