"""Choosing latent codes and body parameters for generation: by training index, at random from
the training codes' Gaussian, the mean, or given values; shapes and poses by name or file."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from model.body import poses, spaces
from model.nets.model import LatentTable


def code_from_spec(table: LatentTable, spec: Any, rng: np.random.Generator) -> torch.Tensor:
    """A code (1, D) from: an int or digit string (training index), an object name, "random"
    (a draw from the per-dimension Gaussian of the training codes), "mean", a list of floats,
    or a .json/.npy file holding one."""
    codes = table.codes.detach()
    if isinstance(spec, (int, np.integer)) or (isinstance(spec, str) and spec.isdigit()):
        k = int(spec)
        if not 0 <= k < len(table):
            raise ValueError(f"code index {k} out of range: {len(table)} training objects")
        return codes[k:k + 1].clone()
    if isinstance(spec, str) and spec in table.names:
        return codes[table.names.index(spec)][None].clone()
    if spec == "mean":
        return codes.mean(0, keepdim=True)
    if spec == "random":
        std = codes.std(0, unbiased=False) if len(codes) > 1 else codes.abs().mean(0) + 1e-3
        noise = torch.as_tensor(rng.standard_normal(codes.shape[1]), dtype=codes.dtype)
        return (codes.mean(0) + std * noise)[None]
    if isinstance(spec, str) and Path(spec).suffix in (".json", ".npy"):
        spec = np.load(spec) if spec.endswith(".npy") else json.loads(Path(spec).read_text())
    value = torch.as_tensor(np.asarray(spec, dtype=np.float32)).reshape(1, -1)
    if value.shape[1] != codes.shape[1]:
        raise ValueError(f"a code needs {codes.shape[1]} values, got {value.shape[1]}; "
                         f"or use an index 0..{len(table) - 1}, a name ({', '.join(table.names)}), 'random' or 'mean'")
    return value


def shape_from_spec(spec: Any) -> np.ndarray:
    """beta_s (6,) from "mean", a {label: value} dict / JSON string, a list of 6 values or a
    .json file."""
    if spec is None or spec == "mean":
        return spaces.shape_vector()
    if isinstance(spec, str):
        spec = json.loads(Path(spec).read_text()) if spec.endswith(".json") else json.loads(spec)
    if isinstance(spec, dict):
        return spaces.shape_vector(spec)
    return spaces.validate_beta_s(np.asarray(spec, dtype=float).reshape(1, -1))[0]


def pose_from_spec(spec: Any) -> np.ndarray:
    """theta (20, 3) radians from a named pose (model.body.poses.POSE_NAMES), "bvh:PATH[:FRAME]"
    (a frame of a BVH clip retargeted to our joints), or a .npy file of (20, 3)."""
    if spec is None:
        return poses.named_pose("canonical")
    if isinstance(spec, str) and spec.startswith("bvh:"):
        path, _, frame = spec[4:].partition(":")
        return bvh_poses(path)[int(frame or 0)]
    if isinstance(spec, str) and spec.endswith(".npy"):
        return spaces.validate_theta(np.load(spec).reshape(1, -1, 3))[0]
    if isinstance(spec, str):
        return poses.named_pose(spec)
    return spaces.validate_theta(np.asarray(spec, dtype=float).reshape(1, -1, 3))[0]


def bvh_poses(path: str | Path, fps: float | None = None) -> np.ndarray:
    """theta (T, 20, 3) of every frame of a BVH clip (model.body.retarget.load_bvh)."""
    from model.body.retarget import load_bvh

    return np.asarray(load_bvh(path, fps=fps).theta)


def rest_joints(beta_s: np.ndarray, body=None) -> np.ndarray:
    """(B, 20, 3) rest joints of shapes (B, 6) from the body model; the mean body's stored
    joints when the body model (anny) is unavailable and every shape is the mean."""
    beta_s = np.atleast_2d(beta_s)
    if body is None:
        try:
            from model.body import BodyModel

            body = BodyModel()
        except Exception:
            if np.allclose(beta_s, spaces.MEAN_SHAPE_VALUE):
                return np.repeat(spaces.MEAN_REST_JOINTS[None], len(beta_s), 0)
            raise
    return body.rest_joints(beta_s).detach().cpu().numpy()
