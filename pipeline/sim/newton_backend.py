"""The only module that imports newton and warp: one Newton model holding W worlds, each a cloth
(particles, VBD triangles with rest shapes from the pattern, bending edges, stitch and pin
springs) and its body as a static mesh collider, stepped by SolverVBD.

Imported lazily by drape/pose (``import pipeline.sim`` stays free of newton and warp).
Kernel caches go to $WARP_CACHE_PATH, default <repo>/.cache/warp.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import ClothMaterial, ContactConfig, SelfContactConfig, SolverConfig
from .garment import ClothMesh

_REPO = Path(__file__).resolve().parents[2]


def _warp():
    """warp, initialised once with the kernel cache under the project (never only in $HOME)."""
    os.environ.setdefault("WARP_CACHE_PATH", str(_REPO / ".cache" / "warp"))
    import warp as wp

    if not getattr(_warp, "done", False):
        wp.config.quiet = True
        wp.config.log_level = wp.LOG_WARNING  # no per-module load lines
        wp.config.kernel_cache_dir = os.environ["WARP_CACHE_PATH"]
        wp.init()
        _warp.done = True
    return wp


def _damp_kernel():
    """Kernel scaling each particle velocity (N,) vec3 by one factor, one thread per particle."""
    if not hasattr(_damp_kernel, "k"):
        wp = _warp()

        @wp.kernel
        def damp_velocities(qd: wp.array(dtype=wp.vec3), factor: float):
            i = wp.tid()
            qd[i] = qd[i] * factor

        _damp_kernel.k = damp_velocities
    return _damp_kernel.k


@dataclass
class WorldSpec:
    """One garment-body pair. cloth: the mesh to simulate (vertices = start positions);
    body_v (V, 3), body_f (F, 3): the collider (closed skin); stitches (S, 2) vertex pairs joined
    by springs; pins (P,) vertices held by springs at anchors on the skin: pin_skin = (body faces
    (P,), barycentric coordinates (P, 3), offsets (P,) m along the face normal), so the anchors
    follow the body when it moves (`ClothSim.set_body`)."""

    cloth: ClothMesh
    body_v: np.ndarray
    body_f: np.ndarray
    stitches: np.ndarray | None = None
    pins: np.ndarray | None = None
    pin_skin: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def skin_anchors(body_v: np.ndarray, body_f: np.ndarray, skin: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Anchor positions (P, 3) m: points on faces `skin[0]` (P,) of the body (V, 3) / (F, 3) at
    barycentric coordinates `skin[1]` (P, 3), moved `skin[2]` (P,) m out along the face normal."""
    face, bary, offset = skin
    tri = np.asarray(body_v, np.float64)[body_f[face]]
    return np.einsum("nc,ncd->nd", bary, tri) + unit_normals(tri) * offset[:, None]


def unit_normals(tri: np.ndarray) -> np.ndarray:
    """Unit normals (P, 3) of triangles (P, 3, 3) (counter-clockwise corners face outwards)."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _rest_geometry(face_uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse rest matrices (F, 2, 2) and rest areas (F,) of flat triangles (F, 3, 2)."""
    d = np.stack([face_uv[:, 1] - face_uv[:, 0], face_uv[:, 2] - face_uv[:, 0]], axis=2)  # columns = edges
    return np.linalg.inv(d), 0.5 * np.abs(np.linalg.det(d))


def _per_world_coloring(wp, color_graph, graphs: list[np.ndarray], offsets: list[int], n_particles: int):
    """Color groups of the whole model as the union of each world's own coloring (local edges
    graphs[w] (E_w, 2), particles offsets[w]..offsets[w+1]). Why per world: Newton's coloring of the
    combined graph (with its color balancing) gives a world other colors, hence another Gauss-Seidel
    order, than it has alone, so a batched garment drifted ~1 cm from its single-world drape in 16
    unsettled frames; worlds share no edge, so the union is a valid coloring of the model."""
    ends = list(offsets[1:]) + [n_particles]
    groups: list[list[np.ndarray]] = []
    for w, (edges, start, end) in enumerate(zip(graphs, offsets, ends)):
        local = wp.array(np.asarray(edges, np.int32).reshape(-1, 2), dtype=int, device="cpu")
        for c, members in enumerate(color_graph(end - start, local)):
            if c == len(groups):
                groups.append([])
            groups[c].append(np.asarray(members, np.int64) + start)
    return [np.concatenate(g) for g in groups]


def _add_world(builder, spec: WorldSpec, mat: ClothMaterial, con: ContactConfig) -> np.ndarray:
    """Add one world's cloth, springs and body; returns its coloring graph edges (E, 2) (local ids)."""
    import newton
    from newton.utils import MeshAdjacency

    c = spec.cloth
    n, f = c.n_vertices, c.faces
    inv_d, area = _rest_geometry(c.face_uv)
    mass = np.zeros(n)
    np.add.at(mass, f.ravel(), np.repeat(area * mat.density / 3.0, 3))  # lumped: a third per corner
    start = builder.particle_count
    builder.add_particles(c.vertices.tolist(), [(0.0, 0.0, 0.0)] * n, mass.tolist(), [mat.radius] * n)
    t0 = len(builder.tri_indices)
    nf = len(f)
    builder.add_triangles(f[:, 0] + start, f[:, 1] + start, f[:, 2] + start, tri_ke=[mat.stretch_ke] * nf,
                          tri_ka=[mat.area_ka] * nf, tri_kd=[mat.stretch_kd] * nf, tri_drag=[0.0] * nf,
                          tri_lift=[0.0] * nf)
    if len(builder.tri_indices) - t0 != nf:
        raise ValueError("the start positions have degenerate (zero-area) triangles")
    # The rest shape is the flat pattern, not the placed box mesh: overwrite what add_triangles
    # derived from the 3-D start positions.
    builder.tri_poses[t0:] = inv_d.tolist()
    builder.tri_areas[t0:] = area.tolist()
    edges = MeshAdjacency(f.tolist()).edge_indices  # (E, 4): opposite0, opposite1, v0, v1
    e = np.where(edges >= 0, edges + start, -1)
    builder.add_edges(e[:, 0], e[:, 1], e[:, 2], e[:, 3], rest=[0.0] * len(e),  # flat rest: no crease
                      edge_ke=[mat.bend_ke] * len(e), edge_kd=[mat.bend_kd] * len(e))
    graph = [f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]
    inner = edges[(edges[:, 0] >= 0) & (edges[:, 1] >= 0)]
    graph.append(inner[:, :2])  # bending couples the two opposite vertices
    for i, j in (spec.stitches if spec.stitches is not None else np.zeros((0, 2), np.int64)):
        builder.add_spring(int(i) + start, int(j) + start, 0.0, 0.0, 0.0)
    if spec.stitches is not None and len(spec.stitches):
        graph.append(np.asarray(spec.stitches))
    pins = np.zeros(0, np.int64) if spec.pins is None else np.asarray(spec.pins, np.int64)
    if len(pins):
        # Anchors: massless, inactive particles on the skin (or where the pinned vertices start).
        a0 = builder.particle_count
        targets = c.vertices[pins] if spec.pin_skin is None else skin_anchors(spec.body_v, spec.body_f, spec.pin_skin)
        builder.add_particles(targets.tolist(), [(0.0, 0.0, 0.0)] * len(pins), [0.0] * len(pins),
                              [0.0] * len(pins), flags=[0] * len(pins))
        for k, p in enumerate(pins):
            builder.add_spring(int(p) + start, a0 + k, 0.0, 0.0, 0.0)
        graph.append(np.stack([pins, n + np.arange(len(pins))], 1))
    cfg = newton.ModelBuilder.ShapeConfig(ke=con.ke, kd=con.kd, mu=con.mu, margin=con.margin, density=0.0)
    mesh = newton.Mesh(np.asarray(spec.body_v, np.float32), np.asarray(spec.body_f, np.int32).ravel(),
                       compute_inertia=False, enable_surface_velocity=True)  # own wp.Mesh per world, movable
    builder.add_shape_mesh(body=-1, mesh=mesh, cfg=cfg)
    return np.concatenate(graph).astype(np.int64)


def _self_contact_args(newton, sc: SelfContactConfig | None) -> dict:
    """SolverVBD keyword arguments for cloth self-contact (empty when off)."""
    if sc is None or not sc.enabled:
        return {}
    slot, kind = newton.solvers.SolverBase.CollisionSlot, newton.solvers.SolverBase.CollisionFrequencyType
    schedule = ({"collision_frequency_type": {slot.SOFT_SELF_CONTACT: kind.ITERATIONS},
                 "collision_frequency": {slot.SOFT_SELF_CONTACT: sc.detect_every}} if sc.detect_every else
                {"collision_frequency_type": {slot.SOFT_SELF_CONTACT: kind.PRE_POST_INIT}})
    return {"particle_enable_self_contact": True, "particle_self_contact_margin": sc.margin,
            "particle_self_contact_gap": sc.gap, "particle_vertex_contact_buffer_size": sc.vertex_buffer,
            "particle_edge_contact_buffer_size": sc.edge_buffer, **schedule}


class ClothSim:
    """W cloth worlds in one Newton model on `device` ("cpu", "cuda", "cuda:0", ...).

    Springs are ordered per world: stitches first, then pins; their rest lengths start at 0 and
    their stiffness at 0 (set with `set_stitches` / `set_pins`). Gravity starts at 0. With
    `self_contact` enabled the cloth collides with itself (detection grouped per world, so worlds
    stay independent); None or disabled: cloth layers pass through each other.
    """

    def __init__(self, worlds: list[WorldSpec], mat: ClothMaterial, con: ContactConfig, sol: SolverConfig,
                 device: str = "cpu", self_contact: SelfContactConfig | None = None) -> None:
        wp = _warp()
        import newton
        from newton.utils import color_graph

        self.wp, self.newton, self.sol, self.con = wp, newton, sol, con
        scene = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, 0.0))
        graphs, self.offsets, self.spring_offsets = [], [], []
        for spec in worlds:
            scene.begin_world()
            self.offsets.append(scene.particle_count)
            self.spring_offsets.append(len(scene.spring_rest_length))
            graphs.append(_add_world(scene, spec, mat, con))  # local ids
            scene.end_world()
        self.sizes = [w.cloth.n_vertices for w in worlds]
        self.n_stitch = [0 if w.stitches is None else len(w.stitches) for w in worlds]
        self.n_pin = [0 if w.pins is None else len(w.pins) for w in worlds]
        self._skins = [(w.pin_skin, np.asarray(w.body_f)) if w.pin_skin is not None and len(w.pins) else None
                       for w in worlds]
        scene.set_coloring(_per_world_coloring(wp, color_graph, graphs, self.offsets, scene.particle_count))
        self.model = scene.finalize(device=device)
        self.model.soft_contact_kd = con.kd
        self.solver = newton.solvers.SolverVBD(self.model, iterations=sol.iterations,
                                               friction_epsilon=con.friction_epsilon,
                                               **_self_contact_args(newton, self_contact))
        self.pipeline = newton.CollisionPipeline(self.model, soft_contact_gap=con.gap,
                                                 enable_rigid_soft_full_surface_contact=con.full_surface)
        self.contacts = self.pipeline.contacts()
        self.state0, self.state1 = self.model.state(), self.model.state()
        self.control = self.model.control()
        self._meshes = [self.model.shape_source[k] for k in range(self.model.shape_count)]
        self.set_contact(con.ke, con.mu)
        self.air_damping = 0.0

    # --- parameters -----------------------------------------------------------------------
    def set_contact(self, ke: float, mu: float) -> None:
        """Cloth-body normal stiffness and friction (both sides of Newton's material average)."""
        m = self.model
        m.soft_contact_ke, m.soft_contact_mu = float(ke), float(mu)
        m.shape_material_ke.fill_(float(ke))
        m.shape_material_mu.fill_(float(mu))
        self.solver.notify_model_changed(self.newton.ModelFlags.SHAPE_PROPERTIES)

    def set_gravity(self, g: float) -> None:
        self.model.set_gravity((0.0, 0.0, -float(g)))
        self.solver.notify_model_changed(self.newton.ModelFlags.MODEL_PROPERTIES)

    def _spring_values(self, which: str, values: list[np.ndarray] | float, array) -> None:
        data = array.numpy()
        for w, off in enumerate(self.spring_offsets):
            lo = off + (0 if which == "stitch" else self.n_stitch[w])
            n = self.n_stitch[w] if which == "stitch" else self.n_pin[w]
            data[lo:lo + n] = values if np.isscalar(values) else values[w]
        array.assign(data)

    def set_stitches(self, ke: float, kd: float, rest: list[np.ndarray] | float = 0.0) -> None:
        """Stitch spring stiffness, damping and rest lengths (per world (S_w,) or one value)."""
        if sum(self.n_stitch):
            self._spring_values("stitch", ke, self.model.spring_stiffness)
            self._spring_values("stitch", kd, self.model.spring_damping)
            self._spring_values("stitch", rest, self.model.spring_rest_length)

    def set_pins(self, ke: float | list[np.ndarray], kd: float = 0.0) -> None:
        """Pin spring stiffness, one value or per world (P_w,) (0 releases a pin)."""
        if sum(self.n_pin):
            self._spring_values("pin", ke, self.model.spring_stiffness)
            self._spring_values("pin", kd, self.model.spring_damping)
            self._spring_values("pin", 0.0, self.model.spring_rest_length)

    # --- state ----------------------------------------------------------------------------
    def positions(self) -> list[np.ndarray]:
        """Per world (N_w, 3) float64 cloth positions (anchors excluded)."""
        q = self.state0.particle_q.numpy().astype(np.float64)
        return [q[o:o + n] for o, n in zip(self.offsets, self.sizes)]

    def velocities(self) -> list[np.ndarray]:
        qd = self.state0.particle_qd.numpy().astype(np.float64)
        return [qd[o:o + n] for o, n in zip(self.offsets, self.sizes)]

    def set_body(self, world: int, vertices: np.ndarray, velocities: np.ndarray | None = None) -> None:
        """Move world `world`'s body collider to `vertices` (V, 3) (same topology) with surface
        velocities (V, 3) m/s (friction and damping see the skin move); refits its BVH."""
        wp = self.wp
        mesh = self._meshes[world].mesh  # the finalized wp.Mesh the collision kernels query
        v = np.asarray(vertices, np.float32)
        mesh.points.assign(v)
        mesh.velocities.assign(np.zeros_like(v) if velocities is None else np.asarray(velocities, np.float32))
        mesh.refit()
        if self._skins[world] is not None:  # the pins' anchors ride on the skin
            skin, faces = self._skins[world]
            lo = self.offsets[world] + self.sizes[world]
            anchors = skin_anchors(v, faces, skin).astype(np.float32)
            for state in (self.state0, self.state1):
                q = state.particle_q.numpy()
                q[lo:lo + len(anchors)] = anchors
                state.particle_q.assign(q)
        # The broad phase culls particles by the shape's local AABB: keep it around the moved body.
        lo, hi = self.model.shape_collision_aabb_lower.numpy(), self.model.shape_collision_aabb_upper.numpy()
        lo[world], hi[world] = v.min(0), v.max(0)
        self.model.shape_collision_aabb_lower.assign(lo)
        self.model.shape_collision_aabb_upper.assign(hi)
        wp.synchronize_device(self.model.device)

    def step_frame(self) -> None:
        """Advance one frame: `substeps` x (contacts against the body, one VBD step)."""
        dt = self.sol.frame_dt / self.sol.substeps
        for _ in range(self.sol.substeps):
            self.pipeline.collide(self.state0, self.contacts)
            self.solver.step(self.state0, self.state1, self.control, self.contacts, dt)
            self.state0, self.state1 = self.state1, self.state0
            if self.air_damping > 0:  # drag on absolute velocity: free hems stop swinging sooner
                self.wp.launch(_damp_kernel(), dim=self.model.particle_count, device=self.model.device,
                               inputs=[self.state0.particle_qd, float(np.exp(-self.air_damping * dt))])
