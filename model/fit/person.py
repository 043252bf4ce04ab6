"""One person out of a depth frame that shows more than the person (a floor, walls, other
people), from a box around them, as a person detector gives it:

    mask, report = select_person(points, box, up)

1. the floor: the plane, within 25 degrees of level, that most valid points lie on (RANSAC over a
   seeded sample, refined by least squares over its inliers); points less than `floor_gap` above
   it are dropped (the soles go with it: the fit's placement does not need them);
2. what is left inside the box is cut into regions where neighbouring pixels (8-neighbours) are
   less than `max_jump` metres apart in depth: a person in front of a wall or of another person
   is a region of their own. Edge pixels (a neighbour more than `max_jump` away) take no part in
   this: depth sensors blend the depths at a silhouette into "flying" pixels that would bridge
   two people. By default max_jump is 3 cm at up to 2.7 m, growing with the square of the median
   depth of the box's middle third (its columns) beyond: structured-light sensors (Kinect v1) quantise depth in steps of about
   2 cm at 2.7 m that grow so, and one surface's neighbours differ by one step, two people's by
   several (two people 20 cm apart, seen at 2.5 m, joined at 5 cm through a ramp of 2 cm steps);
3. the person is the region with the most pixels in the box's middle third (its columns): a
   detector centres its box on the person, while a wall behind or a person beside fills the sides
   of it as much as the middle. Small regions (under 5% of it) that touch it through edge pixels
   join it: a wrist or an ankle a few pixels wide is all edge, and would cut off the hand or the
   foot; another person, bridged to it by flying pixels, is no small region. Then the edge pixels
   next to it within `max_jump` of it join it.

Everything is seeded: the same frame and box give the same mask.
"""
from __future__ import annotations

import numpy as np

from model.fit.inputs import FitInputError

FLOOR_TILT_DEG = 25.0  # the most a floor may tilt from level in the camera's view


def fit_floor(points: np.ndarray, up: np.ndarray, *, inlier: float = 0.03, tries: int = 300,
              sample: int = 20_000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(unit normal (3,) toward `up`, a point on it (3,), share of the points on it) of the
    floor among points (N, 3) metres, or None when no near-level plane holds 5% of them."""
    rng = np.random.default_rng(seed)
    sub = points[rng.choice(len(points), min(sample, len(points)), replace=False)]
    best, best_count = None, 0
    corners = sub[rng.integers(0, len(sub), (tries, 3))]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normals, axis=1)
    level = np.abs(normals @ up) > np.cos(np.radians(FLOOR_TILT_DEG)) * np.maximum(length, 1e-12)
    for k in np.nonzero((length > 1e-9) & level)[0]:
        n = normals[k] / length[k]
        count = int((np.abs((sub - corners[k, 0]) @ n) < inlier).sum())
        if count > best_count:
            best, best_count = (n, corners[k, 0]), count
    if best is None or best_count < 0.05 * len(sub):
        return None
    on = sub[np.abs((sub - best[1]) @ best[0]) < inlier]
    centre = on.mean(0)
    normal = np.linalg.svd(on - centre, full_matrices=False)[2][2]
    return (normal if normal @ up > 0 else -normal), centre, best_count / len(sub)


_FAR = 1e6  # metres: the depth given to pixels without one
_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def _shifted(a: np.ndarray, dv: int, du: int, fill) -> np.ndarray:
    """a (H, W) moved so that out[v, u] = a[v + dv, u + du], `fill` beyond the border."""
    out = np.full_like(a, fill)
    h, w = a.shape
    out[max(0, -dv):h - max(0, dv), max(0, -du):w - max(0, du)] = a[max(0, dv):h + min(0, dv), max(0, du):w + min(0, du)]
    return out


def _interior(keep: np.ndarray, depth: np.ndarray, max_jump: float) -> np.ndarray:
    """(H, W) bool: the keep (H, W) pixels whose 8 neighbours are all in keep and within max_jump
    metres of their depth (H, W): not on an edge."""
    out = keep.copy()
    for dv, du in _NEIGHBOURS:
        out &= _shifted(keep, dv, du, False) & (np.abs(_shifted(depth, dv, du, _FAR) - depth) < max_jump)
    return out


def _beside(region: np.ndarray, depth: np.ndarray, max_jump: float) -> np.ndarray:
    """(H, W) bool: the pixels with an 8-neighbour in region (H, W) within max_jump of their depth."""
    out = np.zeros_like(region)
    for dv, du in _NEIGHBOURS:
        out |= _shifted(region, dv, du, False) & (np.abs(_shifted(depth, dv, du, _FAR) - depth) < max_jump)
    return out


def _regions(keep: np.ndarray, depth: np.ndarray, max_jump: float) -> np.ndarray:
    """(H, W) int64 region labels (-1 outside keep) joining 8-neighbours of keep (H, W) whose
    depths (H, W) metres differ by less than max_jump."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    h, w = keep.shape
    index = np.arange(h * w).reshape(h, w)
    rows, cols = [], []
    for dv, du in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(0, h - dv), slice(max(0, -du), w - max(du, 0)))
        b = (slice(dv, h), slice(max(du, 0), w + min(du, 0)))
        join = keep[a] & keep[b] & (np.abs(depth[a] - depth[b]) < max_jump)
        rows.append(index[a][join])
        cols.append(index[b][join])
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(r), np.int8), (r, c)), shape=(h * w, h * w))
    labels = connected_components(graph, directed=False)[1].reshape(h, w).astype(np.int64)
    return np.where(keep, labels, -1)


SMALL_REGION = 0.05  # the share of the person's region under which a region touching it joins it
JUMP_M, JUMP_DEPTH_M = 0.03, 2.7  # the default max_jump, and the depth beyond which it grows (module doc)


def select_person(points: np.ndarray, box, up: np.ndarray, *, floor_gap: float = 0.05,
                  max_jump: float | None = None, seed: int = 0,
                  where: str = "depth frame") -> tuple[np.ndarray, dict]:
    """(mask (H, W) bool, report) of the person in box = (u0, v0, u1, v1) pixels (columns u0..u1-1,
    rows v0..v1-1) of a camera-frame point map points (H, W, 3) metres (NaN = no data); up: the
    camera-frame unit vector of the world's up (module doc)."""
    h, w = points.shape[:2]
    try:
        u0, v0, u1, v1 = (int(round(float(x))) for x in box)
    except (TypeError, ValueError):
        raise FitInputError(f"{where}: box={box!r}; pass --box u0 v0 u1 v1 (pixels: left, top, right, bottom)") from None
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)
    if u1 - u0 < 4 or v1 - v0 < 4:
        raise FitInputError(f"{where}: the box {list(box)} covers {max(u1 - u0, 0)}x{max(v1 - v0, 0)} pixels of the "
                            f"{w}x{h} image; pass --box u0 v0 u1 v1 around the person (left, top, right, bottom)")
    valid = np.isfinite(points[..., 2]) & (points[..., 2] > 0)
    keep = np.zeros((h, w), bool)
    keep[v0:v1, u0:u1] = valid[v0:v1, u0:u1]
    if not keep.any():
        raise FitInputError(f"{where}: no valid depth in the box {[u0, v0, u1, v1]}; pass --box around the person")
    middle = np.zeros((h, w), bool)
    third = (u1 - u0) / 3.0
    middle[v0:v1, int(u0 + third):max(int(u1 - third), int(u0 + third) + 1)] = True
    if max_jump is None:
        median = float(np.median(points[..., 2][keep & middle] if (keep & middle).any() else points[..., 2][keep]))
        max_jump = JUMP_M * max(1.0, (median / JUMP_DEPTH_M) ** 2)
    report = {"box": [u0, v0, u1, v1], "max_jump_m": round(max_jump, 4)}
    floor = fit_floor(points[valid], up, seed=seed) if valid.sum() >= 100 else None
    if floor is not None:
        normal, centre, share = floor
        above = np.full((h, w), -np.inf)
        above[valid] = (points[valid] - centre) @ normal
        keep &= above > floor_gap
        tilt = float(np.degrees(np.arccos(min(1.0, abs(float(normal @ up))))))
        report["floor"] = {"normal": np.round(normal, 4).tolist(), "tilt_deg": round(tilt, 2),
                           "share_of_points": round(float(share), 3), "gap_m": floor_gap,
                           "pixels_dropped": int((valid[v0:v1, u0:u1] & ~keep[v0:v1, u0:u1]).sum())}
    else:
        report["floor"] = None
    depth = np.where(valid, points[..., 2], _FAR)  # finite: no inf - inf below
    interior = _interior(keep, depth, max_jump)
    labels = _regions(interior, depth, max_jump)
    found, counts = np.unique(labels[(labels >= 0) & middle], return_counts=True)
    if len(found) == 0:
        raise FitInputError(f"{where}: no valid depth in the middle of the box {report['box']} above the floor; "
                            "pass --box around the person")
    order = np.argsort(-counts)
    core = labels == found[order[0]]
    # the regions joined to it through edge pixels, where small (module doc)
    whole = _regions(keep, depth, max_jump)
    touching = labels[(whole == whole[core][0]) & (labels >= 0)]
    ids, sizes = np.unique(touching, return_counts=True)
    small = ids[sizes < SMALL_REGION * core.sum()]
    core = core | np.isin(labels, small)
    mask = core | (keep & ~interior & _beside(core, depth, max_jump))  # its edge pixels
    report["regions"] = {"in_middle_third": int(len(found)), "person_pixels": int(mask.sum()),
                         "small_regions_joined": int(len(small)), "edge_pixels_added": int(mask.sum() - core.sum()),
                         "person_pixels_in_middle": int(counts[order[0]]),
                         "next_in_middle": int(counts[order[1]]) if len(found) > 1 else 0}
    return mask, report
