"""Crashes: `kill -9` of a whole run, and a worker killed on an external dask cluster."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from core.files import file_sha256
from pipeline.dag import RunOptions, load_workflow, run_workflow

from .conftest import complete_samples, toy_workflow, trace_counts


def wait_for(predicate, timeout: float, what: str) -> None:
    end = time.time() + timeout
    while time.time() < end:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def scheduler_address(path: Path) -> str | None:
    """The address in a dask scheduler file, or None while the file is missing or half-written
    (the scheduler creates it, then writes it: reading it the moment it exists can give '')."""
    try:
        return json.loads(path.read_text()).get("address")
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def assert_store_sound(root: Path) -> None:
    """Every folder that looks like an artifact has a manifest whose files match their checksums."""
    for stage_dir in root.iterdir():
        if not stage_dir.is_dir() or stage_dir.name.startswith("_"):
            continue
        for d in stage_dir.iterdir():
            if d.name.startswith("_") or not d.is_dir():
                continue
            manifest = json.loads((d / "manifest.json").read_text())  # raises if missing
            for name, meta in manifest["files"].items():
                assert file_sha256(d / name) == meta["sha256"], (d, name)


def test_kill_minus_9_mid_run_then_resume(tmp_path):
    trace = tmp_path / "trace"
    body = (f'[stages.numbers]\ncount = 16\nsleep_s = 0.3\ntrace = "{trace}"\n'
            f'[stages.square]\ntrace = "{trace}"\n[stages.total]\ntrace = "{trace}"\n')
    wf_path = toy_workflow(tmp_path, body)
    root = tmp_path / "store"
    proc = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "data", "run", str(wf_path), "--workers", "2",
                             "--no-progress"], start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: len(complete_samples(root, "numbers")) >= 4, 60, "4 complete samples")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the run, its cluster and its workers, mid-write
        proc.wait()
    done_before = complete_samples(root, "numbers")
    assert 4 <= len(done_before) < 16
    assert_store_sound(root)
    counts_before = trace_counts(trace)

    report = run_workflow(load_workflow(wf_path), RunOptions(progress=False, workers=2))
    assert report["stages"]["numbers"]["cached"] == len(done_before)
    assert report["stages"]["total"]["ok"] == 1 and report["problems"] == []
    assert_store_sound(root)
    assert not list((root / "numbers" / "_tmp").iterdir())  # the killed run's temp folders are gone
    counts = trace_counts(trace)
    for sample in done_before:  # finished work was not redone
        assert counts[("numbers", sample)] == counts_before[("numbers", sample)] == 1
    total = json.loads(next((root / "total").glob("*/total.json")).read_text())
    assert total == {"total": sum(i * i for i in range(16)), "n": 16}


def _start(cmd: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(cmd, start_new_session=True, stdout=open(log, "w"), stderr=subprocess.STDOUT)


def test_external_scheduler_and_a_killed_worker(tmp_path):
    dask_bin = Path(sys.executable).with_name("dask")
    sched_file = tmp_path / "scheduler.json"
    procs = [_start([str(dask_bin), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(sched_file)], tmp_path / "scheduler.log")]
    try:
        wait_for(lambda: scheduler_address(sched_file), 60, "the scheduler's address in its file")
        address = scheduler_address(sched_file)
        for i in range(2):
            procs.append(_start([str(dask_bin), "worker", address, "--nthreads", "1", "--no-dashboard",
                                 "--host", "127.0.0.1", "--name", f"w{i}", "--resources", "blender=1"],
                                tmp_path / f"worker{i}.log"))
        trace = tmp_path / "trace"
        body = (f'[stages.numbers]\ncount = 20\nsleep_s = 0.25\ntrace = "{trace}"\n'
                f'[stages.square]\ntrace = "{trace}"\n[stages.total]\ntrace = "{trace}"\n')
        wf_path = toy_workflow(tmp_path, body)
        root = tmp_path / "store"
        killed: dict[str, set] = {}

        def kill_one_worker() -> None:
            wait_for(lambda: len(complete_samples(root, "numbers")) >= 6, 60, "6 complete samples")
            killed["done_before"] = complete_samples(root, "numbers")
            os.killpg(procs[1].pid, signal.SIGKILL)  # nanny and worker: the machine is gone

        killer = threading.Thread(target=kill_one_worker)
        killer.start()
        report = run_workflow(load_workflow(wf_path), RunOptions(progress=False, scheduler=address))
        killer.join()
        assert procs[1].poll() is not None, "the worker was not killed during the run"
        assert report["problems"] == [] and report["stages"]["total"]["ok"] == 1
        counts = trace_counts(trace)
        for sample in killed["done_before"]:
            assert counts[("numbers", sample)] == 1, sample  # finished work was not redone
        assert complete_samples(root, "numbers") == {f"n{i:03d}" for i in range(20)}
        assert_store_sound(root)
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()
