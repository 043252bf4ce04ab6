"""Dataset DAG of the neural-abc project: bodies, garments, drapes, canonicalisation, fields, shards."""
