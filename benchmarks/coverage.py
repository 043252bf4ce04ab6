"""Coverage benchmark of the garment pipeline: which garment programs drape and pose on which
bodies at the product's default gates. Prints one JSON line.

Grid: every garment type (pipeline.patterns.GARMENT_TYPES) x `--designs` designs drawn per type
(sample_designs with a one-type block and a generator from (seed, type)) x a body set at the
phenotype extremes (gender 0/1, height and weight 0.1/0.9, adult age; neutral identity) x named
poses. Each (type, design, body) cell does what the product stages do, with their defaults:
pattern + box mesh (pipeline/patterns/stage.py: validation, placement, the inside-body check),
drape (DrapeConfig(); on a simulation failure, an exception or a failed quality gate one retry
with `pipeline.sim.stage.safer` settings), garment_metrics + check_quality(QualityThresholds()),
then, if the drape passed, the pose stage's pose_and_judge(PoseConfig()) at every pose (a failed pose
retried with self-contact or a longer budget, as its failure calls for) and the same gate per pose.

Figures: pass rates per garment type, body and pose, overall drape / pose / end-to-end rates,
failure counts by kind (the gate's metric name, "not settled", "explosion", "nan", "pattern
error", ...), median seconds per drape call and per posed sample, the grid size. Baseline in the
same run: the default T-shirt (design_from_dict({"type": "tshirt"})) draped on the mean body
(all phenotypes 0.5); every cell's drape time is reported relative to it.

Outputs in --out (git-ignored runs/ by default): coverage.json (summary + every cell's metrics and
reasons), drape_sheet.png (rows type/design, columns body; red border + reason = failed),
pose_sheet.png (rows type/design, columns body x pose), cells/<cell>/ (the cache: cell.json,
garment.npz, thumbnails). A rerun skips finished cells whose inputs (design, body, edge length,
device, frame budgets, poses, the simulator and pattern sources) are unchanged.

    python benchmarks/coverage.py                                   # CPU default: 9 types x 1 x 4 bodies, walk
    python benchmarks/coverage.py --types tshirt --bodies 1 --poses walk --edge-length 0.03 --quick   # develop
    python benchmarks/coverage.py --full --device cuda --workers 4  # GPU: 9 x 3 designs x 9 bodies x 4 poses
    python benchmarks/coverage.py --types none --garmentcode DIR --gc-bodies 2   # imported patterns only
    bash benchmarks/coverage_device.sh 540 --bodies 2 --poses walk,sit,arms_up --garmentcode DIR   # 16 CPU cores
    options: --designs K --bodies N|name,name --poses walk,sit,arms_up --types tshirt,skirt|none --seed 0
             --device cpu|cuda --edge-length 0.01 --workers N --out DIR --quick --reuse-stale
             --garmentcode FILE|DIR ... --gc-bodies N|names --gc-poses none|walk,... --cached-only

Imported row (--garmentcode): every GarmentCode file given (or every *.json in a folder given),
through the patterns stage's own import onto each body (`pipeline.patterns.imported`: validation
with the imported seam tolerance, the frame mapping, the waistline of lower garments, the box
mesh), then the same drape, retry and gate; drape only unless --gc-poses. Its figures are
reported apart ("imported" in the JSON, imported_drape_sheet.png) and keyed on the file's
content, never its path. The project ships no third-party files: fetch GarmentCode's own
(assets/Patterns/*_specification.json of maria-korosteleva/GarmentCode, and the 2021 dataset's
templates, data_generation/Patterns/*/*.json of maria-korosteleva/Garment-Pattern-Generator).

Cost (measured on the shared 2-core CPU machine, load ~2): a T-shirt box mesh at 0.01 m has ~7.1k
vertices and steps at ~0.9 s per frame (0.03 m: ~0.8k vertices, ~0.11 s per frame); a default drape
is at most 90 sew + 200 settle frames and the `safer` retry (self-contact on, 300 settle frames)
costs ~2-3x, so at 0.01 m a failing cell
can take ~15 min on the CPU: the default grid there is hours, not minutes; run it with --workers
on the GPU machine, or pass a coarser --edge-length on the CPU (coarse meshes fail the gates
more often: compare like with like). The cache makes every run resumable (Ctrl-C and rerun).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing
import os
import re
import statistics
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))
os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))

import numpy as np  # noqa: E402

CELL_VERSION = 1  # bump when a cell's procedure changes (invalidates the cache)
ADULT = 0.7  # Anny age: 2/3 young adult, 1 old
#: Body set, in the order --bodies N takes them: the first four are a half fraction of the 2^3
#: (gender x height x weight) corners, so four bodies still reach every extreme of every factor
#: for both genders; then the other four corners, then the mean body.
BODIES: dict[str, dict[str, float]] = {
    "m_short_thin": {"gender": 0.0, "height": 0.1, "weight": 0.1},
    "m_tall_heavy": {"gender": 0.0, "height": 0.9, "weight": 0.9},
    "f_short_heavy": {"gender": 1.0, "height": 0.1, "weight": 0.9},
    "f_tall_thin": {"gender": 1.0, "height": 0.9, "weight": 0.1},
    "m_short_heavy": {"gender": 0.0, "height": 0.1, "weight": 0.9},
    "m_tall_thin": {"gender": 0.0, "height": 0.9, "weight": 0.1},
    "f_short_thin": {"gender": 1.0, "height": 0.1, "weight": 0.1},
    "f_tall_heavy": {"gender": 1.0, "height": 0.9, "weight": 0.9},
    "mean": {"age": 0.5},
}
DEFAULTS = {"designs": 1, "bodies": "4", "poses": "walk"}
FULL = {"designs": 3, "bodies": str(len(BODIES)), "poses": "t_pose,walk,sit,arms_up"}
REFERENCE = {"type": "tshirt"}  # every field at its default
DRAPE_PX, POSE_PX = 240, 200  # thumbnail heights
RECORD_KEYS = ("key", "code", "type", "design_id", "design", "body", "beta_s", "reference")


def beta_of(name: str) -> list[float]:
    from model.body.spaces import SHAPE_LABELS

    shape = {"age": ADULT, **BODIES[name]}
    return [float(shape.get(label, 0.5)) for label in SHAPE_LABELS]


def sim_configs(quick: bool):
    """(DrapeConfig, PoseConfig): the product defaults, or reduced frame budgets (--quick)."""
    from pipeline.sim import PoseConfig
    from pipeline.sim.stage import DrapeStageConfig, PoseStageConfig

    drape_cfg, pose_cfg = DrapeStageConfig().sim, PoseStageConfig().sim
    if quick:
        drape_cfg = replace(drape_cfg, sew=replace(drape_cfg.sew, max_frames=40, close_frames=20, lower_frames=15),
                            settle=replace(drape_cfg.settle, max_frames=60, min_frames=15))
        pose_cfg = PoseConfig(frames=20, settle_frames=30, min_settle_frames=5, drape=drape_cfg)
    return drape_cfg, pose_cfg


def code_fingerprint() -> str:
    """sha256 of the sources a cell's result depends on (simulator, patterns, body model)."""
    h = hashlib.sha256(str(CELL_VERSION).encode())
    for folder in ("pipeline/sim", "pipeline/patterns", "model/body"):
        for p in sorted((REPO / folder).rglob("*.py")):
            h.update(str(p.relative_to(REPO)).encode() + p.read_bytes())
    return h.hexdigest()


def cache_hit(rec: dict, spec: dict) -> bool:
    """A cached cell is reused if its inputs match and it ran on the same simulator / pattern /
    body sources (or --reuse-stale)."""
    return rec.get("key") == spec["key"] and (rec.get("code") == spec["code"] or spec["reuse_stale"])


def failure_kind(reason: str) -> str:
    """The kind of a failure reason: the gate's metric name, 'not settled', 'explosion', ..."""
    r = reason.strip()
    for prefix in ("quality gate: ", "simulation failed: "):
        r = r[len(prefix):] if r.startswith(prefix) else r
    gate = re.search(r" > \S+ \((\w+)\)$", r)  # check_quality: "<value> <what> > <limit> (<metric>)"
    if gate:
        return gate.group(1)
    if r.startswith("not settled"):
        return "not settled"
    head = r.split(":", 1)[0]
    return head if ":" in r and len(head) <= 40 else r[:40]


# ---------------------------------------------------------------- worker side (one process per worker)
_STATE: dict = {}


def init_worker(device: str, edge: float, quick: bool, threads: int) -> None:
    """Load the body model and warm the simulator up (kernel loading) once per process."""
    import torch

    torch.set_num_threads(max(1, threads))
    body = make_body("mean")
    _, box = make_box(REFERENCE, body, edge)
    from pipeline.sim import drape

    cfg, _ = sim_configs(True)
    tiny = replace(cfg, sew=replace(cfg.sew, max_frames=2, close_frames=1, lower_frames=1),
                   settle=replace(cfg.settle, max_frames=2, min_frames=1))
    drape(box, body["sim"], tiny, device)


def make_body(name: str) -> dict:
    """As the bodies stage builds it: rest mesh, joints, measurements, landmarks, the SimBody."""
    if name in _STATE.setdefault("bodies", {}):
        return _STATE["bodies"][name]
    import torch

    from model.body.measure import measure
    from model.body.spaces import POSE_JOINTS
    from model.body.threads import one_torch_thread
    from pipeline.bodies.artifact import body_model
    from pipeline.patterns import landmarks_from_joints
    from pipeline.sim import SimBody

    model = body_model()
    beta = np.array(beta_of(name), np.float64)
    with torch.no_grad(), one_torch_thread():  # as the bodies stage: the same bytes with any --workers
        out = model.rest(beta[None])
    v, j = out.vertices[0].double().cpu().numpy(), out.rest_joints[0].double().cpu().numpy()
    m = {k: round(float(x), 6) for k, x in measure(v, model.faces, j).items()}
    body = {"v": v, "shell": np.asarray(model.shell_faces, np.int64), "measurements": m,
            "landmarks": landmarks_from_joints(POSE_JOINTS, j), "sim": SimBody.from_model(model, beta)}
    _STATE["bodies"][name] = body
    return body


def make_box(design: dict, body: dict, edge: float):
    """(pattern, box mesh) as the patterns stage makes them; raises on a pattern error. An
    imported design ({"type": "garmentcode", "path": ...}) goes through the stage's own import
    onto the body (validation, frame mapping, waistline, box mesh), the others are drafted."""
    from pipeline.patterns import (BoxMeshConfig, PlacementConfig, ValidationConfig, build_box_mesh, build_pattern,
                                   validate_pattern)
    from pipeline.patterns.stage import PatternsConfig

    pc = PatternsConfig(edge_length=edge)
    if design["type"] == "garmentcode":
        from pipeline.patterns.imported import imported_box_mesh

        pattern, box, _ = imported_box_mesh(design["path"], body["v"], body["shell"], body["landmarks"], pc)
        return pattern, box
    pattern = build_pattern(design, body["measurements"])
    validate_pattern(pattern, ValidationConfig(length_tol=pc.stitch_tolerance))
    return pattern, build_box_mesh(pattern, body["v"], body["shell"], body["landmarks"],
                                   BoxMeshConfig(edge_length=edge, max_vertices=pc.max_vertices,
                                                 placement=PlacementConfig(clearance=pc.clearance)))


def pattern_box(design: dict, body: dict, edge: float) -> tuple[object, dict | None]:
    """(box mesh, None), or (None, {reason, kind}) where the patterns stage would reject the sample:
    a pattern / triangulation error, box-mesh vertices starting inside the body, or a panel not
    wrapped around its body part (the wrap gate)."""
    import igl

    from pipeline.patterns.wrapgate import wrap_issues

    try:
        pattern, box = make_box(design, body, edge)
    except Exception as exc:  # noqa: BLE001 - PatternError, TriangulationError, ValueError (measurements)...
        return None, {"reason": f"pattern error: {type(exc).__name__}: {exc}"[:300], "kind": "pattern error"}
    inside = int((igl.winding_number(body["v"], body["shell"], box.vertices) > 0.5).sum())
    if inside:
        return None, {"reason": f"pattern error: {inside} box-mesh vertices start inside the body",
                      "kind": "pattern inside body"}
    reasons, _ = wrap_issues(pattern, box, body["landmarks"])
    if reasons:
        return None, {"reason": "pattern error: " + "; ".join(reasons)[:300], "kind": "pattern not wrapped"}
    return box, None


def _jsonable(d: dict) -> dict:
    return json.loads(json.dumps(d, default=float))


def drape_with_retry(box, body: dict, cfg, device: str) -> tuple[dict, object]:
    """The drape stage's two attempts (default, then `safer`); (record, last DrapeResult)."""
    from pipeline.sim import QualityThresholds, drape, judge_drape
    from pipeline.sim.stage import safer

    attempts, res = [], None
    for attempt, settings in enumerate((cfg, safer(cfg))):
        t0 = time.perf_counter()
        try:
            res = drape(box, body["sim"], settings, device=device)
        except Exception as exc:  # noqa: BLE001 - the stage retries any exception too
            reason = f"exception: {type(exc).__name__}: {exc}"[:300]
            attempts.append({"settings": ("default", "safer")[attempt], "ok": False, "reason": reason,
                             "seconds": time.perf_counter() - t0})
            continue
        seconds = time.perf_counter() - t0
        ok, reason, metrics = judge_drape(res, body["sim"].rest_vertices, body["shell"], QualityThresholds(),
                                          attempt=attempt)
        attempts.append({"settings": ("default", "safer")[attempt], "ok": ok, "reason": reason, "seconds": seconds,
                         "metrics": _jsonable(metrics)})
        if ok or metrics.get("broken_start"):  # the stage does not retry a tangled start either
            break
    for a in attempts:
        a["kind"] = "ok" if a["ok"] else failure_kind(a["reason"])
    last = attempts[-1]
    return {"ok": last["ok"], "reason": last["reason"], "kind": last["kind"], "attempts": attempts,
            "seconds": sum(a["seconds"] for a in attempts), "rescued_by_retry": last["ok"] and len(attempts) > 1}, res


def pose_cells(garment, body: dict, names: list[str], cfg, device: str, seed: int) -> tuple[dict, list]:
    """The pose stage on one drape: all poses as worlds of one model, the gate per pose."""
    from pipeline.dag.keys import rng_for
    from pipeline.sim import QualityThresholds
    from pipeline.sim.posing import pose_and_judge
    from pipeline.sim.stage import PoseStageConfig, _targets

    targets = _targets(PoseStageConfig(poses=tuple(names)), lambda s: rng_for(seed, f"pose#{s}", ""))
    t0 = time.perf_counter()
    try:
        frames, entries = pose_and_judge(garment, body["sim"], targets, cfg, body["shell"], QualityThresholds(),
                                         device=device)
    except Exception as exc:  # noqa: BLE001
        reason = f"exception: {type(exc).__name__}: {exc}"[:300]
        return {n: {"ok": False, "reason": reason, "kind": failure_kind(reason), "seconds": 0.0} for n in names}, []
    per_pose = (time.perf_counter() - t0) / max(1, len(frames))
    out = {}
    for f in frames:
        entry = {**entries[f.name], "seconds": per_pose}
        entry["kind"] = "ok" if entry["ok"] else failure_kind(entry["reason"])
        out[f.name] = _jsonable(entry)
    return out, frames


def run_cell(spec: dict) -> dict:
    """One (type, design, body) cell: pattern, drape (+ retry), poses; cached in spec['dir']."""
    from contact_sheet import save_image, thumbnail

    from pipeline.sim import ClothMesh

    cell_dir = Path(spec["dir"])
    cell_dir.mkdir(parents=True, exist_ok=True)
    path = cell_dir / "cell.json"
    rec = json.loads(path.read_text()) if path.exists() else {}
    if not cache_hit(rec, spec):
        rec = {k: spec[k] for k in RECORD_KEYS}
    body = make_body(spec["body"])
    device, (drape_cfg, pose_cfg) = spec["device"], sim_configs(spec["quick"])
    garment = None
    if "drape" not in rec:
        t0 = time.perf_counter()
        box, failed = pattern_box(spec["design"], body, spec["edge"])
        rec["pattern_s"], cloth = time.perf_counter() - t0, None
        if failed:
            rec["drape"] = {"ok": False, **failed, "attempts": [], "seconds": 0.0}
        else:
            rec["box_vertices"] = int(len(box.vertices))
            rec["drape"], res = drape_with_retry(box, body, drape_cfg, device)
            if res is not None:
                garment, cloth = res.garment, (res.garment.vertices, res.garment.faces)
                if rec["drape"]["ok"]:
                    garment.write_npz(cell_dir / "garment.npz")
        img = thumbnail(body["v"], body["shell"], *(cloth or (None, None)), spec["drape_bounds"], DRAPE_PX)
        save_image(cell_dir / "drape", img)
        rec["poses"] = {}
    rec.setdefault("poses", {})
    todo = [p for p in spec["poses"] if p not in rec["poses"]]
    if todo and not rec["drape"]["ok"]:
        rec["poses"].update({p: {"ok": None, "reason": "skipped: drape failed", "kind": "skipped"} for p in todo})
    elif todo:
        garment = garment or ClothMesh.read_npz(cell_dir / "garment.npz")
        from pipeline.sim.stage import with_drape_settings

        drape_metrics = (rec["drape"].get("attempts") or [{}])[-1].get("metrics", {})
        settings = with_drape_settings(pose_cfg, drape_metrics)
        # On the CPU a pose's world is bit-exact whatever its batch (tests/pipeline/sim), so a cell
        # poses all at once as the stage does; on the GPU a batched world's result still depends on
        # its batch (issue [3/7]), so there each pose is its own model, as the CPU would pose it.
        groups = [todo] if device == "cpu" else [[p] for p in todo]
        results, frames = {}, []
        for names in groups:
            r, f = pose_cells(garment, body, names, settings, device, spec["seed"])
            results.update(r)
            frames += f
        for f in frames:
            img = thumbnail(f.body_vertices, body["shell"], f.garment_vertices, garment.faces,
                            spec["pose_bounds"][f.name], POSE_PX)
            save_image(cell_dir / f"pose_{f.name}", img)
        rec["poses"].update(results)
    path.write_text(json.dumps(rec, indent=1, sort_keys=True, default=float) + "\n")
    return rec


# ---------------------------------------------------------------- main side
def parse_args(argv=None):
    from pipeline.patterns.stage import PatternsConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, help=f"sampled designs per type (default {DEFAULTS['designs']})")
    ap.add_argument("--bodies", help=f"N (the first N of {list(BODIES)}) or names (default {DEFAULTS['bodies']})")
    ap.add_argument("--poses", help=f"comma-separated named poses, or 'none' (default {DEFAULTS['poses']})")
    ap.add_argument("--types", default="all", help="comma-separated garment types (default all; none: only the "
                                                   "--garmentcode rows)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--edge-length", type=float, default=PatternsConfig().edge_length,
                    help="box-mesh edge length (m); the product default, coarser for a quick run")
    ap.add_argument("--workers", type=int, default=1, help="cells in parallel processes (spawn)")
    ap.add_argument("--seed", type=int, default=0, help="root seed of the design draws")
    ap.add_argument("--out", default=str(REPO / "runs" / "coverage"), help="output and cache folder")
    ap.add_argument("--full", action="store_true", help=f"the GPU grid: {FULL}")
    ap.add_argument("--garmentcode", nargs="*", default=[], metavar="PATH",
                    help="GarmentCode pattern files or folders of them (*.json): an 'imported' row per file, "
                         "through the patterns stage's own import onto each body")
    ap.add_argument("--gc-bodies", help="bodies of the imported rows: N or names (default: --bodies)")
    ap.add_argument("--gc-poses", default="none", help="poses of the imported rows (default none: drape only)")
    ap.add_argument("--reuse-stale", action="store_true", help="reuse cached cells made by other versions of "
                                                                 "pipeline/sim, pipeline/patterns or model/body")
    ap.add_argument("--cached-only", action="store_true",
                    help="run nothing: summarise and draw the finished cells of the cache (after a stopped run, "
                         "or on a machine other than the one that ran them); the others count as not run")
    ap.add_argument("--quick", action="store_true", help="reduced frame budgets (developing only, not the gates' "
                                                         "real conditions)")
    args = ap.parse_args(argv)
    for k, v in (FULL if args.full else DEFAULTS).items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    return args


def plan(args) -> tuple[list[dict], list[str], list[str]]:
    """(cell specs, body names, pose names); the reference cell comes first."""
    from model.body.poses import POSE_NAMES
    from pipeline.dag.keys import content_key, rng_for
    from pipeline.patterns import GARMENT_TYPES, design_from_dict, sample_designs

    types = list(GARMENT_TYPES) if args.types == "all" else [] if args.types == "none" else args.types.split(",")
    bad = [t for t in types if t not in GARMENT_TYPES]
    bodies = list(BODIES)[: int(args.bodies)] if args.bodies.isdigit() else args.bodies.split(",")
    poses = pose_list(args.poses)
    if bad or any(b not in BODIES for b in bodies) or any(p not in POSE_NAMES for p in poses):
        sys.exit(f"unknown types/bodies/poses; types {list(GARMENT_TYPES)}, bodies {list(BODIES)}, "
                 f"poses {list(POSE_NAMES)}")
    fp, out = code_fingerprint(), Path(args.out)
    common = {"edge": args.edge_length, "device": args.device, "quick": args.quick, "seed": args.seed,
              "reuse_stale": args.reuse_stale}

    def cell(t, design_id, design, body, reference=False, cell_poses=poses):
        keyed = {k: v for k, v in design.items() if k != "path"}  # a file's content, never its path
        inputs = {"version": CELL_VERSION, "design": keyed, "body": beta_of(body), "edge": args.edge_length,
                  "device": args.device, "quick": args.quick}
        key = content_key(inputs)
        return {**common, "key": key, "code": fp, "type": t, "design_id": design_id, "design": design, "body": body,
                "beta_s": beta_of(body), "reference": reference, "poses": list(cell_poses),
                "dir": str(out / "cells" / f"{t}_{design_id}_{body}_{key[:10]}")}

    specs = [cell("tshirt", "default", design_from_dict(REFERENCE).to_dict(), "mean", True, ())]
    for t in types:
        designs = sample_designs({"types": [t], "count": args.designs}, rng_for(args.seed, "coverage#designs", t))
        specs += [cell(t, f"d{i:03d}", d.to_dict(), b) for i, d in enumerate(designs) for b in bodies]
    gc_bodies = bodies if args.gc_bodies is None else (
        list(BODIES)[: int(args.gc_bodies)] if args.gc_bodies.isdigit() else args.gc_bodies.split(","))
    gc_poses = pose_list(args.gc_poses)
    if any(b not in BODIES for b in gc_bodies) or any(p not in POSE_NAMES for p in gc_poses):
        sys.exit(f"unknown --gc-bodies/--gc-poses; bodies {list(BODIES)}, poses {list(POSE_NAMES)}")
    for path in garmentcode_files(args.garmentcode):
        # the key follows the file's content (sha256), the cell folder its name
        design = {"type": "garmentcode", "file": path.name, "sha256": file_sha256(path), "path": str(path)}
        specs += [cell(IMPORTED, path.stem, design, b, cell_poses=gc_poses) for b in gc_bodies]
    return specs, bodies, poses


IMPORTED = "imported"  # the type column of cells made from third-party pattern files


def pose_list(text: str) -> list[str]:
    """Pose names from a --poses / --gc-poses value ('none': no poses)."""
    return [] if text == "none" else text.split(",")


def garmentcode_files(paths: list[str]) -> list[Path]:
    """The .json files named by --garmentcode (files, or folders: their *.json), sorted, unique."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(p.glob("*.json"))
        elif p.is_file():
            out.append(p)
        else:
            sys.exit(f"--garmentcode: no such file or folder {str(p)!r}")
    return list(dict.fromkeys(q.resolve() for q in out))


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def view_bounds(poses: list[str]) -> tuple[list, dict]:
    """Fixed (lo, hi) over every defined body at rest, and per pose: a sheet's columns compare."""
    import torch

    from model.body.poses import named_pose
    from pipeline.bodies.artifact import body_model

    model = body_model()
    betas = np.array([beta_of(n) for n in BODIES])
    names = ["canonical"] + sorted(set(FULL["poses"].split(",")) | set(poses))
    pad = np.array([0.06, 0.06, 0.04])
    bounds = {}
    for name in names:
        theta = np.repeat(named_pose(name)[None], len(betas), 0)
        with torch.no_grad():
            v = model.forward(betas, None, theta).vertices.double().numpy().reshape(-1, 3)
        bounds[name] = [(v.min(0) - pad).tolist(), (v.max(0) + pad).tolist()]
    return bounds.pop("canonical"), bounds


def execute(specs: list[dict], args) -> list[dict]:
    """Run the cells not in the cache (ProcessPoolExecutor, spawn); a worker crash is retried once in a
    fresh pool, then recorded."""
    results, todo = {}, []
    for s in specs:
        p = Path(s["dir"]) / "cell.json"
        rec = json.loads(p.read_text()) if p.exists() else {}
        if cache_hit(rec, s) and "drape" in rec and all(q in rec.get("poses", {}) for q in s["poses"]):
            results[s["key"]] = {**rec, "cached": True}
        else:
            todo.append(s)
    print(f"coverage: {len(specs)} cells, {len(specs) - len(todo)} cached, {len(todo)} to run", file=sys.stderr)
    if args.cached_only:  # summarise what a stopped run finished; the rest is counted as not run
        return [results.get(s["key"]) for s in specs]
    threads = max(1, (os.cpu_count() or 1) // max(1, args.workers))
    breaks: Counter = Counter()
    done = 0
    while todo:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(args.workers, mp_context=ctx, initializer=init_worker,
                                 initargs=(args.device, args.edge_length, args.quick, threads)) as pool:
            futures = {pool.submit(run_cell, s): s for s in todo}
            todo = []
            for fut in as_completed(futures):
                s = futures[fut]
                try:
                    rec = {**fut.result(), "cached": False}
                except BrokenProcessPool:
                    breaks[s["key"]] += 1
                    if breaks[s["key"]] < 2:
                        todo.append(s)
                        continue
                    rec = {k: s[k] for k in RECORD_KEYS}
                    why = "crash: the worker process died (this or a concurrent cell)"
                    rec.update(cached=False, drape={"ok": False, "kind": "crash", "attempts": [], "seconds": 0.0,
                                                    "reason": why},
                               poses={p: {"ok": None, "reason": "skipped: drape failed", "kind": "skipped"}
                                      for p in s["poses"]})
                results[s["key"]] = rec
                done += 1
                poses = " ".join(f"{p}:{rec['poses'][p]['kind']}" for p in s["poses"])
                print(f"[{done}/{len(specs)}] {s['type']} {s['design_id']} {s['body']}: drape {rec['drape']['kind']} "
                      f"{rec['drape']['seconds']:.1f}s {poses}", file=sys.stderr, flush=True)
    return [results[s["key"]] for s in specs]


def _rate(flags) -> float | None:
    flags = list(flags)
    return round(sum(flags) / len(flags), 4) if flags else None


def _median(xs) -> float | None:
    xs = [x for x in xs if x]
    return round(statistics.median(xs), 3) if xs else None


def resolve_work(entries: list[dict]) -> dict:
    """How much the collision-resolution pass had to do over drape attempts or poses (their metrics)."""
    inside = [m.get("resolve_inside", 0) for m in entries]
    needed = [m for m in entries if m.get("resolve_inside", 0) > 0]
    return {"samples": len(entries), "needed": len(needed),
            "vertices_median": _median(m["resolve_inside"] for m in needed) if needed else 0,
            "vertices_max": max(inside, default=0),
            "depth_max_mm": round(1000 * max((m.get("resolve_max_depth", 0.0) for m in entries), default=0.0), 2),
            "final_push": sum(m.get("resolve_final_push", 0) > 0 for m in entries),
            "left_inside": sum(m.get("resolve_left_inside", 0) > 0 for m in entries)}


def imported_summary(cells: list[dict], gc_poses: list[str]) -> dict:
    """The imported rows: drape and pose pass rates, failures by kind, per file its verdicts."""
    tried = [e for r in cells for p in gc_poses if (e := r["poses"].get(p)) and e["ok"] is not None]
    return {"files": len({r["design_id"] for r in cells}), "cells": len(cells), "poses": gc_poses,
            "drape_pass_rate": _rate(r["drape"]["ok"] for r in cells),
            "pose_pass_rate": _rate(e["ok"] for e in tried),
            "failures": dict(Counter(r["drape"]["kind"] for r in cells if not r["drape"]["ok"])),
            "by_file": {r["design_id"] + "/" + r["body"]: r["drape"]["kind"] for r in cells}}


def summarise(recs: list[dict], bodies: list[str], poses: list[str], args, wall: float) -> dict:
    ref, grid = recs[0], [r for r in recs[1:] if r["type"] != IMPORTED]
    imported = [r for r in recs[1:] if r["type"] == IMPORTED]
    types = list(dict.fromkeys(r["type"] for r in grid))
    ref_s = ref["drape"]["attempts"][0]["seconds"] if ref["drape"]["attempts"] else None
    for r in recs:
        first = r["drape"]["attempts"][0]["seconds"] if r["drape"]["attempts"] else None
        r["drape_s_vs_reference"] = round(first / ref_s, 3) if first and ref_s else None
    posed = [(r, p, r["poses"][p]) for r in grid for p in poses]
    tried = [(r, p, e) for r, p, e in posed if e["ok"] is not None]
    out = {"benchmark": "coverage", "device": args.device, "edge_length": args.edge_length, "quick": args.quick,
           "grid": {"types": len(types), "designs_per_type": args.designs, "bodies": bodies, "poses": poses,
                    "cells": len(grid), "posed_samples": len(tried)},
           "cached_cells": sum(r["cached"] for r in grid), "stale_cells": sum(r["stale"] for r in grid),
           "workers": args.workers,
           "drape_pass_rate": _rate(r["drape"]["ok"] for r in grid),
           "pose_pass_rate": _rate(e["ok"] for _, _, e in tried),
           "end_to_end_pass_rate": _rate(bool(e["ok"]) for _, _, e in posed),
           "retry_rescued": sum(bool(r["drape"].get("rescued_by_retry")) for r in grid),
           "by_type": {t: {"drape": _rate(r["drape"]["ok"] for r in grid if r["type"] == t),
                           "pose": _rate(e["ok"] for r, _, e in tried if r["type"] == t)} for t in types},
           "by_pose": {p: {"pass_rate": _rate(e["ok"] for _, q, e in tried if q == p),
                           "attempted": sum(q == p for _, q, _ in tried)} for p in poses},
           "by_body": {b: {"drape": _rate(r["drape"]["ok"] for r in grid if r["body"] == b),
                           "pose": _rate(e["ok"] for r, _, e in tried if r["body"] == b)} for b in bodies},
           "failures": {"drape": dict(Counter(r["drape"]["kind"] for r in grid if not r["drape"]["ok"])),
                        "drape_first_attempt": dict(Counter(r["drape"]["attempts"][0]["kind"] for r in grid
                                                            if r["drape"]["attempts"]
                                                            and not r["drape"]["attempts"][0]["ok"])),
                        "pose": dict(Counter(e["kind"] for _, _, e in tried if not e["ok"]))},
           "s_per_drape_median": _median(a["seconds"] for r in grid for a in r["drape"]["attempts"]),
           "s_per_cell_drape_median": _median(r["drape"]["seconds"] for r in grid),
           "s_per_posed_sample_median": _median(e.get("seconds") for _, _, e in tried),
           "baseline": {"what": "the default T-shirt (all design fields at their defaults) draped on the mean body "
                                "(phenotypes 0.5), same settings and run; ratios = a cell's first drape attempt / it",
                        "reference_s": round(ref_s, 3) if ref_s else None, "reference_ok": ref["drape"]["ok"],
                        "reference_reason": ref["drape"]["reason"],
                        "drape_s_vs_reference_median": _median(r["drape_s_vs_reference"] for r in grid),
                        "by_type_drape_s_vs_reference": {t: _median(r["drape_s_vs_reference"] for r in grid
                                                                    if r["type"] == t) for t in types}},
           "resolve": {"drapes": resolve_work([a["metrics"] for r in grid for a in r["drape"]["attempts"][-1:]
                                               if "metrics" in a]),
                       "poses": resolve_work([e["metrics"] for _, _, e in tried if "metrics" in e])},
           "wall_s": round(wall, 1)}
    if imported:
        out["imported"] = imported_summary(imported, pose_list(args.gc_poses))
    return out


def main(argv=None) -> None:
    args = parse_args(argv)
    t0 = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    specs, bodies, poses = plan(args)
    drape_bounds, pose_bounds = view_bounds(poses)
    for s in specs:
        s.update(drape_bounds=drape_bounds, pose_bounds=pose_bounds)
    recs = execute(specs, args)
    not_run = sum(r is None for r in recs)
    if recs[0] is None:
        sys.exit("coverage --cached-only: the reference cell has not run yet; nothing to compare against")
    specs, recs = zip(*[(s, r) for s, r in zip(specs, recs) if r is not None])
    for r, s in zip(recs, specs):
        r["dir"], r["stale"] = s["dir"], r.get("code") != s["code"]
    summary = summarise(recs, bodies, poses, args, time.perf_counter() - t0)
    summary["code_fingerprint"] = specs[0]["code"][:12]
    summary["cells_not_run"] = not_run
    try:
        from contact_sheet import write_coverage_sheets

        ours = [r for r in recs if r["type"] != IMPORTED]
        files = write_coverage_sheets(ours, bodies, poses, out, DRAPE_PX, POSE_PX) if len(ours) > 1 else []
        imported = [r for r in recs[1:] if r["type"] == IMPORTED]
        if imported:
            gc_bodies = list(dict.fromkeys(r["body"] for r in imported))
            gc_poses = pose_list(args.gc_poses)
            files += write_coverage_sheets([recs[0]] + imported, gc_bodies, gc_poses, out, DRAPE_PX, POSE_PX,
                                           prefix="imported_")
    except ImportError as exc:  # no Pillow here: thumbnails are .npy, draw the sheets elsewhere
        files, summary["sheets"] = [], f"skipped ({exc.name} missing)"
    (out / "coverage.json").write_text(json.dumps({"summary": summary, "cells": recs}, indent=1, default=float) + "\n")
    summary["outputs"] = [str(out / "coverage.json"), *files]
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
