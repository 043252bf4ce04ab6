"""Typed, frozen configs built from TOML or JSON data, with errors that name the file, key and form:
the one config loader of the project (workflow stage configs, model and training configs).

A config is a `@dataclass(frozen=True, kw_only=True)` whose fields each carry a one-line doc in
`field(metadata={"doc": ...})` (use `doc_field`). `build_config` checks a table against it:
unknown keys, missing required keys and wrong types raise `ConfigError` (the engine calls it
ConfigError). `config_to_data` is the inverse (tuples become lists), for keys, manifests and
config files.
"""
from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any, Literal, Union, get_args, get_origin


class ConfigError(ValueError):
    """A config file or a value in it is wrong; the message names the file, the key and the fix."""


def doc_field(doc: str, default: Any = dataclasses.MISSING, *, default_factory: Any = dataclasses.MISSING):
    """A dataclass field with its documentation (shown by `nabc data stages`)."""
    return dataclasses.field(default=default, default_factory=default_factory, metadata={"doc": doc})


def describe_type(tp: Any) -> str:
    """A short human form of a type annotation, e.g. 'list of float' or 'one of "a", "b"'."""
    origin, args = get_origin(tp), get_args(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (Union, types.UnionType):
        return " or ".join(describe_type(a) for a in args if a is not type(None)) + (
            " (or omitted)" if type(None) in args else "")
    if origin in (list, tuple):
        inner = args[0] if args else Any
        return f"list of {describe_type(inner)}"
    if origin is dict:
        return f"table of {describe_type(args[1]) if len(args) == 2 else 'values'}"
    if dataclasses.is_dataclass(tp):
        return f"table [{tp.__name__}]"
    return {int: "integer", float: "number", str: "string", bool: "true/false"}.get(tp, getattr(tp, "__name__", str(tp)))


def _coerce(value: Any, tp: Any, where: str) -> Any:
    """Check `value` (parsed TOML) against annotation `tp`; return it in the config's form.

    Lists become tuples so configs stay hashable and frozen.
    """
    origin, args = get_origin(tp), get_args(tp)
    bad = ConfigError(f"{where}: expected {describe_type(tp)}, got {value!r} ({type(value).__name__})")
    if tp is Any:
        return value
    if origin is Literal:
        if value not in args:
            raise bad
        return value
    if origin in (Union, types.UnionType):
        for option in args:
            try:
                return _coerce(value, option, where)
            except ConfigError:
                continue
        raise bad
    if tp is type(None):
        if value is not None:
            raise bad
        return None
    if origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            raise bad
        if origin is tuple and len(args) >= 1 and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{where}: expected a list of {len(args)} values, got {len(value)}")
            return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
        inner = args[0] if args else Any
        return tuple(_coerce(v, inner, f"{where}[{i}]") for i, v in enumerate(value))
    if origin is dict:
        if not isinstance(value, dict):
            raise bad
        vt = args[1] if len(args) == 2 else Any
        return {str(k): _coerce(v, vt, f"{where}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise bad
        return build_config(tp, value, where)
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    raise ConfigError(f"{where}: unsupported config type {tp!r} (a bug in the stage's config class)")


def build_config(cls: type, table: dict[str, Any], where: str = "config") -> Any:
    """Instantiate config dataclass `cls` from a TOML / JSON `table`; `where` names it in errors
    (e.g. 'file.toml: stages.x'). Missing keys keep their defaults."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {', '.join(unknown)}; allowed keys are: {', '.join(sorted(fields)) or '(none)'}")
    values = {}
    for name, f in fields.items():
        if name in table:
            values[name] = _coerce(table[name], hints[name], f"{where}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{where}: missing required key '{name}' ({describe_type(hints[name])}: "
                                f"{f.metadata.get('doc', '')})")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:  # __post_init__ range checks
        raise ConfigError(f"{where}: {exc}") from exc


def config_to_data(cfg: Any) -> Any:
    """A config as plain JSON data (tuples become lists), for keys and manifests."""
    if dataclasses.is_dataclass(cfg):
        return {f.name: config_to_data(getattr(cfg, f.name)) for f in dataclasses.fields(cfg)}
    if isinstance(cfg, (list, tuple)):
        return [config_to_data(v) for v in cfg]
    if isinstance(cfg, dict):
        return {str(k): config_to_data(v) for k, v in cfg.items()}
    return cfg


def config_docs(cls: type) -> list[tuple[str, str, str, str]]:
    """(name, type, default, doc) for each field of config class `cls`."""
    hints = typing.get_type_hints(cls)
    rows = []
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            default = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = repr(f.default_factory())
        else:
            default = "(required)"
        rows.append((f.name, describe_type(hints[f.name]), default, f.metadata.get("doc", "")))
    return rows
