"""The input layer of `nabc model fit`: users' scans and depth maps, in whatever units and axes
they come, mapped into our frame (metres, right-handed, Z up, -Y forward, soles at z = -0.819 m)
by measured extents, never by assuming a frame. Every decision goes into `FitInput.report`.

Scans (`load_scan`): meshes (.ply with faces, .obj, .stl, .off, .glb / .gltf) and point clouds (.ply
without faces, .npy (N, 3) or (N, 6) with normals, .xyz text, .pcd). PLY, OBJ and glTF go through our
readers (PLY's per-vertex normals, OBJ's line-level errors, glTF's skins at their static pose);
STL, OFF and PLY variants our reader refuses go through trimesh. Steps:
1. read; drop non-finite rows (and the faces that use them); refuse what is left empty; clean
   up (`model.fit.cleanup`: duplicate vertices, non-manifold edges, small floating shells,
   decimation of very large meshes, each counted in the report);
2. up = the axis of largest robust extent (0.1-99.9 % quantiles), its sign from occupancy: the
   upper half of a standing person (torso, head, arms) fills more voxels than the lower (legs);
3. units = the one of m / cm / mm that makes that extent a standing adult (1.0-2.3 m);
4. facing = front-back axis from the chest band (narrower front-back than across the shoulders
   and arms), its sign from the toes, which stick forward of the ankles; snapped to the nearest
   file axis within 20 degrees; refused with a message naming `facing` when unclear;
5. placed: centred horizontally on the hip band (45-55 % of the height) with the lowest point
   (0.1 % quantile) at the soles' z = -0.819 m: a first guess for the fit's global transform.

Depth maps: `model.fit.depth.load_depth` (it shares this module's frame helpers and types).

Measurements on meshes use area-weighted surface samples, so that dense regions (hands, face)
do not outweigh the rest. Heavy modules (PIL, core.gltf_pose) are imported where used.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core import mesh as meshops
from model.fit.cleanup import CleanupConfig, clean_scan

SOLE_Z = -0.819  # the mean body's soles (metres, our frame)
HEIGHT_RANGE = (1.0, 2.3)  # a standing adult, metres
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_Q = 0.001  # robust extent quantile: a few stray noise points do not set the height
_SNAP_DEG = 20.0
_MIN_CONFIDENCE = 0.5
_MEASURE_SAMPLES = 50_000
_UP_OCCUPANCY = 1.15  # upper/lower occupancy beyond which the up sign counts as decided


class FitInputError(ValueError):
    """Unusable fit input; the message names the file, what is wrong and what to pass."""


@dataclass
class Camera:
    """A pinhole camera placed in our frame (after the same placement as the points)."""
    pose: np.ndarray  # (4, 4) camera (OpenCV: x right, y down, z forward) -> ours, metres
    intrinsics: tuple[float, float, float, float]  # fx, fy, cx, cy in pixels
    size: tuple[int, int]  # (width, height) pixels


@dataclass
class FitInput:
    """Fit data in our frame (metres, Z up, -Y forward, soles at -0.819 m)."""
    points: np.ndarray  # (N, 3) float64
    normals: np.ndarray | None  # (N, 3) unit, or None when the file gives none and has no faces
    faces: np.ndarray | None  # (F, 3) int64 indexing `vertices` (meshes only)
    vertices: np.ndarray | None  # (V, 3) the mesh's vertices (== points unless subsampled)
    to_ours: np.ndarray  # (4, 4) input coordinates (input units; camera frame for depth) -> ours
    source: str  # "scan" | "depth" | "image"
    report: dict = field(default_factory=dict)  # JSON-able: every decision and how it was made
    camera: Camera | None = None  # depth and image only
    mask: np.ndarray | None = None  # (H, W) bool, the person's pixels (depth: those the points come from; image)
    depth: np.ndarray | None = None  # (H, W) float64 metres, 0 where no data (depth only)
    pixels: np.ndarray | None = None  # (N, 2) int64 (row, col) of each point (depth only)
    parts: np.ndarray | None = None  # (H, W) uint8 `model.fit.parsing` parts per pixel (image only; no points)
    picture: np.ndarray | None = None  # (H, W, 3) uint8 the image seen (an image's; an RGB-D frame's colours)


# ---------------------------------------------------------------- shared geometry

def _axis(spec, path: Path, flag: str) -> np.ndarray:
    """(3,) unit vector from 'x' / '+y' / '-z' or a 3-sequence."""
    if isinstance(spec, str):
        s = spec.strip().lower()
        sign, name = (-1.0, s[1:]) if s.startswith("-") else (1.0, s.lstrip("+"))
        if name in ("x", "y", "z"):
            return sign * np.eye(3)[("x", "y", "z").index(name)]
    else:
        v = np.asarray(spec, np.float64).reshape(-1)
        if v.shape == (3,) and np.isfinite(v).all() and np.linalg.norm(v) > 0:
            return v / np.linalg.norm(v)
    raise FitInputError(f"{path}: {flag}={spec!r} is not an axis; pass {flag} as x, y, z, -x, -y, -z or a 3-vector")


def _name(v: np.ndarray) -> str:
    """'+y' for an axis vector, else the rounded vector."""
    i = int(np.argmax(np.abs(v)))
    if abs(abs(v[i]) - 1.0) < 1e-9:
        return ("+" if v[i] > 0 else "-") + "xyz"[i]
    return str(np.round(v, 4).tolist())


def _frame(up: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """(3, 3) rotation R (ours = R @ input) taking `up` to +Z and `forward` (made horizontal) to -Y."""
    ez = up / np.linalg.norm(up)
    ey = -(forward - (forward @ ez) * ez)
    ey /= np.linalg.norm(ey)
    return np.stack([np.cross(ey, ez), ey, ez])


def _extent(x: np.ndarray) -> float:
    lo, hi = np.quantile(x, [_Q, 1 - _Q])
    return float(hi - lo)


def _band(q: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Rows of q (N, 3), z up, whose height above the lowest point is in [lo, hi) of the height."""
    z0, height = np.quantile(q[:, 2], _Q), _extent(q[:, 2])
    h = q[:, 2] - z0
    return q[(h >= lo * height) & (h < hi * height)]


def normalise_points(points: np.ndarray, rotation: np.ndarray, scale: float) -> tuple[np.ndarray, dict]:
    """The placement both loaders share: (to_ours (4, 4), report).

    points (N, 3) in input coordinates and units, representative of the surface (area-weighted
    samples for meshes); rotation (3, 3) input axes -> ours; scale metres per input unit.
    ours = scale * rotation @ p + t, t centring the hip band (45-55 % of the height) horizontally
    and putting the 0.1 % height quantile (the soles) at z = SOLE_Z."""
    q = scale * np.asarray(points, np.float64) @ rotation.T
    hips = _band(q, 0.45, 0.55)
    centre = hips[:, :2].mean(0) if len(hips) else 0.5 * (q[:, :2].min(0) + q[:, :2].max(0))
    m = np.eye(4)
    m[:3, :3] = scale * rotation
    m[:3, 3] = [-centre[0], -centre[1], SOLE_Z - np.quantile(q[:, 2], _Q)]
    return m, {"placement": "centred horizontally on the hip band (45-55 % of the height), lowest point (0.1 % "
                            f"quantile) at z = {SOLE_Z} m: a first guess for the fit's global transform",
               "height_m": round(_extent(q[:, 2]), 4)}


def _apply(m: np.ndarray, p: np.ndarray | None, normals: bool = False) -> np.ndarray | None:
    if p is None:
        return None
    if normals:
        n = p @ m[:3, :3].T
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    return p @ m[:3, :3].T + m[:3, 3]


# ---------------------------------------------------------------- reading scans

def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3)) of an OBJ: `v` and `f` lines, `f a/b/c` corners, negative
    (relative) indices, polygons fan-triangulated; everything else ignored."""
    verts, faces = [], []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for ln, line in enumerate(fh, 1):
            words = line.split()
            try:
                if words and words[0] == "v":
                    verts.append([float(w) for w in words[1:4]] if len(words) >= 4 else [])
                    if not verts[-1]:
                        raise ValueError("a vertex needs x y z")
                elif words and words[0] == "f":
                    idx = [int(w.split("/")[0]) for w in words[1:]]
                    idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                    if len(idx) < 3 or min(idx) < 0 or max(idx) >= len(verts):
                        raise ValueError(f"face {words[1:]} refers to a vertex outside 1..{len(verts)}")
                    faces += [(idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1)]
            except ValueError as e:
                raise FitInputError(f"{path}: line {ln}: {e}; fix or re-export the OBJ") from None
    return np.array(verts, np.float64).reshape(-1, 3), np.array(faces, np.int64).reshape(-1, 3)


def _read_glb(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """All mesh nodes of the default scene at their static pose, concatenated, glTF coordinates."""
    from core.gltf import read_glb
    from core.gltf_pose import posed_meshes

    meshes = posed_meshes(read_glb(path))
    if not meshes:
        raise FitInputError(f"{path}: the glTF scene has no mesh; export the scan as a mesh or pass a .ply/.obj")
    offsets = np.cumsum([0] + [len(m.posed) for m in meshes])[:-1]
    normals = None if any(m.normals is None for m in meshes) else np.concatenate([m.normals for m in meshes])
    return (np.concatenate([m.posed for m in meshes]), np.concatenate([m.faces + o for m, o in zip(meshes, offsets)]),
            normals)


def _read_with_trimesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3), F may be 0) of a mesh file in a format trimesh reads: STL,
    OFF, and PLY variants our reader does not know. An STL's corners are merged into shared
    vertices (it stores each triangle apart); other files keep their vertices as stored."""
    import trimesh

    if not path.is_file():
        raise FitInputError(f"{path}: no such file")
    try:
        loaded = trimesh.load(path, process=path.suffix.lower() == ".stl")
    except Exception as e:  # noqa: BLE001 (trimesh raises many kinds for a damaged or unknown file)
        raise FitInputError(f"{path}: unreadable ({type(e).__name__}: {e}); re-export it as binary PLY, OBJ, "
                            "STL or GLB") from None
    if isinstance(loaded, trimesh.Scene):
        loaded = loaded.to_geometry()
    faces = getattr(loaded, "faces", None)
    return (np.asarray(loaded.vertices, np.float64).reshape(-1, 3),
            np.zeros((0, 3), np.int64) if faces is None else np.asarray(faces, np.int64).reshape(-1, 3))


def _read_columns(path: Path, a: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(points, normals or None) from an (N, 3+) table: columns 3-5 are normals if of unit length."""
    if a.ndim != 2 or a.shape[1] < 3:
        raise FitInputError(f"{path}: expected an (N, 3) or (N, 6) array of x y z [nx ny nz], got shape {a.shape}")
    n = a[:, 3:6] if a.shape[1] >= 6 else None
    unit = n is not None and len(n) > 0 and np.nanmedian(np.abs(np.linalg.norm(n, axis=1) - 1)) < 1e-3
    return a[:, :3].astype(np.float64), (n.astype(np.float64) if unit else None)


def _read_ply_scan(path: Path) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, str]:
    """A PLY by our reader (it keeps the per-vertex normals, which the fit uses), else by trimesh
    (big-endian, faces with more properties than their list, ...); our reader's error when
    neither can read it."""
    from core.meshio import MeshFileError, read_ply

    try:
        v, f, attrs = read_ply(path)
    except MeshFileError as ours:
        if not path.is_file():
            raise
        try:
            v, f = _read_with_trimesh(path)
        except FitInputError:
            raise ours from None
        return v, (f if len(f) else None), None, f"ply {'mesh' if len(f) else 'point cloud'} (read by trimesh)"
    n = np.stack([attrs[k] for k in ("nx", "ny", "nz")], 1) if all(k in attrs for k in ("nx", "ny", "nz")) else None
    return v, (f if len(f) else None), n, "ply mesh" if len(f) else "ply point cloud"


def read_scan_file(path: Path | str) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, str]:
    """(vertices (V, 3) input units, faces (F, 3) or None, normals (V, 3) or None, format name)."""
    from core.gltf import GltfError
    from core.meshio import MeshFileError

    path, ext = Path(path), Path(path).suffix.lower()
    try:
        if ext == ".ply":
            return _read_ply_scan(path)
        if ext in (".stl", ".off"):
            v, f = _read_with_trimesh(path)
            return v, (f if len(f) else None), None, f"{ext[1:]} mesh (read by trimesh)"
        if ext == ".obj":
            v, f = _read_obj(path)
            return v, (f if len(f) else None), None, "obj mesh" if len(f) else "obj point cloud"
        if ext in (".glb", ".gltf"):
            v, f, n = _read_glb(path)
            return v, (f if len(f) else None), n, "gltf mesh (glTF says Y-up metres; measured here all the same)"
        if ext == ".npy":
            v, n = _read_columns(path, np.load(path, allow_pickle=False))
            return v, None, n, "npy point cloud"
        if ext == ".pcd":
            from core.pcd import PcdError, read_pcd

            try:
                cloud = read_pcd(path)
            except PcdError as e:
                raise FitInputError(f"{e}; pass the cloud as PCD (ascii, binary or binary_compressed), PLY or .xyz") from None
            v = cloud.points.reshape(-1, 3)
            return v, None, None, "pcd point cloud" + (" (organised: its image grid dropped)" if cloud.organised else "")
        if ext == ".xyz":
            a = np.loadtxt(path, comments="#", ndmin=2) if path.stat().st_size else np.zeros((0, 3))
            v, n = _read_columns(path, a)
            return v, None, n, "xyz point cloud"
    except (MeshFileError, GltfError) as e:
        raise FitInputError(f"{e}; re-export the scan as binary or ASCII PLY, OBJ, STL or GLB") from None
    except (OSError, ValueError) as e:
        if isinstance(e, FitInputError):
            raise
        raise FitInputError(f"{path}: cannot read: {e}") from None
    if ext in (".png", ".tif", ".tiff", ".exr", ".pgm"):
        raise FitInputError(f"{path}: an image is read as a depth map, which needs --intrinsics fx fy cx cy (and "
                            "--mask or --max-depth); a scan is a .ply, .obj, .stl, .off, .glb, .gltf, .npy, .xyz or .pcd file")
    raise FitInputError(f"{path}: unknown scan format {ext!r}; pass a .ply, .obj, .stl, .off, .glb, .gltf, .npy, "
                        ".xyz or .pcd file")


def _drop_nonfinite(v, f, n):
    """Drop vertices with a NaN/Inf coordinate, the faces using them, and renumber: (v, f, n, dropped)."""
    keep = np.isfinite(v).all(1)
    if keep.all():
        return v, f, n, 0
    if f is not None:
        new = np.cumsum(keep) - 1
        f = new[f[keep[f].all(1)]]
        f = f if len(f) else None
    return v[keep], f, (None if n is None else n[keep]), int((~keep).sum())


def _measure_set(v: np.ndarray, f: np.ndarray | None, rng: np.random.Generator) -> np.ndarray:
    """(M, 3) points to measure on: area-weighted surface samples of a mesh, else the points."""
    if f is not None and meshops.face_normals(v, f)[1].sum() > 0:
        return meshops.surface_points(v, f, *meshops.sample_surface(v, f, _MEASURE_SAMPLES, rng))
    return v if len(v) <= _MEASURE_SAMPLES else v[rng.choice(len(v), _MEASURE_SAMPLES, replace=False)]


# ---------------------------------------------------------------- scan frame detection

def detect_up(points: np.ndarray, path: Path) -> tuple[np.ndarray, dict]:
    """(up (3,) in input axes, report) of a standing person, points (N, 3) in any units: the axis
    of largest robust extent; its sign from occupancy (the upper half fills more voxels). A pose
    whose halves fill about the same space (sitting) is refused with --up named."""
    ext = np.array([_extent(points[:, k]) for k in range(3)])
    i, j = np.argsort(ext)[::-1][:2]
    ratio = ext[i] / max(ext[j], 1e-30)
    if ratio < 1.1:
        raise FitInputError(f"{path}: no clear up axis (extents {np.round(ext, 4).tolist()} in file units; the longest "
                            f"is only {ratio:.2f}x the next, e.g. a T-pose); pass --up (x, y, z, -x, -y or -z)")
    # The sign: a standing person's upper half (torso, head, arms) occupies more space than the
    # lower (two legs): measured on Anny's surface, upper/lower occupied voxels 1.8-2.0 standing
    # or walking, 1.3 with the arms up, ~1.0 sitting. Occupancy, not point counts, so that a
    # scanner's dense face or hands do not decide it (the end slices' widths did, and misread a walk).
    x = points[:, i]
    lo, hi = np.quantile(x, [_Q, 1 - _Q])
    voxel = (hi - lo) / 80
    cells = np.unique(np.floor(points[(x >= lo) & (x <= hi)] / voxel).astype(np.int64), axis=0)
    centre = (cells[:, i] + 0.5) * voxel
    upper = int((centre > hi - 0.45 * (hi - lo)).sum())
    lower = int((centre < lo + 0.45 * (hi - lo)).sum())
    ratio_ul = upper / max(lower, 1)
    if 1 / _UP_OCCUPANCY < ratio_ul < _UP_OCCUPANCY:
        raise FitInputError(f"{path}: the up direction along axis {'xyz'[i]} is unclear (the two halves occupy "
                            f"{upper} and {lower} voxels: sitting or crouching?); pass --up ({'xyz'[i]} or -{'xyz'[i]})")
    up = (1.0 if ratio_ul > 1 else -1.0) * np.eye(3)[i]
    how = (f"largest extent, {ratio:.2f}x the next; sign: the {'+' if ratio_ul > 1 else '-'} half occupies "
           f"{max(ratio_ul, 1 / ratio_ul):.2f}x the space of the other (torso and arms vs legs)")
    return up, {"value": _name(up), "decided_by": how + "; override with --up", "extents": np.round(ext, 6).tolist()}


def _units(height: float, units: str | None, path: Path, up: str) -> tuple[float, dict]:
    """(metres per input unit, report) from the extent `height` (input units) along up."""
    lo, hi = HEIGHT_RANGE
    if units is not None:
        if units not in UNITS:
            raise FitInputError(f"{path}: units={units!r} is unknown; pass --units as one of {list(UNITS)}")
        m = height * UNITS[units]
        note = "" if lo <= m <= hi else f" (outside {lo}-{hi} m: a child, a crop or wrong --units?)"
        return UNITS[units], {"value": units, "decided_by": f"given; height {m:.3f} m{note}", "height_m": round(m, 4)}
    fits = [u for u, s in UNITS.items() if lo <= height * s <= hi]
    if not fits:
        as_m = ", ".join(f"{height * s:.4g} m in {u}" for u, s in UNITS.items())
        raise FitInputError(f"{path}: the extent along {up} is {height:.4g} file units ({as_m}); no unit makes it a "
                            f"standing adult ({lo}-{hi} m); pass --units m|cm|mm (and --up if {up} is not up)")
    return UNITS[fits[0]], {"value": fits[0], "height_m": round(height * UNITS[fits[0]], 4),
                            "decided_by": f"measured extent {height:.4g} along {up}: the only unit giving {lo}-{hi} m"}


def detect_facing(q: np.ndarray) -> tuple[np.ndarray | None, dict]:
    """(forward (3,) horizontal unit vector or None, report) of points q (N, 3) metres, Z up:
    the front-back axis is the chest band's (60-80 % of the height) narrowest horizontal
    direction (shoulders and arms make it wide across); its sign points from the shins (6-12 %)
    to the feet (0-4 %), as the toes stick forward of the ankles. Confidence in [0, 1]."""
    height = _extent(q[:, 2])
    feet, shins, chest = _band(q, 0.0, 0.04), _band(q, 0.06, 0.12), _band(q, 0.60, 0.80)
    if min(len(feet), len(shins), len(chest)) < 20:
        return None, {"confidence": 0.0, "decided_by": "too few points at the feet, shins or chest"}
    toe = feet[:, :2].mean(0) - shins[:, :2].mean(0)
    w, vecs = np.linalg.eigh(np.cov(chest[:, :2].T))
    ratio = float(np.sqrt(max(w[0], 0) / max(w[1], 1e-30)))
    if ratio < 0.8:
        s = float(toe @ vecs[:, 0])
        d, conf = (np.sign(s) or 1.0) * vecs[:, 0], min(1.0, abs(s) / (0.02 * height))
        how = (f"front-back axis from the chest band (depth/width {ratio:.2f}), sign from the toes, "
               f"{100 * abs(s):.1f} cm ahead of the shins")
    else:
        norm = float(np.linalg.norm(toe))
        d, conf = toe / max(norm, 1e-30), 0.6 * min(1.0, norm / (0.02 * height))
        how = f"the toes, {100 * norm:.1f} cm from the shins (the chest band gives no axis: depth/width {ratio:.2f})"
    return np.array([d[0], d[1], 0.0]), {"confidence": round(conf, 3), "decided_by": how}


def _snap(forward: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, str]:
    """forward (3,) input axes, snapped to the nearest file axis perpendicular to up within 20 deg."""
    axes = [s * e for e in np.eye(3) for s in (1.0, -1.0) if abs(e @ up) < 1e-9]
    if axes:
        angles = [np.degrees(np.arccos(np.clip(a @ forward, -1, 1))) for a in axes]
        k = int(np.argmin(angles))
        if angles[k] <= _SNAP_DEG:
            return axes[k], f"snapped to the file axis {_name(axes[k])} ({angles[k]:.1f} deg away)"
    return forward, "kept as measured (no file axis within 20 deg)"


def _facing(meas, up, scale, facing, path) -> tuple[np.ndarray, dict]:
    """(forward (3,) in input axes, report): given, or detected on the measurement points."""
    if facing is not None:
        f = _axis(facing, path, "--facing")
        if abs(f @ up) > 0.99:
            raise FitInputError(f"{path}: --facing {facing} is along --up {_name(up)}; pass a horizontal direction")
        return f, {"value": _name(f), "decided_by": "given", "confidence": 1.0}
    r0 = _frame(up, _perpendicular(up))
    fwd, info = detect_facing(scale * meas @ r0.T)
    if fwd is None or info["confidence"] < _MIN_CONFIDENCE:
        raise FitInputError(f"{path}: cannot tell which way the person faces ({info['decided_by']}, confidence "
                            f"{info['confidence']}); pass --facing, the file axis the person faces (e.g. -y or +z)")
    fwd, snapped = _snap(r0.T @ fwd, up)
    return fwd, {"value": _name(fwd), **info, "decided_by": f"{info['decided_by']}; {snapped}; override with --facing"}


def _perpendicular(up: np.ndarray) -> np.ndarray:
    e = np.eye(3)[int(np.argmin(np.abs(up)))]
    return e - (e @ up) * up


# ---------------------------------------------------------------- scans

def _components(points: np.ndarray, faces: np.ndarray | None, voxel: float = 0.03) -> dict:
    """Connected components, reported only: of the faces (shared edges), else of the points
    (3 cm voxels touching, 26-neighbourhood). points (N, 3) metres."""
    if faces is not None:
        lab = meshops.connected_components(faces, len(points))[np.unique(faces)]
        method = "faces sharing edges (vertices in no face left out)"
    else:
        k = np.floor((points - points.min(0)) / voxel).astype(np.int64)
        dims = k.max(0) + 2
        occ, inv = np.unique(np.ravel_multi_index(k.T, dims), return_inverse=True)
        kk = np.stack(np.unravel_index(occ, dims), 1)
        offs = [o for o in np.ndindex(3, 3, 3) if tuple(np.array(o) - 1) > (0, 0, 0)]
        edges = []
        for o in offs:
            nb = kk + np.array(o) - 1
            ok = (nb >= 0).all(1)
            key = np.ravel_multi_index(nb[ok].T, dims)
            pos = np.minimum(np.searchsorted(occ, key), len(occ) - 1)
            hit = occ[pos] == key
            edges.append(np.stack([np.nonzero(ok)[0][hit], pos[hit]], 1))
        lab = meshops.graph_components(np.concatenate(edges), len(occ))[inv.reshape(-1)]
        method = f"{100 * voxel:.0f} cm voxels touching"
    counts = np.bincount(lab) if len(lab) else np.zeros(1, int)
    counts = counts[counts > 0]
    return {"count": len(counts), "largest_fraction": round(float(counts.max() / counts.sum()), 4), "method": method,
            "note": "after the clean-up (`cleanup`: it removes only shells under its size bar)"}


def _scan_points(v, f, n, max_points, rng):
    """(points, normals, how): the vertices, or max_points area-weighted samples of a mesh /
    uniform ones of a point cloud."""
    if f is not None and n is None:
        n = meshops.vertex_normals(v, f)
    if len(v) <= max_points:
        return v, n, "all points"
    if f is not None:
        face, bary = meshops.sample_surface(v, f, max_points, rng)
        return meshops.surface_points(v, f, face, bary), meshops.face_normals(v, f)[0][face], \
            f"{max_points} area-weighted surface samples (faces kept, indexing `vertices`)"
    idx = np.sort(rng.choice(len(v), max_points, replace=False))
    return v[idx], (None if n is None else n[idx]), f"{max_points} uniform samples of {len(v)}"


def load_scan(path: Path | str, *, units: str | None = None, up=None, facing=None, max_points: int = 200_000,
              seed: int = 0, cleanup: CleanupConfig = CleanupConfig()) -> FitInput:
    """A clothed scan in our frame (see the module docstring for the steps).

    Args:
        path: .ply (mesh or point cloud), .obj, .stl, .off, .glb / .gltf, .npy (N, 3) / (N, 6), .xyz.
        units: "m" | "cm" | "mm" or None (detected from the height).
        up, facing: file axes ("y", "-z", ... or 3-vectors) or None (detected, see the report).
        max_points: subsample above this (area-weighted for meshes, uniform for clouds), `seed`ed.
        cleanup: the clean-up's settings (`CleanupConfig(enabled=False)`: the scan as read).
    """
    path, rng = Path(path), np.random.default_rng(seed)
    v, f, n, fmt = read_scan_file(path)
    n_read = len(v)
    v, f, n, dropped = _drop_nonfinite(v, f, n)
    if len(v) < 10:
        raise FitInputError(f"{path}: {len(v)} points after dropping {dropped} NaN/Inf rows of {n_read}; is it empty?")
    v, f, n, cleaned = clean_scan(v, f, n, cleanup)
    if f is not None and len(f) == 0:
        raise FitInputError(f"{path}: no faces left after the clean-up ({cleaned}); pass --no-cleanup to fit it as read")
    meas = _measure_set(v, f, rng)
    if up is None:
        up_v, up_info = detect_up(meas, path)
    else:
        up_v = _axis(up, path, "--up")
        up_info = {"value": _name(up_v), "decided_by": "given"}
    scale, unit_info = _units(_extent(meas @ up_v), units, path, up_info["value"])
    fwd, facing_info = _facing(meas, up_v, scale, facing, path)
    to_ours, place = normalise_points(meas, _frame(up_v, fwd), scale)
    pts, nrm, how = _scan_points(v, f, n, max_points, rng)
    vertices = _apply(to_ours, v) if f is not None else None
    report = {"file": str(path), "format": fmt, "points_read": n_read, "dropped_nonfinite": dropped,
              "points_kept": len(pts), "sampling": how, "faces": 0 if f is None else len(f), "cleanup": cleaned,
              "units": unit_info, "up": up_info, "facing": facing_info, **place,
              "components": _components(vertices if f is not None else _apply(to_ours, v), f)}
    return FitInput(points=_apply(to_ours, pts), normals=_apply(to_ours, nrm, normals=True), faces=f,
                    vertices=vertices, to_ours=to_ours, source="scan", report=report)
