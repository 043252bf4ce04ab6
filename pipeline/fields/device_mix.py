"""Sample mixes drawn on the query device (`mixes.mix_points`' twin in torch): point generation,
area-weighted surface sampling and the Gaussian perturbation run where the distance queries run,
so a GPU fields sample is not bound by host work and never round-trips its points.

Random numbers come from a counter-based generator (SplitMix64 of seed, stream and index) in
torch's int64 arithmetic, which is exact and the same on every device: the same seed gives the
same faces, barycentrics and offsets on a CPU and on any GPU (the float64 transcendental
functions of the Box-Muller step agree to an ulp or so). numpy's Generator cannot run on a GPU,
and torch's CPU and CUDA generators draw different streams from one seed, so neither would make a
sample a function of its seed alone whatever the device. (The SplitMix products overflow int64 on
purpose: torch wraps them mod 2^64 on both.)

The mixes are those of `mixes` (same groups, counts and layout), drawn from another stream than
numpy's: `FieldsStageConfig.points_on_device` selects this path, and enters the key.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch

from . import trigeom
from .config import UNIFORM, SdfMix, UdfMix

# SplitMix64 constants as signed int64 (torch has no uint64 arithmetic); products wrap mod 2^64.
_GOLDEN = 0x9E3779B97F4A7C15 - (1 << 64)
_MIX1 = 0xBF58476D1CE4E5B9 - (1 << 64)
_MIX2 = 0x94D049BB133111EB - (1 << 64)
_STREAM = 0xD1B54A32D192ED03 - (1 << 64)


@dataclass
class DeviceQueryPoints:
    """`mixes.QueryPoints` as tensors on the query device: points (N, 3) float64 (m), group (N,)
    uint8, face (N,) int64 (-1 for uniform points), bary (N, 3) float64."""

    points: torch.Tensor
    group: torch.Tensor
    face: torch.Tensor
    bary: torch.Tensor


def _shift_right(x: torch.Tensor, k: int) -> torch.Tensor:
    """Logical right shift of int64 bit patterns (torch's >> is arithmetic)."""
    return (x >> k) & ((1 << (64 - k)) - 1)


def uniform(seed: int, stream: int, n: int, device: torch.device | str) -> torch.Tensor:
    """n uniforms in [0, 1) float64, a pure function of (seed, stream, index)."""
    x = torch.arange(n, dtype=torch.int64, device=device)
    x = x + (seed * _STREAM + stream * _GOLDEN + _GOLDEN) % (1 << 63)
    for shift, mult in ((30, _MIX1), (27, _MIX2)):
        x = (x ^ _shift_right(x, shift)) * mult
    x = x ^ _shift_right(x, 31)
    return _shift_right(x, 11).to(torch.float64) * 2.0 ** -53


def normal(seed: int, stream: int, n: int, device: torch.device | str) -> torch.Tensor:
    """n standard normals float64: Box-Muller of uniform streams `stream` and `stream + 1`."""
    u1 = 1.0 - uniform(seed, stream, n, device)  # (0, 1]: log stays finite
    u2 = uniform(seed, stream + 1, n, device)
    return torch.sqrt(-2.0 * torch.log(u1)) * torch.cos(2.0 * torch.pi * u2)


def sample_surface(vertices: torch.Tensor, faces: torch.Tensor, n: int, seed: int,
                   face_weights: torch.Tensor | None = None, stream: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """n area-weighted uniform surface samples of (V, 3) float64 / (F, 3) int64 tensors: face (n,)
    int64 and barycentrics (n, 3) float64 on the tensors' device (`core.mesh.sample_surface`);
    draws uniform streams stream .. stream + 2."""
    device = vertices.device
    _, area = trigeom.face_normals(vertices, faces)
    if face_weights is not None:
        area = area * face_weights.to(area)
    cdf = torch.cumsum(area, 0)
    pick = uniform(seed, stream, n, device) * cdf[-1]
    face = torch.searchsorted(cdf, pick, right=True).clamp_max(len(faces) - 1)
    # Uniform on a triangle: fold the unit square's upper half back (no rejection, no sqrt bias).
    r = torch.stack([uniform(seed, stream + 1, n, device), uniform(seed, stream + 2, n, device)], 1)
    r = torch.where(r.sum(1, keepdim=True) > 1, 1 - r, r)
    return face, torch.stack([1 - r[:, 0] - r[:, 1], r[:, 0], r[:, 1]], 1)


def near_surface_points(vertices: torch.Tensor, faces: torch.Tensor, n: int, sigma: float, seed: int,
                        stream: int) -> torch.Tensor:
    """(n, 3) area-weighted surface points plus isotropic N(0, sigma^2) offsets (m); uniform
    streams stream .. stream + 4."""
    face, bary = sample_surface(vertices, faces, n, seed, stream=stream)
    offsets = normal(seed, stream + 3, 3 * n, vertices.device)
    return trigeom.interpolate(vertices, faces, face, bary) + sigma * offsets.view(n, 3)


def mix_points_on_device(vertices, faces, mix: SdfMix | UdfMix, seed: int, device: torch.device | str,
                         face_weights=None, box=None) -> DeviceQueryPoints:
    """Query points of `mix` around the mesh (vertices (V, 3) m, faces (F, 3), numpy or torch),
    drawn on `device` from `seed`; the layout and groups of `mixes.mix_points` (see there for
    `face_weights` and `box`). Uniform streams 0-6 of the seed; callers drawing more from the
    same seed use streams from 10 on."""
    v = trigeom.as_tensor(vertices, device)
    f = trigeom.as_tensor(faces, v.device, torch.int64)
    counts = torch.tensor([mix.surface_count, *mix.near_counts], device=v.device)
    n_surface = int(counts.sum())
    # 1. One batch of surface samples for the surface and every near group, offset per sigma.
    fw = None if face_weights is None else trigeom.as_tensor(face_weights, v.device)
    face, bary = sample_surface(v, f, n_surface, seed, fw)
    group = torch.repeat_interleave(torch.arange(len(counts), device=v.device, dtype=torch.uint8), counts)
    sigmas = torch.tensor([0.0, *mix.near_sigmas], dtype=torch.float64, device=v.device)
    offsets = normal(seed, 4, 3 * n_surface, v.device).view(n_surface, 3) * sigmas[group.long()][:, None]
    near = trigeom.interpolate(v, f, face, bary) + offsets
    # 2. Uniform points in the padded bounding box (grown to hold `box`).
    lo, hi = v.min(0).values - mix.bbox_padding, v.max(0).values + mix.bbox_padding
    if box is not None:
        lo = torch.minimum(lo, trigeom.as_tensor(box[0], v.device))
        hi = torch.maximum(hi, trigeom.as_tensor(box[1], v.device))
    n_uniform = int(mix.uniform_count)
    unit = uniform(seed, 6, 3 * n_uniform, v.device).view(n_uniform, 3)
    return DeviceQueryPoints(  # streams used: uniform 0-2 (surface), 4-5 (offsets), 6 (box)
        points=torch.cat([near, lo + unit * (hi - lo)]),
        group=torch.cat([group, torch.full((n_uniform,), UNIFORM, dtype=torch.uint8, device=v.device)]),
        face=torch.cat([face, torch.full((n_uniform,), -1, dtype=torch.int64, device=v.device)]),
        bary=torch.cat([bary, torch.zeros(n_uniform, 3, dtype=torch.float64, device=v.device)]))
