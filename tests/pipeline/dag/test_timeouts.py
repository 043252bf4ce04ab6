"""The wall-clock safety net: a timed-out attempt is a retryable failure, never a result.

A busy machine must not change what a sample is: the attempt that ran out of time leaves no
artifact and no rejection, does not push the sample onto the stage's retry settings, and the next
run produces the same bytes as a run that was never disturbed. `timeout_s` is not in the key.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from pipeline.dag import RunOptions, Store, load_workflow, run_workflow
from pipeline.dag.plan import make_plan
from pipeline.dag.report import status_text, store_status

from .conftest import complete_samples, toy_workflow, trace_counts

QUIET = RunOptions(progress=False)


def slow_workflow(tmp_path: Path, *, kind: str, timeout: float, flag: Path, root: str = "store",
                  extra: str = "") -> Path:
    """numbers (2) -> sq, whose sample n001 hangs while `flag` exists; one quality retry allowed."""
    trace = tmp_path / "trace"
    body = (f'[stages.numbers]\ncount = 2\n'
            f'[stages.sq]\nkind = "{kind}"\ninputs = {{ numbers = "numbers" }}\nretries = 1\ntimeout_s = {timeout}\n'
            f'slow_ids = ["n001"]\nslow_flag = "{flag}"\ntrace = "{trace}"\n{extra}')
    return toy_workflow(tmp_path, body, root=root, name=f"{root}.toml")


def alive(pid: int) -> bool:
    """Whether `pid` runs (a zombie waiting for its reaper counts as dead)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def sample_files(root: Path, stage: str, sample: str) -> dict[str, bytes]:
    (folder,) = [d for d in (root / stage).iterdir()
                 if (d / "manifest.json").is_file() and json.loads((d / "manifest.json").read_text())["sample_id"] == sample]
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.name != "manifest.json"}


def test_isolated_attempt_is_killed_recorded_retryable_then_rerun_matches(tmp_path, client):
    flag = tmp_path / "busy"
    flag.touch()
    helper = tmp_path / "helper.pid"
    extra = f'poll = false\nhelper_pid_file = "{helper}"\n'  # only the kill can stop it
    # 10 s: ample for n000's fresh child on a loaded CI machine (2 s was not), far short of the hang
    wf_path = slow_workflow(tmp_path, kind="isolated_square", timeout=10, flag=flag, extra=extra)
    t0 = time.monotonic()
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert time.monotonic() - t0 < 45  # the hang (60 s) was cut short
    row = report["stages"]["sq"]
    assert (row["ok"], row["timed_out"], row["failed"], row["rejected"]) == (1, 1, 0, 0)
    root = tmp_path / "store"
    assert complete_samples(root, "sq") == {"n000"}  # nothing committed for the timed-out attempt
    assert trace_counts(tmp_path / "trace")[("sq", "n001")] == 1  # no retry on the safer path
    (problem,) = report["problems"]
    assert problem["timed_out"] and problem["retryable"] and "timeout_s = 10" in problem["reason"]
    assert not report["ok"] and any("timed out" in e and "retryable" in e for e in report["errors"])
    key = make_plan(load_workflow(wf_path)).lookup("sq", "n001").key
    record = Store(root).load_failure("sq", key)
    assert record["timed_out"] and record["retryable"] and len(record["attempts"]) == 1
    assert helper.is_file()  # the child got to its hang, and its helper process died with it
    end = time.monotonic() + 10
    while alive(int(helper.read_text())) and time.monotonic() < end:
        time.sleep(0.05)
    assert not alive(int(helper.read_text()))
    status = store_status(load_workflow(wf_path))
    assert status["stages"]["sq"]["timed_out"] == 1 and status["stages"]["sq"]["failed"] == 0
    assert "timed out sq/n001" in status_text(status) and "timeout_s" in status_text(status)

    # the machine is quiet again; a changed timeout_s keeps every key (n000 stays cached)
    flag.unlink()
    wf_path = slow_workflow(tmp_path, kind="isolated_square", timeout=60, flag=flag, extra=extra)
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert report["ok"] and report["stages"]["sq"]["cached"] == 1 and report["stages"]["sq"]["ok"] == 1
    assert Store(root).load_failure("sq", key) is None
    undisturbed = slow_workflow(tmp_path, kind="isolated_square", timeout=60, flag=flag, extra=extra, root="quiet")
    run_workflow(load_workflow(undisturbed), QUIET, client=client)
    files = sample_files(root, "sq", "n001")
    assert files == sample_files(tmp_path / "quiet", "sq", "n001")
    assert json.loads(files["square.json"])["attempt"] == 0


def test_in_process_stage_polls_its_deadline_and_keeps_attempt_zero(tmp_path, client):
    flag = tmp_path / "busy"
    flag.touch()
    wf_path = slow_workflow(tmp_path, kind="square", timeout=3, flag=flag)  # n000 takes milliseconds
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    row = report["stages"]["sq"]
    assert (row["ok"], row["timed_out"], row["failed"]) == (1, 1, 0)
    assert trace_counts(tmp_path / "trace")[("sq", "n001")] == 1  # retries = 1 was not used
    assert complete_samples(tmp_path / "store", "sq") == {"n000"}
    flag.unlink()
    report = run_workflow(load_workflow(wf_path), QUIET, client=client)
    assert report["ok"] and report["stages"]["sq"]["ok"] == 1
    assert json.loads(sample_files(tmp_path / "store", "sq", "n001")["square.json"]) == {"square": 1, "attempt": 0}


def test_timeout_s_and_min_usable_are_not_in_the_key(tmp_path):
    flag = tmp_path / "absent"
    keys = []
    for timeout, more in ((5, ""), (500, "min_usable = 1.0\n")):
        wf = load_workflow(slow_workflow(tmp_path, kind="square", timeout=timeout, flag=flag, extra=more))
        assert wf.stages["sq"].timeout_s == timeout
        keys.append({(p.stage, p.sample.id): p.key for ps in make_plan(wf).samples.values() for p in ps})
    assert keys[0] == keys[1]
