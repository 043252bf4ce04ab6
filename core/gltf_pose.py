"""Posing glTF 2.0 meshes by the specification's own rules, not any exporter's (numpy only): node
transforms, animation samplers and skins; the file layer is core/gltf.py.

- Nodes: `matrix`, or T @ R @ S (quaternions x, y, z, w); world = parent world @ local.
- Animations: translation / rotation / scale / weights channels; LINEAR (the spec's shortest-arc
  slerp for rotations), STEP (the previous key until the next) and CUBICSPLINE (Hermite with
  tangents times the key interval; rotations then normalised). A time outside a sampler's keys is
  clamped to its first / last value. Channels of extensions (KHR_animation_pointer) are skipped.
- Skins (spec 'Skins'): only the joint transforms are applied to a skinned mesh, the mesh node's own
  transform MUST be ignored: world v' = sum_k w_k G(joint_k) @ IBM_k @ v, IBM identity when absent
  (the tutorial's jointMatrix = G(meshNode)^-1 @ G(joint) @ IBM followed by G(meshNode) is the same).
  Weights are used as stored, not renormalised; JOINTS_n / WEIGHTS_n sets are all used (4 each).
- Morph targets: POSITION / NORMAL deltas times node.weights, else mesh.weights, else 0; an
  animated `weights` channel replaces them at a time.
- Primitives: triangles, strips and fans give faces; points and lines give vertices only; all
  primitives of a mesh node are concatenated. Normals go through the cofactor of the blended matrix.

Measured on Blender 5.0.1's exporter (export_yup, export_all_influences, defaults otherwise; see
tests/core/test_gltf.py::test_blender_export_poses_like_blender):
- a frame f gets the time f / fps, not (f - frame_start) / fps: keys at frames 3 and 12 at 24 fps
  (frame_start 1) are at 0.125 s and 0.5 s; keys at 8 and 14 at 30 fps with frame_start 5 at
  8/30 and 14/30 s, with export_frame_range on or off; export_anim_slide_to_zero=True shifts the
  first key to 0 s. Times are float32 (8/30 s reads back as frame 8.0000004). Rotations are
  resampled at every frame (LINEAR); constant translation / scale are written as 2-key STEP;
- vertices are split per corner attribute and reordered (an 8-segment UV sphere: 34 vertices ->
  52 smooth-shaded, 144 flat): match exported vertices to ours by position, never by index;
- positions are written in world space at the bind pose, and the mesh node is a child of the
  armature's node: applying the mesh node's transform (which the spec forbids) would move a
  skinned Blender mesh by the armature object's offset;
- all influences are written (JOINTS_0/1 + WEIGHTS_0/1 once a vertex has more than 4 groups,
  unused slots joint 0 weight 0), float weights summing to 1 within 1e-7;
- nodes are named after objects (the armature object is the root node) and bones; skin joints are
  in the armature's bone order; bones' rest pose is the nodes' static TRS.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.gltf import Gltf


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations from quaternions (..., 4) x, y, z, w (normalised first)."""
    q = np.asarray(q, np.float64)
    x, y, z, w = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                     2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                     2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1).reshape(q.shape[:-1] + (3, 3))


def local_matrices(g: Gltf, pose: dict | None = None) -> np.ndarray:
    """(N, 4, 4) node local transforms: `matrix`, or T @ R @ S with `pose` {(node, path): value} overriding."""
    nodes, pose = g.doc.get("nodes", []), pose or {}
    trs = {"translation": np.zeros((len(nodes), 3)), "rotation": np.tile([0.0, 0, 0, 1], (len(nodes), 1)),
           "scale": np.ones((len(nodes), 3))}
    matrix = {}
    for i, node in enumerate(nodes):
        for key, arr in trs.items():
            value = pose.get((i, key), g.field(node, key, f"nodes[{i}]", list, None))
            if value is not None:
                if len(value) != arr.shape[1]:
                    g.fail(f"nodes[{i}].{key}", f"expected {arr.shape[1]} numbers, got {len(value)}")
                arr[i] = value
        if "matrix" in node:
            m = np.asarray(g.field(node, "matrix", f"nodes[{i}]", list), np.float64)
            if m.shape != (16,):
                g.fail(f"nodes[{i}].matrix", f"expected 16 numbers, got {m.size}")
            if any((i, key) in pose for key in trs):
                g.fail(f"nodes[{i}].matrix", "a node with a matrix must not be animated (spec)")
            matrix[i] = m.reshape(4, 4).T  # column-major on disk
    out = np.tile(np.eye(4), (len(nodes), 1, 1))
    out[:, :3, :3] = quat_to_matrix(trs["rotation"]) * trs["scale"][:, None, :]
    out[:, :3, 3] = trs["translation"]
    for i, m in matrix.items():
        out[i] = m
    return out


def node_order(g: Gltf) -> tuple[np.ndarray, list[int]]:
    """(parent (N,) int, -1 for roots; all nodes parents-first), rejecting shared children and cycles."""
    nodes = g.doc.get("nodes", [])
    parent = np.full(len(nodes), -1)
    for i, node in enumerate(nodes):
        for c, child in enumerate(g.field(node, "children", f"nodes[{i}]", list, [])):
            g.item("nodes", child, f"nodes[{i}].children[{c}]")
            if parent[child] >= 0 or child == i:
                g.fail(f"nodes[{i}].children[{c}]", f"node {child} already has parent {parent[child]}")
            parent[child] = i
    order = [i for i in range(len(nodes)) if parent[i] < 0]
    for i in order:  # grows while iterating: breadth-first
        order += g.doc["nodes"][i].get("children", [])
    if len(order) < len(nodes):
        g.fail("nodes", f"the children of nodes {sorted(set(range(len(nodes))) - set(order))} form a cycle")
    return parent, order


def world_matrices(g: Gltf, pose: dict | None = None) -> np.ndarray:
    """(N, 4, 4) node world transforms, parent @ local, for a pose (see animation_pose; None = static)."""
    local = local_matrices(g, pose)
    parent, order = node_order(g)
    world = local.copy()
    for i in order:
        if parent[i] >= 0:
            world[i] = world[parent[i]] @ local[i]
    return world


def scene_nodes(g: Gltf) -> list[int]:
    """Nodes of the default scene (`scene`, else scenes[0], else every root), parents first."""
    parent, order = node_order(g)
    if not g.doc.get("scenes"):
        return order
    scene, sp = g.item("scenes", g.doc.get("scene", 0), "scene")
    roots = set(g.field(scene, "nodes", sp, list, []))
    for r in roots:
        g.item("nodes", r, f"{sp}.nodes")
        if parent[r] >= 0:
            g.fail(f"{sp}.nodes", f"node {r} is not a root (its parent is {parent[r]})")
    inside = set(roots)
    for i in order:
        if parent[i] in inside:
            inside.add(i)
    return [i for i in order if i in inside]


def _channels(g: Gltf, animation: int | str) -> list[tuple[int, str, np.ndarray, np.ndarray, str]]:
    """[(node, path, times (K,), values (K, [3,] D), interpolation)] of one animation (index or name)."""
    anims = g.doc.get("animations", [])
    if isinstance(animation, str):
        names = [a.get("name") for a in anims]
        if animation not in names:
            g.fail("animations", f"no animation named {animation!r} (have {names})")
        animation = names.index(animation)
    anim, ap = g.item("animations", animation, "animation")
    samplers, out = g.field(anim, "samplers", ap, list), []
    for c, ch in enumerate(g.field(anim, "channels", ap, list)):
        cp = f"{ap}.channels[{c}]"
        target = g.field(ch, "target", cp, dict)
        path = g.field(target, "path", f"{cp}.target", str)
        if path not in ("translation", "rotation", "scale", "weights") or "node" not in target:
            continue  # extension targets (KHR_animation_pointer) change no geometry we read
        node = target["node"]
        g.item("nodes", node, f"{cp}.target.node")
        s = g.field(ch, "sampler", cp)
        if not 0 <= s < len(samplers):
            g.fail(f"{cp}.sampler", f"{s} is not an index into {ap}.samplers (it has {len(samplers)})")
        sp = f"{ap}.samplers[{s}]"
        times = g.accessor(g.field(samplers[s], "input", sp), f"{sp}.input")
        values = g.accessor(g.field(samplers[s], "output", sp), f"{sp}.output")
        interp = g.field(samplers[s], "interpolation", sp, str, "LINEAR")
        if interp not in ("LINEAR", "STEP", "CUBICSPLINE"):
            g.fail(f"{sp}.interpolation", f"unknown interpolation {interp!r}")
        if times.ndim != 1 or np.any(np.diff(times) <= 0):
            g.fail(f"{sp}.input", "key times must be SCALAR and strictly increasing")
        per = 3 if interp == "CUBICSPLINE" else 1
        if values.size % (len(times) * per):
            g.fail(f"{sp}.output", f"{len(values)} values do not fit {len(times)} keys x {per}")
        values = values.reshape(len(times), -1) if per == 1 else values.reshape(len(times), 3, -1)
        out.append((node, path, times, values, interp))
    return out


def animation_times(g: Gltf, animation: int | str = 0) -> np.ndarray:
    """(T,) sorted unique key times in seconds over all channels of an animation (index or name)."""
    chans = _channels(g, animation)
    return np.unique(np.concatenate([c[2] for c in chans])) if chans else np.zeros(0)


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Slerp of unit quaternions (4,) a -> b at s in [0, 1] along the shorter arc, as the glTF
    tutorial's reference code (q and -q are one rotation; the sign picks the arc)."""
    d = float(a @ b)
    if d < 0:
        b, d = -b, -d
    if d > 0.9995:  # nearly equal: sin(theta) ~ 0, a normalised lerp is exact to ~1e-7
        q = a + s * (b - a)
    else:
        theta = np.arccos(d)
        q = (np.sin((1 - s) * theta) * a + np.sin(s * theta) * b) / np.sin(theta)
    return q / np.linalg.norm(q)


def sample(times: np.ndarray, values: np.ndarray, interp: str, t: float, rotation: bool = False) -> np.ndarray:
    """A sampler's value (D,) at time t (clamped). values (K, D), or (K, 3, D) in-tangent/value/out-tangent
    for CUBICSPLINE; rotation: slerp for LINEAR and a unit result."""
    key = values[:, 1] if interp == "CUBICSPLINE" else values
    if t <= times[0] or len(times) == 1:
        return key[0]
    if t >= times[-1]:
        return key[-1]
    k = int(np.searchsorted(times, t, side="right")) - 1  # times[k] <= t < times[k + 1]
    dt = times[k + 1] - times[k]
    s = (t - times[k]) / dt
    if interp == "STEP":
        return key[k]
    if interp == "LINEAR":
        return _slerp(key[k], key[k + 1], s) if rotation else (1 - s) * key[k] + s * key[k + 1]
    v = ((2 * s**3 - 3 * s**2 + 1) * key[k] + (s**3 - 2 * s**2 + s) * dt * values[k, 2]
         + (-2 * s**3 + 3 * s**2) * key[k + 1] + (s**3 - s**2) * dt * values[k + 1, 0])
    return v / np.linalg.norm(v) if rotation else v


def animation_pose(g: Gltf, time: float, animation: int | str = 0) -> dict[tuple[int, str], np.ndarray]:
    """{(node, 'translation'|'rotation'|'scale'|'weights'): value} of an animation at `time` seconds."""
    return {(node, path): sample(times, values, interp, float(time), path == "rotation")
            for node, path, times, values, interp in _channels(g, animation)}


@dataclass(frozen=True)
class PosedMesh:
    """One mesh node of the default scene; V vertices over all its primitives, glTF frame, metres."""
    node: int
    name: str  # the node's name
    mesh_name: str
    faces: np.ndarray  # (F, 3) int64 triangles (from triangle, strip and fan primitives)
    rest: np.ndarray  # (V, 3) float64 bind shape: stored positions if skinned (spec), else static G(node) @ v
    posed: np.ndarray  # (V, 3) float64: skinned (or world-transformed) positions at the requested time
    normals: np.ndarray | None  # (V, 3) posed unit normals, None if a primitive has no NORMAL
    joints: np.ndarray  # (V, K) int64 indices into joint_names (K = 4 per JOINTS_n set; 0 if unskinned)
    weights: np.ndarray  # (V, K) float64 as stored (spec: they should sum to 1)
    joint_names: tuple[str, ...]  # node names of the skin's joints


def _faces(g: Gltf, prim: dict, pp: str, n: int) -> np.ndarray:
    """(F, 3) triangles of a primitive with n vertices (none for points and lines)."""
    mode = g.field(prim, "mode", pp, default=4)
    idx = g.accessor(prim["indices"], f"{pp}.indices") if "indices" in prim else np.arange(n)
    if idx.ndim != 1 or idx.dtype.kind != "i" or (len(idx) and (idx.min() < 0 or idx.max() >= n)):
        g.fail(f"{pp}.indices", f"indices must be unsigned SCALAR ints below the vertex count {n}")
    if mode == 4:
        if len(idx) % 3:
            g.fail(f"{pp}.indices", f"{len(idx)} triangle indices is not a multiple of 3")
        return idx.reshape(-1, 3)
    i = np.arange(max(len(idx) - 2, 0))
    if mode == 5:  # strip: every other triangle is flipped to keep the winding (spec)
        return np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], 1)
    if mode == 6:
        return np.stack([idx[i + 1], idx[i + 2], np.full_like(i, idx[0] if len(idx) else 0)], 1)
    if mode not in (0, 1, 2, 3):
        g.fail(f"{pp}.mode", f"unknown primitive mode {mode}")
    return np.zeros((0, 3), np.int64)


def _attribute(g: Gltf, prim: dict, pp: str, name: str, n: int | None = None) -> tuple[np.ndarray, np.ndarray] | None:
    """(value (V, 3), morph target deltas (T, V, 3), zero where a target lacks it) of POSITION or
    NORMAL (n vertices if given); None if the primitive has no NORMAL."""
    attrs = g.field(prim, "attributes", pp, dict)
    if name not in attrs and name == "NORMAL":
        return None
    value = g.accessor(g.field(attrs, name, f"{pp}.attributes"), f"{pp}.attributes.{name}")
    if value.ndim != 2 or value.shape[1] != 3 or (n is not None and len(value) != n):
        g.fail(f"{pp}.attributes.{name}", f"expected VEC3 x {n or len(value)}, got shape {value.shape}")
    targets = g.field(prim, "targets", pp, list, [])
    deltas = np.zeros((len(targets),) + value.shape)
    for t, target in enumerate(targets):
        if name in target:
            d = g.accessor(target[name], f"{pp}.targets[{t}].{name}")
            if d.shape != value.shape:
                g.fail(f"{pp}.targets[{t}].{name}", f"expected shape {value.shape}, got {d.shape}")
            deltas[t] = d
    return value, deltas


def _morph(attr: tuple[np.ndarray, np.ndarray] | None, weights: np.ndarray) -> np.ndarray | None:
    return None if attr is None else attr[0] + np.einsum("t,tvi->vi", weights, attr[1])


def _influences(g: Gltf, prim: dict, pp: str, n: int, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """(joints (n, K) int64, weights (n, K)) from every JOINTS_i / WEIGHTS_i set of a primitive."""
    attrs, joints, weights = prim["attributes"], [], []
    while f"JOINTS_{len(joints)}" in attrs:
        i = len(joints)
        if f"WEIGHTS_{i}" not in attrs:
            g.fail(f"{pp}.attributes.WEIGHTS_{i}", f"required with JOINTS_{i}")
        for name, out in ((f"JOINTS_{i}", joints), (f"WEIGHTS_{i}", weights)):
            a = g.accessor(attrs[name], f"{pp}.attributes.{name}")
            if a.shape != (n, 4):
                g.fail(f"{pp}.attributes.{name}", f"expected VEC4 x {n}, got shape {a.shape}")
            out.append(a)
        if joints[-1].dtype.kind != "i" or weights[-1].dtype.kind != "f":
            g.fail(f"{pp}.attributes.JOINTS_{i}", "JOINTS must be unsigned ints, WEIGHTS float or normalized")
        bad = (weights[-1] != 0) & ((joints[-1] < 0) | (joints[-1] >= n_joints))
        if bad.any():
            g.fail(f"{pp}.attributes.JOINTS_{i}", f"joint {joints[-1][bad].max()} is not in the skin's {n_joints}")
        joints[-1] = np.where(weights[-1] != 0, joints[-1], 0)  # unused slots may hold any index
    if not joints:
        g.fail(f"{pp}.attributes.JOINTS_0", "a skinned mesh's primitive needs JOINTS_0 and WEIGHTS_0")
    return np.concatenate(joints, 1), np.concatenate(weights, 1)


def skin_matrices(g: Gltf, skin_index: int, world: np.ndarray, where: str = "skin") -> tuple[np.ndarray, list[int]]:
    """((J, 4, 4) G(joint_j) @ IBM_j in world space (IBM identity if absent), joint node indices)."""
    skin, sp = g.item("skins", skin_index, where)
    joints = g.field(skin, "joints", sp, list)
    for j, node in enumerate(joints):
        g.item("nodes", node, f"{sp}.joints[{j}]")
    if "inverseBindMatrices" in skin:
        ibm = g.accessor(skin["inverseBindMatrices"], f"{sp}.inverseBindMatrices")
        if ibm.shape[1:] != (4, 4) or len(ibm) < len(joints):
            g.fail(f"{sp}.inverseBindMatrices", f"need MAT4 x {len(joints)}, got {ibm.shape}")
    else:
        ibm = np.tile(np.eye(4), (len(joints), 1, 1))
    return world[joints] @ ibm[:len(joints)], joints


def _transform(m: np.ndarray, p: np.ndarray, n: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Points p (V, 3) and unit normals n (V, 3) through matrices m (4, 4) or (V, 4, 4); normals go
    through the cofactor (det * inverse transpose), which needs no inverse and keeps the direction."""
    m = np.broadcast_to(m, (len(p), 4, 4))
    out = np.einsum("vij,vj->vi", m[:, :3, :3], p) + m[:, :3, 3]
    if n is None:
        return out, None
    a, b, c = m[:, :3, 0], m[:, :3, 1], m[:, :3, 2]
    cof = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], -1)
    nn = np.einsum("vij,vj->vi", cof, n) * np.sign(np.einsum("vi,vi->v", a, cof[:, :, 0]))[:, None]
    return out, nn / np.maximum(np.linalg.norm(nn, axis=-1, keepdims=True), 1e-30)


def _mesh_arrays(g: Gltf, mesh: dict, mp: str, morph: tuple[np.ndarray, np.ndarray], n_joints: int | None) -> dict:
    """A mesh's primitives concatenated: 'rest' / 'pos' (V, 3) with the static / posed morph weights,
    'nrm' (V, 3) posed or None, 'faces' (F, 3), 'joints' / 'weights' (V, K) padded to the widest."""
    parts = []
    for p, prim in enumerate(g.field(mesh, "primitives", mp, list)):
        pp = f"{mp}.primitives[{p}]"
        pos = _attribute(g, prim, pp, "POSITION")
        nrm = _attribute(g, prim, pp, "NORMAL", len(pos[0]))
        ws = [w if len(w) else np.zeros(len(pos[1])) for w in morph]
        if any(len(w) != len(pos[1]) for w in ws):
            g.fail(f"{mp}.weights", f"{len(ws[0])} morph weights for {len(pos[1])} targets of {pp}")
        n = len(pos[0])
        jw = _influences(g, prim, pp, n, n_joints) if n_joints is not None else (np.zeros((n, 0), np.int64),) * 2
        parts.append({"rest": _morph(pos, ws[0]), "pos": _morph(pos, ws[1]), "nrm": _morph(nrm, ws[1]),
                      "faces": _faces(g, prim, pp, n), "joints": jw[0], "weights": jw[1].astype(np.float64)})
    k = max(q["joints"].shape[1] for q in parts)
    for q, offset in zip(parts, np.cumsum([0] + [len(q["pos"]) for q in parts])):
        q["faces"] = q["faces"].astype(np.int64) + offset
        q["joints"], q["weights"] = (np.pad(q[key], ((0, 0), (0, k - q[key].shape[1]))) for key in ("joints", "weights"))
    out = {key: np.concatenate([q[key] for q in parts]) for key in ("rest", "pos", "faces", "joints", "weights")}
    out["nrm"] = None if any(q["nrm"] is None for q in parts) else np.concatenate([q["nrm"] for q in parts])
    return out


def posed_meshes(g: Gltf, time: float | None = None, animation: int | str = 0) -> list[PosedMesh]:
    """Every mesh node of the default scene at `time` seconds of `animation` (index or name; None:
    the static pose, no animation). Skinned: posed = sum_k w_k G(joint_k) @ IBM_k @ v and rest = v
    (the mesh node's transform is ignored, spec); unskinned: posed = G(node) @ v, rest = static G(node) @ v."""
    pose = animation_pose(g, time, animation) if time is not None else {}
    rest_world = world_matrices(g)
    world = world_matrices(g, pose) if pose else rest_world
    out = []
    for n in scene_nodes(g):
        node, where = g.doc["nodes"][n], f"nodes[{n}]"
        if "mesh" not in node:
            continue
        mesh, mp = g.item("meshes", node["mesh"], f"{where}.mesh")
        static_w = np.asarray(node.get("weights", mesh.get("weights", [])), np.float64)
        morph = (static_w, np.asarray(pose.get((n, "weights"), static_w), np.float64))
        if "skin" in node:
            mats, joints = skin_matrices(g, node["skin"], world, f"{where}.skin")
            a = _mesh_arrays(g, mesh, mp, morph, len(joints))
            blend = np.zeros((len(a["pos"]), 4, 4))
            for k in range(a["joints"].shape[1]):  # a loop over influence slots, not vertices
                blend += a["weights"][:, k, None, None] * mats[a["joints"][:, k]]
            (posed, normals), rest = _transform(blend, a["pos"], a["nrm"]), a["rest"]
        else:
            joints, a = [], _mesh_arrays(g, mesh, mp, morph, None)
            (posed, normals), rest = _transform(world[n], a["pos"], a["nrm"]), _transform(rest_world[n], a["rest"])[0]
        out.append(PosedMesh(n, g.name("nodes", n), g.name("meshes", node["mesh"]), a["faces"], rest, posed, normals,
                             a["joints"], a["weights"], tuple(g.name("nodes", j) for j in joints)))
    return out
