"""Marching-cubes tables, derived here from first principles (no copied table).

Cube corners c = cx + 2 cy + 4 cz (offsets (cx, cy, cz) in {0, 1}^3); a case is the 8-bit mask of
the corners that are *inside* (value < level). For every case:

1. On each of the 6 cube faces, walk the 4 corners counter-clockwise about the outward normal.
   Every run of consecutive inside corners is cut off by one segment, from the crossing where
   the walk goes outside -> inside to the crossing where it goes inside -> outside. An
   ambiguous face (inside corners diagonal) therefore always separates its inside corners; the
   rule depends only on that face's corner signs, so two cubes sharing a face cut it the same
   way and the mesh is watertight.
2. Each crossing (a cube edge) lies on exactly two faces and starts one segment and ends
   another, so the segments chain into closed loops, oriented with the outside on their left
   seen from outside the cube.
3. Each loop is triangulated keeping its orientation, so the right-hand normals point from
   inside to outside (towards larger values: outward for an SDF). Among the loop's
   triangulations we take the one (dynamic programming, minimum weight) whose diagonals avoid
   joining two crossings on the same cube face (such a diagonal could be made again by the
   neighbouring cube, giving an edge with four triangles), then the shortest diagonals.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

CORNERS = np.array([[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)], dtype=np.int64)


def _edges() -> tuple[np.ndarray, np.ndarray, dict[tuple[int, int], int]]:
    """The 12 cube edges: origin corner offset (12, 3), axis (12,) and corner pair -> edge id."""
    origins, axes, lookup = [], [], {}
    for axis in range(3):
        for c in range(8):
            if CORNERS[c, axis] == 0:
                d = c | (1 << axis)
                lookup[(c, d)] = lookup[(d, c)] = len(axes)
                origins.append(CORNERS[c])
                axes.append(axis)
    return np.array(origins), np.array(axes), lookup


EDGE_ORIGIN, EDGE_AXIS, _EDGE_OF = _edges()


def _face_cycles() -> list[list[int]]:
    """For each face, its 4 corners counter-clockwise about the outward normal."""
    cycles = []
    for axis in range(3):
        u, v = (axis + 1) % 3, (axis + 2) % 3  # (u, v, axis) is right-handed
        for side in (0, 1):
            ring = []
            for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                bits = {axis: side, u: du, v: dv}
                ring.append(bits[0] + 2 * bits[1] + 4 * bits[2])
            cycles.append(ring if side == 1 else ring[::-1])
    return cycles


def _segments(case: int) -> dict[int, int]:
    """Directed face segments of a case as {start edge: end edge}."""
    inside = [(case >> c) & 1 == 1 for c in range(8)]
    nxt: dict[int, int] = {}
    for ring in _face_cycles():
        for k in range(4):
            a, b = ring[k - 1], ring[k]
            if not inside[a] and inside[b]:  # a run of inside corners starts at ring[k]
                start = _EDGE_OF[(a, b)]
                m = k
                while inside[ring[m % 4]]:
                    m += 1
                end = _EDGE_OF[(ring[(m - 1) % 4], ring[m % 4])]
                nxt[start] = end
    return nxt


def _loops(case: int) -> list[list[int]]:
    nxt = _segments(case)
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, e = [], start
        while e not in seen:
            seen.add(e)
            loop.append(e)
            e = nxt[e]
        loops.append(loop)
    return loops


def _edge_faces() -> list[set[int]]:
    """The two face ids (axis * 2 + side) of each cube edge."""
    out = []
    for origin, axis in zip(EDGE_ORIGIN, EDGE_AXIS):
        out.append({int(a) * 2 + int(origin[a]) for a in range(3) if a != axis})
    return out


def _triangulate_loop(loop: list[int]) -> list[tuple[int, int, int]]:
    """Minimum-weight triangulation of an oriented loop of edge ids (order kept)."""
    k = len(loop)
    faces = _edge_faces()
    mid = EDGE_ORIGIN + 0.5 * np.eye(3)[EDGE_AXIS]

    def weight(i: int, j: int) -> float:
        if (j - i) % k in (1, k - 1):
            return 0.0  # a loop side, not a diagonal
        shared = bool(faces[loop[i]] & faces[loop[j]])
        return 100.0 * shared + float(np.linalg.norm(mid[loop[i]] - mid[loop[j]]))

    # cost[i][j]: best triangulation of the sub-polygon loop[i..j]; split[i][j] its apex.
    cost = [[0.0] * k for _ in range(k)]
    split = [[-1] * k for _ in range(k)]
    for span in range(2, k):
        for i in range(k - span):
            j = i + span
            cost[i][j], split[i][j] = min(
                (cost[i][m] + cost[m][j] + weight(i, m) + weight(m, j), m) for m in range(i + 1, j))
    tris: list[tuple[int, int, int]] = []

    def emit(i: int, j: int) -> None:
        if j - i < 2:
            return
        m = split[i][j]
        tris.append((loop[i], loop[m], loop[j]))
        emit(i, m)
        emit(m, j)
    emit(0, k - 1)
    return tris


@lru_cache(maxsize=1)
def triangle_table() -> tuple[np.ndarray, np.ndarray]:
    """(256, T, 3) int64 local edge ids of each case's triangles (-1 padding) and (256,) counts."""
    per_case = []
    for case in range(256):
        tris = []
        for loop in _loops(case):
            tris += _triangulate_loop(loop)
        per_case.append(tris)
    t_max = max(len(t) for t in per_case)
    table = -np.ones((256, t_max, 3), dtype=np.int64)
    for case, tris in enumerate(per_case):
        if tris:
            table[case, :len(tris)] = tris
    return table, np.array([len(t) for t in per_case], dtype=np.int64)
