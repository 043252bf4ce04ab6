"""Resource annotations route tasks to the workers that offer them; a missing resource is an error."""
from __future__ import annotations

import os

import pytest
from distributed import Client, Nanny, Scheduler, SpecCluster

from pipeline.dag import RunError, RunOptions, load_workflow, run_workflow

from .conftest import toy_workflow


def test_tasks_go_only_to_workers_with_the_resource(tmp_path):
    trace = tmp_path / "trace"
    body = (f'[stages.numbers]\ncount = 8\ntrace = "{trace}"\n'
            f'[stages.blender_square]\ninputs = {{ numbers = "numbers" }}\ntrace = "{trace}"\n')
    wf = load_workflow(toy_workflow(tmp_path, body))
    workers = {"with": {"cls": Nanny, "options": {"nthreads": 1, "resources": {"blender": 1}}},
               "without": {"cls": Nanny, "options": {"nthreads": 1}}}
    scheduler = {"cls": Scheduler, "options": {"dashboard_address": ":0"}}
    with SpecCluster(workers=workers, scheduler=scheduler) as cluster:
        with Client(cluster) as client:
            client.wait_for_workers(2)
            pids = client.run(os.getpid)
            info = client.scheduler_info(n_workers=-1)["workers"]
            blender_pid = next(pids[a] for a, w in info.items() if w.get("resources", {}).get("blender"))
            report = run_workflow(wf, RunOptions(progress=False), client=client)
    assert report["stages"]["blender_square"]["ok"] == 8
    lines = [line.split() for line in trace.read_text().splitlines()]
    assert {int(pid) for stage, _, pid in lines if stage == "blender_square"} == {blender_pid}


def test_missing_resource_is_a_clear_error(tmp_path, client):
    wf = load_workflow(toy_workflow(tmp_path, '[stages.numbers]\ncount = 2\n'
                                              '[stages.gpu_square]\ninputs = { numbers = "numbers" }\n'))
    with pytest.raises(RunError, match=r"gpu_square needs worker resource GPU=1.*--resources \"GPU=1\""):
        run_workflow(wf, RunOptions(progress=False), client=client)
