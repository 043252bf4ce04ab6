"""Run the add-on in a fresh headless Blender (`bpy`) process: bpy is one global state per process,
so each session is a subprocess whose Blender user folders (config, scripts, extensions) live in the
test's tmp dir. The session installs and enables the extension .zip the way a user does, points the
`nabc` preference at this environment's command, runs the test's script and returns what it saved.

    result = run_session(tmp_path, addon_zip, '''
        OUT["body"] = op("body_create")          # {"ok", "result", "error", "report", "seconds"}
        OUT["names"] = sorted(o.name for o in bpy.data.objects)
    ''')
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
NABC = Path(sys.executable).parent / "nabc"
#: the Python whose `bpy` runs the sessions: this one, or another Blender's (`bash dev.sh blender 4.2.0`)
BLENDER_PYTHON = os.environ.get("NABC_TEST_BLENDER_PYTHON") or sys.executable
ADDON_MODULE = "bl_ext.user_default.neural_abc"

_PRELUDE = '''
import json, os, sys, time, traceback
ZIP, NABC_PATH, WORK, RESULT = sys.argv[1:5]
import bpy

ADDON = "bl_ext.user_default.neural_abc"
OUT = {}
# The user's way in: Preferences > Get Extensions > Install from Disk, as its operator.
OUT["install"] = list(bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default",
                                                              enable_on_install=True))
PREFS = bpy.context.preferences.addons[ADDON].preferences
PREFS.nabc_path, PREFS.work_dir = NABC_PATH, WORK
bpy.ops.wm.read_homefile(use_empty=True)  # an empty scene; keeps the preferences (factory settings would not)
SCENE = bpy.context.scene
PROPS = SCENE.neural_abc


def op(name, **kwargs):
    """Run bpy.ops.neural_abc.<name> as a script does; an ERROR report raises RuntimeError there."""
    t = time.perf_counter()
    out = {"ok": True, "result": None, "error": None}
    try:
        out["result"] = sorted(getattr(bpy.ops.neural_abc, name)(**kwargs))
    except RuntimeError as exc:
        out["ok"], out["error"] = False, str(exc)
    out["report"] = bpy.context.window_manager.neural_abc_report
    out["seconds"] = round(time.perf_counter() - t, 2)
    print(f"[session] {name}: {out}", flush=True)
    return out


def save():
    with open(RESULT, "w") as fh:
        json.dump(OUT, fh, indent=1)


try:
'''

_EPILOGUE = '''
finally:
    save()
# Done: leave without Python's finalisation. bpy 4.2 as a module segfaults there (exit -11 after
# every operator had run and OUT was saved); Blender itself exits its own way.
sys.stdout.flush(); sys.stderr.flush()
os._exit(0)
'''


class SessionError(AssertionError):
    pass


def run_session(tmp_path: Path, addon_zip: Path, body: str, nabc: Path | str = NABC, timeout: float = 600,
                env: dict[str, str] | None = None) -> dict:
    """Run `body` (Python, with bpy, OUT, op, PROPS, SCENE, WORK in scope) after installing the add-on;
    returns OUT plus the process's 'stdout' and 'stderr'. Fails the test if the process fails."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    script = tmp_path / "session.py"
    script.write_text(_PRELUDE + textwrap.indent(textwrap.dedent(body), "    ") + _EPILOGUE)
    user = tmp_path / "blender_user"
    full_env = {**os.environ, "BLENDER_USER_CONFIG": str(user / "config"),
                "BLENDER_USER_SCRIPTS": str(user / "scripts"), "BLENDER_USER_EXTENSIONS": str(user / "extensions"),
                **(env or {})}
    work, result = tmp_path / "work", tmp_path / "result.json"
    proc = subprocess.run([BLENDER_PYTHON, str(script), str(addon_zip), str(nabc), str(work), str(result)],
                          cwd=tmp_path, env=full_env, capture_output=True, text=True, timeout=timeout, check=False)
    if proc.returncode != 0 or not result.is_file():
        raise SessionError(f"Blender session failed (exit {proc.returncode}):\n{proc.stdout[-4000:]}\n"
                           f"{proc.stderr[-4000:]}")
    out = json.loads(result.read_text())
    out["stdout"], out["stderr"] = proc.stdout, proc.stderr
    return out
