"""The shipped checkpoint's recipe (checkpoints/recipe.sh) rehearsed on the CPU at a tiny scale:
the real workflow and training files with their counts cut down (2 bodies, 2 designs, 1 pose, a
few dozen steps), every step run (data, train, export, eval, samples), one call cut off by its time
limit and resumed by the next, and what a GPU call hands back checked."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tarfile
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def shrink(text: str, changes: dict[str, str]) -> str:
    """`text` with each `key = value` line's value replaced; every key must occur (a renamed field
    in the real file fails here instead of leaving the rehearsal at full size)."""
    for key, value in changes.items():
        text, n = re.subn(rf"(?m)^({re.escape(key)}\s*=\s*).*$", lambda m: m.group(1) + value, text)
        assert n, f"{key} not in the recipe file"
    return text


def tiny_recipe(tmp: Path) -> dict[str, str]:
    """Environment of a tiny rehearsal under tmp: open_model.toml and open_model_train.toml cut down
    (the training config as JSON, which `nabc model train --config` also reads)."""
    wf = shrink((ROOT / "workflows/open_model.toml").read_text(), {
        "root": json.dumps(str(tmp / "runs")), "device": '"cpu"', "identities": "2", "shapes": "1",
        "types": '["tshirt", "skirt"]', "count": "2", "bodies_per_design": "0", "edge_length": "0.02",
        "poses": '["walk"]', "held_out": "{ identities = 0.5, designs = 0.5 }",
        "sdf": "{ near_counts = [3000, 3000], uniform_count = 1000 }",
        "udf": "{ surface_count = 2000, near_counts = [2000, 2000, 1000], uniform_count = 1000, body_near_count = 2000 }"})
    train = tomllib.loads((ROOT / "workflows/open_model_train.toml").read_text())
    for stage in ("identity", "clothing", "shape", "skinning", "pose"):
        train[stage].update(steps=6, batch_objects=1, points=256, warmup_steps=2)
        if "extra_points" in train[stage]:
            train[stage]["extra_points"] = 128
    train["checkpoint_every"] = 4
    small = {"hidden": 32, "layers": 2, "skips": []}
    train["model"].update(identity={"hidden": 32, "layers": 2, "mapping_hidden": 16},
                          shape={"mlp": small}, skinning={"mlp": small}, pose={"mlp": small})
    train["model"]["clothing"].update(hidden=32, blocks=1)
    (tmp / "open_model.toml").write_text(wf)
    (tmp / "open_model_train.json").write_text(json.dumps(train))
    return {"WORKFLOW": str(tmp / "open_model.toml"), "TRAIN_CONFIG": str(tmp / "open_model_train.json"),
            "DEVICE": "cpu", "MODEL_OUT": str(tmp / "model"), "TRAIN_DIR": str(tmp / "train"),
            "NABC": f"{sys.executable} -m pipeline.cli", "OUT": str(tmp / "out"),
            "EVAL_ARGS": "--fit-steps 5 --fit-points 512 --max-per-space 1 --resolution 32"}


def recipe(env: dict[str, str], seconds: int = 0) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(ROOT / "checkpoints/recipe.sh"), str(seconds)], cwd=ROOT,
                          env={**os.environ, **env}, capture_output=True, text=True)


@pytest.mark.slow
def test_the_recipe_runs_every_step_and_resumes_a_call_cut_off(tmp_path):
    env = tiny_recipe(tmp_path)
    first = recipe(env, seconds=30)  # too short for the dataset: cut off, call again
    assert first.returncode == 3, first.stdout + first.stderr
    assert "pending" in first.stdout  # where the cut-off run stands (nabc data status)
    done = recipe(env)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-2000:]
    model = Path(env["MODEL_OUT"])
    from safetensors import safe_open

    with safe_open(model / "model.safetensors", "pt") as weights:  # exported in bf16, the form that ships
        assert {str(weights.get_tensor(k).dtype) for k in weights.keys()} == {"torch.bfloat16"}
    report = json.loads((model / "eval" / "eval.json").read_text())
    assert report["held_out"]["identity"] and report["held_out"]["garment"]
    # the held-out body is measured against a body record (a garment's shape pairs hold no body points)
    bodies = [r for r in report["samples"] if r["space"] in ("identity", "shape")]
    assert {r["space"] for r in bodies} == {"identity", "shape"} and all(r["chamfer_cm"] < 1e3 for r in bodies)
    assert list((model / "samples").glob("garment_0/*_body.ply"))
    out = Path(env["OUT"])
    assert (out / "model.safetensors").is_file()
    with tarfile.open(out / "recipe.tar.gz") as tar:
        names = tar.getnames()
    assert any(n.endswith("eval/eval.json") for n in names) and any(n.endswith("train.log") for n in names)
    assert any("/drape/" in n and n.endswith("manifest.json") for n in names)  # where a cut-off loan's time went
    again = recipe(env)  # everything complete: every step skipped
    assert again.returncode == 0, again.stdout + again.stderr
    assert not [step for step in ("data", "train", "export", "eval") if f"recipe: {step} (" in again.stdout], again.stdout
