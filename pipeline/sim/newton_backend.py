"""The module that imports newton (and with `monitor`, the only ones importing warp): one Newton
model holding W worlds, each a cloth (particles, VBD triangles with rest shapes from the pattern,
bending edges, stitch and pin springs) and its body as a mesh collider, stepped by SolverVBD,
with what a frame changes (body motion, pin anchors, stitch lengths) written on the device and
the substeps replayed from a captured graph.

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


def bending_edges(faces: np.ndarray) -> np.ndarray:
    """Newton's bending-edge table of a triangle mesh (F, 3): rows (E, 4) int64 [opposite vertex
    in the first face, in the second (-1 on a boundary), v0, v1 as the first face lists them],
    in the order the faces first list the edges; a third face on an edge is ignored. The same
    table as `newton.utils.MeshAdjacency(faces).edge_indices`, whose per-corner Python loop cost
    0.2 s per T-shirt."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    v0, v1, opposite = f.ravel(), f[:, [1, 2, 0]].ravel(), f[:, [2, 0, 1]].ravel()  # corner k: edge k -> k+1
    key = np.minimum(v0, v1) * (int(f.max(initial=0)) + 1) + np.maximum(v0, v1)
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    rank = np.empty(len(first), np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    edge = rank[inverse.ravel()]  # edge id of every corner entry, in first-listing order
    order = np.lexsort((np.arange(len(edge)), edge))  # entries by edge, then by listing order
    starts = np.searchsorted(edge[order], np.arange(len(first)))
    out = np.full((len(first), 4), -1, np.int64)
    a = order[starts]
    out[:, 0], out[:, 2], out[:, 3] = opposite[a], v0[a], v1[a]
    counts = np.bincount(edge, minlength=len(first))
    two = counts >= 2
    out[two, 1] = opposite[order[starts[two] + 1]]
    return out


def _world_builder(spec: WorldSpec, mat: ClothMaterial, con: ContactConfig):
    """One world's cloth, springs and body in a builder of its own (merged into the scene with
    `add_builder`: Newton's add_triangles / add_edges read the builder's whole particle list, so
    adding every world to one builder cost O(W^2)). Returns (builder, its coloring graph edges
    (E, 2))."""
    import newton

    builder = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, 0.0))
    c = spec.cloth
    n, f = c.n_vertices, c.faces
    inv_d, area = _rest_geometry(c.face_uv)
    mass = np.zeros(n)
    np.add.at(mass, f.ravel(), np.repeat(area * mat.density / 3.0, 3))  # lumped: a third per corner
    nf = len(f)
    # add_triangles derives rest shapes from the particles' positions and drops the triangles that
    # are degenerate there; the rest shape is the flat pattern (written below), so it is given
    # generic positions (seeded, hence the same every time): a drape or a collision push that left
    # a triangle collapsed (two corners pushed to one skin point) still builds.
    generic = np.random.default_rng(0).standard_normal((n, 3))
    builder.add_particles(generic.tolist(), [(0.0, 0.0, 0.0)] * n, mass.tolist(), [mat.radius] * n)
    builder.add_triangles(f[:, 0], f[:, 1], f[:, 2], tri_ke=[mat.stretch_ke] * nf,
                          tri_ka=[mat.area_ka] * nf, tri_kd=[mat.stretch_kd] * nf, tri_drag=[0.0] * nf,
                          tri_lift=[0.0] * nf)
    if len(builder.tri_indices) != nf:
        raise ValueError("the cloth has triangles with a repeated corner")
    builder.tri_poses[:] = inv_d.tolist()
    builder.tri_areas[:] = area.tolist()
    builder.particle_q = c.vertices.tolist()  # the start positions (add_edges reads them)
    edges = bending_edges(f)
    builder.add_edges(edges[:, 0], edges[:, 1], edges[:, 2], edges[:, 3], rest=[0.0] * len(edges),  # flat: no crease
                      edge_ke=[mat.bend_ke] * len(edges), edge_kd=[mat.bend_kd] * len(edges))
    graph = [f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]
    inner = edges[(edges[:, 0] >= 0) & (edges[:, 1] >= 0)]
    graph.append(inner[:, :2])  # bending couples the two opposite vertices
    for i, j in (spec.stitches if spec.stitches is not None else np.zeros((0, 2), np.int64)):
        builder.add_spring(int(i), int(j), 0.0, 0.0, 0.0)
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
            builder.add_spring(int(p), a0 + k, 0.0, 0.0, 0.0)
        graph.append(np.stack([pins, n + np.arange(len(pins))], 1))
    cfg = newton.ModelBuilder.ShapeConfig(ke=con.ke, kd=con.kd, mu=con.mu, margin=con.margin, density=0.0)
    mesh = newton.Mesh(np.asarray(spec.body_v, np.float32), np.asarray(spec.body_f, np.int32).ravel(),
                       compute_inertia=False, enable_surface_velocity=True)  # own wp.Mesh per world, movable
    builder.add_shape_mesh(body=-1, mesh=mesh, cfg=cfg)
    return builder, np.concatenate(graph).astype(np.int64)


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
                 device: str = "cpu", self_contact: SelfContactConfig | None = None, use_graph: bool = True) -> None:
        wp = _warp()
        import newton
        from newton.utils import color_graph

        self.wp, self.newton, self.sol, self.con = wp, newton, sol, con
        scene = newton.ModelBuilder(up_axis=newton.Axis.Z, gravity=(0.0, 0.0, 0.0))
        graphs, self.offsets, self.spring_offsets = [], [], []
        for spec in worlds:
            world, graph = _world_builder(spec, mat, con)
            scene.begin_world()
            self.offsets.append(scene.particle_count)
            self.spring_offsets.append(len(scene.spring_rest_length))
            scene.add_builder(world)
            scene.end_world()
            graphs.append(graph)  # local ids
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
        self.use_graph = use_graph and sol.substeps % 2 == 0  # an even number of swaps ends where it began
        self.graph = None  # the captured substeps (`step_frame`); None until the first frame
        self._stitch_rest, self._stitch_base = 0.0, None  # `scale_stitch_rest`
        self._motion = None  # `load_motions`
        self._tethers = None  # `set_tethers`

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

    def set_stitches(self, ke: float, kd: float, rest: list[np.ndarray] | float = 0.0) -> None:
        """Stitch spring stiffness, damping and rest lengths (per world (S_w,) or one value)."""
        if sum(self.n_stitch):
            self._spring_values("stitch", ke, self.model.spring_stiffness)
            self._spring_values("stitch", kd, self.model.spring_damping)
            self._spring_values("stitch", rest, self.model.spring_rest_length)
            self._stitch_rest, self._stitch_base = rest, None

    def scale_stitch_rest(self, scale: float) -> None:
        """Stitch rest lengths = `scale` x the ones last given to `set_stitches` (in float64, then
        stored as float32), on the device: the sewing phase shrinks them every frame without a
        host copy."""
        if not sum(self.n_stitch):
            return
        wp, dev = self.wp, self.model.device
        if self._stitch_base is None:
            ids = np.concatenate([np.arange(o, o + n) for o, n in zip(self.spring_offsets, self.n_stitch)])
            rest = self._stitch_rest
            base = (np.full(len(ids), float(rest)) if np.isscalar(rest) else
                    np.concatenate([np.asarray(r, np.float64).reshape(-1) for r in rest]))
            self._stitch_base = (wp.array(ids.astype(np.int32), dtype=wp.int32, device=dev),
                                 wp.array(base, dtype=wp.float64, device=dev))
        ids, base = self._stitch_base
        wp.launch(_motion_kernels()["scale"], dim=base.shape[0], inputs=[ids, base, float(scale)],
                  outputs=[self.model.spring_rest_length], device=dev)

    # --- moving bodies on the device ------------------------------------------------------
    def load_motions(self, motions: list[np.ndarray | None]) -> int:
        """Upload per-world body motions, vertex frames (K, V_w, 3) m with the same K for every
        world (None: that body holds still), for `body_frame`. Returns K. The pins' anchors and
        the broad phase's bounds of every frame are computed here, on the host, once."""
        wp, dev = self.wp, self.model.device
        k = next((len(m) for m in motions if m is not None), 0)
        if any(m is not None and len(m) != k for m in motions):
            raise ValueError("every world's motion needs the same number of frames")
        frames, anchor_ids, anchors = [], [], []
        lo = np.tile(self.model.shape_collision_aabb_lower.numpy()[None], (max(k, 1), 1, 1))
        hi = np.tile(self.model.shape_collision_aabb_upper.numpy()[None], (max(k, 1), 1, 1))
        for w, m in enumerate(motions):
            if m is None:
                frames.append(None)
                continue
            m = np.asarray(m, np.float64)
            frames.append(wp.array(m.reshape(-1, 3), dtype=wp.vec3d, device=dev))
            v32 = m.astype(np.float32)
            lo[:, w], hi[:, w] = v32.min(1), v32.max(1)
            if self._skins[w] is not None:
                skin, faces = self._skins[w]
                anchors.append(np.stack([skin_anchors(v, faces, skin).astype(np.float32) for v in v32], 1))
                start = self.offsets[w] + self.sizes[w]
                anchor_ids.append(np.arange(start, start + self.n_pin[w]))
        self._motion = {
            "k": k, "frames": frames,
            "lo": wp.array(lo.reshape(-1, 3), dtype=wp.vec3, device=dev),
            "hi": wp.array(hi.reshape(-1, 3), dtype=wp.vec3, device=dev),
            "anchor_ids": wp.array(np.concatenate(anchor_ids).astype(np.int32) if anchors else np.zeros(0, np.int32),
                                   dtype=wp.int32, device=dev),
            "anchors": wp.array(np.concatenate(anchors).transpose(1, 0, 2).reshape(-1, 3) if anchors
                                else np.zeros((0, 3), np.float32), dtype=wp.vec3, device=dev)}
        return k

    def body_frame(self, frame: int) -> None:
        """Move the loaded bodies (`load_motions`) to motion frame `frame` on the device: skin
        points, surface velocities (difference to the previous frame / frame_dt; zero from frame
        K on, where the bodies stop at their last frame), BVH refit, pin anchors and the broad
        phase's bounds."""
        wp, m, dev, kern = self.wp, self._motion, self.model.device, _motion_kernels()
        k = m["k"]
        if k == 0 or frame > k:
            return
        at, still = min(frame, k - 1), int(frame >= k)
        for w, arr in enumerate(m["frames"]):
            if arr is None:
                continue
            mesh = self._meshes[w].mesh
            n = mesh.points.shape[0]
            wp.launch(kern["body"], dim=n, inputs=[arr, at, n, float(self.sol.frame_dt), still],
                      outputs=[mesh.points, mesh.velocities], device=dev)
            mesh.refit()
        n_anchor = m["anchor_ids"].shape[0]
        if n_anchor:
            for state in (self.state0, self.state1):
                wp.launch(kern["anchors"], dim=n_anchor, inputs=[m["anchors"], m["anchor_ids"], at * n_anchor],
                          outputs=[state.particle_q], device=dev)
        n_w = len(self.sizes)
        wp.copy(self.model.shape_collision_aabb_lower, m["lo"], src_offset=at * n_w, count=n_w)
        wp.copy(self.model.shape_collision_aabb_upper, m["hi"], src_offset=at * n_w, count=n_w)

    # --- stepping -------------------------------------------------------------------------
    def _substeps(self) -> None:
        dt = self.sol.frame_dt / self.sol.substeps
        for _ in range(self.sol.substeps):
            self.pipeline.collide(self.state0, self.contacts)
            self.solver.step(self.state0, self.state1, self.control, self.contacts, dt)
            self.state0, self.state1 = self.state1, self.state0
            if self.air_damping > 0:  # drag on absolute velocity: free hems stop swinging sooner
                self.wp.launch(_damp_kernel(), dim=self.model.particle_count, device=self.model.device,
                               inputs=[self.state0.particle_qd, float(np.exp(-self.air_damping * dt))])
            if self._tethers is not None:  # after the damping: the limit is what the step ends with
                ids, anchors, lengths = self._tethers
                self.wp.launch(_motion_kernels()["tethers"], dim=ids.shape[0], device=self.model.device,
                               inputs=[ids, anchors, lengths, 1.0 / dt, self.state0.particle_q,
                                       self.state0.particle_qd])

    def set_tethers(self, per_world: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None]) -> None:
        """Long-range tethers (`pipeline.sim.tethers`) per world: (cloth vertices (T,), their anchor
        vertices (T,), max lengths (T,) m), local ids; None: none. Set before the first frame (the
        substeps are captured with them)."""
        rows = [(o + np.asarray(t[0]), o + np.asarray(t[1]), np.asarray(t[2])) for o, t in zip(self.offsets, per_world)
                if t is not None and len(t[0])]
        if not rows:
            self._tethers = None
            return
        wp, dev = self.wp, self.model.device
        self._tethers = (wp.array(np.concatenate([r[0] for r in rows]).astype(np.int32), dtype=wp.int32, device=dev),
                         wp.array(np.concatenate([r[1] for r in rows]).astype(np.int32), dtype=wp.int32, device=dev),
                         wp.array(np.concatenate([r[2] for r in rows]).astype(np.float32), dtype=float, device=dev))

    def step_frame(self) -> None:
        """Advance one frame: `substeps` x (contacts against the body, one VBD step).

        With `use_graph` the substeps are captured once (a CUDA graph; warp's recorded
        operation stream on the CPU) and replayed: the same kernels with the same arguments, so
        the same results, without Python and launch overhead. Everything a frame changes
        between replays (stitch lengths, pin stiffness, body meshes) is written into arrays in
        place. A capture Newton refuses (a host read inside the step) falls back to plain steps."""
        wp = self.wp
        if self.graph is not None:
            wp.capture_launch(self.graph)
            return
        if self.use_graph:
            states = self.state0, self.state1
            try:
                with wp.ScopedCapture(device=self.model.device) as capture:
                    self._substeps()
                self.graph = capture.graph
            except Exception:  # noqa: BLE001 - any refusal: step without a graph from now on
                self.state0, self.state1 = states
                self.use_graph = False
            else:
                wp.capture_launch(self.graph)
                return
        self._substeps()


def _motion_kernels():
    """Kernels that move bodies, anchors and stitch lengths and apply the tethers on the device,
    compiled once."""
    if hasattr(_motion_kernels, "k"):
        return _motion_kernels.k
    wp = _warp()

    @wp.kernel
    def body_to_frame(motion: wp.array(dtype=wp.vec3d), frame: int, n: int, frame_dt: wp.float64, still: int,
                      points: wp.array(dtype=wp.vec3), velocities: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        x = motion[frame * n + i]
        points[i] = wp.vec3(wp.float32(x[0]), wp.float32(x[1]), wp.float32(x[2]))
        if still != 0:
            velocities[i] = wp.vec3(0.0, 0.0, 0.0)
        else:
            p = motion[wp.max(frame - 1, 0) * n + i]
            velocities[i] = wp.vec3(wp.float32((x[0] - p[0]) / frame_dt), wp.float32((x[1] - p[1]) / frame_dt),
                                    wp.float32((x[2] - p[2]) / frame_dt))

    @wp.kernel
    def place_anchors(anchors: wp.array(dtype=wp.vec3), ids: wp.array(dtype=wp.int32), offset: int,
                      q: wp.array(dtype=wp.vec3)):
        i = wp.tid()
        q[ids[i]] = anchors[offset + i]

    @wp.kernel
    def scale_rest(ids: wp.array(dtype=wp.int32), base: wp.array(dtype=wp.float64), scale: wp.float64,
                   rest: wp.array(dtype=float)):
        i = wp.tid()
        rest[ids[i]] = wp.float32(base[i] * scale)

    @wp.kernel
    def apply_tethers(particle: wp.array(dtype=wp.int32), anchor: wp.array(dtype=wp.int32),
                      max_len: wp.array(dtype=float), inv_dt: float, q: wp.array(dtype=wp.vec3),
                      qd: wp.array(dtype=wp.vec3)):
        # pipeline.sim.tethers: a particle farther than its max length from its anchor goes back onto
        # that sphere, and the move is taken off its velocity (as the step that overshot would have)
        i = wp.tid()
        p = particle[i]
        d = q[p] - q[anchor[i]]
        length = wp.length(d)
        if length > max_len[i]:
            move = d * (1.0 - max_len[i] / length)
            q[p] = q[p] - move
            qd[p] = qd[p] - move * inv_dt

    _motion_kernels.k = {"body": body_to_frame, "anchors": place_anchors, "scale": scale_rest,
                         "tethers": apply_tethers}
    return _motion_kernels.k
