"""A fit's progress off a terminal: one line per `every` steps and at each stage's end."""
import io

from model.fit.progress import FitProgress


def test_lines_every_few_steps_and_at_the_end_of_each_stage():
    out = io.StringIO()
    report = FitProgress(out, every=4)
    for step in range(1, 11):
        report("body", step, 10, 1.0 / step)
    report("clothed", 1, 1, 0.25)
    lines = out.getvalue().splitlines()
    assert lines == ["fit body: step 4/10, loss 0.25", "fit body: step 8/10, loss 0.125", "fit body: step 10/10, loss 0.1",
                     "fit clothed: step 1/1, loss 0.25"]
    silent = io.StringIO()
    FitProgress(silent, enabled=False)("body", 10, 10, 0.1)
    assert silent.getvalue() == ""
