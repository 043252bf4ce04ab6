"""The DAG engine: stages, content keys, the atomic store, planning and dask execution."""
from .config import WorkflowError, doc_field
from .runner import RunError, RunOptions, run_workflow
from .stage import Context, Rejected, Sample, Stage, TimedOut, register
from .store import Artifact, Store
from .workflow import Workflow, load_workflow

__all__ = ["Artifact", "Context", "Rejected", "RunError", "RunOptions", "Sample", "Stage", "Store", "TimedOut",
           "Workflow", "WorkflowError", "doc_field", "load_workflow", "register", "run_workflow"]
