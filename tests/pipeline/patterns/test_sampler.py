"""The design sampler: explicit Generator, determinism, overrides, clear errors."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.patterns import GARMENT_TYPES, sample_designs


def test_deterministic_and_independent_of_the_global_rng():
    block = {"types": ["tshirt", "skirt"], "count": 8}
    np.random.seed(1)
    a = sample_designs(block, np.random.default_rng(42))
    np.random.seed(2)
    b = sample_designs(block, np.random.default_rng(42))
    assert a == b and len(a) == 8
    assert {d.garment_type for d in a} <= {"tshirt", "skirt"}
    assert sample_designs(block, np.random.default_rng(43)) != a


def test_all_types_and_weights():
    ds = sample_designs({"types": "all", "count": 200}, np.random.default_rng(0))
    assert {d.garment_type for d in ds} == set(GARMENT_TYPES)
    only = sample_designs({"types": ["tank", "dress"], "weights": [1, 0], "count": 10}, np.random.default_rng(0))
    assert {d.garment_type for d in only} == {"tank"}


def test_overrides_ranges_choices_and_fixed_values():
    block = {"types": ["skirt", "tshirt"], "count": 40,
             "params": {"skirt.style": ["pencil"], "ease": [0.05, 0.06], "tshirt.neck_style": "v"}}
    for d in sample_designs(block, np.random.default_rng(5)):
        assert 0.05 <= d.ease <= 0.06
        assert d.style == "pencil" if d.garment_type == "skirt" else d.neck_style == "v"


@pytest.mark.parametrize("block, match", [
    ({"types": ["cape"], "count": 1}, "unknown garment type"),
    ({"types": ["tshirt"], "count": -1}, "count must be"),
    ({"types": ["tshirt"], "count": 1, "colour": 1}, "unknown key"),
    ({"types": ["tshirt"], "count": 1, "params": {"flare": [0, 1]}}, "no selected garment type has a parameter 'flare'"),
    ({"types": ["tshirt"], "count": 1, "params": {"ease": [0.0, 0.9]}}, r"tshirt.ease = \[0.0, 0.9\] is outside"),
    ({"types": ["skirt"], "count": 1, "params": {"skirt.style": ["kilt"]}}, "not among"),
    ({"types": ["skirt"], "count": 1, "params": {"tshirt.ease": [0.1, 0.2]}}, "names type 'tshirt'"),
])
def test_bad_blocks_raise(block, match):
    with pytest.raises(ValueError, match=match):
        sample_designs(block, np.random.default_rng(0))


def test_needs_a_generator():
    with pytest.raises(TypeError, match="Generator"):
        sample_designs({"types": ["tshirt"], "count": 1}, 0)


def test_balanced_blocks_give_every_type_its_share():
    from collections import Counter

    designs = sample_designs({"types": "all", "count": 2 * len(GARMENT_TYPES) + 1, "balanced": True}, np.random.default_rng(3))
    counts = Counter(d.garment_type for d in designs)
    assert set(counts) == set(GARMENT_TYPES) and sorted(counts.values())[0] == 2 and max(counts.values()) == 3
    again = sample_designs({"types": "all", "count": 2 * len(GARMENT_TYPES) + 1, "balanced": True}, np.random.default_rng(3))
    assert [d.garment_type for d in again] == [d.garment_type for d in designs]  # seeded
    with pytest.raises(ValueError, match="weights or balanced"):
        sample_designs({"types": ["tank", "dress"], "weights": [1, 1], "balanced": True, "count": 2},
                       np.random.default_rng(0))
