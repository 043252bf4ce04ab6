"""Lazy package facades (PEP 562): a package re-exports names from its submodules, and a
submodule is imported the first time one of its names is used, so importing a light part of a
package (a config dataclass, a stage's plan) does not pull torch, scipy or warp with it.

    # pkg/__init__.py
    from core.lazy import lazy_exports
    __all__, __getattr__, __dir__ = lazy_exports(__name__, {"SdfMix": "mixes", "MeshQuery": "query"})
"""
from __future__ import annotations

import importlib
import sys
from typing import Any, Callable


def lazy_exports(package: str, exports: dict[str, str]) -> tuple[list[str], Callable[[str], Any], Callable[[], list[str]]]:
    """(__all__, __getattr__, __dir__) for the facade of `package` (its __name__) that exports
    {name: submodule (relative, without the dot)}. A name's value is cached in the package once
    loaded; an unknown name raises the usual AttributeError."""
    names = sorted(exports)

    def __getattr__(name: str) -> Any:
        sub = exports.get(name)
        if sub is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{sub}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(names) | set(vars(sys.modules[package])))

    return names, __getattr__, __dir__
