"""The `drape` and `pose` stages' artifacts, owned here: file names and readers for the stages
that consume them (pose reads the drape, canon both).

drape: garment.npz (the welded ClothMesh), garment.ply, drape.png.
pose:  pose_<name>.npz (garment_vertices (M, 3), body_vertices (V, 3), theta (J, 3), float32),
       poses.json (per pose: metrics, quality, ok / reason), strip.png.
"""
from __future__ import annotations

import json

import numpy as np

GARMENT = "garment.npz"
GARMENT_PLY = "garment.ply"
DRAPE_PNG = "drape.png"
POSES = "poses.json"
STRIP_PNG = "strip.png"
POSE_ARRAYS = ("garment_vertices", "body_vertices", "theta")


def pose_file(name: str) -> str:
    """The file of one pose of a `pose` artifact."""
    return f"pose_{name}.npz"


def read_garment(artifact):
    """The draped garment (ClothMesh, validated on read) of a `drape` artifact."""
    from .garment import ClothMesh, validate_cloth

    cloth = ClothMesh.read_npz(artifact.file(GARMENT))
    validate_cloth(cloth)
    return cloth


def pose_report(artifact) -> dict:
    """poses.json of a `pose` artifact: {pose name: {metrics, quality, ok, reason}}."""
    return json.loads(artifact.file(POSES).read_text())


def ok_poses(artifact) -> list[str]:
    """Names of the poses of a `pose` artifact that passed its quality gate, in file order."""
    return [name for name, entry in pose_report(artifact).items() if entry.get("ok")]


def read_poses(artifact, names) -> dict[str, np.ndarray]:
    """{garment_vertices (P, M, 3), body_vertices (P, V, 3), theta (P, J, 3)} float64 of the named
    poses of a `pose` artifact, stacked in `names` order; ValueError naming a file that lacks one."""
    out = {k: [] for k in POSE_ARRAYS}
    for n in names:
        path = artifact.file(pose_file(n))
        with np.load(path) as z:
            missing = [k for k in POSE_ARRAYS if k not in z.files]
            if missing:
                raise ValueError(f"{path}: missing array(s) {missing}; rerun the pose stage (--force pose)")
            for k in POSE_ARRAYS:
                out[k].append(z[k].astype(np.float64))
    return {k: np.stack(v) if v else np.zeros((0, 0, 3)) for k, v in out.items()}
