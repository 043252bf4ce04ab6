"""Bad workflow files give errors naming the file, the key and the expected form."""
from __future__ import annotations

import pytest

from pipeline.dag import WorkflowError, load_workflow

from .conftest import toy_workflow


def error_of(tmp_path, body: str, **kw) -> str:
    path = toy_workflow(tmp_path, body, **kw)
    with pytest.raises(WorkflowError) as info:
        load_workflow(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    return msg


def test_unknown_key_names_it_and_the_allowed_keys(tmp_path):
    msg = error_of(tmp_path, "[stages.numbers]\ncount = 3\ncuont = 4\n")
    assert "stages.numbers" in msg and "cuont" in msg and "count" in msg and "allowed keys" in msg


def test_wrong_type_names_key_and_expected_form(tmp_path):
    msg = error_of(tmp_path, '[stages.numbers]\ncount = "three"\n')
    assert "stages.numbers.count" in msg and "expected integer" in msg and "'three'" in msg


def test_wrong_element_type_in_a_list(tmp_path):
    msg = error_of(tmp_path, '[stages.numbers]\ncount = 2\n[stages.square]\nfail_ids = ["n000", 3]\n')
    assert "stages.square.fail_ids[1]" in msg and "expected string" in msg


def test_missing_required_key(tmp_path):
    msg = error_of(tmp_path, "[stages.numbers]\nstart = 1\n")
    assert "missing required key 'count'" in msg


def test_missing_upstream_stage(tmp_path):
    msg = error_of(tmp_path, "[stages.square]\n")
    assert "stages.square.inputs.numbers" in msg and "needs stage 'numbers'" in msg


def test_cycle_is_named(tmp_path):
    body = ("[stages.numbers]\ncount = 2\n"
            "[stages.a]\nkind = \"square\"\ninputs = { numbers = \"b\" }\n"
            "[stages.b]\nkind = \"square\"\ninputs = { numbers = \"a\" }\n")
    msg = error_of(tmp_path, body)
    assert "cycle" in msg and ("a -> b -> a" in msg or "b -> a -> b" in msg)


def test_unknown_kind_lists_known_kinds(tmp_path):
    msg = error_of(tmp_path, "[stages.sqaure]\n")
    assert "unknown stage kind 'sqaure'" in msg and "square" in msg


def test_unknown_input_slot(tmp_path):
    msg = error_of(tmp_path, '[stages.numbers]\ncount = 2\n[stages.square]\ninputs = { nums = "numbers" }\n')
    assert "stages.square.inputs" in msg and "nums" in msg and "numbers" in msg


def test_bad_retries(tmp_path):
    msg = error_of(tmp_path, "[stages.numbers]\ncount = 2\nretries = -1\n")
    assert "stages.numbers.retries" in msg


def test_toml_syntax_error(tmp_path):
    msg = error_of(tmp_path, "[stages.numbers\ncount = 2\n")
    assert "not valid TOML" in msg and "line" in msg


def test_run_table_checked(tmp_path):
    path = tmp_path / "wf.toml"
    path.write_text('[run]\nname = "x"\nroot = "s"\nseed = "zero"\n[stages.numbers]\ncount = 1\n')
    with pytest.raises(WorkflowError, match=r"run\.seed: expected integer"):
        load_workflow(path)
    path.write_text('[stages.numbers]\ncount = 1\n')
    with pytest.raises(WorkflowError, match=r"missing \[run\] table"):
        load_workflow(path)
    path.write_text('[run]\nname = "x"\nroot = "s"\n[stage.numbers]\ncount = 1\n')
    with pytest.raises(WorkflowError, match="unknown top-level table"):
        load_workflow(path)


def test_missing_file(tmp_path):
    with pytest.raises(WorkflowError, match="no such workflow file"):
        load_workflow(tmp_path / "nope.toml")


def test_good_file_loads_in_topological_order(tmp_path):
    wf = load_workflow(toy_workflow(tmp_path, "[stages.total]\n[stages.square]\n[stages.numbers]\ncount = 2\n"))
    assert wf.order == ("numbers", "square", "total")
    assert wf.stages["numbers"].config.count == 2


@pytest.mark.parametrize("value", ["0", "-1", '"10"', "true", "nan"])
def test_bad_timeout_s(tmp_path, value):
    msg = error_of(tmp_path, f"[stages.numbers]\ncount = 2\ntimeout_s = {value}\n")
    assert "stages.numbers.timeout_s" in msg and "number of seconds > 0" in msg


@pytest.mark.parametrize("value", ["1.5", "-0.1", '"all"', "false"])
def test_bad_min_usable(tmp_path, value):
    msg = error_of(tmp_path, f"[stages.numbers]\ncount = 2\nmin_usable = {value}\n")
    assert "stages.numbers.min_usable" in msg and "fraction from 0 to 1" in msg


def test_engine_keys_load_with_kind_defaults(tmp_path):
    body = ("[stages.numbers]\ncount = 2\ntimeout_s = 7\nmin_usable = 0.5\n"
            "[stages.a]\nkind = \"patient_square\"\ninputs = { numbers = \"numbers\" }\n"
            "[stages.b]\nkind = \"patient_square\"\ninputs = { numbers = \"numbers\" }\ntimeout_s = inf\n")
    wf = load_workflow(toy_workflow(tmp_path, body))
    assert (wf.stages["numbers"].timeout_s, wf.stages["numbers"].min_usable) == (7.0, 0.5)
    assert (wf.stages["a"].timeout_s, wf.stages["a"].min_usable) == (120.0, None)  # the kind's default
    assert wf.stages["b"].timeout_s is None  # inf: no safety net


def test_config_may_not_use_engine_keys():
    import dataclasses

    from pipeline.dag import Stage, register

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class Cfg:
        timeout_s: float = 1.0

    class Bad(Stage):
        name, code_version, Config = "bad_timeout", "1", Cfg

    with pytest.raises(TypeError, match="reserved workflow key"):
        register(Bad)
