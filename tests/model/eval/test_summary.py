"""The evaluation's per-space summary: the clothing space counts whole garments by the hole bar,
and says so plainly when the dataset cannot judge holes (an index without openings)."""
from model.eval.evaluate import summarise, summary_table


def _row(space, chamfer, **extra):
    return {"space": space, "sample": "s", "chamfer_cm": chamfer, "pred_to_ref_cm": chamfer, "ref_to_pred_cm": chamfer,
            "normal_consistency": 0.9, "f_score": 0.9, "largest_component": 1.0, **extra}


def test_whole_garments_are_counted_by_the_hole_bar():
    rows = [_row("clothing", 0.8, whole=True, largest_hole_cm2=0.2),
            _row("clothing", 1.4, whole=False, largest_hole_cm2=41.0),
            _row("identity", 0.4)]
    s = summarise(rows)
    assert s["clothing"]["whole"] == 1 and s["clothing"]["judged"] == 2
    assert s["clothing"]["largest_hole_cm2"] == 41.0
    assert s["identity"]["meets_chamfer_target"] and not s["clothing"]["meets_chamfer_target"]  # mean 1.1 > 1.0
    assert "(whole 1/2)" in summary_table(s)


def test_a_dataset_without_openings_is_not_judged_whole():
    s = summarise([_row("clothing", 0.8, whole=None, boundary_loops=5, openings=None)])
    assert s["clothing"]["judged"] == 0 and s["clothing"]["whole"] == 0
    assert "rebuild its shards" in summary_table(s)
