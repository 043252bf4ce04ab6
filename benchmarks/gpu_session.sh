#!/usr/bin/env bash
# The GPU figures of the README and benchmarks/GPU_RESULTS.md, as steps for one lease of the GPU
# machine (after the wheels of the README's GPU section are in /tmp/site: ../shared/tools/device-wheels):
#
#   bash benchmarks/gpu_session.sh STEP [STEP ...]
#
# Steps (each under its own time limit, its output in $OUT/<step>.log, one JSON line per figure):
#   profile    benchmarks/drape_profile.py at 1, 8 and 32 worlds (where a frame's time goes)
#   drape      benchmarks/drape.py sweep over .benchdata/tshirts at 1, 8, 32 worlds, one process
#   drape_mp   the same at 8 and 32 worlds with 4 processes sharing the GPU
#   pose       benchmarks/pose.py at 1, 8, 32 worlds, the first 8 of 32 posed alone too (batched = single?)
#   tests      the gpu-marked tests (NABC_TEST_PROFILE=gpu)
#   gpu_small  workflows/gpu_small.toml end to end, its report in $OUT/gpu_small.json
#   fit        benchmarks/fit.py's real inputs on cuda (README "Real inputs"), its JSON in $OUT/fit.json;
#              carry .gpufit: the model as .gpufit/model and the scans as .gpufit/real_inputs
#              (from .benchdata/real_inputs; no pymeshlab there, so --no-cleanup). Wheels: anny, roma,
#              trimesh, libigl (device-wheels prepare anny==0.6.2 roma==1.8.0 trimesh==5.2.5 libigl==2.6.3)
#   fit_profile  benchmarks/fit_profile.py on the polo scan in .gpufit/real_inputs, on cuda and on one
#              CPU thread of that machine (where a fit's time goes: stages, kernels, host waits)
#   physics    benchmarks/physics_animate.py on cuda (README "Physics animation"): the model as
#              .gpufit/model and a fit's sample.json, its "pose" entry removed, as
#              .gpufit/physics/sample.json; physics.json and the pictures in $OUT/phys
# .benchdata/tshirts must travel (carry it): python benchmarks/drape.py --write-set .benchdata/tshirts --count 8
set -uo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 ANNY_CACHE_DIR=/tmp/anny WARP_CACHE_PATH=/tmp/warp
out=${OUT:-/tmp/out}
mkdir -p "$out"
step() {  # name seconds command...: run it under its limit, log it, keep going whatever it returns
  local name=$1 limit=$2; shift 2
  echo "== $name ($(date -u +%H:%M:%S), limit ${limit}s)"
  local t0=$SECONDS
  timeout "$limit" "$@" 2>&1 | grep -v -e "CUDA driver" -e "^Warp" -e "^ *CUDA Toolkit" -e "^ *Devices:" \
    -e '^ *"cpu"' -e '^ *"cuda' -e "Kernel cache" -e "^ */tmp/warp" | tee "$out/$name.log" | cut -c1-1500
  echo "== $name: rc ${PIPESTATUS[0]}, $((SECONDS - t0)) s"
}
gpu_tests="tests/pipeline/sim/test_gpu.py tests/pipeline/fields/test_sdf_udf.py tests/pipeline/fields/test_device_mix.py
  tests/model/body/test_model.py tests/model/train/test_fast_step.py tests/model/train/test_prefetch.py
  tests/model/train/test_resident.py tests/model/train/test_stages.py"
for name in "$@"; do
  case $name in
    profile) step profile 300 python benchmarks/drape_profile.py --device cuda --worlds 1,8,32 --frames 60 ;;
    drape) step drape 300 python benchmarks/drape.py --device cuda --set .benchdata/tshirts --worlds 1,8,32 --skip-baseline ;;
    drape_mp) step drape_mp 300 python benchmarks/drape.py --device cuda --set .benchdata/tshirts --worlds 8,32 \
                --processes 4 --skip-baseline ;;
    pose) step pose 300 python benchmarks/pose.py --device cuda --set .benchdata/tshirts --worlds 1,8,32 --alone 8 ;;
    tests) # shellcheck disable=SC2086
      NABC_TEST_PROFILE=gpu step tests 300 python -m pytest -m gpu -q -p no:cacheprovider $gpu_tests ;;
    gpu_small)
      # the project's entry points (its stage kinds) without the bpy pin or its Python 3.11 bound
      python -m pip install -q --no-deps --no-build-isolation --no-index --ignore-requires-python -e . >/dev/null 2>&1
      step gpu_small 560 python -m pipeline.cli data run workflows/gpu_small.toml --no-progress
      cp runs/gpu_small/_runs/latest.json "$out/gpu_small.json" 2>/dev/null ;;
    fit) step fit 300 sh -c "python benchmarks/fit.py .gpufit/model --real benchmarks/real_inputs.toml \
           --data .gpufit/real_inputs --device cuda --no-cleanup --steps 100 150 120 --refine 100 --resolution 128 \
           > '$out/fit.json'" ;;
    fit_profile)
      polo=.gpufit/real_inputs/wangsen1312__unsupervised3dhuman__poloshort_ATUsquat.000110.obj
      step fit_profile 300 sh -c "python benchmarks/fit_profile.py .gpufit/model $polo --device cuda \
           > '$out/fit_profile.json' && python benchmarks/fit_profile.py .gpufit/model $polo --top 8 \
           > '$out/fit_profile_cpu.json'" ;;
    physics) step physics 540 sh -c "python benchmarks/physics_animate.py --model .gpufit/model \
           --sample .gpufit/physics/sample.json --device cuda --out /tmp/phys > '$out/physics.json'; \
           mkdir -p '$out/phys' && cp /tmp/phys/*.json /tmp/phys/*.png '$out/phys/'" ;;
    *) echo "unknown step $name (profile drape drape_mp pose tests gpu_small fit fit_profile physics)"; exit 2 ;;
  esac
done
