"""The `bodies` stage's artifact, owned here: its file names, its writer, a validating reader for the
stages that consume it, the body model a stage evaluates it with, and the float64 body at rest.

    body = BodyArtifact(inputs["bodies"][0])      # reads and checks body.json once
    model = body_model(ctx)                        # the workflow's cache setting, one per process
    rest = body.rest(model)                        # RestBody: vertices, shell faces, weights, joints
    body.beta_s(model.shape_labels), body.beta_i, body.labels, body.measurements

Light at import (numpy and json only): torch and anny load when a body model is first asked for.
"""
from __future__ import annotations

import dataclasses
import functools
import json
from pathlib import Path
from typing import Any

import numpy as np

CANONICAL = "canonical.ply"                 # rest mesh at (identity, shape)
IDENTITY_ON_MEAN = "mean_shape_identity.ply"  # the same identity on the mean shape
JOINTS = "joints.npy"                       # (J, 3) float32 rest joints
SKIN_WEIGHTS = "skin_weights.npy"           # (V, J) float32
MEASUREMENTS = "measurements.json"          # metres, model.body.measure
META = "body.json"                          # beta_s / beta_i by label, ids, joint names, alignment
PREVIEW = "preview.png"

_META_KEYS = ("beta_s", "beta_i", "identity_id", "shape_id", "joint_names", "alignment")


@dataclasses.dataclass
class RestBody:
    """A body at rest: vertices (V, 3) float64 m, faces (F, 3) (the closed skin shell), weights
    (V, J), joints (J, 3) rest joints (m)."""

    vertices: np.ndarray
    faces: np.ndarray
    weights: np.ndarray
    joints: np.ndarray


def write_body(out_dir: Path, body, identity_id: int, shape_id: int) -> None:
    """Write a built body (pipeline.bodies.build.BuiltBody) as the files above: meshes and
    arrays in float32, measurements.json and body.json (parameters by label, ids, joint names,
    the alignment to the mean body)."""
    from core.meshio import write_ply
    from model.body import spaces

    write_ply(out_dir / CANONICAL, body.vertices, body.faces)
    write_ply(out_dir / IDENTITY_ON_MEAN, body.identity_vertices, body.faces)
    np.save(out_dir / JOINTS, body.joints.astype(np.float32))
    np.save(out_dir / SKIN_WEIGHTS, body.skin_weights.astype(np.float32))
    _write_json(out_dir / MEASUREMENTS, body.measurements)
    _write_json(out_dir / META, {
        "beta_s": {k: float(v) for k, v in zip(spaces.SHAPE_LABELS, body.beta_s)},
        "beta_i": [float(v) for v in body.beta_i], "identity_labels": list(spaces.IDENTITY_LABELS),
        "identity_id": identity_id, "shape_id": shape_id, "joint_names": list(spaces.POSE_JOINTS),
        "alignment": body.alignment, "n_vertices": int(len(body.vertices)), "n_faces": int(len(body.faces))})


def _write_json(path: Path, data) -> None:
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


class BodyArtifactError(ValueError):
    """A `bodies` artifact whose files are missing or malformed (names the file and field)."""


class BodyArtifact:
    """One `bodies` sample's files, read on demand; `artifact` is the store's Artifact (or any
    object with `.file(name) -> Path` and `.sample_id`)."""

    def __init__(self, artifact) -> None:
        self.artifact = artifact

    def path(self, name: str) -> Path:
        return self.artifact.file(name)

    @functools.cached_property
    def meta(self) -> dict[str, Any]:
        """body.json, checked for the fields consumers read."""
        path = self.path(META)
        try:
            meta = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise BodyArtifactError(f"{path}: cannot read the body's metadata: {exc}") from None
        missing = [k for k in _META_KEYS if k not in meta]
        if missing:
            raise BodyArtifactError(f"{path}: missing field(s) {missing}; rerun the bodies stage (--force bodies)")
        return meta

    def beta_s(self, labels) -> np.ndarray:
        """(S,) float64 shape parameters in the order of `labels` (BodyModel.shape_labels)."""
        shape = self.meta["beta_s"]
        missing = [k for k in labels if k not in shape]
        if missing:
            raise BodyArtifactError(f"{self.path(META)}: beta_s lacks {missing}")
        return np.array([shape[k] for k in labels], np.float64)

    @property
    def beta_i(self) -> np.ndarray:
        """(K,) float64 identity parameters."""
        return np.array(self.meta["beta_i"], np.float64)

    @property
    def labels(self) -> dict[str, str]:
        """The body's shard labels: identity and shape ids (shared by the grid's samples)."""
        return {"identity": f"id{int(self.meta['identity_id']):03d}", "shape": f"shape{int(self.meta['shape_id']):03d}"}

    @functools.cached_property
    def measurements(self) -> dict[str, float]:
        return json.loads(self.path(MEASUREMENTS).read_text())

    def joints(self) -> np.ndarray:
        """(J, 3) float32 rest joints as stored."""
        return np.load(self.path(JOINTS))

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """The stored rest mesh: vertices (V, 3) float32 m and faces (F, 3) (the whole body: skin,
        eyes, tongue)."""
        from core.meshio import read_ply

        vertices, faces, _ = read_ply(self.path(CANONICAL))
        return vertices, faces

    def skin_weights(self) -> np.ndarray:
        """(V, J) float32 skinning weights over the pose joints, as stored."""
        weights = np.load(self.path(SKIN_WEIGHTS))
        if weights.ndim != 2 or len(weights) != self.meta.get("n_vertices", len(weights)):
            raise BodyArtifactError(f"{self.path(SKIN_WEIGHTS)}: shape {weights.shape} does not fit the body's "
                                    f"{self.meta.get('n_vertices')} vertices; rerun the bodies stage (--force bodies)")
        return weights

    def rest(self, model) -> RestBody:
        """The body at rest re-evaluated from `model` (float64), not read back from float32 files."""
        import torch

        from model.body.threads import one_torch_thread

        with torch.no_grad(), one_torch_thread():  # the same bytes whatever the worker's threads
            out = model.rest(self.beta_s(model.shape_labels)[None], self.beta_i[None])
        return _rest_body(model, out)


def mean_body(model) -> RestBody:
    """The mean body at rest (mean shape, neutral identity)."""
    import torch

    from model.body.threads import one_torch_thread

    with torch.no_grad(), one_torch_thread():
        return _rest_body(model, model.mean_body())


def _rest_body(model, out) -> RestBody:
    return RestBody(vertices=out.rest_vertices[0].double().cpu().numpy(), faces=np.asarray(model.shell_faces, np.int64),
                    weights=model.skin_weights.double().cpu().numpy(), joints=out.rest_joints[0].double().cpu().numpy())


def body_model(ctx=None, device: str = "cpu"):
    """The body model for a stage: the workflow's cache setting (ctx.cache_dir/anny; no ctx or an
    empty setting: the project's .cache/anny), on `device`, one per process (loading costs ~1 s,
    building it once ~50 s)."""
    cache = getattr(ctx, "cache_dir", "") or ""
    return _load_model(str(Path(cache) / "anny") if cache else "", device)


@functools.lru_cache(maxsize=2)
def _load_model(cache_dir: str, device: str):
    from model.body import BodyModel

    return BodyModel(cache_dir=cache_dir or None, device=device)
