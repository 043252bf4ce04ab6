"""The `train` stage: the four-space model trained from a run's shards (model.train), inside the DAG."""
