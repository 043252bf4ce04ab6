"""The extension package: reproducible, valid by Blender's own validator, installs, enables and
disables in headless bpy (Blender's user folders in the test's tmp dir)."""
from __future__ import annotations

import hashlib
import importlib.util
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

from pipeline.blender.addon_package import ADDON_DIR, build_addon_zip

from .blender_session import ADDON_MODULE, BLENDER_PYTHON, run_session

pytestmark = pytest.mark.blender

OPERATORS = ("body_create", "body_read", "programs_load", "design_reset", "garment_create", "drape", "poses_load",
             "pose_apply", "model_load", "model_run", "export", "check_nabc", "cancel")


def _blender_ext_cli() -> Path:
    """Blender's own extension command (`blender --command extension`), shipped inside the bpy wheel
    of the Blender the sessions run (BLENDER_PYTHON)."""
    if BLENDER_PYTHON == sys.executable:
        origin = importlib.util.find_spec("bpy").origin
    else:
        origin = subprocess.run([BLENDER_PYTHON, "-c", "import importlib.util; print(importlib.util.find_spec('bpy').origin)"],
                                capture_output=True, text=True, check=True, timeout=60).stdout.strip()
    root = Path(origin).parent
    found = sorted(root.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    assert found, f"no blender_ext.py under {root}"
    return found[-1]


def test_zip_is_reproducible_and_has_the_manifest_at_its_root(addon_zip, tmp_path):
    manifest = tomllib.loads((ADDON_DIR / "blender_manifest.toml").read_text())
    assert addon_zip.name == f"neural_abc-{manifest['version']}.zip"
    assert manifest["id"] == "neural_abc" and manifest["type"] == "add-on"
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"] and manifest["blender_version_min"] == "4.2.0"
    again = build_addon_zip(tmp_path)
    assert hashlib.sha256(again.read_bytes()).digest() == hashlib.sha256(addon_zip.read_bytes()).digest()
    with zipfile.ZipFile(addon_zip) as zf:
        names = zf.namelist()
        assert names == sorted(names)
        assert {"blender_manifest.toml", "__init__.py", "runner.py", "panels.py"} <= set(names)
        assert not [n for n in names if "__pycache__" in n or n.endswith(".pyc")]
        assert {i.date_time for i in zf.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_blenders_validator_accepts_the_package(addon_zip):
    proc = subprocess.run([BLENDER_PYTHON, str(_blender_ext_cli()), "validate", str(addon_zip)],
                          capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Success" in proc.stdout


def test_addon_imports_nothing_but_blender_and_the_standard_library():
    allowed = {"bpy", "mathutils"} | set(sys.stdlib_module_names)
    for path in ADDON_DIR.glob("*.py"):
        for line in path.read_text().splitlines():
            words = line.split()
            if len(words) >= 2 and words[0] in ("import", "from") and not words[1].startswith("."):
                top = words[1].split(".")[0].rstrip(",")
                assert top in allowed or top == "__future__", f"{path.name}: {line.strip()}"


def test_installs_enables_and_disables_in_headless_blender(addon_zip, tmp_path):
    out = run_session(tmp_path, addon_zip, '''
        OUT["enabled"] = ADDON in bpy.context.preferences.addons
        OUT["operators"] = sorted(n for n in dir(bpy.ops.neural_abc) if not n.startswith("_"))
        OUT["panel"] = hasattr(bpy.types, "NABC_PT_main")
        OUT["program"] = PROPS.garment.program
        OUT["installed"] = sorted(os.listdir(os.path.join(os.environ["BLENDER_USER_EXTENSIONS"], "user_default",
                                                          "neural_abc")))
        bpy.ops.preferences.addon_disable(module=ADDON)
        OUT["after_disable"] = [ADDON in bpy.context.preferences.addons, hasattr(bpy.types.Scene, "neural_abc"),
                                hasattr(bpy.types, "NABC_PT_main")]
        bpy.ops.preferences.addon_enable(module=ADDON)
        OUT["after_enable"] = [ADDON in bpy.context.preferences.addons, hasattr(bpy.types.Scene, "neural_abc")]
    ''', timeout=120)
    assert out["install"] == ["FINISHED"] and out["enabled"]
    assert set(OPERATORS) <= set(out["operators"]), out["operators"]
    assert out["panel"] and out["program"] == "tshirt"
    assert "blender_manifest.toml" in out["installed"] and "__init__.py" in out["installed"]
    assert out["after_disable"] == [False, False, False]
    assert out["after_enable"] == [True, True]
    assert ADDON_MODULE.endswith("neural_abc")
    assert "Traceback" not in out["stdout"] + out["stderr"]
