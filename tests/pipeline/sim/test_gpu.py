"""The CUDA path of the cloth loop (run on the GPU machine: `pytest -m gpu tests/pipeline/sim`):
the substeps are captured as a CUDA graph, a drape passes the same gates as on the CPU, and a
world batched with another garment ends as it does alone (the same gate verdict, positions
within a centimetre on average: GPU atomics may reorder sums, so runs are not bit-identical)."""
from __future__ import annotations

import numpy as np
import pytest

from pipeline.sim import DrapeConfig, DrapeItem, check_quality, drape, drape_batch, garment_metrics

pytestmark = pytest.mark.gpu


@pytest.fixture(scope="module")
def cuda():
    import warp as wp

    if not wp.is_cuda_available():
        pytest.fail("the gpu tests need CUDA (deselect them with -m 'not gpu')")
    return "cuda:0"


def test_a_cuda_drape_captures_a_graph_and_passes_the_gates(cuda, boxes, small_body, drapes, monkeypatch):
    from pipeline.sim import newton_backend

    sims = []
    real = newton_backend.ClothSim.__init__

    def spy(self, *a, **k):
        real(self, *a, **k)
        sims.append(self)

    monkeypatch.setattr(newton_backend.ClothSim, "__init__", spy)
    res = drape(boxes["skirt"], small_body, DrapeConfig(), device=cuda)
    assert all(s.graph is not None for s in sims)
    q = garment_metrics(res.garment, small_body.rest_vertices, small_body.faces)
    ok, reason = check_quality({**res.metrics, **q})
    cpu_ok, _ = check_quality({**drapes["skirt"][0].metrics,
                               **garment_metrics(drapes["skirt"][0].garment, small_body.rest_vertices, small_body.faces)})
    assert ok == cpu_ok, reason


def test_a_batched_cuda_world_ends_as_it_does_alone(cuda, boxes, small_body):
    alone = drape(boxes["skirt"], small_body, DrapeConfig(), device=cuda)
    _, batched = drape_batch([DrapeItem(boxes["tshirt"], small_body), DrapeItem(boxes["skirt"], small_body)],
                             DrapeConfig(), device=cuda)
    assert batched.failure is None and alone.failure is None
    verdicts = [check_quality({**r.metrics, **garment_metrics(r.garment, small_body.rest_vertices, small_body.faces)})[0]
                for r in (alone, batched)]
    assert verdicts[0] == verdicts[1]
    assert np.linalg.norm(batched.garment.vertices - alone.garment.vertices, axis=1).mean() < 0.01
