"""The `canon` stage's artifact, owned here: its file names, its writer and a validating reader of
canon.npz for the stages that consume it (fields, train).

canon.npz (float32 unless noted; the sample aligned to the mean body):
  faces (F, 3) int32, weights (N, J) transferred skinning weights, garment (N, 3) on its own
  body at rest, mean_garment (N, 3) moved to the mean shape, body (V, 3) its body at rest,
  rest_joints (J, 3), poses (P,) str, posed (P, N, 3) garment per pose, posed_body (P, V, 3),
  theta (P, J, 3) axis-angle, canonical (P, N, 3) each pose's garment unposed, binding_face (N,)
  int32 / binding_bary (N, 3) / binding_offset (N, 3): the garment's binding to the mean body.
"""
from __future__ import annotations

import json

import numpy as np

CANON = "canon.npz"
MEAN_SHAPE = "mean_shape.ply"    # the garment on the mean shape (mesh)
SUMMARY = "canon.json"           # the quality figures per pose
PREVIEW = "mean_shape.png"

KEYS = ("faces", "weights", "garment", "mean_garment", "body", "rest_joints", "poses", "posed", "posed_body",
        "theta", "canonical", "binding_face", "binding_bary", "binding_offset")


def write_canon(out_dir, res, faces, rest_joints, poses, theta, posed, posed_body, summary: dict) -> None:
    """Write a canonicalised sample (`canonicalise_sample`'s CanonSample `res`; faces (F, 3),
    rest_joints (J, 3), pose names (P,), theta (P, J, 3), posed garments (P, N, 3) and bodies
    (P, V, 3) in the body's frame; `summary` the JSON figures): canon.npz in the aligned frame,
    mean_shape.ply and canon.json."""
    from core.meshio import write_ply

    f32 = np.float32
    al, b = res.alignment, res.mean_shape.binding
    theta_aligned = theta @ al.r  # per joint r^T theta_j (row vectors): the motion in the aligned frame
    np.savez(out_dir / CANON, faces=faces.astype(np.int32), weights=res.weights.weights.astype(f32),
             garment=res.aligned["garment"].astype(f32), mean_garment=res.mean_shape.vertices.astype(f32),
             body=res.aligned["body"].astype(f32), rest_joints=al.points(rest_joints).astype(f32),
             poses=np.array(poses), posed=al.points(posed).astype(f32), posed_body=al.points(posed_body).astype(f32),
             theta=theta_aligned.astype(f32), canonical=res.aligned["canonical"].astype(f32),
             binding_face=b.face.astype(np.int32), binding_bary=b.bary.astype(f32), binding_offset=b.offset.astype(f32))
    write_ply(out_dir / MEAN_SHAPE, res.mean_shape.vertices, faces)
    (out_dir / SUMMARY).write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")


class CanonArtifactError(ValueError):
    """A `canon` artifact whose canon.npz is missing, unreadable or inconsistent."""


def read_canon(artifact) -> dict[str, np.ndarray]:
    """Every array of a `canon` artifact's canon.npz, checked for the keys and shapes consumers rely on."""
    path = artifact.file(CANON)
    try:
        with np.load(path) as z:
            c = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise CanonArtifactError(f"{path}: cannot read: {exc}") from None
    missing = [k for k in KEYS if k not in c]
    if missing:
        raise CanonArtifactError(f"{path}: missing array(s) {missing}; rerun the canon stage (--force canon)")
    n, p = len(c["garment"]), len(c["poses"])
    bad = [k for k in ("weights", "mean_garment", "binding_face") if len(c[k]) != n]
    bad += [k for k in ("posed", "canonical") if c[k].shape[:2] != (p, n)]
    bad += [k for k in ("posed_body", "theta") if len(c[k]) != p]
    if bad or c["faces"].max(initial=-1) >= n:
        raise CanonArtifactError(f"{path}: inconsistent array(s) {bad or ['faces']} for {n} garment vertices "
                                 f"and {p} poses")
    return c
