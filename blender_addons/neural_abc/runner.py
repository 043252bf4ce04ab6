"""The project's `nabc` command in a subprocess (standard library only; no bpy here).

    job = Job([nabc, "blender", "body", out_dir], label="Body")
    job.start()
    while job.running:
        for line in job.poll():     # new stdout lines, never blocking; job.progress follows them
            ...
    reason = job.failure()          # None on success, else one line for a Blender report

The command's contract: exit 0 on success; on a user error a non-zero exit with one line
`error: <reason>` on stderr; long commands print `progress <done> <total> <stage> <status>` lines.
The process runs in its own process group (session), so a cancel ends its workers too.
"""
from __future__ import annotations

import os
import queue
import shutil
import signal
import subprocess
import threading
import time
from dataclasses import dataclass

PREFERENCE = "Preferences > Add-ons > Neural-ABC > 'nabc command'"
#: variables of Blender's own Python that must not leak into the project's interpreter
_DROPPED_ENV = ("PYTHONHOME", "PYTHONPATH", "PYTHONSTARTUP", "PYTHONEXECUTABLE")
_STOP_GRACE_S = 3.0


class NabcError(Exception):
    """A failure to show the user as one Blender report line (names what to fix)."""


def resolve_nabc(path: str) -> str:
    """The absolute path of the nabc executable: `path` (the preference), or `nabc` on PATH when empty."""
    path = (path or "").strip()
    if not path:
        found = shutil.which("nabc")
        if found is None:
            raise NabcError(f"no nabc command: set its path in {PREFERENCE} "
                            "(the project's environment, e.g. <project>/.venv/bin/nabc)")
        return os.path.abspath(found)
    path = os.path.abspath(os.path.expanduser(path))
    if os.path.isdir(path):
        raise NabcError(f"nabc command '{path}' is a folder, not the nabc program: fix {PREFERENCE}")
    if not os.path.isfile(path):
        raise NabcError(f"nabc command not found at '{path}': fix {PREFERENCE}")
    if not os.access(path, os.X_OK):
        raise NabcError(f"nabc command '{path}' is not executable: fix {PREFERENCE}")
    return path


@dataclass
class Progress:
    """The last `progress <done> <total> <stage> <status>` line of a command."""

    done: int
    total: int
    stage: str
    status: str

    @property
    def fraction(self) -> float:
        return min(1.0, self.done / self.total) if self.total > 0 else 0.0

    def text(self) -> str:
        return f"{self.done}/{self.total} {self.stage} {self.status}".strip()


def parse_progress(line: str) -> Progress | None:
    """A Progress from a `progress 3 7 drape running` line, else None."""
    parts = line.split(maxsplit=4)
    if len(parts) < 3 or parts[0] != "progress":
        return None
    try:
        done, total = int(parts[1]), int(parts[2])
    except ValueError:
        return None
    return Progress(done, total, parts[3] if len(parts) > 3 else "", parts[4] if len(parts) > 4 else "")


def error_reason(stderr_lines: list[str], returncode: int | None) -> str:
    """The reason of a failed command: its last `error:` line, else its last stderr line, else its exit code."""
    lines = [s.strip() for s in stderr_lines if s.strip()]
    for line in reversed(lines):
        if line.startswith("error:"):
            return line[len("error:"):].strip()
    if lines:
        return f"{lines[-1]} (exit code {returncode})"
    return f"nabc exited with code {returncode} and no message"


def child_environment(extra: dict[str, str] | None = None) -> dict[str, str]:
    """This process's environment without Blender's Python variables, plus `extra` (non-empty values)."""
    env = {k: v for k, v in os.environ.items() if k not in _DROPPED_ENV}
    env["PYTHONUNBUFFERED"] = "1"  # progress lines arrive as they are printed
    env.update({k: v for k, v in (extra or {}).items() if v})
    return env


class Job:
    """One command line run in the background: lines are collected by reader threads, so polling
    never blocks Blender's UI."""

    def __init__(self, argv: list[str], label: str, cwd: str | None = None, env: dict[str, str] | None = None):
        self.argv, self.label, self.cwd, self.env = [str(a) for a in argv], label, cwd, env
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self.progress: Progress | None = None
        self.history: list[Progress] = []
        self.cancelled = False
        self._proc: subprocess.Popen | None = None
        self._lines: queue.Queue = queue.Queue()
        self._threads: list[threading.Thread] = []

    def start(self) -> Job:
        """Start the process (NabcError if it cannot be started)."""
        kwargs = {}
        if os.name == "posix":
            kwargs["start_new_session"] = True
        else:  # Windows: a process group that a CTRL_BREAK reaches
            kwargs["creationflags"] = subprocess.CREATE_NEW_PROCESS_GROUP
        try:
            self._proc = subprocess.Popen(self.argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                          stderr=subprocess.PIPE, text=True, encoding="utf-8", errors="replace",
                                          bufsize=1, cwd=self.cwd, env=self.env, **kwargs)
        except OSError as exc:
            raise NabcError(f"cannot run '{self.argv[0]}': {exc.strerror or exc}; fix {PREFERENCE}") from None
        for stream, sink in ((self._proc.stdout, self._lines), (self._proc.stderr, None)):
            t = threading.Thread(target=self._read, args=(stream, sink), daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def _read(self, stream, sink) -> None:
        for line in stream:
            line = line.rstrip("\r\n")
            if sink is None:
                self.stderr.append(line)
            else:
                sink.put(line)
        stream.close()

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    @property
    def returncode(self) -> int | None:
        return None if self._proc is None else self._proc.poll()

    def poll(self) -> list[str]:
        """The stdout lines that arrived since the last call (never blocks)."""
        new = []
        while True:
            try:
                new.append(self._lines.get_nowait())
            except queue.Empty:
                break
        for line in new:
            step = parse_progress(line)
            if step is not None:
                self.progress = step
                self.history.append(step)
        self.stdout.extend(new)
        return new

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the end (and for the reader threads), then collect the remaining lines."""
        rc = self._proc.wait(timeout)
        for t in self._threads:
            t.join(5.0)
        self.poll()
        return rc

    def cancel(self) -> None:
        """End the process and its children: terminate the group, kill what is left after a grace period."""
        self.cancelled = True
        if self._proc is None or (not self.running and not self._group_alive()):
            return
        self._signal_group(terminate=True)
        deadline = time.monotonic() + _STOP_GRACE_S
        while time.monotonic() < deadline and (self.running or self._group_alive()):
            time.sleep(0.05)
        if self.running or self._group_alive():
            self._signal_group(terminate=False)
        try:
            self._proc.wait(_STOP_GRACE_S)
        except subprocess.TimeoutExpired:
            pass  # unkillable (a stuck disk read): Blender goes on, the report says cancelled

    def _group_alive(self) -> bool:
        """Whether a process of the job's group is left (POSIX; elsewhere only the process counts)."""
        if os.name != "posix":
            return self.running
        try:
            os.killpg(self._proc.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def _signal_group(self, terminate: bool) -> None:
        try:
            if os.name == "posix":
                os.killpg(self._proc.pid, signal.SIGTERM if terminate else signal.SIGKILL)
            elif terminate:
                self._proc.send_signal(signal.CTRL_BREAK_EVENT)
            else:
                self._proc.kill()
        except (ProcessLookupError, PermissionError, OSError):
            pass  # already gone

    def failure(self) -> str | None:
        """None after a success; the reason (one line) after a failure or a cancel."""
        if self.cancelled:
            return "cancelled"
        rc = self.returncode
        if rc == 0:
            return None
        return error_reason(self.stderr, rc)

    def stdout_text(self) -> str:
        return "\n".join(self.stdout)
