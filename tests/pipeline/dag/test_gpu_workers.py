"""One pinned dask worker per GPU: GPU tasks run only there, each worker on its own device, the
isolated subprocess on its worker's device; CPU tasks keep the CPU workers. On a CPU machine the
GPUs are simulated by an explicit GPU count (the pinning is an environment variable, so nothing
here needs CUDA)."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from pipeline.dag import RunError, RunOptions, load_workflow, run_workflow
from pipeline.dag.cluster import ClusterError, gpu_device_ids, worker_specs

from .conftest import toy_workflow


def manifests(root: Path, stage: str) -> list[dict]:
    return [json.loads(m.read_text()) for m in (root / stage).glob("*/manifest.json")]


def test_worker_specs_pin_one_gpu_per_gpu_worker():
    specs = worker_specs(2, ["0", "1"], threads=1, memory_gib=8.0)
    assert sorted(specs) == ["cpu-0", "cpu-1", "gpu-0", "gpu-1"]
    opts = {name: s["options"] for name, s in specs.items()}
    assert [opts[f"gpu-{k}"]["env"]["CUDA_VISIBLE_DEVICES"] for k in range(2)] == ["0", "1"]
    assert all(opts[f"cpu-{k}"]["env"]["CUDA_VISIBLE_DEVICES"] == "" for k in range(2))
    assert all(o["resources"]["MEMORY"] == 2.0 for o in opts.values())
    assert all("GPU" not in opts[f"cpu-{k}"]["resources"] and "blender" not in opts[f"gpu-{k}"]["resources"]
               for k in range(2))
    cpu_only = worker_specs(2, [], threads=1, memory_gib=8.0)
    assert all("CUDA_VISIBLE_DEVICES" not in s["options"]["env"] for s in cpu_only.values())
    shared = worker_specs(0, ["0"], threads=1, memory_gib=8.0, tasks_per_gpu=3)["gpu-0"]["options"]
    assert shared["resources"]["GPU"] == 3 and shared["nthreads"] == 3
    with pytest.raises(ClusterError, match="no workers"):
        worker_specs(0, [], threads=1, memory_gib=8.0)


def test_gpu_ids_follow_this_process_visible_devices(monkeypatch):
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "3,5")
    assert gpu_device_ids(2) == ["3", "5"] and gpu_device_ids(1) == ["3"]
    with pytest.raises(ClusterError, match=r"--gpus 3, but CUDA_VISIBLE_DEVICES='3,5' lists 2"):
        gpu_device_ids(3)
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES")
    assert gpu_device_ids(2) == ["0", "1"]


def test_gpu_tasks_run_pinned_on_the_gpu_workers(tmp_path, monkeypatch):
    monkeypatch.delenv("CUDA_VISIBLE_DEVICES", raising=False)
    body = ('[stages.numbers]\ncount = 8\n'
            '[stages.gpu_probe]\nsleep_s = 0.3\n'
            '[stages.few]\nkind = "numbers"\ncount = 2\n'  # an isolated sample costs a Python start-up
            '[stages.isolated_gpu_probe]\ninputs = { numbers = "few" }\n'
            '[stages.blender_probe]\ninputs = { numbers = "numbers" }\n')
    path = toy_workflow(tmp_path, body)
    path.write_text(path.read_text().replace("seed = 0\n", 'seed = 0\ndevice = "cuda"\n'))
    report = run_workflow(load_workflow(path), RunOptions(progress=False, workers=1, gpus=2))
    assert {s: row["ok"] for s, row in report["stages"].items()} == {
        "numbers": 8, "few": 2, "gpu_probe": 8, "isolated_gpu_probe": 2, "blender_probe": 8}
    root = tmp_path / "store"
    gpu = [m["metrics"] for m in manifests(root, "gpu_probe")]
    iso = [m["metrics"] for m in manifests(root, "isolated_gpu_probe")]
    # GPU tasks ran only on GPU workers (CPU workers hide every GPU: visible ""), each worker
    # pinned to one device; the isolated stage's subprocess sees its worker's GPU
    by_pid: dict[int, set] = {}
    for g in gpu:
        by_pid.setdefault(g["pid"], set()).add(g["visible"])
    assert 1 <= len(by_pid) <= 2 and all(len(v) == 1 for v in by_pid.values())
    assert {g["visible"] for g in gpu + iso} == {"0", "1"}  # both GPUs used
    assert all(g["device"] == "cuda" and g["gpu"] == 1.0 for g in gpu)
    assert {g["device"] for g in iso} == {"cuda"} and not {g["pid"] for g in iso} & set(by_pid)
    # CPU-only work: blender tasks only on the CPU worker; unannotated stages get device "cpu"
    blender = [m["metrics"] for m in manifests(root, "blender_probe")]
    assert {b["visible"] for b in blender} == {""} and {b["device"] for b in blender} == {"cpu"}
    assert {m["device"] for m in manifests(root, "numbers")} == {"cpu"}


def test_gpu_count_errors_name_the_fix(tmp_path):
    wf = load_workflow(toy_workflow(tmp_path, '[stages.numbers]\ncount = 2\n'))
    with pytest.raises(RunError, match=r'--gpus 2 needs \[run\] device = "cuda"'):
        run_workflow(wf, RunOptions(progress=False, gpus=2))
    with pytest.raises(RunError, match="start one worker per GPU: CUDA_VISIBLE_DEVICES=k dask worker"):
        run_workflow(wf, RunOptions(progress=False, gpus=1, scheduler="tcp://127.0.0.1:1"))
