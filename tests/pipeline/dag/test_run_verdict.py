"""A degraded run is a failed run: a stage that ran with nothing usable (or fewer usable samples
than its `min_usable` share) fails the run, with the stage, the counts and the first reasons."""
from __future__ import annotations

from pipeline.dag import RunOptions, load_workflow, run_workflow
from pipeline.dag.report import needed_usable

from .conftest import toy_workflow

QUIET = RunOptions(progress=False)


def squares(tmp_path, *, reject: list[str], min_usable: float | None = None, root: str = "store"):
    body = ('[stages.numbers]\ncount = 4\n'
            f'[stages.square]\nreject_ids = {reject!r}\n'.replace("'", '"')
            + (f"min_usable = {min_usable}\n" if min_usable is not None else "") + "[stages.total]\n")
    return toy_workflow(tmp_path, body, root=root, name=f"{root}.toml")


ALL = ["n000", "n001", "n002", "n003"]


def test_a_stage_with_nothing_usable_fails_the_run_also_when_cached(tmp_path, client):
    wf = load_workflow(squares(tmp_path, reject=ALL))
    for _ in range(2):  # the second run finds the rejected samples cached: still nothing usable
        report = run_workflow(wf, QUIET, client=client)
        assert not report["ok"]
        (error,) = report["errors"]  # total ran (on no input) and numbers are fine
        assert error.startswith("square: 0 of 4 samples usable (at least 1 needed): 4 rejected; first: n000 rejected: "
                                "square too large"), error
        assert "nabc data status" in error
    assert report["stages"]["square"]["cached"] == 4


def test_min_usable_demands_a_share(tmp_path, client):
    wf = load_workflow(squares(tmp_path, reject=ALL[1:]))  # one of four usable
    assert run_workflow(wf, QUIET, client=client)["ok"]  # the default: at least one
    report = run_workflow(load_workflow(squares(tmp_path, reject=ALL[1:], min_usable=0.5)), QUIET, client=client)
    assert not report["ok"] and report["errors"][0].startswith("square: 1 of 4 samples usable (min_usable = 0.5: 2 needed)")
    assert run_workflow(load_workflow(squares(tmp_path, reject=ALL[1:], min_usable=0.25)), QUIET, client=client)["ok"]
    # min_usable = 0: an optional stage may end empty
    assert run_workflow(load_workflow(squares(tmp_path, reject=ALL, min_usable=0, root="opt")), QUIET,
                        client=client)["ok"]


def test_only_checks_the_stages_that_ran(tmp_path, client):
    wf = load_workflow(squares(tmp_path, reject=ALL))
    assert run_workflow(wf, RunOptions(progress=False, only=("numbers",)), client=client)["ok"]


def test_needed_usable():
    assert [needed_usable(None, n) for n in (0, 1, 7)] == [0, 1, 1]
    assert [needed_usable(f, 4) for f in (0.0, 0.25, 0.5, 0.51, 1.0)] == [0, 1, 2, 3, 4]
    assert needed_usable(0.1, 3) == 1 and needed_usable(0.3, 10) == 3
