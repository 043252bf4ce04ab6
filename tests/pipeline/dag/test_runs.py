"""Runs through real dask on real files: caching, invalidation, failures, determinism."""
from __future__ import annotations

import json
import threading
import time
from pathlib import Path

from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.report import store_status

from .conftest import complete_samples, toy_workflow, trace_counts

QUIET = RunOptions(progress=False)


def chain(tmp_path: Path, *, count=4, start=0, offset=0.0, fail="", reject="", retries=0, seed=0, root="store",
          name_suffix=""):
    trace = tmp_path / f"{root}.trace"
    body = (f'[stages.numbers]\ncount = {count}\nstart = {start}\ntrace = "{trace}"\n'
            f'[stages.square]\noffset = {offset}\nfail_ids = [{fail}]\nreject_ids = [{reject}]\n'
            f'retries = {retries}\ntrace = "{trace}"\n'
            f'[stages.total]\ntrace = "{trace}"\n')
    return toy_workflow(tmp_path, body, seed=seed, root=root, name=f"wf{name_suffix}.toml"), trace


def executed(trace: Path, before: dict) -> dict[str, int]:
    """Executions per stage since the `before` snapshot of the trace."""
    out: dict[str, int] = {"numbers": 0, "square": 0, "total": 0}
    for k, n in trace_counts(trace).items():
        out[k[0]] = out.get(k[0], 0) + n - before.get(k, 0)
    return out


def test_config_change_reruns_only_affected_stages(tmp_path, client):
    wf_path, trace = chain(tmp_path)
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert report["stages"]["numbers"]["ok"] == 4 and report["stages"]["total"]["ok"] == 1
    snap = trace_counts(trace)
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert executed(trace, snap) == {"numbers": 0, "square": 0, "total": 0}
    assert report["stages"]["square"]["cached"] == 4

    wf_path, _ = chain(tmp_path, offset=1.0)  # a downstream config change
    snap = trace_counts(trace)
    run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert executed(trace, snap) == {"numbers": 0, "square": 4, "total": 1}
    totals = sorted(json.loads(p.read_text())["total"] for p in (tmp_path / "store" / "total").glob("*/total.json"))
    assert totals == [0 + 1 + 4 + 9, 0 + 1 + 4 + 9 + 4 * 1.0]  # the old key's result is kept beside


def test_upstream_change_propagates_downstream(tmp_path, client):
    wf_path, trace = chain(tmp_path)
    run_workflow(load_workflow(wf_path), QUIET, client=client)
    wf_path, _ = chain(tmp_path, start=10)
    snap = trace_counts(trace)
    run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert executed(trace, snap) == {"numbers": 4, "square": 4, "total": 1}
    totals = sorted(json.loads(p.read_text())["total"] for p in (tmp_path / "store" / "total").glob("*/total.json"))
    assert totals == [14.0, 100.0 + 121 + 144 + 169]


def test_failing_sample_is_recorded_and_the_rest_finish(tmp_path, client):
    wf_path, trace = chain(tmp_path, count=5, fail='"n001"', reject='"n003"', retries=1)
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    sq = report["stages"]["square"]
    assert (sq["ok"], sq["failed"], sq["rejected"]) == (3, 1, 1)
    assert trace_counts(trace)[("square", "n001")] == 2  # one retry
    # the aggregate ran on what is available: n000, n002, n004
    total = json.loads(next((tmp_path / "store" / "total").glob("*/total.json")).read_text())
    assert total == {"total": 0 + 4 + 16, "n": 3}

    status = store_status(load_workflow(wf_path))
    assert status["stages"]["square"] == {"total": 5, "complete": 3, "rejected": 1, "failed": 1, "timed_out": 0,
                                         "pending": 0}
    failed = [p for p in status["problems"] if p["status"] == "failed"]
    assert failed[0]["sample"] == "n001" and "configured to fail" in failed[0]["reason"]
    record = json.loads(Path(failed[0]["path"]).read_text())
    assert "Traceback" in record["traceback"] and len(record["attempts"]) == 2

    # a rerun retries the failure; the rejected sample and the aggregate stay as they are
    snap = trace_counts(trace)
    run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert executed(trace, snap) == {"numbers": 0, "square": 2, "total": 0}


def test_transient_failure_fixed_later_updates_the_aggregate(tmp_path, client):
    flag = tmp_path / "fault"
    flag.touch()
    wf_path = toy_workflow(tmp_path, f'[stages.numbers]\ncount = 3\n[stages.square]\nfail_ids = ["n001"]\n'
                                     f'fail_flag = "{flag}"\n[stages.total]\n')
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert report["stages"]["square"]["failed"] == 1
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)  # still failing: total is current
    assert report["stages"]["total"]["cached"] == 1
    flag.unlink()
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert report["stages"]["square"]["ok"] == 1 and report["stages"]["total"]["ok"] == 1
    total = json.loads(next((tmp_path / "store" / "total").glob("*/total.json")).read_text())
    assert total == {"total": 0 + 1 + 4, "n": 3}
    assert store_status(load_workflow(wf_path))["problems"] == []


def test_same_seed_gives_byte_identical_artifacts(tmp_path, client):
    def files(root: Path) -> dict[str, bytes]:
        return {f"{p.parent.parent.name}/{json.loads((p.parent / 'manifest.json').read_text())['sample_id']}/{p.name}":
                p.read_bytes() for p in root.glob("*/*/*") if p.name != "manifest.json" and "_" not in p.parent.name[:1]}

    a, _ = chain(tmp_path, root="a", seed=7)
    run_workflow(load_workflow(a), QUIET, client=client)
    b, _ = chain(tmp_path, root="b", seed=7)
    run_workflow(load_workflow(b), QUIET, client=client)
    c, _ = chain(tmp_path, root="c", seed=8)
    run_workflow(load_workflow(c), QUIET, client=client)
    fa, fb, fc = files(tmp_path / "a"), files(tmp_path / "b"), files(tmp_path / "c")
    assert len(fa) == 4 * 2 + 4 + 1 and fa == fb
    assert fa["numbers/n000/noise.npy"] != fc["numbers/n000/noise.npy"]


def test_force_only_and_dry_run(tmp_path, client):
    wf_path, trace = chain(tmp_path)
    wf = load_workflow(wf_path)
    dry = run_workflow(wf, RunOptions(progress=False, dry_run=True))
    assert {s: r["to_run"] for s, r in dry["stages"].items()} == {"numbers": 4, "square": 4, "total": 1}
    assert not (tmp_path / "store" / "numbers").exists()

    report = run_workflow(wf, RunOptions(progress=False, only=("square",)), client=client)
    assert set(report["stages"]) == {"numbers", "square"}
    assert complete_samples(tmp_path / "store", "total") == set()
    snap = trace_counts(trace)
    run_workflow(wf, RunOptions(progress=False, force=("numbers",)), client=client)
    assert executed(trace, snap) == {"numbers": 4, "square": 0, "total": 1}


def test_isolated_stage_survives_a_crashing_sample(tmp_path, client):
    body = ('[stages.numbers]\ncount = 3\n'
            '[stages.isolated_square]\ninputs = { numbers = "numbers" }\ncrash_ids = ["n001"]\n')
    wf_path = toy_workflow(tmp_path, body)
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    row = report["stages"]["isolated_square"]
    assert (row["ok"], row["failed"]) == (2, 1)
    problem = report["problems"][0]
    assert problem["sample"] == "n001" and "exit code 3" in problem["reason"]


def test_default_local_cluster_run_and_lock(tmp_path):
    wf_path, _ = chain(tmp_path, count=2)
    report = run_workflow(load_workflow(wf_path), RunOptions(progress=False, workers=1))
    assert report["stages"]["total"]["ok"] == 1
    latest = json.loads((tmp_path / "store" / "_runs" / "latest.json").read_text())
    assert latest["stages"] == report["stages"]
    assert list((tmp_path / "store" / "_runs").glob("*.txt"))


def test_a_run_waits_on_its_own_client_not_the_current_one(tmp_path, client):
    """Another client current in the process (a notebook's; here the module's) whose event loop is
    busy must not hold up a run on a client of its own: its futures are tracked on its own loop."""
    wf_path, _ = chain(tmp_path, count=2)
    release = threading.Event()
    client.loop.add_callback(release.wait, 60)  # the other client's loop blocks until released
    try:
        with client.as_current():
            t0 = time.monotonic()
            report = run_workflow(load_workflow(wf_path), RunOptions(progress=False, workers=1))
            elapsed = time.monotonic() - t0
    finally:
        release.set()
    assert report["stages"]["total"]["ok"] == 1 and elapsed < 40
