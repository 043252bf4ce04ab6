"""Batched stages (`Stage.batch_size > 1`): the engine hands a worker fixed chunks of the plan, the
stage runs each chunk at once (`run_batch`), and every sample still gets its own artifact, manifest
and failure record; one member's failure fails only itself; a rerun redoes only what is missing."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.batch import plan_batches

from .conftest import complete_samples, toy_workflow, trace_counts
from .test_crash_resume import assert_store_sound, wait_for


def _batches(path: Path) -> list[tuple[int, list[str]]]:
    return [(int(a), b.split(",")) for a, b in (line.split() for line in path.read_text().splitlines())]


def _squares(root: Path, stage: str) -> dict[str, float]:
    out = {}
    for d in (root / stage).iterdir():
        if (d / "manifest.json").is_file():
            m = json.loads((d / "manifest.json").read_text())
            if m["status"] == "ok":
                out[m["sample_id"]] = json.loads((d / "square.json").read_text())["square"]
    return out


def test_plan_batches_are_fixed_chunks():
    assert plan_batches(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]
    assert plan_batches([], 4) == [] and plan_batches([1], 8) == [[1]]


@pytest.mark.parametrize("kind", ["batched_square", "isolated_batched_square"])
def test_batches_run_chunks_and_match_single_samples(tmp_path, client, kind):
    batches = tmp_path / "batches"
    body = (f'[stages.numbers]\ncount = 7\n[stages.square]\n'
            f'[stages.batched]\nkind = "{kind}"\ninputs = {{ numbers = "numbers" }}\nbatch_trace = "{batches}"\n')
    wf = toy_workflow(tmp_path, body)
    report = run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    assert report["stages"]["batched"]["ok"] == 7 and report["problems"] == []
    assert sorted(b for _, b in _batches(batches)) == [["n000", "n001", "n002"], ["n003", "n004", "n005"], ["n006"]]
    root = tmp_path / "store"
    assert _squares(root, "batched") == _squares(root, "square")  # one artifact per sample, same results
    assert_store_sound(root)


def test_an_exploding_world_fails_alone_and_its_retry_runs_alone(tmp_path, client):
    batches = tmp_path / "batches"
    body = (f'[stages.numbers]\ncount = 6\n'
            f'[stages.batched]\nkind = "batched_square"\ninputs = {{ numbers = "numbers" }}\n'
            f'batch_trace = "{batches}"\nexplode_ids = ["n001"]\nfail_ids = ["n004"]\n')
    wf = toy_workflow(tmp_path, body)
    report = run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    row = report["stages"]["batched"]
    assert row["ok"] == 4 and row["failed"] == 2
    reasons = {p["sample"]: p["reason"] for p in report["problems"]}
    assert reasons.keys() == {"n001", "n004"} and "exploded" in reasons["n001"]
    assert complete_samples(tmp_path / "store", "batched") == {"n000", "n002", "n003", "n005"}
    # with a retry, only the failed members run again, together, at attempt 1
    (tmp_path / "batches").unlink()
    wf = toy_workflow(tmp_path, body.replace('kind = "batched_square"', 'kind = "batched_square"\nretries = 1'))
    report = run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    assert sorted(_batches(batches)) == [(0, ["n001"]), (0, ["n004"]), (1, ["n001"]), (1, ["n004"])]
    assert report["stages"]["batched"]["ok"] == 1 and report["stages"]["batched"]["failed"] == 1  # n004 always fails
    assert json.loads(next(m for m in (tmp_path / "store" / "batched").glob("*/manifest.json")
                           if json.loads(m.read_text())["sample_id"] == "n001").read_text())["attempts"] == 2


@pytest.mark.parametrize("kind", ["batched_square", "isolated_batched_square"])
def test_a_member_that_fails_its_whole_batch_fails_alone(tmp_path, client, kind):
    """A batch call that raises (one member's input breaks the shared model) runs its members
    again one at a time in the same attempt: only the member that fails alone fails."""
    batches = tmp_path / "batches"
    body = (f'[stages.numbers]\ncount = 6\n[stages.square]\n'
            f'[stages.batched]\nkind = "{kind}"\ninputs = {{ numbers = "numbers" }}\n'
            f'batch_trace = "{batches}"\npoison_ids = ["n001"]\n')
    wf = toy_workflow(tmp_path, body)
    report = run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    row = report["stages"]["batched"]
    assert row["ok"] == 5 and row["failed"] == 1
    (problem,) = [p for p in report["problems"] if p["stage"] == "batched"]
    assert problem["sample"] == "n001" and "degenerate" in problem["reason"]
    assert sorted(_batches(batches)) == [(0, ["n000"]), (0, ["n000", "n001", "n002"]), (0, ["n001"]), (0, ["n002"]),
                                         (0, ["n003", "n004", "n005"])]
    root = tmp_path / "store"
    squares = _squares(root, "batched")
    assert squares == {k: v for k, v in _squares(root, "square").items() if k != "n001"}
    assert_store_sound(root)


def test_a_killed_batched_run_redoes_only_unfinished_samples(tmp_path, client):
    trace, batches = tmp_path / "trace", tmp_path / "batches"
    body = (f'[stages.numbers]\ncount = 12\n'
            f'[stages.batched]\nkind = "batched_square"\ninputs = {{ numbers = "numbers" }}\nbatch = 2\n'
            f'sleep_s = 0.8\ntrace = "{trace}"\nbatch_trace = "{batches}"\n')
    wf = toy_workflow(tmp_path, body)
    root = tmp_path / "store"
    proc = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "data", "run", str(wf), "--workers", "1",
                             "--no-progress"], start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: len(complete_samples(root, "batched")) >= 4, 120, "two finished batches")
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    done = complete_samples(root, "batched")
    assert 4 <= len(done) < 12 and len(done) % 2 == 0  # whole batches: both members commit together
    before = trace_counts(trace)
    report = run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    assert report["stages"]["batched"]["cached"] == len(done) and report["stages"]["batched"]["ok"] == 12 - len(done)
    counts = trace_counts(trace)
    assert all(counts[("batched", s)] == before[("batched", s)] == 1 for s in done)
    assert sum(counts.values()) == 12 + sum(before.values()) - len(done)  # the killed batch ran twice
    assert_store_sound(root)
