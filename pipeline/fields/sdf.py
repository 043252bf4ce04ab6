"""Signed distance to a closed, outward-oriented triangle mesh (negative inside), fast.

Distance: the exact closest point (`query.MeshQuery`). Sign, by `SignConfig.method`:
- "winding_number": fast winding number > threshold -> inside, for every point (the reference
  `igl.signed_distance(..., SIGNED_DISTANCE_TYPE_FAST_WINDING_NUMBER)` uses; slowest);
- "pseudonormal": the angle-weighted pseudonormal at the closest point (free once the closest
  point is known; exact for a closed mesh without self-intersections);
- "hybrid" (default): pseudonormal, except for points whose closest triangle lies near a
  self-intersection of the mesh, which get the winding number. Those triangles are found once per
  mesh: the triangles that cross another one (Moeller's test on BVH candidates, warp backend),
  plus the patches buried inside another sheet of the surface (e.g. where the Anny skin folds
  into itself behind the knee, or fingers interpenetrate), found by a flood fill from the
  crossing ones that probes each triangle with the winding number just outside and just inside
  its centroid (a probe on the wrong side means buried), plus `rings` rings around those.
  A closed component lying wholly inside another (no crossing) is caught by probing one triangle
  per component. (Without the crossing test, igl backend: every triangle is probed.) Why: if a
  point's closest point c is on triangle T and the point is inside another sheet, the segment to
  c crosses no surface (c is closest), so c is buried too: T is crossing or buried.

Note: igl's FAST_WINDING_NUMBER signed distance returns (1 - 2 w) * d, not +-d (libigl PR #2348),
so compare its sign, and compare distances with |P - C| or igl.point_mesh_squared_distance.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import torch

from . import trigeom
from .config import SignConfig
from .query import SURFACE_EPS, Closest, MeshQuery


@dataclass
class SdfResult:
    """sdf (N,) float64 (m, negative inside); gradient (N, 3) float64 unit vectors (the
    direction of steepest ascent: sign * (p - c) / |p - c|, or the feature's pseudonormal for a
    point on the surface); closest: the closest points."""

    sdf: torch.Tensor
    gradient: torch.Tensor
    closest: Closest


def grow_faces(faces: torch.Tensor, flagged: torch.Tensor, rings: int) -> torch.Tensor:
    """Flags (F,) bool grown by `rings` rings of vertex-sharing neighbours."""
    n_vertices = int(faces.max()) + 1
    for _ in range(rings):
        touched = torch.zeros(n_vertices, dtype=torch.bool, device=faces.device)
        touched[faces[flagged].reshape(-1)] = True
        flagged = touched[faces].any(dim=1)
    return flagged


_COMPONENTS: dict[bytes, np.ndarray] = {}


def face_components(faces: np.ndarray) -> np.ndarray:
    """Connected-component label (F,) int64 of each triangle, labels 0..C-1. A function of the
    topology alone, so it is computed once per process per face array: every body of a run shares
    Anny's faces, and this host pass was a fifth of a GPU SDF sampler's time."""
    from core.mesh import connected_components

    f = np.ascontiguousarray(faces, np.int64)
    key = hashlib.blake2b(f.tobytes(), digest_size=16).digest() + bytes(str(f.shape), "ascii")
    if key not in _COMPONENTS:
        _, comp = np.unique(connected_components(f)[f[:, 0]], return_inverse=True)
        if len(_COMPONENTS) >= 8:
            _COMPONENTS.pop(next(iter(_COMPONENTS)))
        _COMPONENTS[key] = comp.astype(np.int64)
    return _COMPONENTS[key]


class SignedDistanceField:
    """Signed distance queries to one closed mesh, structures built once.

    Args:
        vertices: (V, 3) metres; faces: (F, 3) int, closed and outward-oriented (for the Anny
            body: `BodyModel.shell_faces`, the skin without eyes and tongue).
        device, backend, threads: see `query.MeshQuery`.
        sign: see `SignConfig`.
    """

    def __init__(self, vertices, faces, *, device: str | torch.device = "cpu", backend: str = "auto",
                 sign: SignConfig = SignConfig(), threads: int = 0) -> None:
        self.sign = sign
        self.query = MeshQuery(vertices, faces, device=device, backend=backend, threads=threads)
        self.device = self.query.device
        v, f = self.query.vertices, self.query.faces
        self.normals = trigeom.pseudonormals(v, f)
        self.suspect = torch.zeros(len(f), dtype=torch.bool, device=self.device)
        if sign.method == "hybrid":
            self.suspect = self._buried_faces()

    def _probe_buried(self, which: torch.Tensor) -> torch.Tensor:
        """(len(which),) bool: whether each listed triangle is buried in another sheet, by the
        winding number just outside and just inside its centroid."""
        v, f = self.query.vertices, self.query.faces[which]
        centre = v[f].mean(1)
        n = self.normals.face[which] * self.sign.probe_offset
        w = self.query.winding_number(torch.cat([centre + n, centre - n]), self.sign.winding_accuracy)
        t = self.sign.winding_threshold
        return (w[:len(f)] > t) | (w[len(f):] <= t)

    def _buried_components(self, crossing: torch.Tensor) -> torch.Tensor:
        """(F,) bool: the triangles of connected components lying wholly inside another. Such a
        component crosses nothing, so only components without crossing triangles are probed,
        one triangle each."""
        f = self.query.faces.cpu().numpy()
        comp = torch.as_tensor(face_components(f), device=self.device)
        n_comp = int(comp.max()) + 1
        touched = torch.zeros(n_comp, dtype=torch.bool, device=self.device)
        touched[comp[crossing]] = True
        first = torch.full((n_comp,), len(f), dtype=torch.int64, device=self.device)
        first.scatter_reduce_(0, comp, torch.arange(len(f), device=self.device), reduce="amin")
        buried = torch.zeros(n_comp, dtype=torch.bool, device=self.device)
        clean = torch.nonzero(~touched).reshape(-1)
        if len(clean):
            buried[clean] = self._probe_buried(first[clean])
        return buried[comp]

    def _buried_faces(self) -> torch.Tensor:
        """(F,) bool: triangles near a self-intersection (see the module doc), grown by rings.

        With a self-intersection test (warp backend): the crossing triangles, plus the buried
        patches they bound, found by a flood fill that probes only the fill's frontier (a buried
        patch is bounded by intersection curves, so it touches a crossing triangle). Without one
        (igl backend): every triangle is probed."""
        f = self.query.faces
        crossing = self.query.self_intersecting_faces()
        if crossing is None:
            buried = self._probe_buried(torch.arange(len(f), device=self.device))
            return grow_faces(f, buried, self.sign.rings)
        suspect, probed = crossing.clone(), torch.zeros_like(crossing)
        suspect |= self._buried_components(crossing)
        frontier = grow_faces(f, crossing, 1) & ~crossing
        while frontier.any():
            idx = torch.nonzero(frontier).reshape(-1)
            probed[idx] = True
            new = torch.zeros_like(crossing)
            new[idx[self._probe_buried(idx)]] = True
            new &= ~suspect
            suspect |= new
            frontier = grow_faces(f, new, 1) & ~probed
        return crossing | grow_faces(f, suspect & ~crossing, self.sign.rings)

    def __call__(self, points) -> SdfResult:
        """Signed distances of points (N, 3) (m); see `SdfResult`."""
        pts = trigeom.as_tensor(points, self.device).reshape(-1, 3)
        c = self.query.closest(pts)
        inside, gradient = self.query.pseudonormal_side(c, self.normals)
        if self.sign.method == "winding_number":
            redo = torch.arange(len(pts), device=self.device)
        elif self.sign.method == "hybrid":
            redo = torch.nonzero(self.suspect[c.face]).reshape(-1)
        else:
            redo = torch.zeros(0, dtype=torch.int64, device=self.device)
        if len(redo):
            # Winding-number sign where the pseudonormal cannot be trusted; the gradient keeps
            # pointing away from the closest point, outwards for outside points.
            wn = self.query.winding_number(pts[redo], self.sign.winding_accuracy)
            wn_inside = wn > self.sign.winding_threshold
            moved = c.distance[redo] > SURFACE_EPS
            inside[redo] = wn_inside & moved
            flipped = torch.where(wn_inside[:, None], -c.direction[redo], c.direction[redo])
            gradient[redo] = torch.where(moved[:, None], flipped, gradient[redo])
        sign = 1.0 - 2.0 * inside.to(torch.float64)
        return SdfResult(sdf=sign * c.distance, gradient=gradient, closest=c)


def signed_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray,
                    **kwargs) -> np.ndarray:
    """Convenience: (N,) float64 signed distances (builds a SignedDistanceField; reuse one for
    many query sets)."""
    return SignedDistanceField(vertices, faces, **kwargs)(points).sdf.cpu().numpy()
