"""The `nabc` command line: --help everywhere, clear errors, run/status/dry-run end to end."""
from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from pipeline.cli import app

from .dag.conftest import toy_workflow

runner = CliRunner()


@pytest.mark.parametrize("args", [[], ["data"], ["data", "run"], ["data", "status"], ["data", "stages"]])
def test_help_on_every_command(args):
    result = runner.invoke(app, args + ["--help"])
    assert result.exit_code == 0, result.output
    assert "Usage" in result.output


def test_bad_workflow_exits_2_with_the_message(tmp_path):
    path = toy_workflow(tmp_path, "[stages.numbers]\ncount = -1.5\n")
    result = runner.invoke(app, ["data", "run", str(path)])
    assert result.exit_code == 2
    assert "stages.numbers.count" in result.output and "expected integer" in result.output


def test_unknown_only_stage_is_an_error(tmp_path):
    path = toy_workflow(tmp_path, "[stages.numbers]\ncount = 1\n")
    result = runner.invoke(app, ["data", "run", str(path), "--only", "nope"])
    assert result.exit_code == 2 and "--only nope: no such stage" in result.output


def test_dry_run_status_and_run(tmp_path):
    path = toy_workflow(tmp_path, '[stages.numbers]\ncount = 3\n[stages.square]\nfail_ids = ["n001"]\n')
    result = runner.invoke(app, ["data", "run", str(path), "--dry-run", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["stages"]["square"]["to_run"] == 3  # --json: stdout is the report alone
    assert "[run] modules imported" in result.stderr and "tests.pipeline.dag.toy_stages" in result.stderr
    result = runner.invoke(app, ["data", "run", str(path), "--workers", "1", "--no-progress"])
    assert result.exit_code == 0, result.output  # two of three usable: a failed sample alone is data
    assert "failed square/n001" in result.output and "run FAILED" not in result.output
    result = runner.invoke(app, ["data", "run", str(path), "--workers", "1", "--no-progress", "--strict"])
    assert result.exit_code == 1  # --strict: a failed sample fails the command
    result = runner.invoke(app, ["data", "status", str(path)])
    assert result.exit_code == 0 and "failed square/n001" in result.output


def test_run_with_a_stage_left_empty_exits_1_naming_it(tmp_path):
    path = toy_workflow(tmp_path, '[stages.numbers]\ncount = 2\n[stages.square]\nreject_ids = ["n000", "n001"]\n')
    result = runner.invoke(app, ["data", "run", str(path), "--workers", "1", "--no-progress"])
    assert result.exit_code == 1, result.output
    assert "run FAILED" in result.output and "square: 0 of 2 samples usable" in result.output
    assert "square too large" in result.output
    report = json.loads((tmp_path / "store" / "_runs" / "latest.json").read_text())
    assert report["ok"] is False and report["errors"][0].startswith("square: 0 of 2")
    assert "run FAILED" in next((tmp_path / "store" / "_runs").glob("*.txt")).read_text()


def test_stages_lists_config_docs():
    result = runner.invoke(app, ["data", "stages", "--modules", "tests.pipeline.dag.toy_stages"])
    assert result.exit_code == 0
    assert "[stages.square]" in result.output and "fail_ids" in result.output and "sample ids that raise" in result.output
