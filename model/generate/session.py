"""Sample specifications and their meshes, shared by the generate/interpolate/edit/animate
commands: a sample is {identity, garment, shape, pose} (see ``codes``), resolved against a model."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from model.extract.grid import GridConfig
from model.generate import codes, compose
from model.nets.model import FourSpaceModel

SPACES = ("identity", "clothing", "shape", "pose")


@dataclass
class Sample:
    """Resolved parameters of one clothed body."""

    z_i: torch.Tensor   # (1, Di)
    z_c: torch.Tensor   # (1, Dc)
    beta_s: np.ndarray  # (6,)
    theta: np.ndarray   # (20, 3) rad

    def mix(self, other: "Sample", space: str, t: float) -> "Sample":
        """This sample with one space moved a fraction t towards ``other``'s."""
        lerp = lambda a, b: a + (b - a) * t  # noqa: E731
        return Sample(z_i=lerp(self.z_i, other.z_i) if space == "identity" else self.z_i,
                      z_c=lerp(self.z_c, other.z_c) if space == "clothing" else self.z_c,
                      beta_s=lerp(self.beta_s, other.beta_s) if space == "shape" else self.beta_s,
                      theta=lerp(self.theta, other.theta) if space == "pose" else self.theta)

    def swap(self, other: "Sample", space: str) -> "Sample":
        return self.mix(other, space, 1.0)


def parse_spec(text: str | None) -> dict[str, Any]:
    """A sample spec from JSON text or a .json file: keys identity, garment, shape, pose."""
    if not text:
        return {}
    data = json.loads(Path(text).read_text()) if text.endswith(".json") and Path(text).is_file() else json.loads(text)
    bad = set(data) - {"identity", "garment", "shape", "pose"}
    if bad:
        raise ValueError(f"unknown sample keys {sorted(bad)}; use identity, garment, shape, pose")
    return data


def resolve(model: FourSpaceModel, spec: dict[str, Any], rng: np.random.Generator) -> Sample:
    """Codes and body parameters of a spec (defaults: training object 0, mean shape, rest)."""
    return Sample(z_i=codes.code_from_spec(model.identity_codes, spec.get("identity", 0), rng),
                  z_c=codes.code_from_spec(model.garment_codes, spec.get("garment", 0), rng),
                  beta_s=codes.shape_from_spec(spec.get("shape", "mean")),
                  theta=codes.pose_from_spec(spec.get("pose", "canonical")))


class Mesher:
    """Meshes of samples, caching canonical extractions by code and rest joints by shape."""

    def __init__(self, model: FourSpaceModel, grid: GridConfig) -> None:
        self.model, self.grid = model, grid
        self._canonical: dict[tuple, tuple] = {}
        self._joints: dict[tuple, np.ndarray] = {}
        self._body = None

    def canonical(self, s: Sample):
        key = (tuple(s.z_i.flatten().tolist()), tuple(s.z_c.flatten().tolist()))
        if key not in self._canonical:
            self._canonical[key] = (compose.body_mesh(self.model, s.z_i, self.grid),
                                    compose.garment_mesh(self.model, s.z_c, self.grid, s.z_i))
        return self._canonical[key]

    def rest_joints(self, beta_s: np.ndarray) -> np.ndarray:
        key = tuple(np.round(beta_s, 6).tolist())
        if key not in self._joints:
            if self._body is None and not np.allclose(beta_s, 0.5):
                from model.body import BodyModel

                self._body = BodyModel()
            self._joints[key] = codes.rest_joints(beta_s[None], self._body)[0]
        return self._joints[key]

    def meshes(self, s: Sample) -> compose.ClothedBody:
        posed = not np.allclose(s.theta, 0.0)
        return compose.clothed_body(self.model, s.z_i, s.z_c, s.beta_s, s.theta if posed else None,
                                    self.rest_joints(s.beta_s) if posed else None, self.grid,
                                    canonical=self.canonical(s))


def write_sample(sample: compose.ClothedBody, out: Path, stem: str, mesh_format: str = "ply") -> list[Path]:
    """<stem>_body.<mesh_format> and <stem>_garment.<mesh_format> (`core.meshio.MESH_FORMATS`;
    empty meshes are skipped)."""
    from core.meshio import write_mesh

    out.mkdir(parents=True, exist_ok=True)
    return [write_mesh(out / f"{stem}_{part}.{mesh_format}", v, f)
            for part, (v, f) in (("body", sample.body), ("garment", sample.garment)) if len(f)]
