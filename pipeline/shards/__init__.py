"""Stage `shards`: the fields stage's records written as one verified training dataset.

The format itself (schema, shard files, index, writer, verification, reader) is ``core.shards``,
below both halves: the pipeline writes it, the model reads it. ``stage`` (the DAG stage),
``artifact`` (where a shards artifact keeps its dataset).
"""
