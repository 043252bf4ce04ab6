#!/usr/bin/env bash
# Set up this project's virtualenv (idempotent), then run the demo or the tests.
#
#   bash dev.sh demo [ARGS]   set up, run the main job (nabc data run workflows/demo.toml [ARGS]),
#                             verify its shards and print where the trained model is
#   bash dev.sh test [ARGS]   set up, then run the test suite: python -m pytest [ARGS]
#   bash dev.sh setup         set up only
#   bash dev.sh blender VER   set up, then run the add-on's tests in Blender VER (bpy==VER in .venv-bpy-VER;
#                             the default suite runs them in the main venv's bpy 5.0.1)
#   bash dev.sh checkpoint    on a CUDA machine: the shipped checkpoint's recipe (checkpoints/recipe.sh:
#                             the workflows/open_model.toml dataset, training with open_model_train.toml,
#                             a bf16 export to checkpoints/open_model, its held-out evaluation, samples)
#
# The virtualenv is .venv/ in this folder; heavy caches (the Anny body model, warp kernels) go to
# .cache/ in this folder. Nothing is installed outside them. torch==2.13.0 is installed first so that
# no other requirement can pull a multi-GB CUDA build. PYTHON picks the interpreter (3.11: bpy needs it).
set -euo pipefail
cd "$(dirname "$0")"
py=${PYTHON:-python3.11}
command -v "$py" >/dev/null || py=python3
venv=.venv
if [ ! -x "$venv/bin/python" ]; then
  "$py" -m venv "$venv"
fi
# Reinstall only when what defines the environment changed.
want=$(cat pyproject.toml dev.sh | sha256sum | cut -d' ' -f1)
if [ "$(cat "$venv/.installed" 2>/dev/null)" != "$want" ]; then
  "$venv/bin/python" -m pip install -q --upgrade pip
  "$venv/bin/python" -m pip install -q torch==2.13.0
  "$venv/bin/python" -m pip install -q -e ".[test]"
  echo "$want" > "$venv/.installed"
fi
export ANNY_CACHE_DIR=${ANNY_CACHE_DIR:-$PWD/.cache/anny}
export WARP_CACHE_PATH=${WARP_CACHE_PATH:-$PWD/.cache/warp}
cmd=${1:-}
shift || true
case "$cmd" in
  demo)  "$venv/bin/nabc" data run workflows/demo.toml "$@"
         "$venv/bin/nabc" data verify workflows/demo.toml
         echo "trained model, meshes and pictures:"
         "$venv/bin/nabc" data outputs workflows/demo.toml train ;;
  test)  exec "$venv/bin/python" -m pytest "$@" ;;
  setup) echo "set up: $venv (activate with: source $venv/bin/activate)" ;;
  blender)  # the add-on's tests in another Blender: bpy==VERSION in its own venv runs the sessions
         version=${1:?"give a bpy version, e.g. bash dev.sh blender 4.2.0"}; shift
         bvenv=.venv-bpy-$version
         [ -x "$bvenv/bin/python" ] || "$py" -m venv "$bvenv"
         "$bvenv/bin/python" -c "import bpy" 2>/dev/null ||
           "$bvenv/bin/python" -m pip install -q "bpy==$version" "numpy<2"
         NABC_TEST_BLENDER_PYTHON=$PWD/$bvenv/bin/python exec "$venv/bin/python" -m pytest -m blender \
           tests/blender_addons "$@" ;;
  checkpoint)  # the shipped checkpoint's recipe (checkpoints/recipe.sh: it continues where it stopped)
         NABC="$venv/bin/nabc" exec bash checkpoints/recipe.sh "$@" ;;
  *)     sed -n '2,19p' "$0"; exit 2 ;;
esac
