"""Models of the neural-abc project: the parametric body (``model.body``), shared by the dataset
pipeline and the four-space implicit model."""
