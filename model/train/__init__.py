"""Training of the four-space model: the data contract (``data``), configs (``config``), losses
(``losses``), the staged loop (``trainer``), checkpoints (``checkpoint``), curves (``plot``),
and the quick CPU run (``small``). Small real demo data (Anny bodies, sewing-pattern box meshes) is
made on the data side: ``pipeline.training.demo_data``."""
