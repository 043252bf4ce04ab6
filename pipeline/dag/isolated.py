"""`python -m pipeline.dag.isolated JOB.json`: one attempt of one sample in a process of its own."""
import sys

from .execute import isolated_main

if __name__ == "__main__":
    isolated_main(sys.argv[1])
