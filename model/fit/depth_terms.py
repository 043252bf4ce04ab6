"""What a depth map says about the parts of a fit the camera cannot see, as differentiable terms
(torch) for `model.fit.optimise`:

    terms = DepthTerms.from_input(fit_input)
    seen = terms.visible(world, normals, spacing)   # (N,) bool: which model samples the camera sees
    loss = terms.free_space(world)                    # metres, mean over the samples

- visibility: a sample is seen when it faces the camera, lies inside the image, and is within
  `occlusion` metres of the nearest sample falling into its bin of the image or the 8 around it
  (a z-buffer of the samples, bins about one sample spacing wide). Only seen samples are matched to the depth
  points: a depth map says nothing about the back.
- free space: every model sample, seen or not, must lie where the camera saw nothing in front of
  it. Outside the mask a sample is charged its distance to the silhouette (a distance transform
  of the mask less one pixel, pixels times depth / fx: metres, bilinear, so its gradient pulls the sample into
  the silhouette); inside, a sample nearer the camera than the observed depth (the nearest of
  the 3 x 3 pixels around it) by more than `tolerance` is charged that margin (it would have
  hidden the observed surface).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from model.fit.inputs import FitInput


@dataclass
class DepthTerms:
    rotation: torch.Tensor  # (3, 3) camera -> ours
    centre: torch.Tensor  # (3,) the camera's position, ours
    intrinsics: tuple[float, float, float, float]  # fx, fy, cx, cy pixels
    size: tuple[int, int]  # (width, height)
    outside: torch.Tensor  # (1, 1, H, W) pixels to the nearest mask pixel (0 inside)
    observed: torch.Tensor  # (H, W) metres: the nearest person pixel's depth of each 3 x 3, 0 where none
    tolerance: float = 0.01  # m a sample may lie in front of the observed depth (sensor noise)
    occlusion: float = 0.05  # m behind the nearest sample around that still counts as seen (grazing views)

    @classmethod
    def from_input(cls, data: FitInput, **kw) -> DepthTerms:
        from scipy.ndimage import distance_transform_edt, minimum_filter

        if data.camera is None or data.mask is None or data.depth is None:
            raise ValueError("DepthTerms: the input is not a depth map (no camera, mask or depth)")
        cam = data.camera
        # the silhouette's true edge lies up to a pixel beyond the last mask pixel's centre
        outside = np.maximum(distance_transform_edt(~data.mask) - 1.0, 0.0).astype(np.float32)
        # the nearest observed depth around each pixel: where the view grazes the surface, one
        # pixel's depth is far behind a surface point that projects into it
        observed = minimum_filter(np.where(data.mask & (data.depth > 0), data.depth, np.inf), size=3)
        return cls(rotation=torch.as_tensor(cam.pose[:3, :3], dtype=torch.float32),
                   centre=torch.as_tensor(cam.pose[:3, 3], dtype=torch.float32),
                   intrinsics=tuple(float(x) for x in cam.intrinsics), size=tuple(cam.size),
                   outside=torch.as_tensor(outside)[None, None],
                   observed=torch.as_tensor(np.where(np.isfinite(observed), observed, 0.0), dtype=torch.float32), **kw)

    def to(self, device: torch.device | str) -> DepthTerms:
        """These terms with their tensors on device."""
        return dataclasses.replace(self, rotation=self.rotation.to(device), centre=self.centre.to(device),
                                   outside=self.outside.to(device), observed=self.observed.to(device))

    def project(self, world: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Column u (N,), row v (N,) pixels and depth z (N,) metres of our points (N, 3)."""
        pc = (world - self.centre) @ self.rotation
        fx, fy, cx, cy = self.intrinsics
        z = pc[:, 2].clamp_min(1e-3)
        return fx * pc[:, 0] / z + cx, fy * pc[:, 1] / z + cy, z

    def _inside(self, u: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        w, h = self.size
        return (u > -0.5) & (u < w - 0.5) & (v > -0.5) & (v < h - 0.5)

    @torch.no_grad()
    def visible(self, world: torch.Tensor, normals: torch.Tensor, spacing: float) -> torch.Tensor:
        """(N,) bool: the samples world (N, 3) with unit normals (N, 3) the camera sees (module
        doc); spacing: the samples' typical distance (m), which sets the z-buffer's bins."""
        u, v, z = self.project(world)
        facing = ((self.centre - world) * normals).sum(1) > 0
        fx = self.intrinsics[0]
        cell = max(1.0, spacing * fx / float(z.median()))  # pixels per bin: about one sample spacing
        w, h = self.size
        cols, rows = int(np.ceil(w / cell)) + 1, int(np.ceil(h / cell)) + 1
        inside = self._inside(u, v) & facing
        bu = ((u + 0.5) / cell).floor().long().clamp(0, cols - 1)
        bv = ((v + 0.5) / cell).floor().long().clamp(0, rows - 1)
        key = bv * cols + bu
        nearest = torch.full((rows * cols,), 1e6, device=world.device)
        nearest.scatter_reduce_(0, key[inside], z[inside], reduce="amin")
        # the nearest of each bin's 3 x 3 neighbourhood: an empty bin (samples are random) must
        # not let the surface behind it through
        nearest = -torch.nn.functional.max_pool2d(-nearest.view(1, 1, rows, cols), 3, 1, 1).view(-1)
        return inside & (z <= nearest[key] + self.occlusion)

    def free_space(self, world: torch.Tensor) -> torch.Tensor:
        """Mean over the samples world (N, 3) of the free-space violation (metres; module doc)."""
        u, v, z = self.project(world)
        w, h = self.size
        grid = torch.stack([2 * u / max(w - 1, 1) - 1, 2 * v / max(h - 1, 1) - 1], -1)[None, None]
        # beyond the image the distance keeps growing: border padding plus the overshoot
        off = torch.nn.functional.grid_sample(self.outside, grid, mode="bilinear", padding_mode="border",
                                              align_corners=True)[0, 0, 0]
        off = off + (u.clamp(max=0) ** 2 + (u - (w - 1)).clamp(min=0) ** 2 + v.clamp(max=0) ** 2
                     + (v - (h - 1)).clamp(min=0) ** 2).add(1e-12).sqrt() * (~self._inside(u, v))
        silhouette = off * z / self.intrinsics[0]
        col = u.detach().round().long().clamp(0, w - 1)
        row = v.detach().round().long().clamp(0, h - 1)
        seen_depth = self.observed[row, col]
        in_front = torch.where(seen_depth > 0, (seen_depth - z - self.tolerance).clamp_min(0), torch.zeros_like(z))
        return (silhouette + in_front).mean()
