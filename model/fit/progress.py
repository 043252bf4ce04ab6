"""Progress of a fit while it runs: a bar per stage on a terminal, a line every few steps
otherwise (a log file, a CI job), each with the stage, the step and the loss.

    report = FitProgress()                 # stderr; FitProgress(enabled=False) is silent
    fit_points(model, body, points, cfg, progress=report)
"""
from __future__ import annotations

import sys
from typing import Callable, TextIO

ProgressFn = Callable[[str, int, int, float], None]
"""(stage label, steps done, the stage's steps, the last step's loss) -> None, after every step."""


class FitProgress:
    """A ProgressFn: tqdm bars where `stream` is a terminal (and tqdm is installed), else one line
    per `every` steps and at each stage's end."""

    def __init__(self, stream: TextIO | None = None, every: int = 50, enabled: bool = True) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.every, self.enabled = max(1, every), enabled
        self._bar, self._label = None, None
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, label: str, step: int, total: int, loss: float) -> None:
        if not self.enabled:
            return
        if self._tty and self._bar_for(label, total) is not None:
            self._bar.update(1)
            self._bar.set_postfix(loss=f"{loss:.4g}", refresh=False)
            if step >= total:
                self._bar.close()
                self._bar, self._label = None, None
            return
        if step % self.every == 0 or step >= total:
            print(f"fit {label}: step {step}/{total}, loss {loss:.5g}", file=self.stream, flush=True)

    def _bar_for(self, label: str, total: int):
        if self._label != label:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                self._tty = False
                return None
            if self._bar is not None:
                self._bar.close()
            self._bar = tqdm(total=total, desc=f"fit {label}", file=self.stream, leave=False)
            self._label = label
        return self._bar
