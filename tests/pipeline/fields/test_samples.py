"""Sample mixes and the per-sample records: counts, groups, dtypes per the shard schema, and the
invariants of each kind (surface UDF 0, unit gradients, weights partitions of unity, identity
correspondences where the shapes / poses coincide)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.fields import (
    UNIFORM,
    PoseSampleConfig,
    SdfMix,
    ShapePairConfig,
    SkinningSampleConfig,
    UdfMix,
    clothing_udf_samples,
    identity_sdf_samples,
    mix_points,
    pose_samples,
    shape_pairs,
    skinning_samples,
)
from tests.pipeline.fields.helpers import check_schema

SMALL_UDF = UdfMix(surface_count=2000, near_counts=(2000, 1500, 300), uniform_count=300)


def test_mix_counts_groups_and_box(mean_body):
    mix = SdfMix(surface_count=10, near_counts=(100, 50), near_sigmas=(0.001, 0.05), uniform_count=20)
    qp = mix_points(mean_body.vertices, mean_body.faces, mix, np.random.default_rng(0))
    assert len(qp.points) == mix.total == 180
    assert np.bincount(qp.group)[:3].tolist() == [10, 100, 50] and (qp.group == UNIFORM).sum() == 20
    lo, hi = mean_body.vertices.min(0) - 0.1, mean_body.vertices.max(0) + 0.1
    uni = qp.points[qp.group == UNIFORM]
    assert (uni >= lo).all() and (uni <= hi).all() and (qp.face[qp.group == UNIFORM] == -1).all()
    # same seed, same points
    again = mix_points(mean_body.vertices, mean_body.faces, mix, np.random.default_rng(0))
    assert np.array_equal(qp.points, again.points)
    with pytest.raises(ValueError):
        SdfMix(near_counts=(1, 2), near_sigmas=(0.1,))


def test_identity_sdf_record(mean_body):
    mix = SdfMix(surface_count=500, near_counts=(2000, 2000), uniform_count=500)
    rec = identity_sdf_samples(mean_body.vertices, mean_body.faces, np.random.default_rng(1), mix)
    check_schema("identity_sdf", rec)
    assert (rec["sdf"][rec["group"] == 0] == 0).all()
    near = rec["group"] == 1
    assert np.abs(rec["sdf"][near]).mean() < 0.01 and (rec["sdf"][near] < 0).mean() > 0.3


def test_clothing_udf_record(skirt):
    rec = clothing_udf_samples(skirt.vertices, skirt.faces, np.random.default_rng(2), SMALL_UDF)
    check_schema("clothing_udf", rec)
    assert len(rec["points"]) == SMALL_UDF.total
    on = rec["group"] == 0
    assert (rec["udf"][on] == 0).all() and (rec["udf"] >= 0).all() and rec["udf"].max() <= np.float32(0.1)
    assert rec["udf"][rec["group"] == 3].max() == np.float32(0.1)  # sigma 0.1: some clipped


def test_shape_pairs_are_identity_on_the_same_shape(mean_body, skirt):
    cfg = ShapePairConfig(body_surface_count=500, body_near_count=500, garment_surface_count=300)
    rec = shape_pairs(mean_body.vertices, mean_body.vertices, mean_body.faces, np.random.default_rng(3), cfg,
                      garment_mean=skirt.vertices, garment_shaped=skirt.vertices, garment_faces=skirt.faces)
    rec["beta_s"] = np.full(6, 0.5, np.float32)
    check_schema("shape_pairs", rec)
    np.testing.assert_allclose(rec["mean"], rec["shaped"], atol=1e-6)
    assert np.bincount(rec["part"]).tolist() == [500, 500, 300]


def test_shape_pairs_follow_the_shape(mean_body):
    from tests.pipeline.canon.helpers import HEAVY, body

    heavy = body(tuple(HEAVY))
    cfg = ShapePairConfig(body_surface_count=300, body_near_count=0, garment_surface_count=0)
    rec = shape_pairs(mean_body.vertices, heavy.vertices, mean_body.faces, np.random.default_rng(4), cfg)
    from pipeline.fields import signed_distance

    assert np.abs(signed_distance(rec["shaped"], heavy.vertices, heavy.faces)).max() < 1e-5  # on the heavy body


def test_skinning_record(mean_body, skirt):
    from pipeline.canon import transfer_weights

    gw = transfer_weights(skirt.vertices, skirt.faces, mean_body.vertices, mean_body.faces, mean_body.weights).weights
    cfg = SkinningSampleConfig(surface_count=500, near_counts=(500, 500), garment_count=200)
    rec = skinning_samples(mean_body.vertices, mean_body.faces, mean_body.weights, np.random.default_rng(5), cfg,
                           garment_vertices=skirt.vertices, garment_faces=skirt.faces, garment_weights=gw)
    check_schema("skinning", rec)
    assert (rec["group"] == 254).sum() == 200


def test_pose_record_at_rest_is_identity(mean_body, skirt):
    cfg = PoseSampleConfig(body_surface_count=400, garment_surface_count=300,
                           query_mix=UdfMix(surface_count=0, near_counts=(500, 500, 100), uniform_count=100))
    rec = pose_samples(mean_body.vertices, mean_body.vertices, mean_body.faces, np.random.default_rng(6), cfg,
                       garment_canonical=skirt.vertices, garment_posed=skirt.vertices, garment_faces=skirt.faces)
    rec["theta"] = np.zeros((20, 3), np.float32)
    rec["beta_s"] = np.full(6, 0.5, np.float32)
    rec["rest_joints"] = np.zeros((20, 3), np.float32)
    check_schema("pose", rec)
    np.testing.assert_array_equal(rec["mean"], rec["canonical"])  # no mean shape given: the canonical one
    np.testing.assert_allclose(rec["canonical"], rec["posed"], atol=1e-6)
    assert len(rec["query"]) == 1200 and np.bincount(rec["part"]).tolist() == [400, 300]


def test_clothing_udf_record_around_its_body(mean_body, skirt):
    """With the body: body-near points (group BODY_NEAR) and uniform points over the whole body
    box, not only the garment's (an extraction box covers the body)."""
    from pipeline.fields.config import BODY_NEAR

    mix = UdfMix(surface_count=500, near_counts=(500, 500, 100), uniform_count=2000, body_near_count=700)
    rec = clothing_udf_samples(skirt.vertices, skirt.faces, np.random.default_rng(3), mix,
                               body=(mean_body.vertices, mean_body.faces))
    check_schema("clothing_udf", rec)
    assert len(rec["points"]) == mix.total and (rec["group"] == BODY_NEAR).sum() == 700
    uniform = rec["points"][rec["group"] == UNIFORM]
    assert uniform[:, 2].max() > skirt.vertices[:, 2].max() + 0.3  # reaches the head, above the skirt
    assert uniform[:, 2].min() < skirt.vertices[:, 2].min() - 0.3  # and the feet


def test_fields_can_leave_the_gpu_worker_to_the_simulation():
    """[stages.fields] gpu = false: in a CUDA run the samples ask for no GPU (the CPU workers take
    them while drape and pose hold the GPU); by default they take the GPU worker."""
    from pipeline.fields.stage import Fields, FieldsStageConfig

    assert Fields().resources(FieldsStageConfig(), "cuda") == {"GPU": 1}
    assert Fields().resources(FieldsStageConfig(gpu=False), "cuda") == {}
    assert Fields().resources(FieldsStageConfig(), "cpu") == {}
