"""Bad command-line arguments, one row each: the command exits 2 with a message naming the file
or the flag, and writes nothing."""
from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from tests.pipeline.dag.conftest import toy_workflow

runner = CliRunner()


def _escaping_workflow(tmp_path):
    return [toy_workflow(tmp_path, '[stages."../out"]\nkind = "numbers"\ncount = 1\n')], ["stages.../out", "plain name"]


def _two_roots(tmp_path):
    a = toy_workflow(tmp_path, "[stages.numbers]\ncount = 1\n", name="a.toml", root="sa")
    b = toy_workflow(tmp_path, "[stages.numbers]\ncount = 1\n", name="b.toml", root="sb")
    return [a, b], ["different stores"]


def _depth_without_intrinsics(tmp_path):
    from PIL import Image

    Image.fromarray(np.full((20, 30), 1500, np.uint16)).save(tmp_path / "d.png")
    return [tmp_path / "d.png", "--model", tmp_path], ["d.png", "--intrinsics"]


def _missing_workflow(tmp_path):
    return [tmp_path / "nope.toml"], ["nope.toml: no such workflow file"]


CASES = {
    "data run: a stage name that leaves the store": (["data", "run"], _escaping_workflow),
    "data gc: workflows of two stores": (["data", "gc"], _two_roots),
    "model fit: a depth image without intrinsics": (["model", "fit"], _depth_without_intrinsics),
    "data status: no such workflow": (["data", "status"], _missing_workflow),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_arguments(tmp_path, case):
    command, make = CASES[case]
    args, words = make(tmp_path)
    if case.startswith("model fit"):  # a model folder is needed before the input is read
        from model.nets.model import FourSpaceModel
        from model.train.checkpoint import save_model
        from model.train.small import small_model_config

        save_model(FourSpaceModel(small_model_config(), ["i0"], ["g0"]), tmp_path / "m")
        args[2] = tmp_path / "m"
    before = sorted(p.name for p in tmp_path.rglob("*"))
    res = runner.invoke(app, command + [str(a) for a in args])
    assert res.exit_code == 2, res.output
    assert all(w in res.output for w in words), res.output
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written
