#!/usr/bin/env bash
# The coverage benchmark on the GPU machine's CPU cores (16 there, 2 here): the same cells as
# `python benchmarks/coverage.py` here (--device cpu: the CPU simulator, so the same results), many
# cells at once. Resumable: the cell cache stays in runs/coverage_device while the machine is warm,
# so a second back-to-back call goes on where the first stopped at its time limit.
#
#   bash benchmarks/coverage_device.sh SECONDS [coverage.py options]
#   DEVICE=cuda bash benchmarks/coverage_device.sh SECONDS [options]   # the GPU simulator, 8 cells at once
#
# Needs the wheels of the README's GPU section in /tmp/site (../shared/tools/device-wheels). Writes
# $OUT/coverage.tgz (every cell's record and thumbnails, the sheets, coverage.json) and
# $OUT/coverage.log. Unpack it here over runs/ and rerun coverage.py with the same options to
# redraw or summarise (every cell is then cached).
set -uo pipefail
cd "$(dirname "$0")/.."
budget=${1:?seconds to run}; shift
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 ANNY_CACHE_DIR=/tmp/anny WARP_CACHE_PATH=/tmp/warp
# one thread per worker process: libigl, BLAS and OpenMP would each start one per core (oversubscribed)
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
out=runs/coverage_device${DEVICE:+_$DEVICE}
mkdir -p "$out" "${OUT:-/tmp/out}"
# Build the body model's cache and compile the simulator's kernels once, before the workers start
# (each would otherwise build them at the same time): a tiny T-shirt and a tiny pair of trousers
# (tethers, the collision pass).
python - <<'PY' 2>&1 | grep -v "CUDA driver" || true
import os, sys; sys.path.insert(0, "benchmarks")
from dataclasses import replace
import coverage as c
from pipeline.sim import drape
c.init_worker(os.environ.get("DEVICE", "cpu"), 0.04, True, 1)
cfg, _ = c.sim_configs(True)
tiny = replace(cfg, sew=replace(cfg.sew, max_frames=2, close_frames=1, lower_frames=1),
               settle=replace(cfg.settle, max_frames=2, min_frames=1))
body = c.make_body("mean")
drape(c.make_box({"type": "trousers"}, body, 0.04)[1], body["sim"], tiny, os.environ.get("DEVICE", "cpu"))
print("warm-up done")
PY
device=${DEVICE:-cpu}
workers=$(( $(getconf _NPROCESSORS_ONLN) - 1 ))
# on the GPU, cells share one card: each is launch-bound, so a few at once fill it; the rest of
# the cores do the box meshes and the gates
[ "$device" = cpu ] || workers=$(( workers < 8 ? workers : 8 ))
timeout --signal=INT "$budget" python benchmarks/coverage.py --out "$out" --workers "$workers" --device "$device" "$@" \
  2>&1 | tee -a "${OUT:-/tmp/out}/coverage.log" | grep -v "CUDA driver" | tail -n 60
pkill -f "multiprocessing.spawn" 2>/dev/null || true  # workers a timeout left behind
# the summary and sheets of what finished (a run stopped by its budget writes none itself)
python benchmarks/coverage.py --out "$out" --device "$device" --cached-only "$@" 2>&1 \
  | grep -v "CUDA driver" | tee "${OUT:-/tmp/out}/coverage.json.line" | tail -c 3000
tar czf "${OUT:-/tmp/out}/coverage.tgz" --exclude="*.npz" -C runs "$(basename "$out")"
ls -la "${OUT:-/tmp/out}"
