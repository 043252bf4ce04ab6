"""``BodyModel``: a batched, differentiable torch body model on Anny's default topology.

    body = BodyModel()                       # loads (or builds once) <repo>/.cache/anny
    out = body(beta_s, beta_i, theta)        # (B,6), (B,K) or None, (B,J,3) or None
    out.vertices, out.joints, body.faces     # (B,V,3), (B,J,3), (F,3)

Rest shape (B bodies, P phenotype basis rows):
    rest_vertices = template + sum_p c_p(beta_s) S_p + head_mask * sum_k beta_i,k I_k
    rest_joints   = joint_template + sum_p c_p(beta_s) S^J_p
with c(beta_s) Anny's (compacted) phenotype coefficients. Identity never moves a joint (its joint
blendshapes are dropped) and never moves a vertex outside the head region (``head_vertices``: the
vertices above the base of the neck, i.e. the neck joint, of the mean body; 4,636 of 13,718), so
the body below the neck is unchanged by identity in every shape and pose. (For a few extreme
shapes, e.g. babies, the chin hangs below the neck joint's height; it stays a head vertex.)
Posing is forward kinematics over the 20 pose joints and linear blend skinning with Anny's
weights folded onto them (see skin_weights); it reproduces Anny's own 104-bone skinning exactly.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from model.body import anny_data, lbs, spaces
from model.body.skin_weights import point_skin_weights


@dataclass
class BodyOutput:
    """Batched bodies (B bodies, V vertices, J pose joints); metres."""

    vertices: torch.Tensor       # (B, V, 3) posed
    joints: torch.Tensor         # (B, J, 3) posed pose joints
    rest_vertices: torch.Tensor  # (B, V, 3) canonical (A-pose) at this shape and identity
    rest_joints: torch.Tensor    # (B, J, 3)
    transforms: torch.Tensor     # (B, J, 4, 4) skinning transforms, rest -> posed
    faces: np.ndarray            # (F, 3) int64 triangles (shared by every body)


class BodyModel(torch.nn.Module):
    """Anny bodies from shape ``beta_s`` (B, 6), identity ``beta_i`` (B, K) and pose ``theta``
    (B, J, 3); see ``model.body.spaces`` for the spaces and frames.

    Args:
        cache_dir: Anny's cache directory; default ``<repo root>/.cache/anny``.
        device: "cpu", "cuda", ... (the same code runs on each).
        dtype: evaluation dtype (float32 default; float64 for geometry checks).
    """

    def __init__(self, cache_dir: str | Path | None = None, device: str | torch.device = "cpu",
                 dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        data = anny_data.load_body_data(str(Path(cache_dir).resolve()) if cache_dir else None)
        self._data = data
        self.phenotype_labels = data.phenotype_labels
        if tuple(data.phenotype_labels) != spaces.SHAPE_LABELS:
            raise RuntimeError(f"Anny phenotype order {data.phenotype_labels} != SHAPE_LABELS")
        buffers = {
            "template": data.template_vertices,
            "phenotype_blendshapes": data.phenotype_blendshapes,
            "phenotype_mask": data.phenotype_mask,
            "phenotype_projection": data.phenotype_projection,
            "joint_template": data.joint_template,
            "joint_blendshapes": data.joint_blendshapes,
            "identity_blendshapes": data.identity_blendshapes,
            "skin_weights": data.skin_weights,
        }
        for name, value in buffers.items():
            self.register_buffer(name, value.to(dtype), persistent=False)
        self.register_buffer("identity_index", torch.as_tensor(data.identity_vertices),
                             persistent=False)
        self.register_buffer("faces_tensor", torch.as_tensor(data.faces), persistent=False)
        self.to(device)

    # --- static facts --------------------------------------------------------------------
    @property
    def device(self) -> torch.device:
        return self.template.device

    @property
    def dtype(self) -> torch.dtype:
        return self.template.dtype

    @property
    def faces(self) -> np.ndarray:
        """(F, 3) int64 triangles of the whole mesh: the skin plus eyes and tongue, four closed
        components (every edge shared by exactly two faces)."""
        return self._data.faces

    @property
    def shell_faces(self) -> np.ndarray:
        """(Fs, 3) triangles of the skin alone (one closed component; same vertex indices)."""
        return self._data.shell_faces

    @property
    def n_vertices(self) -> int:
        return self.template.shape[0]

    joint_names = spaces.POSE_JOINTS
    joint_parents = spaces.JOINT_PARENTS
    identity_labels = spaces.IDENTITY_LABELS
    shape_labels = spaces.SHAPE_LABELS

    @property
    def head_vertices(self) -> np.ndarray:
        """(Vh,) indices of the vertices identity may move (above the base of the neck)."""
        return self._data.identity_vertices

    @property
    def bone_skin_weights(self) -> torch.Tensor:
        """(V, 104) Anny's dense per-bone weights (float64, CPU); fold with ``bone_to_joint``."""
        return self._data.bone_skin_weights

    @property
    def bone_labels(self) -> tuple[str, ...]:
        return self._data.bone_labels

    @property
    def bone_to_joint(self) -> np.ndarray:
        """(104,) the pose joint each Anny bone follows."""
        return self._data.bone_to_joint

    @property
    def identity_leak(self) -> float:
        """Largest identity displacement the head mask removes (m); 0 for the chosen labels."""
        return self._data.identity_leak

    # --- evaluation ----------------------------------------------------------------------
    def _tensor(self, value: Any, validate) -> torch.Tensor:
        """Validated input as a tensor of the model's dtype and device (autograd kept)."""
        validate(value)
        if isinstance(value, torch.Tensor):
            return value.to(device=self.device, dtype=self.dtype)  # keeps autograd
        return torch.as_tensor(np.asarray(value), dtype=self.dtype, device=self.device)

    def shape_coefficients(self, beta_s: torch.Tensor) -> torch.Tensor:
        """(B, P) coefficients of the compact phenotype basis for validated beta_s (B, 6)."""
        weights = anny_data.phenotype_weights(beta_s, self.phenotype_mask, self.phenotype_labels)
        return weights @ self.phenotype_projection

    def rest_joints(self, beta_s: Any) -> torch.Tensor:
        """(B, J, 3) rest joints of shapes beta_s (B, 6); identity never moves joints."""
        c = self.shape_coefficients(self._tensor(beta_s, spaces.validate_beta_s))
        return self.joint_template + torch.einsum("bp,pjc->bjc", c, self.joint_blendshapes)

    def _rest_state(self, beta_s: torch.Tensor, beta_i: torch.Tensor | None):
        # 1. Phenotype coefficients, then the linear blendshapes of vertices and joints.
        c = self.shape_coefficients(beta_s)
        verts = self.template + torch.einsum("bp,pvc->bvc", c, self.phenotype_blendshapes)
        joints = self.joint_template + torch.einsum("bp,pjc->bjc", c, self.joint_blendshapes)
        if beta_i is None:
            return verts, joints
        # 2. Identity: +1/-1 targets weighted by the positive/negative parts, head region only.
        coeff = torch.stack([beta_i.clamp(min=0), (-beta_i).clamp(min=0)], dim=-1)
        disp = torch.einsum("bk,kvc->bvc", coeff.flatten(1), self.identity_blendshapes)
        if verts.shape[0] != disp.shape[0]:
            verts = verts.expand(disp.shape[0], -1, -1)
        return torch.index_add(verts, 1, self.identity_index, disp), joints

    def forward(self, beta_s: Any, beta_i: Any = None, theta: Any = None,
                transl: Any = None) -> BodyOutput:
        """Posed bodies.

        Args:
            beta_s: (B, 6) phenotypes in [0, 1] (SHAPE_LABELS order).
            beta_i: (B, K) identity in [-1, 1] (IDENTITY_LABELS order), None = neutral.
            theta: (B, J, 3) axis-angles (rad) of POSE_JOINTS, None = rest (A-pose).
            transl: (B, 3) global translation (m), None = 0.
            Batch-1 inputs broadcast to the batch of the others.
        Returns BodyOutput; raises ValueError naming the bad parameter.
        """
        beta_s = self._tensor(beta_s, spaces.validate_beta_s)
        beta_i = None if beta_i is None else self._tensor(beta_i, spaces.validate_beta_i)
        theta = None if theta is None else self._tensor(theta, spaces.validate_theta)
        if transl is not None:
            transl = self._tensor(transl, _validate_transl)
        batch = spaces.validate_batch(
            beta_s=beta_s.shape[0], beta_i=None if beta_i is None else beta_i.shape[0],
            theta=None if theta is None else theta.shape[0],
            transl=None if transl is None else transl.shape[0])
        # 1. Rest shape, broadcast to the batch.
        rest_v, rest_j = self._rest_state(beta_s, beta_i)
        rest_v = rest_v.expand(batch, -1, -1)
        rest_j = rest_j.expand(batch, -1, -1)
        if theta is None and transl is None:  # the rest pose: no skinning round-off
            eye = torch.eye(4, dtype=self.dtype, device=self.device)
            return BodyOutput(vertices=rest_v, joints=rest_j, rest_vertices=rest_v,
                              rest_joints=rest_j, faces=self.faces,
                              transforms=eye.expand(batch, len(self.joint_names), 4, 4))
        # 2. Kinematics: local rotations -> posed joints and skinning transforms.
        if theta is None:
            theta = torch.zeros(1, len(self.joint_names), 3, dtype=self.dtype, device=self.device)
        rotations = lbs.axis_angle_to_matrix(theta).expand(batch, -1, -1, -1)
        if transl is not None:
            transl = transl.expand(batch, -1)
        joints, transforms = lbs.forward_kinematics(rotations, rest_j, self.joint_parents, transl)
        # 3. Skinning.
        verts = lbs.lbs(rest_v, self.skin_weights, transforms)
        return BodyOutput(vertices=verts, joints=joints, rest_vertices=rest_v, rest_joints=rest_j,
                          transforms=transforms, faces=self.faces)

    def rest(self, beta_s: Any, beta_i: Any = None) -> BodyOutput:
        """Canonical (rest A-pose) bodies; vertices == rest_vertices."""
        return self.forward(beta_s, beta_i)

    def mean_body(self) -> BodyOutput:
        """The mean shape, neutral identity, at rest (batch 1)."""
        return self.rest(np.full((1, len(self.shape_labels)), spaces.MEAN_SHAPE_VALUE))

    def unpose(self, points: torch.Tensor, transforms: torch.Tensor,
               weights: torch.Tensor | None = None) -> torch.Tensor:
        """Inverse LBS (float64 inside): rest points (B, N, 3) of posed points (B, N, 3), with
        their weights (N, J) / (B, N, J) (default: the body's vertex weights, N = V)."""
        w = self.skin_weights if weights is None else weights
        return lbs.inverse_lbs(points, w, transforms)

    def point_skin_weights(self, points: np.ndarray, rest_vertices: np.ndarray,
                           k: int = 8) -> np.ndarray:
        """(N, J) weights of rest-space points near the body with rest vertices (V, 3)."""
        return point_skin_weights(points, rest_vertices, self.shell_faces,
                                  self.skin_weights.detach().cpu().double().numpy(), k=k)


def _validate_transl(transl: Any) -> np.ndarray:
    return spaces._check(transl, "transl", (None, 3), None, None,
                         "pass (B, 3) translations in metres")
