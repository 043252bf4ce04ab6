"""The operators' common part: run one `nabc` command line, then import what it wrote.

An operator subclasses `NabcCommand` and defines
    prepare(context) -> (args after `nabc`, work folder)      raises NabcError for a user mistake
    finish(context, work, job) -> message                      imports the files; raises NabcError
Called from a script or in background mode (`bpy.app.background`), `execute` runs the command to
its end; from the panel, `invoke` runs it in the background of the UI: a timer polls its output,
the status bar shows its progress and Esc (or the panel's Cancel) ends its process group.
Every failure becomes a Blender report (and `window_manager.neural_abc_report`), never only a
traceback in the console.
"""
from __future__ import annotations

import json
import os
import tempfile
import time
import traceback

import bpy

from . import preferences, runner
from .runner import NabcError

#: the job in flight (one at a time: they share the body, the garment and the CPU)
CURRENT: dict = {"job": None}
#: what the last finished job did (for a look from Blender's Python console, and for tests)
LAST_JOB: dict = {}
_POLL_S = 0.25
_QUICK_TIMEOUT_S = 120.0


def set_report(context, level: str, message: str) -> None:
    context.window_manager.neural_abc_report = f"{level}: {message}"


def tell(op, context, level: str, message: str) -> None:
    """A Blender report from `op` that the panel also shows (its last message)."""
    op.report({level}, message)
    set_report(context, level, message)


def job_folder(context, kind: str) -> str:
    """A fresh folder for one run's files, under the work folder."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return tempfile.mkdtemp(prefix=f"{kind}-{stamp}-", dir=preferences.work_root(context))


def start_job(context, args: list[str], label: str, cwd: str | None = None) -> runner.Job:
    nabc = runner.resolve_nabc(preferences.nabc_setting(context))
    env = runner.child_environment()
    return runner.Job([nabc, *args], label=label, cwd=cwd, env=env).start()


def run_quick(context, args: list[str], label: str) -> str:
    """Run a short command to its end and return its stdout (NabcError with its reason if it failed)."""
    job = start_job(context, args, label)
    try:
        job.wait(_QUICK_TIMEOUT_S)
    except Exception:  # noqa: BLE001 (subprocess.TimeoutExpired: a quick command that hangs)
        job.cancel()
        raise NabcError(f"no answer from nabc in {_QUICK_TIMEOUT_S:.0f} s") from None
    failure = job.failure()
    if failure:
        raise NabcError(failure)
    return job.stdout_text()


def parse_json_output(text: str, what: str):
    """The JSON a command printed (the lines from the first '{' or '[' on: libraries may log before it)."""
    lines = text.splitlines()
    for k, line in enumerate(lines):
        if line.lstrip().startswith(("{", "[")):
            try:
                return json.loads("\n".join(lines[k:]))
            except json.JSONDecodeError:
                continue
    raise NabcError(f"nabc printed no JSON for {what}; is the nabc command the project's? ({text[-200:]!r})")


def armature_of(obj):
    """The armature that drives `obj` (itself, its parent or its Armature modifier's object), or None."""
    if obj is None:
        return None
    if obj.type == "ARMATURE":
        return obj
    if obj.parent is not None and obj.parent.type == "ARMATURE":
        return obj.parent
    for mod in getattr(obj, "modifiers", ()):
        if mod.type == "ARMATURE" and mod.object is not None:
            return mod.object
    return None


def target_armature(context, need_body: bool = True):
    """The body to work on: the active object's armature, else the scene's body (NabcError if none).
    With `need_body`, it must be a body made by this add-on (it carries its parameters)."""
    props = context.scene.neural_abc
    active = getattr(context, "active_object", None) or context.view_layer.objects.active
    candidates = [armature_of(active), props.body_object]
    for arm in candidates:
        if arm is not None and (not need_body or "nabc_body" in arm):
            return arm
    if need_body:
        raise NabcError("no body: create one in the Body section, or select a body made by Neural-ABC")
    raise NabcError("no armature: select an armature (or create a body in the Body section)")


def body_json_for(arm, work: str) -> str:
    """The body's parameters (kept on its armature) as body.json in `work`; returns its path."""
    path = os.path.join(work, "body.json")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(arm["nabc_body"])
    return path


def _redraw(context) -> None:
    screen = getattr(context, "screen", None)
    for area in (screen.areas if screen else ()):
        if area.type in {"VIEW_3D", "PROPERTIES"}:
            area.tag_redraw()


class NabcCommand:
    """Mixin for a bpy.types.Operator that runs one nabc command (see the module's docstring)."""

    bl_options = frozenset({"REGISTER", "UNDO"})
    _job: runner.Job | None = None
    _work: str = ""
    _timer = None

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def prepare(self, context) -> tuple[list[str], str]:
        raise NotImplementedError

    def finish(self, context, work: str, job: runner.Job) -> str:
        raise NotImplementedError

    def explain(self, work: str, failure: str) -> str:
        """The reason of a failed run shown to the user (subclasses may read their result files)."""
        return failure

    def _fail(self, context, message: str) -> set[str]:
        tell(self, context, "ERROR", f"{self.bl_label}: {message}")
        return {"CANCELLED"}

    def _launch(self, context) -> None:
        busy = CURRENT["job"]
        if busy is not None and busy.running:
            raise NabcError(f"'{busy.label}' is still running: wait for it or cancel it")
        args, self._work = self.prepare(context)
        self._job = start_job(context, args, self.bl_label, cwd=self._work)
        CURRENT["job"] = self._job

    def _try_launch(self, context) -> set[str] | None:
        """None when the command started, else the operator's result after a report."""
        try:
            self._launch(context)
        except NabcError as exc:
            return self._fail(context, str(exc))
        except Exception as exc:  # noqa: BLE001 (a bug must still reach the user as a report)
            traceback.print_exc()
            return self._fail(context, f"{type(exc).__name__}: {exc}")
        return None

    def execute(self, context):
        failed = self._try_launch(context)
        if failed is not None:
            return failed
        try:
            self._follow()
        except KeyboardInterrupt:
            self._job.cancel()
        finally:
            CURRENT["job"] = None
        return self._conclude(context)

    def _follow(self) -> None:
        """Wait for the job, echoing its progress to the console (`blender -b` users see it there)."""
        job, shown = self._job, None
        while job.running:
            time.sleep(_POLL_S)
            job.poll()
            if job.progress is not None and job.progress != shown:
                shown = job.progress
                print(f"Neural-ABC {self.bl_label}: {shown.text()}", flush=True)
        job.wait()

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        failed = self._try_launch(context)
        if failed is not None:
            return failed
        wm = context.window_manager
        self._timer = wm.event_timer_add(_POLL_S, window=context.window)
        wm.modal_handler_add(self)
        self._status(context)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        try:
            if event.type == "ESC" and event.value == "PRESS":
                self._job.cancel()
            elif event.type != "TIMER":
                return {"PASS_THROUGH"}
            self._job.poll()
            if self._job.running:
                self._status(context)
                return {"PASS_THROUGH"}
            self._job.wait()
        except Exception as exc:  # noqa: BLE001 (end the job and say why rather than leave it running)
            traceback.print_exc()
            self._job.cancel()
            self._end_modal(context)
            return self._fail(context, f"{type(exc).__name__}: {exc}")
        self._end_modal(context)
        return self._conclude(context)

    def _end_modal(self, context) -> None:
        context.window_manager.event_timer_remove(self._timer)
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        CURRENT["job"] = None
        _redraw(context)

    def _status(self, context) -> None:
        progress = self._job.progress
        text = f"Neural-ABC {self.bl_label}: {progress.text() if progress else 'running'}  (Esc to cancel)"
        if context.workspace is not None:
            context.workspace.status_text_set(text)
        _redraw(context)

    def _conclude(self, context) -> set[str]:
        job = self._job
        LAST_JOB.clear()
        LAST_JOB.update(label=self.bl_label, argv=job.argv, returncode=job.returncode, cancelled=job.cancelled,
                        work=self._work, progress=[[p.done, p.total, p.stage, p.status] for p in job.history])
        if job.cancelled:
            tell(self, context, "WARNING", f"{self.bl_label}: cancelled")
            return {"CANCELLED"}
        failure = job.failure()
        if failure is not None:
            return self._fail(context, self.explain(self._work, failure))
        try:
            message = self.finish(context, self._work, job)
        except NabcError as exc:
            return self._fail(context, str(exc))
        except Exception as exc:  # noqa: BLE001 (a bug or a surprise in Blender: still a report)
            traceback.print_exc()
            return self._fail(context, f"{type(exc).__name__}: {exc} (files in {self._work})")
        tell(self, context, "INFO", message)
        return {"FINISHED"}


class QuickOperator:
    """Mixin of the operators that do one short thing: `act(context)` returns the INFO message or
    raises NabcError, which becomes the ERROR report (one place for the report and the poll)."""

    bl_options = frozenset({"REGISTER"})

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def act(self, context) -> str:
        raise NotImplementedError

    def execute(self, context):
        try:
            message = self.act(context)
        except NabcError as exc:
            tell(self, context, "ERROR", f"{self.bl_label}: {exc}")
            return {"CANCELLED"}
        tell(self, context, "INFO", message)
        return {"FINISHED"}

