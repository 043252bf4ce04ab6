"""The stage context's random streams: per sample by default, shared across samples only by name."""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from pipeline.dag import Sample
from pipeline.dag.keys import rng_for
from pipeline.dag.stage import Context


def _ctx(sample_id: str, stage: str = "fields", seed: int = 0) -> Context:
    return Context(stage=stage, sample=Sample(sample_id), out_dir=Path("."), log=logging.getLogger("t"),
                   device="cpu", resources={}, attempt=0, seed=seed)


def test_two_samples_draw_differently_from_the_same_stream():
    a, b = _ctx("body_0000").rng("identity_sdf"), _ctx("body_0001").rng("identity_sdf")
    assert not np.allclose(a.random(3), b.random(3))


def test_streams_of_one_sample_are_independent_and_reproducible():
    ctx = _ctx("body_0000")
    sdf, skin = ctx.rng("identity_sdf").random(3), ctx.rng("skinning").random(3)
    assert not np.allclose(sdf, skin)
    again = _ctx("body_0000")
    assert np.array_equal(again.rng("identity_sdf").random(3), sdf)  # a function of the key, not the order
    assert not np.array_equal(again.rng("identity_sdf").random(3), sdf)  # asking again continues the stream


def test_the_unnamed_stream_is_the_engines_per_sample_generator():
    # results drawn before streams had names keep their bytes
    assert np.array_equal(_ctx("s1", "bodies", 7).rng().random(4), rng_for(7, "bodies", "s1").random(4))


def test_a_shared_stream_gives_every_sample_the_same_draws():
    a, b = _ctx("body_0000", "bodies").shared_rng("identity/1"), _ctx("body_0003", "bodies").shared_rng("identity/1")
    assert np.array_equal(a.random(3), b.random(3))
    other = _ctx("body_0000", "bodies").shared_rng("identity/2")
    assert not np.allclose(_ctx("x", "bodies").shared_rng("identity/1").random(3), other.random(3))
    # neither equals a sample's own stream of the same name
    assert not np.allclose(_ctx("body_0000", "bodies").rng("identity/1").random(3),
                           _ctx("body_0000", "bodies").shared_rng("identity/1").random(3))


def test_a_shared_stream_needs_a_name():
    with pytest.raises(ValueError, match="stream name"):
        _ctx("a").shared_rng("")
