"""Sample ids that carry their lineage: parts joined by '__' (design__body__pose ...).

Stages downstream of a fan-out need to know, at plan time, which body (or design, pose) a sample
belongs to; the plan sees only upstream ids, so ids are the contract. Parts never contain '__'.
"""
from __future__ import annotations

SEP = "__"


def join(*parts: str) -> str:
    for p in parts:
        if not p or SEP in p:
            raise ValueError(f"id part {p!r} must be non-empty and must not contain {SEP!r}")
    return SEP.join(parts)


def split(sample_id: str) -> list[str]:
    return sample_id.split(SEP)
