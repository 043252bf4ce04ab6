"""Checks shared by the field-sample tests."""
from __future__ import annotations

from core.shards import schema


def check_schema(kind: str, rec: dict) -> None:
    """The record's group counts and every field's rules per the shard schema."""
    rk = schema.kind(kind)
    schema.group_counts(rk, rec)
    for f in rk.fields:
        assert not schema.rule_violations(f, rec[f.name], {"clip": 0.1}), f.name
