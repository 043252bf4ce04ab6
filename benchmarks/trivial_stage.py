"""A trivial stage for the engine-overhead benchmark: each sample writes one small JSON file."""
import dataclasses
import json
from pathlib import Path

from core.config import doc_field
from pipeline.dag.stage import Sample, Stage, register


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrivialConfig:
    count: int = doc_field("number of samples")


def write_value(folder: str, i: int) -> int:
    """The work of one task, shared by the engine stage and the bare-dask baseline."""
    (Path(folder) / "value.json").write_text(json.dumps({"value": i}))
    return i


@register
class Trivial(Stage):
    name = "trivial"
    code_version = "1"
    Config = TrivialConfig

    def samples(self, cfg, upstream):
        return [Sample(id=f"t{i:05d}", params={"i": i}) for i in range(cfg.count)]

    def run(self, cfg, inputs, ctx):
        write_value(str(ctx.out_dir), ctx.sample.params["i"])
        return {}
