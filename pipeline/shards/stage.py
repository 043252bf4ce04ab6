"""Stage `shards`: every `fields` record of the run packed into one verified shard dataset.

Files (one sample, `dataset`):
  dataset/          the shard dataset (index.json, <kind>/<n>.safetensors); see pipeline.shards
  verify.json       the verification report of the written dataset
With `held_out` shares, some identities, garment designs and poses are marked held out in the
index (training skips their records, evaluation reads them). The clothing_udf kind's params list
each design's openings (`{"openings": {design: boundary loops of its sewn garment}}`, the first
body's), the bar the evaluation's hole report counts against. The dataset is written from the
fields samples that exist (rejected upstream samples are listed as missing inputs and left
out); identities seen on several bodies (grid runs) keep
their first identity-SDF record only, so one identity is one object of the identity space, and
each garment design its first body's clothing-UDF record (`one_record_per_design`), so one
design is one sheet of the clothing space.
Rerunning after more fields samples complete rebuilds the dataset (an aggregate is current only
while its inputs are unchanged).
"""
from __future__ import annotations

import dataclasses
import json


from core.config import doc_field
from pipeline.dag.stage import Rejected, Sample, Stage, register

from core.shards.writer import DatasetWriter, Record, ShardConfig

#: Record kinds whose rules need the clip distance, and where the fields stage keeps it.
CLIPPED = ("clothing_udf", "pose")


@dataclasses.dataclass(frozen=True, kw_only=True)
class HeldOutConfig:
    """Shares of the dataset's identities, garment designs and poses held out of training (drawn
    with the workflow's seed; at least one of each where the share is > 0 and two or more exist,
    never all). Training (`ShardData`, split "train") skips every record with a held-out label;
    evaluation reads them (split "held_out")."""

    identities: float = doc_field("share of the identities held out", 0.0)
    designs: float = doc_field("share of the garment designs held out", 0.0)
    poses: float = doc_field("share of the poses held out", 0.0)

    def __post_init__(self) -> None:
        for name in ("identities", "designs", "poses"):
            if not 0.0 <= getattr(self, name) < 1.0:
                raise ValueError(f"held_out.{name} must be in [0, 1), got {getattr(self, name)}")


@dataclasses.dataclass(frozen=True, kw_only=True)
class ShardsStageConfig:
    shard: ShardConfig = doc_field("shard sizes", default_factory=ShardConfig)
    one_record_per_identity: bool = doc_field("keep one identity-SDF record per identity label", True)
    one_record_per_design: bool = doc_field(
        "keep one clothing-UDF record per garment design: its first body's (in sample order) that is not held out. "
        "A design's drapes on other bodies differ at the mean shape (the demo's T-shirt by 9 mm median, 2 cm on a "
        "quarter of it); fitted with one code, the UDF learns their union, a slab of near-zero values where "
        "extraction must guess. The other bodies reach the model through their shape and pose records", True)
    held_out: HeldOutConfig = doc_field("the held-out split (none by default)", default_factory=HeldOutConfig)


def held_out_names(names: list[str], share: float, rng) -> list[str]:
    """round(share x n) of `names` (sorted first, so the draw depends only on the set), at least
    one when share > 0 and n >= 2, at most n - 1."""
    names = sorted(set(names))
    if share <= 0 or len(names) < 2:
        return []
    k = min(max(1, round(share * len(names))), len(names) - 1)
    return sorted(rng.choice(names, size=k, replace=False).tolist())


@register
class Shards(Stage):
    name = "shards"
    # 2: clothing_udf params list the designs' openings; 3: one clothing-UDF record per design
    code_version = "3"
    Config = ShardsStageConfig
    inputs = ("fields",)
    allow_missing_inputs = True
    dependencies = ("numpy", "safetensors")

    def samples(self, cfg, upstream):
        return [Sample(id="dataset", inputs={"fields": tuple(sorted(upstream["fields"]))})]

    def run(self, cfg: ShardsStageConfig, inputs, ctx):
        from core.shards.verify import verify_dataset
        from pipeline.fields.artifact import read_record, read_table

        arts = sorted((a for a in inputs["fields"] if a.ok), key=lambda a: a.sample_id)
        if not arts:
            raise Rejected("no fields samples to pack (every upstream sample failed)")
        tables = [read_table(a) for a in arts]
        clip = self._clip(tables)
        seen_identities: set[str] = set()
        labels = [e["labels"] for t in tables for e in t.values()]
        rng = ctx.shared_rng("held_out")
        held = {label: held_out_names([lab[label] for lab in labels if lab.get(label)], share, rng)
                for label, share in (("identity", cfg.held_out.identities), ("garment", cfg.held_out.designs),
                                     ("pose", cfg.held_out.poses))}
        params = {k: {"clip": clip} for k in CLIPPED}
        params["clothing_udf"]["openings"] = self._openings(tables)
        design_record = self._design_records(arts, tables, set(held["identity"])) if cfg.one_record_per_design else None
        with DatasetWriter(ctx.out_dir / "dataset", cfg.shard, params=params) as w:
            w.index.held_out = {k: v for k, v in held.items() if v}
            for art, table in zip(arts, tables):
                for name in sorted(table):
                    entry = table[name]
                    if entry["kind"] == "identity_sdf" and cfg.one_record_per_identity:
                        if entry["labels"]["identity"] in seen_identities:
                            continue
                        seen_identities.add(entry["labels"]["identity"])
                    if entry["kind"] == "clothing_udf" and design_record is not None:
                        if design_record.get(entry["labels"].get("garment")) != (art.sample_id, name):
                            continue
                    w.add(entry["kind"], Record(arrays=read_record(art, name), sample_id=f"{art.sample_id}/{name}",
                                                labels=entry["labels"]))
        report = verify_dataset(ctx.out_dir / "dataset")
        report.root = "dataset"  # relative: the folder is moved into the store after this
        (ctx.out_dir / "verify.json").write_text(json.dumps(report.to_dict(), indent=1) + "\n")
        if not report.ok:
            raise RuntimeError(f"the written dataset fails verification: {report.summary()}")
        kinds = w.index.kinds
        return {"fields_samples": len(arts), "shards": sum(len(k.shards) for k in kinds.values()),
                **{f"held_out_{label}": len(v) for label, v in held.items()},
                "bytes": sum(s.bytes for k in kinds.values() for s in k.shards),
                **{f"records_{name}": sum(s.records for s in k.shards) for name, k in kinds.items()}}

    @staticmethod
    def _design_records(arts, tables: list[dict], held_identities: set[str]) -> dict[str, tuple[str, str]]:
        """Design -> (fields sample id, record name) of the clothing-UDF record it keeps: the first,
        in sample order, whose body is not held out (else the first: a design made only for held-out
        bodies is evaluated from it)."""
        first: dict[str, tuple[str, str]] = {}
        trained: dict[str, tuple[str, str]] = {}
        for art, table in zip(arts, tables):
            for name in sorted(table):
                e = table[name]
                design = e["labels"].get("garment")
                if e["kind"] != "clothing_udf" or not design:
                    continue
                first.setdefault(design, (art.sample_id, name))
                if e["labels"].get("identity") not in held_identities:
                    trained.setdefault(design, (art.sample_id, name))
        return {**first, **trained}

    @staticmethod
    def _openings(tables: list[dict]) -> dict[str, int]:
        """Design -> its openings (the first clothing_udf record's that lists them, in sample order)."""
        out: dict[str, int] = {}
        for table in tables:
            for name in sorted(table):
                e = table[name]
                if e["kind"] == "clothing_udf" and "openings" in e and e["labels"].get("garment"):
                    out.setdefault(e["labels"]["garment"], int(e["openings"]))
        return dict(sorted(out.items()))

    @staticmethod
    def _clip(tables: list[dict]) -> float:
        """The clip distance of every clipped record (one per dataset: its rule is per kind), from
        the fields samples' labels.json tables."""
        clips = {float(e["clip"]) for table in tables for e in table.values() if "clip" in e}
        if len(clips) > 1:
            raise ValueError(f"fields samples use different UDF clip distances {sorted(clips)}; "
                             "set one fields.udf.clip = fields.pose.query_mix.clip")
        return clips.pop() if clips else 0.1
