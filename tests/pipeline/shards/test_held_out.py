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
