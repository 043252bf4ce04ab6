"""The shards stage's held-out split: which names are held out, and bad shares."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.shards.stage import HeldOutConfig, held_out_names


def test_held_out_names_are_a_seeded_share_never_all_and_never_none():
    names = [f"id{k:03d}" for k in range(10)]
    picked = held_out_names(names, 0.2, np.random.default_rng(0))
    assert len(picked) == 2 and set(picked) <= set(names)
    assert picked == held_out_names(list(reversed(names)), 0.2, np.random.default_rng(0))  # order does not matter
    assert len(held_out_names(names[:2], 0.9, np.random.default_rng(0))) == 1  # never every name
    assert len(held_out_names(names, 0.01, np.random.default_rng(0))) == 1  # a share > 0 holds one out
    assert held_out_names(names[:1], 0.5, np.random.default_rng(0)) == []  # one name: nothing to hold out
    assert held_out_names(names, 0.0, np.random.default_rng(0)) == []


@pytest.mark.parametrize("share", [-0.1, 1.0])
def test_a_bad_share_is_refused_with_its_field(share):
    with pytest.raises(ValueError, match="held_out.designs"):
        HeldOutConfig(designs=share)


def test_a_design_keeps_the_udf_record_of_its_first_trained_body():
    """One clothing-UDF record per design: the first body's in sample order, unless that body is
    held out (then the first trained one); a design worn only by held-out bodies keeps its first."""
    from types import SimpleNamespace

    from pipeline.shards.stage import Shards

    def table(design, identity):
        return {"clothing_udf": {"kind": "clothing_udf", "labels": {"garment": design, "identity": identity}},
                "skinning": {"kind": "skinning", "labels": {"garment": design, "identity": identity}}}

    worn = [("x000__b0", "x000", "id0"), ("x000__b1", "x000", "id1"), ("x001__b0", "x001", "id0"),
            ("x002__b0", "x002", "id0")]
    arts = [SimpleNamespace(sample_id=s) for s, _, _ in worn]
    tables = [table(d, i) for _, d, i in worn]
    assert Shards._design_records(arts, tables, set()) == {
        "x000": ("x000__b0", "clothing_udf"), "x001": ("x001__b0", "clothing_udf"), "x002": ("x002__b0", "clothing_udf")}
    held = Shards._design_records(arts, tables, {"id0"})
    assert held["x000"] == ("x000__b1", "clothing_udf")  # id0 is held out: the trained body's record
    assert held["x001"] == ("x001__b0", "clothing_udf")  # worn by held-out bodies only: kept for evaluation
