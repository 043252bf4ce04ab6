"""Mesh extraction time: marching cubes of an SDF, and of a UDF both MeshUDF and the closed offset
shell's outer sheet (the garment path since issue 31, `model.extract.shell`), on cubic grids
(256^3 and a smaller one), with the field evaluated through a default-size network in chunks.
The UDF rows also count each mesh's boundary loops (the open cylinder has 2).

Fields: a sphere SDF and an open-cylinder UDF, each computed as ``analytic(x) + 0 * net(x)`` so
that the timing includes evaluating the default 5x512 identity SIREN / clothing network (and,
for the UDF, its gradients in the narrow band) while the surface stays a known, realistic-size
one (an untrained network has no meaningful zero set). Extraction is narrow-band by default
(`model.extract.band`); the dense evaluation is the named baseline, with a check that both give
the same mesh. Further baselines in the same run: a naive
per-cube Python marching cubes (same table) at 24^3, against ours at 24^3; skimage's marching
cubes on the same grid values when scikit-image is installed. torch + numpy only.

    python benchmarks/extract.py [--device cuda] [--resolutions 128 256] [--repeats 3]
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from core.mesh import boundary_loops  # noqa: E402
from model.extract.band import evaluate_banded  # noqa: E402
from model.extract.grid import GridConfig, evaluate  # noqa: E402
from model.extract.marching import marching_cubes  # noqa: E402
from model.extract.meshops import compact, drop_degenerate, drop_small_components  # noqa: E402
from model.extract.sdf import SDFExtractConfig, extract_sdf  # noqa: E402
from model.extract.tables import CORNERS, EDGE_AXIS, EDGE_ORIGIN, triangle_table  # noqa: E402
from model.extract.udf import UDFExtractConfig, extract_udf  # noqa: E402
from model.nets.clothing import ClothingConfig, ClothingUDF  # noqa: E402
from model.nets.siren import IdentityConfig, IdentitySDF  # noqa: E402


def fields(device, size: str):
    small = size == "small"
    sdf_net = IdentitySDF(IdentityConfig(hidden=128, layers=3) if small else IdentityConfig()).to(device).eval()
    udf_net = ClothingUDF(ClothingConfig(hidden=128, blocks=3) if small else ClothingConfig()).to(device).eval()
    z_i = torch.zeros(1, sdf_net.cfg.code_dim, device=device)
    z_c = torch.zeros(1, udf_net.cfg.code_dim, device=device)

    def sdf(p):
        return p.norm(dim=-1) - 0.5 + 0.0 * sdf_net(p[None], z_i)[0]

    def udf(p):
        r = (p[:, 0] ** 2 + p[:, 1] ** 2).sqrt()
        dz = (p[:, 2].abs() - 0.5).clamp_min(0)
        return ((r - 0.5) ** 2 + dz ** 2 + 1e-12).sqrt() + 0.0 * udf_net(p[None], z_c)[0]
    return sdf, udf


def _away_from_axis(p: np.ndarray) -> np.ndarray:
    """(P, 3) unit directions away from the z axis: the cylinder's outside."""
    d = np.array(p, np.float64)
    d[:, 2] = 0.0
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)


def timed(fn, repeats: int, device) -> tuple[float, object]:
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    out, times = None, []
    for _ in range(repeats):
        sync()
        start = time.perf_counter()
        out = fn()
        sync()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def naive_marching_cubes(values: np.ndarray) -> int:
    """Per-cube Python loop with the same table (the baseline): returns the triangle count."""
    table, counts = triangle_table()
    x, y, z = values.shape
    inside = values < 0
    tris = 0
    verts: dict[tuple, tuple] = {}
    for i in range(x - 1):
        for j in range(y - 1):
            for k in range(z - 1):
                case = sum(int(inside[i + cx, j + cy, k + cz]) << c for c, (cx, cy, cz) in enumerate(CORNERS))
                for t in range(counts[case]):
                    for e in table[case, t]:
                        o = (i + EDGE_ORIGIN[e][0], j + EDGE_ORIGIN[e][1], k + EDGE_ORIGIN[e][2], EDGE_AXIS[e])
                        verts.setdefault(o, o)
                    tris += 1
    return tris


def baselines(repeats: int) -> dict:
    n = 24
    g = np.linspace(-1, 1, n)
    vals = np.sqrt(sum(a ** 2 for a in np.meshgrid(g, g, g, indexing="ij"))) - 0.5
    t_naive, _ = timed(lambda: naive_marching_cubes(vals), 1, torch.device("cpu"))
    t_ours, _ = timed(lambda: marching_cubes(torch.as_tensor(vals, dtype=torch.float32), (-1, -1, -1), 2 / (n - 1)),
                      repeats, torch.device("cpu"))
    row = {"resolution": n, "naive_python_s": round(t_naive, 4), "ours_cpu_s": round(t_ours, 5),
           "speedup": round(t_naive / t_ours, 1)}
    try:
        from skimage.measure import marching_cubes as sk_mc

        t_sk, _ = timed(lambda: sk_mc(vals, 0.0), repeats, torch.device("cpu"))
        row["skimage_s"] = round(t_sk, 5)
    except ImportError:
        row["skimage_s"] = None
    return row


def _same(v, f, v2, f2) -> bool:
    """The banded mesh is the dense one: same faces, vertices within a micrometre."""
    return bool(f.shape == f2.shape and np.array_equal(f, f2) and np.abs(v - v2).max(initial=0) < 1e-6)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--resolutions", type=int, nargs="+", default=[128, 256])
    ap.add_argument("--size", choices=("default", "small"), default="default")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunk", type=int, default=None, help="points per network call (default 262144 cuda, 65536 cpu)")
    args = ap.parse_args()
    device = torch.device(args.device)
    sdf, udf = fields(device, args.size)
    chunk = args.chunk or (262144 if device.type == "cuda" else 65536)
    row: dict = {"benchmark": "extract", "device": str(device) if device.type == "cpu" else torch.cuda.get_device_name(device),
                 "size": args.size, "torch": torch.__version__}
    for res in args.resolutions:
        grid = GridConfig(resolution=res, lo=(-1, -1, -1), hi=(1, 1, 1), chunk=chunk)
        t_eval, values = timed(lambda: evaluate(sdf, grid, device), args.repeats, device)
        t_mc, _ = timed(lambda: marching_cubes(values, grid.lo, grid.spacing), args.repeats, device)
        t_sdf, (v, f) = timed(lambda: extract_sdf(sdf, grid, device=device), args.repeats, device)
        # where the banded SDF extraction's time goes: the banded field, and the host clean-up
        t_band, _ = timed(lambda: evaluate_banded(sdf, grid, device), args.repeats, device)
        raw = [a.cpu().numpy() for a in marching_cubes(values, grid.lo, grid.spacing)]
        t_clean, _ = timed(lambda: drop_small_components(*compact(raw[0], drop_degenerate(*raw)), 0.01),
                           args.repeats, torch.device("cpu"))
        t_udf, (vu, fu) = timed(lambda: extract_udf(udf, grid, device=device), args.repeats, device)
        # the garment path (compose.garment_mesh): the closed offset shell's outer sheet, outward
        # away from the cylinder's axis (a body's blurred mass does this for a garment)
        t_shell, (vs, fs) = timed(lambda: extract_udf(udf, grid, device=device, outward=_away_from_axis),
                                  args.repeats, device)
        # the named baseline: the dense evaluation (every grid point through the network)
        t_sdf_d, (vd, fd) = timed(lambda: extract_sdf(sdf, grid, SDFExtractConfig(band_coarse=1), device), args.repeats, device)
        t_udf_d, (vud, fud) = timed(lambda: extract_udf(udf, grid, UDFExtractConfig(band_coarse=1), device),
                                    args.repeats, device)
        row[f"r{res}"] = {"points": int(np.prod(grid.shape)), "sdf_s": round(t_sdf, 3), "sdf_dense_s": round(t_sdf_d, 3),
                          "sdf_speedup": round(t_sdf_d / t_sdf, 2), "udf_s": round(t_udf, 3),
                          "udf_dense_s": round(t_udf_d, 3), "udf_speedup": round(t_udf_d / t_udf, 2),
                          "sdf_field_eval_dense_s": round(t_eval, 3), "sdf_field_eval_banded_s": round(t_band, 3),
                          "marching_cubes_s": round(t_mc, 4), "host_cleanup_s": round(t_clean, 4),
                          "udf_shell_s": round(t_shell, 3), "udf_shell_over_meshudf": round(t_shell / t_udf, 2),
                          "udf_boundary_loops": boundary_loops(fu), "udf_shell_boundary_loops": boundary_loops(fs),
                          "sdf_faces": int(len(f)), "udf_faces": int(len(fu)), "udf_shell_faces": int(len(fs)),
                          "sdf_same_mesh_as_dense": _same(v, f, vd, fd), "udf_same_mesh_as_dense": _same(vu, fu, vud, fud)}
    row["baseline_r24"] = baselines(args.repeats)
    print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
