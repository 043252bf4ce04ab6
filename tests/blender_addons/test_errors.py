"""What the artist sees when something is wrong: an ERROR report with the reason (and what to fix),
nothing half-imported, no traceback in the console: a missing or unusable nabc command, a
malformed pattern file, a failing drape."""
from __future__ import annotations

import pytest

from .blender_session import run_session

pytestmark = pytest.mark.blender

_SESSION = '''
bad = os.path.join(WORK, "..", "inputs")
os.makedirs(bad, exist_ok=True)
def write(name, text):
    path = os.path.abspath(os.path.join(bad, name))
    with open(path, "w") as fh:
        fh.write(text)
    return path

# 1. The nabc command: missing, not executable, a folder, not on PATH
PREFS.nabc_path = os.path.join(bad, "no", "such", "nabc")
OUT["missing"] = op("body_create")
PREFS.nabc_path = write("nabc_not_executable", "#!/bin/sh\\necho hi\\n")
OUT["not_executable"] = op("body_create")
PREFS.nabc_path = bad
OUT["folder"] = op("body_create")
PREFS.nabc_path, path = "", os.environ["PATH"]
os.environ["PATH"] = "/usr/bin:/bin"
OUT["not_on_path"] = op("programs_load")
os.environ["PATH"] = path
OUT["objects_after_nabc_errors"] = len(bpy.data.objects)
PREFS.nabc_path = NABC_PATH
OUT["check"] = op("check_nabc")

# 2. A drape or a garment before there is a body
OUT["no_body"] = op("drape")

# 3. A body with an unknown identity label; then pattern files: not JSON, JSON that is no pattern
PROPS.body.identity = "nose-wiggle-incr=0.5"
OUT["bad_identity"] = op("body_create")
PROPS.body.identity = ""
OUT["body"] = op("body_create")
n_objects = len(bpy.data.objects)
g = PROPS.garment
g.source = "FILE"
g.pattern_file = write("broken_pattern.json", '{"panels": [{"name": "front", ')
OUT["malformed"] = op("garment_create")
g.pattern_file = write("not_a_pattern.json", '{"hello": "world"}')
OUT["not_a_pattern"] = op("garment_create")
g.pattern_file = os.path.join(bad, "missing_pattern.json")
OUT["missing_pattern"] = op("garment_create")
OUT["garment_after_errors"] = [g.garment_json, bpy.data.images.get("NABC Pattern") is not None]

# 4. Failing drapes: no garment yet, an impossible design, a corrupt body
OUT["no_garment"] = op("drape")
g.garment_json = write("impossible_garment.json",
                       json.dumps({"source": "program", "design": {"type": "tshirt", "sleeve_length": 7.0}}))
OUT["impossible_design"] = op("drape")
g.garment_json = write("lost_pattern_garment.json", json.dumps(
    {"source": "file", "file": os.path.join(bad, "gone.json"), "format": "garmentcode"}))
OUT["lost_pattern"] = op("drape")
arm = bpy.data.objects["body_armature"]
arm["nabc_body"] = '{"shape": {"gender": 0.5'
OUT["corrupt_body"] = op("drape")
OUT["objects_after_drape_errors"] = [len(bpy.data.objects), n_objects]
'''


@pytest.fixture(scope="module")
def errors(addon_zip, tmp_path_factory):
    return run_session(tmp_path_factory.mktemp("errors"), addon_zip, _SESSION, timeout=300)


def _error(result: dict) -> str:
    assert not result["ok"] and result["report"].startswith("ERROR: "), result
    assert result["error"].startswith("Error: "), result
    return result["error"]


def test_missing_or_unusable_nabc_names_the_preference_to_fix(errors):
    assert "nabc command not found at" in _error(errors["missing"])
    assert "is not executable" in _error(errors["not_executable"])
    assert "is a folder" in _error(errors["folder"])
    assert "no nabc command" in _error(errors["not_on_path"])
    for key in ("missing", "not_executable", "folder", "not_on_path"):
        assert "Preferences > Add-ons > Neural-ABC > 'nabc command'" in errors[key]["error"]
    assert errors["objects_after_nabc_errors"] == 0
    assert errors["check"]["ok"], errors["check"]


def test_no_body_yet(errors):
    assert "no body: create one in the Body section" in _error(errors["no_body"])


def test_unknown_identity_label(errors):
    message = _error(errors["bad_identity"])
    assert "Create Body:" in message and "unknown label 'nose-wiggle-incr'" in message


def test_malformed_pattern_file_gives_the_reason(errors):
    assert errors["body"]["ok"], errors["body"]
    message = _error(errors["malformed"])
    assert "Make Garment:" in message and "broken_pattern.json" in message and "not JSON" in message
    assert "not_a_pattern.json" in _error(errors["not_a_pattern"])
    assert "pattern file not found" in _error(errors["missing_pattern"])
    assert errors["garment_after_errors"] == ["", False]


def test_failing_drape_gives_the_reason(errors):
    assert "no garment: make one in the Garment section" in _error(errors["no_garment"])
    message = _error(errors["impossible_design"])
    assert message.startswith("Error: Drape: ") and "sleeve_length" in message and "outside" in message
    assert "gone.json" in _error(errors["lost_pattern"])
    assert "cannot read the body" in _error(errors["corrupt_body"])
    n_after, n_before = errors["objects_after_drape_errors"]
    assert n_after == n_before == 2


def test_errors_leave_no_traceback(errors):
    assert "Traceback" not in errors["stdout"] + errors["stderr"]
