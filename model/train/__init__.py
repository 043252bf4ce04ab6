"""Training of the four-space model: the data contract (``data``), configs (``config``), losses
(``losses``), the staged loop (``trainer``), checkpoints (``checkpoint``), curves (``plot``),
small real data made here (``demo_data``) and the quick CPU run (``small``)."""
