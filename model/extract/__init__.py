"""Meshes from the implicit fields (torch, any device): a marching-cubes table derived here
(``tables``), vectorised marching cubes (``marching``), grids and chunked evaluation (``grid``),
closed meshes of SDFs (``sdf.extract_sdf``), open meshes of UDFs MeshUDF-style
(``udf.extract_udf``), clean-up and measures (``meshops``)."""
from model.extract.grid import GridConfig
from model.extract.marching import marching_cubes
from model.extract.sdf import SDFExtractConfig, extract_sdf
from model.extract.udf import UDFExtractConfig, extract_udf

__all__ = ["GridConfig", "SDFExtractConfig", "UDFExtractConfig", "extract_sdf", "extract_udf", "marching_cubes"]
