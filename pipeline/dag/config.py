"""The engine's view of the shared config loader (core.config): a wrong workflow value raises
WorkflowError, which is core.config.ConfigError under the name the engine's callers catch."""
from core.config import ConfigError as WorkflowError
from core.config import build_config, config_docs, config_to_data, describe_type, doc_field

__all__ = ["WorkflowError", "build_config", "config_docs", "config_to_data", "describe_type", "doc_field"]
