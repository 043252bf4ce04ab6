"""Retries declared as data: a rejected sample of a `retry_rejected` stage runs again with
`config_for_attempt(cfg, 1)`; the manifest records the committed attempt, its settings and the
earlier rejection; a retry that is rejected too is kept as the sample's rejection."""
from __future__ import annotations

import json

from pipeline.dag import RunOptions, Store, load_workflow, run_workflow

from .conftest import toy_workflow


def _manifest(root, stage, sample_id):
    """(Artifact, manifest) of the complete sample `sample_id` of `stage`."""
    (folder,) = [d for d in (root / stage).iterdir() if (d / "manifest.json").is_file()
                 and json.loads((d / "manifest.json").read_text())["sample_id"] == sample_id]
    art = Store(root).load(stage, folder.name)
    return art, art.manifest


def test_a_rejection_is_retried_with_the_attempts_settings(tmp_path, client):
    wf = toy_workflow(tmp_path, '[stages.numbers]\ncount = 2\n[stages.retried_square]\nreject_ids = ["n000"]\n')
    report = run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    assert report["ok"]
    art, m = _manifest(tmp_path / "store", "retried_square", "n000")
    assert m["status"] == "ok" and m["attempts"] == 2
    assert [(e["attempt"], e["status"]) for e in m["earlier_attempts"]] == [(0, "rejected")]
    assert m["attempt_config"]["offset"] == 100 and m["attempt_config"]["reject_ids"] == []
    assert m["config"]["reject_ids"] == ["n000"]  # the key's config is the workflow's
    assert json.loads(art.file("square.json").read_text()) == {"square": 100, "attempt": 1}
    _, m1 = _manifest(tmp_path / "store", "retried_square", "n001")
    assert m1["attempts"] == 1 and m1["earlier_attempts"] == [] and "attempt_config" not in m1


def test_a_retry_rejected_again_is_kept_as_the_rejection(tmp_path, client):
    wf = toy_workflow(tmp_path, '[stages.numbers]\ncount = 1\n[stages.retried_square]\noffset = 13\n'
                                'reject_ids = ["n000"]\n')
    run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    art, m = _manifest(tmp_path / "store", "retried_square", "n000")
    assert m["status"] == "rejected" and m["attempts"] == 2 and not art.ok
    assert json.loads(art.file("square.json").read_text())["attempt"] == 1  # the last attempt's files


def test_a_final_rejection_is_not_retried(tmp_path, client):
    """Rejected(final=True) (a broken start no setting can cure) is committed at the first attempt,
    even in a `retry_rejected` stage with tries left."""
    wf = toy_workflow(tmp_path, '[stages.numbers]\ncount = 1\n[stages.retried_square]\n'
                                'final_reject_ids = ["n000"]\n')
    run_workflow(load_workflow(wf), RunOptions(progress=False), client=client)
    art, m = _manifest(tmp_path / "store", "retried_square", "n000")
    assert m["status"] == "rejected" and m["attempts"] == 1 and not art.ok
    assert m["earlier_attempts"] == []
    assert json.loads(art.file("square.json").read_text())["attempt"] == 0
