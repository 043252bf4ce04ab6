"""A rig to files in one Blender process (bpy): build the scene, write the requested formats and a
picture. The stage `rig` and the `nabc blender` commands both come through here.

    paths = write_rigged(rig, out_dir, "rig", formats=("glb", "fbx", "blend"), picture=True)
"""
from __future__ import annotations

from pathlib import Path

from . import export, scene
from .rig_data import Rig


def write_rigged(rig: Rig, out_dir: Path, stem: str, formats=export.FORMATS, picture: bool = True,
                 picture_size: int = 384) -> dict[str, Path]:
    """Files `<stem>.<format>` (and `<stem>.png`, the last pose front | side) in `out_dir`;
    returns {format or 'png': path}. Unknown formats raise ValueError before anything is built."""
    unknown = [f for f in formats if f not in export.WRITERS]
    if unknown:
        raise ValueError(f"unknown export format(s) {unknown}; choose from {list(export.WRITERS)}")
    scene.build_scene(rig)
    paths = {f: export.WRITERS[f](Path(out_dir) / f"{stem}.{f}") for f in formats}
    if picture:
        paths["png"] = export.render_views(Path(out_dir) / f"{stem}.png", frame=rig.n_poses, size=picture_size)
    return paths
