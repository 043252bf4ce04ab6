"""The adapter to ``anny``: builds (once) or loads Anny's model data and extracts the arrays our
body model evaluates. Nothing else in ``model.body`` imports anny.

Anny's cache: ``anny.models.model_data.cache_builder`` stores each build step as a safetensors file
``<cache>/v14/<step>_<sha256 of the step's arguments>.safetensors`` (``load_data`` ~560 MB with
every blendshape in float64, then ``build_model_data`` and ``build_compact_model_data`` for our
local-change selection, ~1 GB in all). The directory comes from ``anny.paths`` (initialised from
``ANNY_CACHE_DIR`` or ``~/.cache/anny`` at import); we never rely on the environment: the cache
dir is set explicitly around each build and restored afterwards. A file lock serialises
concurrent first builds (several dask workers), so the ~1.5 min build happens once and every
later load reads the files (well under a second).

Only the default topology (MakeHuman mesh, 13,718 vertices, 27,420 triangles) and the default
"anny" rig (104 bones) are used: the smpl/smplx topologies download non-commercial data.
"""
from __future__ import annotations

import functools
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from core.mesh import largest_component_faces
from model.body.skin_weights import fold_bone_weights
from model.body.spaces import IDENTITY_ANNY_LABELS, IDENTITY_LABELS, JOINT_ANNY_BONES, POSE_JOINTS

REPO_ROOT = Path(__file__).resolve().parents[2]
_PROCESS_LOCK = threading.Lock()  # anny's cache path is process-global state


def default_cache_dir() -> Path:
    """``<repo root>/.cache/anny`` (the project's git-ignored cache)."""
    return REPO_ROOT / ".cache" / "anny"


@dataclass(frozen=True)
class BodyData:
    """Everything the body model needs, as float64 CPU tensors (V vertices, F faces, P phenotype
    basis rows, K identity labels, NB Anny bones, J pose joints)."""

    template_vertices: torch.Tensor        # (V, 3) m
    faces: np.ndarray                      # (F, 3) int64 triangles
    phenotype_blendshapes: torch.Tensor    # (P, V, 3) compact phenotype basis
    phenotype_mask: torch.Tensor           # (624, 26) Anny's stacked phenotype variation mask
    phenotype_projection: torch.Tensor     # (624, P) Anny coefficients -> compact basis
    phenotype_labels: tuple[str, ...]      # Anny's phenotype order (== SHAPE_LABELS)
    joint_template: torch.Tensor           # (J, 3) subset joints of the template
    joint_blendshapes: torch.Tensor        # (P, J, 3)
    identity_vertices: np.ndarray          # (Vh,) int64 head-region vertex indices
    identity_blendshapes: torch.Tensor     # (2K, Vh, 3) rows (+1 target, -1 target) per label
    identity_leak: float                   # max |displacement| masked away below the neck (m)
    skin_weights: torch.Tensor             # (V, J) dense, subset joints
    bone_skin_weights: torch.Tensor        # (V, NB) dense, every Anny bone
    bone_labels: tuple[str, ...]           # (NB,)
    bone_to_joint: np.ndarray              # (NB,) int64: the pose joint each bone follows
    mean_rest_vertices: np.ndarray         # (V, 3) mean shape, neutral identity
    mean_rest_joints: np.ndarray           # (J, 3)
    shell_faces: np.ndarray                # (Fs, 3) the skin only (largest closed component)


def build_anny(cache_dir: Path):
    """The Anny model (built into ``cache_dir`` on first use), default topology and rig."""
    import anny
    import anny.paths
    from filelock import FileLock

    cache_dir = Path(cache_dir).resolve()
    cache_dir.mkdir(parents=True, exist_ok=True)
    local_changes = sorted({a for labels in IDENTITY_ANNY_LABELS.values() for a in labels})
    with _PROCESS_LOCK, FileLock(str(cache_dir / ".build.lock")):
        previous = anny.paths.get_anny_cache_path()
        anny.paths.set_anny_cache_path(cache_dir)
        try:
            # "lbs" skinning: no warp import (warp stays behind pipeline/sim); we skin ourselves.
            return anny.Anny(rig="anny", topology="anny", local_changes=local_changes,
                             facial_actions="none", phenotypes="default",
                             skinning_method="lbs", phenotype_blendshapes="compact")
        finally:
            anny.paths.set_anny_cache_path(previous)


@functools.lru_cache(maxsize=4)
def load_body_data(cache_dir: str | None = None) -> BodyData:
    """Body data from the Anny cache in ``cache_dir`` (default: ``default_cache_dir()``),
    built there on first use. Memoised per directory within a process."""
    return extract_body_data(build_anny(Path(cache_dir) if cache_dir else default_cache_dir()))


def extract_body_data(anny_model) -> BodyData:
    """Extract our arrays from a built ``anny.Anny`` model (see BodyData)."""
    m = anny_model
    n_pheno = m.phenotype_blendshape_projection.shape[1]
    labels = list(m.bone_labels)
    joint_bones = [labels.index(JOINT_ANNY_BONES[name]) for name in POSE_JOINTS]
    with torch.no_grad():
        mean = m()  # default phenotypes (0.5), no local change: the mean body
    mean_vertices = mean["rest_vertices"][0].double()
    mean_joints = mean["rest_bone_heads"][0, joint_bones].double()

    # 1. The head region: vertices above the base of the neck (neck01 joint) of the mean body.
    neck_z = mean_joints[POSE_JOINTS.index("neck"), 2]
    head = torch.nonzero(mean_vertices[:, 2] >= neck_z)[:, 0]
    # 2. Identity rows: sum the Anny targets each label drives, then keep the head region only
    #    (a hard mask; the selected targets are exactly zero outside it, so it removes nothing and
    #    the mesh stays continuous; identity_leak records what it would have removed).
    identity = _identity_blendshapes(m, n_pheno)
    outside = torch.ones(len(mean_vertices), dtype=torch.bool)
    outside[head] = False
    leak = float(identity[:, outside].norm(dim=-1).max()) if outside.any() else 0.0
    # 3. Skinning: every non-subset bone stays at rest relative to its parent, so its transform is
    #    its nearest subset ancestor's: fold its weights into that joint.
    bone_to_joint = _bone_to_joint(labels, list(m.bone_parents), joint_bones)
    bone_weights = torch.zeros(len(mean_vertices), len(labels), dtype=torch.float64)
    bone_weights.scatter_add_(1, m.vertex_bone_indices.long(), m.vertex_bone_weights.double())
    joint_weights = torch.as_tensor(
        fold_bone_weights(bone_weights.numpy(), np.asarray(bone_to_joint), len(POSE_JOINTS)))
    faces = m.faces.long().numpy().astype(np.int64)
    return BodyData(
        template_vertices=m.template_vertices.double().clone(),
        faces=faces,
        phenotype_blendshapes=m.blendshapes[:n_pheno].double().clone(),
        phenotype_mask=m.stacked_phenotype_blend_shapes_mask.double().clone(),
        phenotype_projection=m.phenotype_blendshape_projection.double().clone(),
        phenotype_labels=tuple(m.phenotype_labels),
        joint_template=m.template_bone_heads[joint_bones].double().clone(),
        joint_blendshapes=m.bone_heads_blendshapes[:n_pheno, joint_bones].double().clone(),
        identity_vertices=head.numpy().astype(np.int64),
        identity_blendshapes=identity[:, head].contiguous(),
        identity_leak=leak,
        skin_weights=joint_weights,
        bone_skin_weights=bone_weights,
        bone_labels=tuple(labels),
        bone_to_joint=np.asarray(bone_to_joint, dtype=np.int64),
        mean_rest_vertices=mean_vertices.numpy(),
        mean_rest_joints=mean_joints.numpy(),
        shell_faces=largest_component_faces(faces),
    )


def _identity_blendshapes(m, n_pheno: int) -> torch.Tensor:
    """(2K, V, 3): for each identity label, the summed +1 and -1 displacements of its targets."""
    local = list(m.local_change_labels)
    first = m.blendshapes.shape[0] - 2 * len(local)  # local-change pairs come last
    if first != n_pheno:
        raise RuntimeError(f"unexpected Anny blendshape layout: {first} rows before the local "
                           f"changes, {n_pheno} phenotype rows")
    rows = []
    for name in IDENTITY_LABELS:
        idx = [first + 2 * local.index(a) for a in IDENTITY_ANNY_LABELS[name]]
        rows.append(m.blendshapes[idx].double().sum(0))       # positive targets
        rows.append(m.blendshapes[[i + 1 for i in idx]].double().sum(0))  # negative targets
    return torch.stack(rows)


def _bone_to_joint(labels: list[str], parents: list[int], joint_bones: list[int]) -> list[int]:
    """For each Anny bone, the pose joint of its nearest subset ancestor-or-self."""
    of_bone = {bone: j for j, bone in enumerate(joint_bones)}
    out = []
    for bone in range(len(labels)):
        b = bone
        while b not in of_bone:
            b = parents[b]
            if b < 0:
                raise RuntimeError(f"Anny bone {labels[bone]!r} has no pose-joint ancestor")
        out.append(of_bone[b])
    return out



def phenotype_weights(beta_s: torch.Tensor, data_mask: torch.Tensor,
                      labels: tuple[str, ...]) -> torch.Tensor:
    """Anny's phenotype blendshape coefficients (B, 624) for phenotypes (B, 6) in [0, 1]
    (piecewise-linear in each phenotype, products across them; no extrapolation)."""
    from anny.models.phenotype import make_phenotype_anchors, phenotype_blendshape_weights

    anchors = make_phenotype_anchors(beta_s.dtype, beta_s.device)
    return phenotype_blendshape_weights(beta_s, list(labels), anchors, data_mask,
                                        extrapolate=False)
