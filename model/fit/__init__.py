"""Fitting the model to users' data (issue 17). ``inputs``: third-party scans (PLY / OBJ / GLB
meshes, PLY / .npy / .xyz point clouds) and depth maps (16-bit PNG or float .npy with pinhole
intrinsics) read into our frame (metres, Z up, -Y forward, soles at z = -0.819 m) by measured
extents, with a report of every decision. numpy-only at import."""
from model.fit.depth import load_depth
from model.fit.inputs import Camera, FitInput, FitInputError, load_scan, normalise_points

__all__ = ["Camera", "FitInput", "FitInputError", "load_depth", "load_scan", "normalise_points"]
