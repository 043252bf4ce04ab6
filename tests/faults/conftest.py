"""The model-side fixtures (the in-memory demo data) for the fault-injection tests."""
from tests.model.train.conftest import demo  # noqa: F401
