"""Scan clean-up before fitting, through pymeshlab (the project's one pymeshlab boundary):

    v, f, n, report = clean_scan(vertices, faces, normals, CleanupConfig())

Real scans come with duplicate vertices (an STL's corners, a photogrammetry tile seam), edges
shared by three or more faces, floating shells of noise (a bit of floor, a stray blob of
points) and a million faces where the fit works on a few hundred thousand samples. Each step is
counted in the report, which `load_scan` puts in `fit.json` (`cleanup`):
1. duplicate vertices merged (exactly coincident; their faces re-indexed), duplicate faces and
   vertices no face uses removed;
2. faces on non-manifold edges removed (the fewest faces that make every edge manifold);
3. shells (connected components) whose bounding-box diagonal is below `min_shell_diagonal` of
   the whole scan's removed, unless that would remove over `max_shell_faces_removed` of the faces
   (then none are: a scan in many pieces is a scan, not noise);
4. decimated by quadric edge collapse to `max_faces` when it has more.
Point clouds get step 1 only (coincident points merged). Vertex normals from the file are kept
where the mesh did not change; they are recomputed from the faces otherwise (None is returned).
Units do not matter: every threshold is relative to the scan's own size.

pymeshlab runs in a child process (`python -m model.fit.cleanup`): its bundled libraries (an
older Embree among them) shadow bpy's once loaded, and `import bpy` then fails in that process
("undefined symbol: rtcGetSceneTraversable"), so a process that cleaned a scan could no longer
rig or export. The child costs about a second per scan.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class CleanupConfig:
    enabled: bool = True
    """False: the scan goes to the fit as read (the report says so)."""
    min_shell_diagonal: float = 0.1
    """Shells smaller than this fraction of the scan's bounding-box diagonal are noise (about
    20 cm for a standing adult: a loose hand of a scan with gaps is larger)."""
    max_shell_faces_removed: float = 0.05
    """Remove small shells only if they hold at most this fraction of the faces."""
    max_faces: int = 400_000
    """Decimate meshes with more faces to this many (the fit samples 200,000 points of it)."""


def clean_scan(vertices: np.ndarray, faces: np.ndarray | None, normals: np.ndarray | None,
               cfg: CleanupConfig = CleanupConfig()) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, dict]:
    """(vertices (V', 3), faces (F', 3) or None, normals (V', 3) or None, report) of a scan
    (vertices (V, 3) in its own units, faces (F, 3) int or None for a point cloud)."""
    if not cfg.enabled:
        return vertices, faces, normals, {"enabled": False}
    import dataclasses
    import json
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory(prefix="nabc_cleanup_") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, vertices=np.asarray(vertices, np.float64),
                 **({} if faces is None else {"faces": np.asarray(faces, np.int64)}))
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[2]),
                                                            os.environ.get("PYTHONPATH", "")])}
        done = subprocess.run([sys.executable, "-m", "model.fit.cleanup", str(src), str(dst),
                               json.dumps(dataclasses.asdict(cfg))], capture_output=True, text=True, env=env)
        if done.returncode != 0:
            raise RuntimeError(f"the scan clean-up (pymeshlab, in a child process) failed: "
                               f"{done.stderr.strip()[-800:]}; pass --no-cleanup to fit the scan as read")
        with np.load(dst) as z:
            out_v = z["vertices"]
            out_f = z["faces"] if "faces" in z else None
        report = json.loads(done.stdout)
    return out_v, out_f, normals if not report["changed"] else None, report


def _clean(vertices: np.ndarray, faces: np.ndarray | None, cfg: CleanupConfig
           ) -> tuple[np.ndarray, np.ndarray | None, dict]:
    """The clean-up itself (the child process's work; see `clean_scan`)."""
    import pymeshlab

    v = np.ascontiguousarray(vertices, np.float64)
    ms = pymeshlab.MeshSet()
    if faces is None:
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v))
    else:
        ms.add_mesh(pymeshlab.Mesh(vertex_matrix=v, face_matrix=np.ascontiguousarray(faces, np.int32)))
    counts = lambda: (ms.current_mesh().vertex_number(), ms.current_mesh().face_number())  # noqa: E731
    report: dict = {"enabled": True, "tool": f"pymeshlab {pymeshlab.__version__}" if hasattr(pymeshlab, "__version__")
                    else "pymeshlab", "vertices_in": len(v), "faces_in": 0 if faces is None else len(faces)}
    before = counts()
    ms.meshing_remove_duplicate_vertices()
    report["duplicate_vertices_merged"] = before[0] - counts()[0]
    if faces is not None:
        before = counts()
        ms.meshing_remove_duplicate_faces()
        report["duplicate_faces_removed"] = before[1] - counts()[1]
        before = counts()
        ms.meshing_repair_non_manifold_edges(method=0)  # 0: remove the fewest faces
        report["non_manifold_faces_removed"] = before[1] - counts()[1]
        report["small_shells"] = _remove_small_shells(ms, cfg)
        before = counts()
        if before[1] > cfg.max_faces:
            ms.meshing_decimation_quadric_edge_collapse(targetfacenum=cfg.max_faces, preservenormal=True,
                                                        preservetopology=True, autoclean=True)
            report["decimated"] = {"from_faces": before[1], "to_faces": counts()[1]}
        else:
            report["decimated"] = None
        before = counts()
        ms.meshing_remove_unreferenced_vertices()
        report["unreferenced_vertices_removed"] = before[0] - counts()[0]
    mesh = ms.current_mesh()
    out_v = mesh.vertex_matrix().astype(np.float64)
    out_f = None if faces is None else mesh.face_matrix().astype(np.int64)
    unchanged = len(out_v) == len(v) and (faces is None or len(out_f) == len(faces))
    report["vertices_out"], report["faces_out"] = len(out_v), 0 if out_f is None else len(out_f)
    report["changed"] = not unchanged
    return out_v, out_f, report


def _remove_small_shells(ms, cfg: CleanupConfig) -> dict:
    """Step 3 (see the module doc): the small shells' count and faces, and whether removed."""
    import pymeshlab

    faces = ms.current_mesh().face_number()
    threshold = pymeshlab.PercentageValue(100.0 * cfg.min_shell_diagonal)
    # count first, on a copy: removing is refused when the small shells hold too much of the scan
    ms.generate_copy_of_current_mesh()
    ms.meshing_remove_connected_component_by_diameter(mincomponentdiag=threshold, removeunref=True)
    small_faces = faces - ms.current_mesh().face_number()
    ms.delete_current_mesh()
    ms.set_current_mesh(0)
    info = {"min_diagonal_fraction": cfg.min_shell_diagonal, "faces": small_faces,
            "removed": bool(small_faces and small_faces <= cfg.max_shell_faces_removed * faces)}
    if info["removed"]:
        ms.meshing_remove_connected_component_by_diameter(mincomponentdiag=threshold, removeunref=True)
    elif small_faces:
        info["kept_because"] = (f"they hold {small_faces / faces:.1%} of the faces, over "
                                f"{cfg.max_shell_faces_removed:.0%}: a scan in pieces, not noise")
    return info


def _main(argv: list[str]) -> None:
    """python -m model.fit.cleanup IN.npz OUT.npz CONFIG_JSON: the cleaned arrays to OUT, the
    report as JSON on stdout."""
    import json

    src, dst, cfg = argv
    with np.load(src) as z:
        v, f = z["vertices"], (z["faces"] if "faces" in z else None)
    out_v, out_f, report = _clean(v, f, CleanupConfig(**json.loads(cfg)))
    np.savez(dst, vertices=out_v, **({} if out_f is None else {"faces": out_f}))
    print(json.dumps(report))


if __name__ == "__main__":
    import sys

    _main(sys.argv[1:])
