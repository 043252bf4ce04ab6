"""Benchmark of `nabc model animate --physics`: a fitted garment simulated on its moving body along
a 4-second clip on the CPU, every frame judged by the pose gates; prints one JSON line.

Figures: seconds in all and per part (garment preparation, simulation, judging, pose-space
animation), frames that pass the pose gate (after the per-frame collision push, and as
simulated), the worst stretch / self-intersection / penetration, and the mean and largest
distance to the pose-space animation. Baseline in the same run: the pose-space animation of the
same frames (`compose.clothed_body` per frame, what `nabc model animate` does), timed inside the
run; `ratio_vs_pose_space` is the physics animation's time over it.

The clip: the tests' CMU-style walk (tests/bvh_files.py: one 1.1 s gait cycle at 120 fps, arms
hanging at the sides) repeated to 4 s, or `--bvh FILE`; the arms are raised where they would trap
the cloth (`PhysicsConfig.arms`, `--arm-clearance`; 0 plays the clip as it is). The garment: a fit's sample.json
(`--sample`; the README's figures: the demo model's fit of a CAPE scan) extracted at `--resolution` (136 gives
about 5k vertices after the clean-up).

    python benchmarks/physics_animate.py --model MODEL --sample SAMPLE
        [--bvh clip.bvh] [--seconds 4] [--arms-out 15] [--arm-clearance 0.08] [--resolution 136] [--self-contact] [--iterations N]
        [--out DIR] [--device cuda]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("WARP_CACHE_PATH", str(REPO / ".cache" / "warp"))
os.environ.setdefault("ANNY_CACHE_DIR", str(REPO / ".cache" / "anny"))

import numpy as np  # noqa: E402


def walk_clip(folder: Path, seconds: float, arms_out: float = 0.0, cycle_frames: int = 132, fps: float = 120.0) -> Path:
    """A BVH of the tests' gait cycle repeated to `seconds` (the hips advancing on), its hanging
    arms raised `arms_out` degrees away from the body (0: the tests' 2 deg, against the thighs)."""
    from tests.bvh_files import walk, write_cmu

    rotations, root = walk(cycle_frames)
    rotations["LeftArm"][:, 0] += arms_out  # Z channel: -88 deg brings the T-pose arm down
    rotations["RightArm"][:, 0] -= arms_out
    n = int(round(seconds * fps)) + 1
    reps = -(-n // cycle_frames)
    tiled = {k: np.tile(v, (reps, 1))[:n] for k, v in rotations.items()}
    step = root[-1] - root[0] + (root[1] - root[0])  # one cycle's advance
    full = np.concatenate([root + k * np.array([0.0, 0.0, step[2]]) for k in range(reps)])[:n]
    return write_cmu(folder / "walk.bvh", tiled, full, fps)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True, help="a trained model folder (the main job's: nabc data outputs "
                                                   "workflows/demo.toml train)")
    ap.add_argument("--sample", required=True, help="a sample spec: a fit's sample.json, or JSON text such as "
                                                    "'{\"identity\": 0, \"garment\": 0}'")
    ap.add_argument("--bvh", default=None, help="a clip (default: the tests' walk, repeated)")
    ap.add_argument("--seconds", type=float, default=4.0, help="clip length (s) of the default walk")
    ap.add_argument("--arms-out", type=float, default=0.0, help="the default walk's arms this many degrees further "
                                                                "from the body")
    ap.add_argument("--resolution", type=int, default=136)
    ap.add_argument("--arm-clearance", type=float, default=None,
                    help="m the forearms keep from the body (default: PhysicsConfig's; 0: the clip as it is)")
    ap.add_argument("--self-contact", action="store_true")
    ap.add_argument("--iterations", type=int, default=None, help="VBD iterations per step (default: PhysicsConfig's)")
    ap.add_argument("--chunk-frames", type=int, default=60)
    ap.add_argument("--out", default=None, help="output folder (default: a temporary one)")
    ap.add_argument("--device", default="cpu", help="cpu or cuda: the model's fields and the cloth simulation")
    args = ap.parse_args()

    import torch

    torch.set_num_threads(1)  # as the stages and the tests: results do not depend on the thread count
    from model.body.retarget import load_bvh
    from model.generate.session import parse_spec, resolve
    from model.train.checkpoint import load_model
    from pipeline.sim.config import SolverConfig
    from pipeline.sim.physics_animate import PhysicsConfig, animate_physics

    with tempfile.TemporaryDirectory() as tmp:
        clip = Path(args.bvh) if args.bvh else walk_clip(Path(tmp), args.seconds, args.arms_out)
        rate = 1.0 / SolverConfig().frame_dt
        thetas = load_bvh(clip, fps=rate).theta
        model = load_model(args.model, args.device)
        spec = parse_spec(args.sample)
        spec.pop("pose", None)
        sample = resolve(model, spec, np.random.default_rng(0))
        cfg = PhysicsConfig(self_contact=args.self_contact, chunk_frames=args.chunk_frames,
                            resolution=args.resolution)
        if args.iterations:
            cfg = dataclasses.replace(cfg, iterations=args.iterations)
        if args.arm_clearance is not None:
            cfg = dataclasses.replace(cfg, arms=dataclasses.replace(cfg.arms, distance=args.arm_clearance))
        out = Path(args.out) if args.out else Path(tmp) / "physics"
        report = animate_physics(model, sample, thetas, out, cfg, device=args.device,
                                 progress=lambda s: print(s, file=sys.stderr),
                                 clip={"bvh": str(clip) if args.bvh else f"tests/bvh_files.walk, {args.seconds} s, "
                                                                         f"arms out {args.arms_out} deg"})
    s, t, g = report["summary"], report["timings"], report["garment"]
    print(json.dumps({
        "benchmark": "physics_animate", "device": args.device, "clip_seconds": round((len(thetas) - 1) / rate, 3),
        "frames": s["frames"], "garment_vertices": g["vertices"], "extracted_vertices": g["extracted_vertices"],
        "clip": "--bvh" if args.bvh else f"walk, arms out {args.arms_out} deg",
        "self_contact": args.self_contact, "substeps": g["substeps"], "arm_clearance": {k: v for k, v in report["arm_clearance"].items() if k != "degrees"},
        "iterations": report["settings"]["pose_config_used"]["drape"]["solver"]["iterations"],
        "seconds": round(t["total_s"], 1), "prepare_s": round(t["prepare_s"], 1),
        "simulate_s": round(t["simulate_s"], 1), "lead_in_s": round(t["lead_in_s"], 1),
        "clip_frame_s": round(t["clip_frame_s"], 3), "judge_s": round(t["judge_s"], 1),
        "write_s": round(t["write_s"], 1),
        "pose_space_s": round(t["pose_space_s"] + t["pose_space_setup_s"], 1),
        "ratio_vs_pose_space": round(t["total_s"] / max(t["pose_space_s"] + t["pose_space_setup_s"], 1e-9), 2),
        "lead_in": report["lead_in"], "gate_passed": s["passed"], "gate_passed_raw": s["passed_raw"],
        "first_failed": s["first_failed"], "failure": s["failure"],
        "max_penetrating_raw": s["max_penetrating_raw"], "max_crossing_edges": s["max_crossing_edges"],
        "max_self_intersection_ratio": round(s["max_self_intersection_ratio"], 4),
        "max_stretch": round(s["max_stretch"], 3), "max_mean_stretch": round(s["max_mean_stretch"], 4),
        "pose_space_mean_cm": round(s["pose_space_mean_m"] * 100, 2),
        "pose_space_max_cm": round(s["pose_space_max_m"] * 100, 2), "peak_skin_speed": round(s["peak_skin_speed"], 3),
        "fail_reasons": _reasons(report["frames"])}))


def _reasons(frames: list[dict]) -> dict:
    """{the gate's failed limit: frames} over the frames that failed."""
    out: dict[str, int] = {}
    for f in frames:
        if not f["ok"]:
            key = f["reason"].rsplit("(", 1)[-1].rstrip(")")
            out[key] = out.get(key, 0) + 1
    return out


if __name__ == "__main__":
    main()
