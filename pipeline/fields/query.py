"""`MeshQuery`: closest surface points, pseudonormal sides and winding numbers of many points
against one triangle mesh, with the acceleration structures built once and reused.

Backends (the same results to float64 round-off; `backend="auto"` picks warp when importable):
- "warp": Warp's BVH (float32) picks each point's closest triangle and the closest point on it is
  recomputed in float64 in the same kernel, one thread per point, on the CPU (split over several
  OS threads: a Warp CPU launch runs on one core and releases the GIL) or a CUDA device (the
  torch device of the queries). Winding numbers: igl's FastWindingNumberBVH on the CPU (cheaper
  to build than Warp's), Warp's on CUDA.
- "igl": libigl's AABB tree (`igl.AABB`, CPU) for the closest triangle, then the same float64
  refinement in torch (`trigeom`); no self-intersection test.
Distances match a double-precision search to ~1e-7 m: the float32 BVH can only pick another
triangle when two are within float32 round-off of each other.
"""
from __future__ import annotations

import os
import threading
from dataclasses import dataclass

import numpy as np
import torch

from . import trigeom

BACKENDS = ("auto", "warp", "igl")
#: Points closer than this to the surface (m) count as on it: their direction (p - c) / |p - c|
#: would be round-off noise, so the surface normal is used instead.
SURFACE_EPS = 1e-10


@dataclass
class Closest:
    """Closest surface points of N queries: face (N,) int64; bary (N, 3) float64 (exact zeros on
    vertex/edge features); point (N, 3) float64 (m); distance (N,) float64 (m); direction (N, 3)
    float64 unit vectors (p - c) / |p - c|, the triangle's unit normal where p is on the surface
    (distance <= SURFACE_EPS)."""

    face: torch.Tensor
    bary: torch.Tensor
    point: torch.Tensor
    distance: torch.Tensor
    direction: torch.Tensor

    def select(self, index: torch.Tensor) -> "Closest":
        return Closest(*(getattr(self, k)[index] for k in ("face", "bary", "point", "distance", "direction")))


def spatial_order(points: torch.Tensor, cell: float = 0.02) -> torch.Tensor:
    """(N,) permutation visiting points (N, 3) cell by cell (cells of `cell` m, row-major)."""
    ijk = torch.floor((points - points.min(0).values) / cell).to(torch.int64)
    dims = ijk.max(0).values + 1
    return torch.argsort(ijk[:, 0] + dims[0] * (ijk[:, 1] + dims[1] * ijk[:, 2]))


def default_threads() -> int:
    """CPU threads of the queries by default: torch's intra-op thread count (so OMP_NUM_THREADS,
    which the DAG's workers set to their thread share, or torch.set_num_threads, rules both)."""
    return max(1, torch.get_num_threads())


def available_cores() -> int:
    """The CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def warp_available() -> bool:
    """Whether the warp backend can be used (warp-lang importable)."""
    try:
        import warp  # noqa: F401
    except ImportError:
        return False
    return True


def resolve_backend(backend: str, device: torch.device) -> str:
    """The concrete backend ("warp" or "igl") for a requested one on a torch device."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend == "auto":
        backend = "warp" if warp_available() else "igl"
    if backend == "igl" and device.type != "cpu":
        raise ValueError(f"the igl backend runs on the CPU only (device {device}); use backend='warp'")
    return backend


class MeshQuery:
    """Queries against one triangle mesh.

    Args:
        vertices: (V, 3) metres (numpy or torch); faces: (F, 3) int triangles.
        device: torch device of the queries and results ("cpu", "cuda", ...).
        backend: "auto", "warp" or "igl" (see the module doc).
        threads: CPU threads of the warp backend's queries (0: `default_threads()`, torch's count).
    """

    def __init__(self, vertices, faces, *, device: str | torch.device = "cpu", backend: str = "auto",
                 threads: int = 0) -> None:
        self.device = torch.device(device)
        if self.device.type == "cuda" and self.device.index is None:
            # warp needs an index: plain "cuda" means torch's current device
            self.device = torch.device("cuda", torch.cuda.current_device())
        self.threads = int(threads) or default_threads()
        self.backend = resolve_backend(backend, self.device)
        self.vertices = trigeom.as_tensor(vertices, self.device).contiguous()
        self.faces = trigeom.as_tensor(faces, self.device, torch.int64).contiguous()
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3 or self.faces.ndim != 2 \
                or self.faces.shape[1] != 3 or len(self.faces) == 0:
            raise ValueError(f"need vertices (V, 3) and faces (F >= 1, 3), got {tuple(self.vertices.shape)} "
                             f"and {tuple(self.faces.shape)}")
        self._wn = None
        if self.backend == "warp":
            self._init_warp()
        else:
            import igl

            self._tree = igl.AABB()
            self._tree.init(*self._numpy_mesh())

    # --- set-up ----------------------------------------------------------------------------
    def _init_warp(self) -> None:
        import warp as wp

        from . import warp_kernels  # noqa: F401  (compiles, or loads from Warp's cache, once)

        wp.init()
        self._wp = wp
        self._wp_device = wp.device_from_torch(self.device)
        self._faces32 = self.faces.to(torch.int32).reshape(-1).contiguous()
        self._points32 = self.vertices.to(torch.float32).contiguous()
        self._wp_points = wp.from_torch(self._points32, dtype=wp.vec3)
        self._wp_index = wp.from_torch(self._faces32)
        self._mesh = wp.Mesh(points=self._wp_points, indices=self._wp_index)

    def _numpy_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        if not hasattr(self, "_np_mesh"):
            self._np_mesh = (np.ascontiguousarray(self.vertices.cpu().numpy(), np.float64),
                             np.ascontiguousarray(self.faces.cpu().numpy(), np.int64))
        return self._np_mesh

    def _winding_engine(self):
        """Built on first use: igl's FastWindingNumberBVH on the CPU, a winding-number Warp mesh
        on CUDA."""
        if self._wn is None:
            if self.device.type == "cpu":
                import igl

                self._wn = igl.FastWindingNumberBVH()
                self._wn.init(*self._numpy_mesh(), 2)
            else:
                self._wn = self._wp.Mesh(points=self._wp_points, indices=self._wp_index,
                                         support_winding_number=True)
        return self._wn

    # --- warp launches ---------------------------------------------------------------------
    def _to_warp(self, x):
        wp = self._wp
        if not isinstance(x, torch.Tensor):
            return x
        if x.dtype == torch.float64 and x.ndim == 2:
            return wp.from_torch(x, dtype=wp.vec3d)
        if x.dtype == torch.float32 and x.ndim == 2:
            return wp.from_torch(x, dtype=wp.vec3)
        return wp.from_torch(x)

    def _launch(self, kernel, n: int, inputs: list, outputs: list, split: tuple[int, ...],
                offset: int | None = None) -> None:
        """Launch kernel over n items; the arguments listed in `split` (indices into
        inputs + outputs) are per-item tensors, sliced per CPU thread, and argument `offset`
        (if given) receives the slice's first item; on CUDA the launch goes on torch's current
        stream, so no extra synchronisation is needed."""
        wp = self._wp
        if n == 0:
            return
        args = list(inputs) + list(outputs)

        def run(lo: int, hi: int) -> None:
            part = [self._to_warp(a[lo:hi] if k in split else a) for k, a in enumerate(args)]
            if offset is not None:
                part[offset] = lo
            wp.launch(kernel, dim=hi - lo, inputs=part[:len(inputs)], outputs=part[len(inputs):],
                      device=self._wp_device)

        if self.device.type == "cuda":
            with wp.ScopedStream(wp.stream_from_torch(self.device)):
                run(0, n)
            return
        n_threads = max(1, min(self.threads, n // 4096))
        cuts = np.linspace(0, n, n_threads + 1).astype(int)
        workers = [threading.Thread(target=run, args=(int(a), int(b))) for a, b in zip(cuts[1:-1], cuts[2:])]
        for w in workers:
            w.start()
        run(int(cuts[0]), int(cuts[1]))
        for w in workers:
            w.join()

    # --- queries ---------------------------------------------------------------------------
    def closest(self, points, sort: bool = True) -> Closest:
        """Closest surface point of each query point (N, 3) (m); see `Closest`.

        sort: query in a spatially coherent order (then restore the input order): neighbouring
        queries walk the same BVH nodes, ~30% faster on the CPU for randomly ordered points."""
        pts = trigeom.as_tensor(points, self.device).reshape(-1, 3).contiguous()
        if not torch.isfinite(pts).all():
            raise ValueError("query points must be finite")
        if not sort or len(pts) < 2:
            return self._closest(pts)
        order = spatial_order(pts)
        out = self._closest(pts[order].contiguous())
        inverse = torch.empty_like(order)
        inverse[order] = torch.arange(len(order), device=order.device)
        return out.select(inverse)

    def _closest(self, pts: torch.Tensor) -> Closest:
        n = len(pts)
        if self.backend == "igl":
            return self._closest_igl(pts)
        from .warp_kernels import closest_exact

        f64 = dict(dtype=torch.float64, device=self.device)
        out = Closest(face=torch.empty(n, dtype=torch.int32, device=self.device),
                      bary=torch.empty(n, 3, **f64), point=torch.empty(n, 3, **f64),
                      distance=torch.empty(n, **f64), direction=torch.empty(n, 3, **f64))
        outputs = [out.face, out.bary, out.point, out.distance, out.direction]
        self._launch(closest_exact, n, [self._mesh.id, pts, self.vertices, self._faces32, SURFACE_EPS], outputs,
                     split=(1, 5, 6, 7, 8, 9))
        out.face = out.face.to(torch.int64)
        return out

    def _closest_igl(self, pts: torch.Tensor) -> Closest:
        _, face, _ = self._tree.squared_distance(*self._numpy_mesh(), pts.numpy())
        face = torch.as_tensor(face, dtype=torch.int64)
        tri = self.vertices[self.faces[face]]
        bary = trigeom.closest_barycentrics(pts, tri[:, 0], tri[:, 1], tri[:, 2])
        foot = (bary[..., None] * tri).sum(1)
        diff = pts - foot
        dist = diff.norm(dim=-1)
        normal = torch.linalg.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal = normal / normal.norm(dim=-1, keepdim=True).clamp_min(1e-300)
        direction = torch.where((dist > SURFACE_EPS)[:, None], diff / dist.clamp_min(1e-300)[:, None], normal)
        return Closest(face=face, bary=bary, point=foot, distance=dist, direction=direction)

    def pseudonormal_side(self, closest: Closest, normals: trigeom.PseudoNormals) -> tuple[torch.Tensor, torch.Tensor]:
        """Inside flags (N,) bool by the angle-weighted pseudonormal at each closest point, and
        the signed distance's unit gradient (N, 3) (the pseudonormal for points on the surface)."""
        n = len(closest.face)
        if self.backend == "igl":
            feature = trigeom.feature_normals(normals, self.faces, closest.face, closest.bary)
            inside = (closest.direction * feature).sum(-1) < 0
            on = closest.distance <= SURFACE_EPS
            grad = torch.where(inside[:, None], -closest.direction, closest.direction)
            return inside & ~on, torch.where(on[:, None], feature, grad)
        from .warp_kernels import pseudonormal_side

        inside = torch.empty(n, dtype=torch.int32, device=self.device)
        grad = closest.direction.clone()
        face32 = closest.face.to(torch.int32)
        inputs = [self._faces32, face32, closest.bary, closest.distance, SURFACE_EPS, normals.face.contiguous(),
                  normals.edge.reshape(-1, 3).contiguous(), normals.vertex.contiguous()]
        self._launch(pseudonormal_side, n, inputs, [inside, grad], split=(1, 2, 3, 8, 9))
        return inside.bool(), grad

    def winding_number(self, points, accuracy: float = 2.0) -> torch.Tensor:
        """Fast winding number (N,) float64 at points (N, 3): ~1 inside a closed outward-oriented
        mesh, ~0 outside, ~2 where two sheets of a self-intersecting surface overlap."""
        pts = trigeom.as_tensor(points, self.device).reshape(-1, 3)
        engine = self._winding_engine()
        if self.device.type == "cpu":
            p = np.ascontiguousarray(pts.numpy(), np.float64)
            return torch.as_tensor(engine.winding_number(p, float(accuracy)), dtype=torch.float64)
        from .warp_kernels import winding_number

        out = torch.empty(len(pts), dtype=torch.float32, device=self.device)
        self._launch(winding_number, len(pts), [engine.id, pts.to(torch.float32).contiguous(), float(accuracy)],
                     [out], split=(1, 3))
        return out.to(torch.float64)

    def self_intersecting_faces(self) -> torch.Tensor | None:
        """(F,) bool: triangles crossing another triangle with which they share no corner
        (Moeller's test in float64 on BVH candidates); None on the igl backend (no such test)."""
        if self.backend != "warp":
            return None
        from .warp_kernels import self_intersecting

        flags = torch.zeros(len(self.faces), dtype=torch.int32, device=self.device)
        self._launch(self_intersecting, len(self.faces),
                     [self._mesh.id, self.vertices, self._faces32, 1e-6, 0], [flags], split=(5,), offset=4)
        return flags.bool()
