"""Warp kernels of the mesh queries (imported only by the warp backend of `query.MeshQuery`).

One thread per query point on flat typed arrays. Warp's BVH (float32) picks each point's closest
triangle; the closest point on that triangle is then recomputed in float64 here, so distances
are exact to double round-off unless two triangles are within float32 round-off of each other.
"""
from __future__ import annotations

import warp as wp

wp.config.quiet = True

# Warp's native fast winding number without the closest-point search that its Python builtin
# mesh_query_point_sign_winding_number adds (about 5x the cost).
_WINDING_SNIPPET = "return wp::mesh_query_winding_number(id, p, accuracy);"


@wp.func_native(_WINDING_SNIPPET)
def _mesh_winding_number(id: wp.uint64, p: wp.vec3, accuracy: float) -> float:  # noqa: A002
    ...


@wp.func
def closest_bary(p: wp.vec3d, a: wp.vec3d, b: wp.vec3d, c: wp.vec3d) -> wp.vec3d:
    """Barycentrics of the closest point to p on triangle (a, b, c) by Voronoi regions
    (Ericson 5.1.5); vertex and edge regions give exact zeros (the feature test relies on it)."""
    zero = wp.float64(0.0)
    one = wp.float64(1.0)
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= zero and d2 <= zero:
        return wp.vec3d(one, zero, zero)
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= zero and d4 <= d3:
        return wp.vec3d(zero, one, zero)
    vc = d1 * d4 - d3 * d2
    if vc <= zero and d1 >= zero and d3 <= zero:
        t = d1 / (d1 - d3)
        return wp.vec3d(one - t, t, zero)
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= zero and d5 <= d6:
        return wp.vec3d(zero, zero, one)
    vb = d5 * d2 - d1 * d6
    if vb <= zero and d2 >= zero and d6 <= zero:
        t = d2 / (d2 - d6)
        return wp.vec3d(one - t, zero, t)
    va = d3 * d6 - d5 * d4
    if va <= zero and (d4 - d3) >= zero and (d5 - d6) >= zero:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return wp.vec3d(zero, one - t, t)
    denom = one / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    return wp.vec3d(one - v - w, v, w)


@wp.kernel
def closest_exact(mesh: wp.uint64, points: wp.array(dtype=wp.vec3d), vertices: wp.array(dtype=wp.vec3d),
                  faces: wp.array(dtype=wp.int32), eps: wp.float64, face: wp.array(dtype=wp.int32),
                  bary: wp.array(dtype=wp.vec3d), foot: wp.array(dtype=wp.vec3d),
                  dist: wp.array(dtype=wp.float64), grad: wp.array(dtype=wp.vec3d)):
    """Closest triangle, barycentrics, point, distance and unit direction (p - c) / |p - c|
    (the triangle's unit normal where p lies on it: distance <= eps) of each point."""
    i = wp.tid()
    p = points[i]
    q = wp.mesh_query_point_no_sign(mesh, wp.vec3(p), 1.0e6)
    t = int(-1)
    if q.result:
        t = q.face
    face[i] = t
    if t < 0:
        return
    a = vertices[faces[3 * t]]
    b = vertices[faces[3 * t + 1]]
    c = vertices[faces[3 * t + 2]]
    w = closest_bary(p, a, b, c)
    x = w[0] * a + w[1] * b + w[2] * c
    d = wp.length(p - x)
    bary[i] = w
    foot[i] = x
    dist[i] = d
    if d > eps:
        grad[i] = (p - x) / d
    else:
        grad[i] = wp.normalize(wp.cross(b - a, c - a))


@wp.kernel
def pseudonormal_side(faces: wp.array(dtype=wp.int32), face: wp.array(dtype=wp.int32),
                      bary: wp.array(dtype=wp.vec3d), dist: wp.array(dtype=wp.float64),
                      eps: wp.float64, face_n: wp.array(dtype=wp.vec3d),
                      edge_n: wp.array(dtype=wp.vec3d), vertex_n: wp.array(dtype=wp.vec3d),
                      inside: wp.array(dtype=wp.int32), grad: wp.array(dtype=wp.vec3d)):
    """inside[i] = 1 if the direction grad[i] = (p - c)/|p - c| points against the pseudonormal
    of the feature (vertex, edge of corners k, k+1, or face) the closest point lies on; grad[i] is
    turned into the signed distance's gradient (flipped inside; the pseudonormal on the surface)."""
    i = wp.tid()
    t = face[i]
    w = bary[i]
    zero = wp.float64(0.0)
    n = face_n[t]
    if w[0] == zero and w[1] == zero:
        n = vertex_n[faces[3 * t + 2]]
    elif w[1] == zero and w[2] == zero:
        n = vertex_n[faces[3 * t]]
    elif w[0] == zero and w[2] == zero:
        n = vertex_n[faces[3 * t + 1]]
    elif w[2] == zero:
        n = edge_n[3 * t]
    elif w[0] == zero:
        n = edge_n[3 * t + 1]
    elif w[1] == zero:
        n = edge_n[3 * t + 2]
    g = grad[i]
    inside[i] = 0
    if dist[i] <= eps:  # on the surface: no direction; the outward pseudonormal
        grad[i] = n
    elif wp.dot(g, n) < zero:
        inside[i] = 1
        grad[i] = -g


@wp.kernel
def winding_number(mesh: wp.uint64, points: wp.array(dtype=wp.vec3), accuracy: float,
                   out: wp.array(dtype=float)):
    """out[i] = the fast winding number (Barill et al. 2018) of the mesh at points[i]."""
    i = wp.tid()
    out[i] = _mesh_winding_number(mesh, points[i], accuracy)


@wp.kernel
def self_intersecting(mesh: wp.uint64, vertices: wp.array(dtype=wp.vec3d), faces: wp.array(dtype=wp.int32),
                      pad: float, first: int, flags: wp.array(dtype=wp.int32)):
    """flags[i] = 1 if triangle t = first + i crosses another triangle with which it shares no
    corner (`first`: the start of this launch's slice of the triangles)."""
    i = wp.tid()
    t = first + i
    a, b, c = faces[3 * t], faces[3 * t + 1], faces[3 * t + 2]
    va, vb, vc = vertices[a], vertices[b], vertices[c]
    lo = wp.min(wp.min(wp.vec3(va), wp.vec3(vb)), wp.vec3(vc)) - wp.vec3(pad, pad, pad)
    hi = wp.max(wp.max(wp.vec3(va), wp.vec3(vb)), wp.vec3(vc)) + wp.vec3(pad, pad, pad)
    query = wp.mesh_query_aabb(mesh, lo, hi)
    other = int(0)
    hit = int(0)
    while wp.mesh_query_aabb_next(query, other):
        x, y, z = faces[3 * other], faces[3 * other + 1], faces[3 * other + 2]
        shared = (x == a or x == b or x == c or y == a or y == b or y == c or z == a or z == b or z == c)
        if other != t and not shared:
            if wp.intersect_tri_tri(va, vb, vc, vertices[x], vertices[y], vertices[z]) != 0:
                hit = 1
    flags[i] = hit
