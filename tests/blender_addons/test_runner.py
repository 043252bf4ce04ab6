"""The add-on's subprocess runner (standard library only, so it loads without Blender) on the real
`nabc` command: progress lines arrive while a drape runs, and a cancel ends the whole process group
(the drape's workers too) within seconds."""
from __future__ import annotations

import importlib.util
import json
import os
import sys
import time
from pathlib import Path

import pytest

from pipeline.blender.addon_package import ADDON_DIR

from .blender_session import NABC

pytestmark = pytest.mark.blender


def _runner():
    spec = importlib.util.spec_from_file_location("neural_abc_runner", ADDON_DIR / "runner.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def _group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes of a process group, from /proc."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z" and int(fields[2]) == pgid:
            out.append(int(stat.parent.name))
    return out


def test_progress_lines_and_their_parse():
    runner = _runner()
    p = runner.parse_progress("progress 3 6 drape ok")
    assert (p.done, p.total, p.stage, p.status, p.fraction) == (3, 6, "drape", "ok", 0.5)
    assert runner.parse_progress("progress three 6") is None and runner.parse_progress("18:11 INFO x") is None
    assert runner.error_reason(["INFO noise", "error: the reason", "EGL Error"], 2) == "the reason"
    assert runner.error_reason([], 3) == "nabc exited with code 3 and no message"
    assert "PYTHONHOME" not in runner.child_environment() and "PYTHONPATH" not in runner.child_environment()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process groups from /proc")
def test_cancel_ends_a_running_drape_and_its_process_group(tmp_path):
    runner = _runner()
    body = tmp_path / "body.json"
    body.write_text(json.dumps({"shape": {k: 0.5 for k in ("gender", "age", "muscle", "weight", "height",
                                                           "proportions")}, "identity": {}}))
    garment = tmp_path / "garment.json"
    garment.write_text(json.dumps({"source": "program", "design": {"type": "skirt"}}))
    job = runner.Job([str(NABC), "blender", "dress", str(tmp_path / "out"), "--body", str(body), "--garment",
                      str(garment), "--edge-length", "0.04"], label="Drape",
                     env=runner.child_environment()).start()
    deadline = time.monotonic() + 180
    while job.running and job.progress is None and time.monotonic() < deadline:
        time.sleep(0.1)
        job.poll()
    assert job.running, job.stderr[-5:]
    assert job.progress is not None and job.progress.done >= 1 and job.progress.total >= 3
    pgid = os.getpgid(job._proc.pid)
    assert pgid == job._proc.pid  # its own group, apart from ours
    t = time.monotonic()
    job.cancel()
    assert time.monotonic() - t < 8
    assert not job.running and job.failure() == "cancelled"
    time.sleep(0.5)
    assert _group_members(pgid) == []
