"""`python -m pipeline.dag.isolated JOB.json`: one attempt of one sample (or of a batch of a batched
stage) in a process of its own."""
import json
import sys
from pathlib import Path

if __name__ == "__main__":
    if "members" in json.loads(Path(sys.argv[1]).read_text()):
        from .batch import isolated_batch_main

        isolated_batch_main(sys.argv[1])
    else:
        from .execute import isolated_main

        isolated_main(sys.argv[1])
