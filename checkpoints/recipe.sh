#!/usr/bin/env bash
# The shipped checkpoint's recipe, dataset to shipped model, as one chain that continues where it
# stopped, so that it fits a machine lent in short calls (commands of at most 10 minutes, files kept
# only between back-to-back calls):
#
#   bash checkpoints/recipe.sh [SECONDS]      work for at most SECONDS (default: no limit), then stop
#
# Steps, each skipped where its output is complete (and newer than its input):
#   1. data     nabc data run $WORKFLOW (bodies, patterns, drape, pose, canon, fields, shards; no rig)
#   2. train    nabc model train <dataset> $TRAIN_DIR/<dataset key> --config $TRAIN_CONFIG (resumes from checkpoints)
#   3. export   nabc model export $TRAIN_DIR/<dataset key> $MODEL_OUT --bf16
#   4. eval     nabc model eval $MODEL_OUT <dataset> --out $MODEL_OUT/eval (the held-out split)
#   5. samples  nabc model generate $MODEL_OUT $MODEL_OUT/samples/garment_K (identity 0 in 3 designs)
# A step cut off by SECONDS is resumed by the next call: the DAG skips finished samples and training
# goes on from its last checkpoint. Exit 0: every step is done; 3: time ran out, call again; other: a
# step failed (its log says why). With OUT set (the GPU machine's output folder) the logs, the run
# reports and, once exported, the model are copied there after every call (model.safetensors as it
# is, the rest as recipe.tar.gz: the machine returns at most 8 files).
#
# Environment (defaults in brackets):
#   WORKFLOW [workflows/open_model.toml]  TRAIN_CONFIG [workflows/open_model_train.toml] ('' = the small CPU config)
#   DEVICE [cuda]  MODEL_OUT [checkpoints/open_model]  TRAIN_DIR [runs/open_model_train]
#   NABC [nabc; on a machine where the project is not installed: "python -m pipeline.cli"]
#   EVAL_ARGS [] extra `nabc model eval` options (the CPU rehearsal shrinks the fits)
# On a CUDA machine with this project's environment the whole recipe is `bash dev.sh checkpoint`.
set -uo pipefail
cd "$(dirname "$0")/.."
limit=${1:-0}
workflow=${WORKFLOW:-workflows/open_model.toml}
train_config=${TRAIN_CONFIG-workflows/open_model_train.toml}
device=${DEVICE:-cuda}
model_out=${MODEL_OUT:-checkpoints/open_model}
train_dir=${TRAIN_DIR:-runs/open_model_train}
read -r -a nabc <<< "${NABC:-nabc}"
read -r -a eval_args <<< "${EVAL_ARGS:-}"
logs=$train_dir/recipe_logs
mkdir -p "$logs"
start=$SECONDS

left() {  # seconds left of the limit (a large number without one)
  if [ "$limit" -gt 0 ]; then echo $((limit - (SECONDS - start))); else echo 999999; fi
}

collect() {  # what a call hands back: the logs, the run reports, the model once exported
  [ -n "${OUT:-}" ] || return 0
  mkdir -p "$OUT"
  [ -f "$model_out/model.safetensors" ] && cp "$model_out/model.safetensors" "$OUT/"
  local root; root=$(python3 -c "import sys,tomllib; print(tomllib.load(open(sys.argv[1],'rb'))['run']['root'])" "$workflow")
  # the finished samples' manifests too (timings, attempts, gate metrics): a cut-off run has no report,
  # and they say where a loan's time went (the 2026-12-25 loan left only "drape 3 of 27")
  tar -czf "$OUT/recipe.tar.gz" --exclude=model.safetensors --exclude=checkpoints \
    "$logs" $(ls -d "$root/_runs" "$model_out" "${run:-/nonexistent}"/{curves.png,history.json,train_config.json} \
    "$root"/{bodies,patterns,drape,pose,canon,fields}/*/manifest.json 2>/dev/null) 2>/dev/null
}

run_step() {  # name command...: run it within the time left; 3 when cut off
  local name=$1; shift
  local t; t=$(left)
  if [ "$t" -le 20 ]; then echo "recipe: $name: no time left in this call"; return 3; fi
  echo "recipe: $name ($(date -u +%H:%M:%S), ${t}s left)"
  local t0=$SECONDS
  timeout --signal=INT --kill-after=30 "$t" "$@" > "$logs/$name.log" 2>&1
  local rc=$?
  tail -n 25 "$logs/$name.log"
  echo "recipe: $name: rc $rc, $((SECONDS - t0)) s"
  if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then return 3; fi
  return "$rc"
}

finish() { collect; echo "recipe: exit $1 after $((SECONDS - start)) s"; exit "$1"; }

dataset() {  # the shards stage's dataset folder, or nothing before it exists
  local folder; folder=$("${nabc[@]}" data outputs "$workflow" shards 2>/dev/null | cut -f2)
  [ -n "$folder" ] && [ -f "$folder/dataset/index.json" ] && echo "$folder/dataset"
}

# 1. data: a run that ends with some failed samples still gives a dataset (their records say why).
if [ -z "$(dataset)" ]; then
  run_step data "${nabc[@]}" data run "$workflow" --no-progress
  rc=$?
  if [ "$rc" -eq 3 ]; then  # cut off: say where it stands (the DAG's report is written only at the end)
    timeout 120 "${nabc[@]}" data status "$workflow" > "$logs/data_status.log" 2>&1
    grep -v "^   " "$logs/data_status.log" | tail -n 12
    finish 3
  fi
  if [ -z "$(dataset)" ]; then echo "recipe: data: no dataset (rc $rc); see $logs/data.log"; finish 1; fi
fi
ds=$(dataset)
run=$train_dir/$(basename "$(dirname "$ds")")  # one training per dataset (its shards key)
echo "recipe: dataset $ds"

# 2. train: done once the trainer wrote its model files after the last stage.
if [ ! -f "$run/model.json" ] || [ -f "$run.partial" ]; then
  config=(); [ -n "$train_config" ] && config=(--config "$train_config")
  touch "$run.partial"
  run_step train "${nabc[@]}" model train "$ds" "$run" "${config[@]}" --device "$device" --no-progress
  rc=$?
  [ "$rc" -eq 0 ] || finish "$rc"
  rm -f "$run.partial"
fi

# 3. export (bf16: the form that ships); again when the trained model is newer than the export
newer() { [ ! -f "$2" ] || [ "$1" -nt "$2" ]; }  # file $1 is newer than $2, or $2 is missing
if newer "$run/model.safetensors" "$model_out/model.safetensors"; then
  run_step export "${nabc[@]}" model export "$run" "$model_out" --bf16 || finish $?
fi

# 4. held-out evaluation (of the export as it is now)
if newer "$model_out/model.safetensors" "$model_out/eval/eval.json"; then
  run_step eval "${nabc[@]}" model eval "$model_out" "$ds" --device "$device" --out "$model_out/eval" \
    "${eval_args[@]}" || finish $?
fi

# 5. samples: the first training identity in three training designs (spread over the list), T pose
if newer "$model_out/model.safetensors" "$model_out/samples/.done"; then
  designs=$(python3 -c "import json, sys; n = len(json.load(open(sys.argv[1]))['garments'])
print(*sorted({0, n // 3, 2 * n // 3}))" "$model_out/model.json")
  for k in $designs; do
    run_step "samples_$k" "${nabc[@]}" model generate "$model_out" "$model_out/samples/garment_$k" \
      --sample "{\"identity\": 0, \"garment\": $k, \"pose\": \"t_pose\"}" --device "$device" || finish $?
  done
  touch "$model_out/samples/.done"
fi
finish 0
