"""What a parsed image says about a fit, as differentiable terms (torch) for `model.fit.optimise`:
each part's silhouette matched by the part of the model the camera sees there.

    terms = ImageTerms.from_input(fit_input)          # an image input (`model.fit.image.load_image`)
    seen = terms.camera.visible(world, normals, spacing)  # the depth fit's z-buffer of the samples
    loss = terms.silhouette_loss(world, labels, seen, by_part=True, generator=gen)
    loss = loss + terms.camera.free_space(world)       # every sample inside the person's silhouette

The camera terms are a `DepthTerms` with no observed depth: their visibility (facing the camera,
not occluded by nearer samples) picks the samples that make the image, and their free-space term
charges every sample, seen or not, its distance outside the person's silhouette.

The data term is a 2D chamfer per target, in metres (pixels times the sample's depth over fx):
- samples -> pixels: each seen sample of the target's label is charged its distance (a distance
  transform, bilinear) to the target's pixels or the OTHER pixels (hair, shoes, bags: where
  something the model lacks hides the part, a sample is not wrong to project);
- pixels -> samples: each of up to `pixel_draw` of the target's pixels drawn per step is charged
  its distance to the nearest projected seen sample of that label (the pairs found without
  autograd, the distances differentiated: `result.nearest`).
Targets: always the person (every seen sample against the person's pixels; the pixels to cover
are the skin and garment ones, a plain mask's every person pixel); when the fit matches parts,
also the garment (label GARMENT, both ways) and the bare skin's pixels (to be covered by body
samples the garment leaves uncovered, label SKIN). A skin sample landing on garment pixels is not
charged on its own: it means the garment is too short, which the garment's uncovered pixels
already charge, and charging it too pushed the body out from under a garment that had not yet
grown (on a rendered record the body rose 30 cm).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from model.fit.depth_terms import DepthTerms
from model.fit.inputs import Camera

SKIN_LABEL, GARMENT_LABEL = 0, 1  # the samples' labels: the model's body and garment parts


@dataclass
class ImageTerms:
    camera: DepthTerms  # projection, visibility and the person silhouette's free space
    outside: torch.Tensor  # (3, 1, H, W) pixels from each target's pixels or OTHER (0 there): skin, garment, person
    pixels: tuple[torch.Tensor, torch.Tensor, torch.Tensor]  # per target, (P_k, 2) (u, v) of its pixels
    parts: np.ndarray  # (H, W) uint8 the input's parts (`model.fit.parsing`), for rendering checks
    view: Camera  # the input's camera (numpy), for rendering checks
    pixel_draw: int = 20000  # of each target's pixels, how many one step matches

    @classmethod
    def from_input(cls, data, **kw) -> ImageTerms:
        """The terms of an image input (a `FitInput` with `parts` and `camera`)."""
        from scipy.ndimage import distance_transform_edt

        from model.fit.parsing import GARMENT, OTHER, SKIN

        if data.parts is None or data.camera is None:
            raise ValueError("ImageTerms: the input is not a parsed image (no parts or camera)")
        parts, cam = data.parts, data.camera
        person = parts != 0
        masks = [parts == SKIN, parts == GARMENT, (parts == SKIN) | (parts == GARMENT)]
        if not masks[2].any():  # a plain person mask: every person pixel is the person target
            masks[2] = person
        # a silhouette's true edge lies up to a pixel beyond its last pixel's centre
        outside = np.stack([np.maximum(distance_transform_edt(~(m | (parts == OTHER))) - 1.0, 0.0) for m in masks])
        pixels = tuple(torch.as_tensor(np.argwhere(m)[:, ::-1].astype(np.float32).copy()) for m in masks)
        camera = DepthTerms(rotation=torch.as_tensor(cam.pose[:3, :3], dtype=torch.float32),
                            centre=torch.as_tensor(cam.pose[:3, 3], dtype=torch.float32),
                            intrinsics=tuple(float(x) for x in cam.intrinsics), size=tuple(cam.size),
                            outside=torch.as_tensor(np.maximum(distance_transform_edt(~person) - 1.0, 0.0),
                                                    dtype=torch.float32)[None, None],
                            observed=torch.zeros(person.shape))
        return cls(camera=camera, outside=torch.as_tensor(outside, dtype=torch.float32)[:, None], pixels=pixels,
                   parts=parts, view=cam, **kw)

    def to(self, device: torch.device | str) -> ImageTerms:
        """These terms with their tensors on device."""
        return dataclasses.replace(self, camera=self.camera.to(device), outside=self.outside.to(device),
                                   pixels=tuple(p.to(device) for p in self.pixels))

    @property
    def has_parts(self) -> bool:
        """Whether the image says which pixels are skin and which garment (not a plain mask)."""
        return len(self.pixels[0]) > 0 and len(self.pixels[1]) > 0

    def silhouette_loss(self, world: torch.Tensor, labels: torch.Tensor, seen: torch.Tensor, by_part: bool,
                        generator: torch.Generator) -> torch.Tensor:
        """The 2D chamfer (module doc), metres: samples world (N, 3) ours, labels (N,) SKIN_LABEL /
        GARMENT_LABEL, seen (N,) bool (the samples the camera sees); by_part: the skin and garment
        targets (when the image has both), else the person target."""
        from model.fit.result import nearest

        u, v, z = self.camera.project(world)
        fx = self.camera.intrinsics[0]
        # (target, its samples, samples -> pixels too): the person; the garment; the skin's pixels
        targets = [(2, seen, True)]
        if by_part and self.has_parts:
            targets += [(1, seen & (labels == GARMENT_LABEL), True), (0, seen & (labels == SKIN_LABEL), False)]
        w, h = self.camera.size
        loss = world.new_zeros(())
        for k, pick, both_ways in targets:
            if int(pick.sum()) < 4 or len(self.pixels[k]) == 0:
                continue  # nothing of this part is seen (yet): the other targets and free space act
            uv, depth = torch.stack([u[pick], v[pick]], 1), z[pick].detach()
            if both_ways:
                grid = torch.stack([2 * uv[:, 0] / max(w - 1, 1) - 1, 2 * uv[:, 1] / max(h - 1, 1) - 1], -1)[None, None]
                off = torch.nn.functional.grid_sample(self.outside[k:k + 1], grid, mode="bilinear",
                                                      padding_mode="border", align_corners=True)[0, 0, 0]
                loss = loss + (off * depth).mean() / fx
            pix = self.pixels[k]
            if len(pix) > self.pixel_draw:
                pix = pix[torch.randint(len(pix), (self.pixel_draw,), generator=generator).to(pix.device)]
            d, near = nearest(pix, uv)
            loss = loss + (d * depth[near]).mean() / fx
        return loss
