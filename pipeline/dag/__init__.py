"""The DAG engine: stages, content keys, the atomic store, planning and dask execution."""
from core.lazy import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "WorkflowError": "config", "doc_field": "config",
    "RunError": "runner", "RunOptions": "runner", "run_workflow": "runner",
    "Context": "stage", "Rejected": "stage", "Sample": "stage", "Stage": "stage", "TimedOut": "stage",
    "register": "stage",
    "Artifact": "store", "Store": "store",
    "Workflow": "workflow", "load_workflow": "workflow",
})
