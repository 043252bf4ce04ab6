"""The `patterns` stage's artifact, owned here: its file names, its writer and readers for the
stages that consume it (drape reads the box mesh, canon the pattern's panel frames)."""
from __future__ import annotations

import json

DESIGN = "design.json"          # the design (type and parameters) or the imported file's name
PATTERN = "pattern.json"        # our pattern (metres), lossless
PATTERN_GC = "pattern_gc.json"  # the same in GarmentCode's specification format
PATTERN_SVG = "pattern.svg"
PATTERN_PNG = "pattern.png"
BOX_MESH = "box_mesh.npz"       # BoxMesh: vertices, faces, panel_id, rest_uv, stitch_pairs, ...
BOX_MESH_PLY = "box_mesh.ply"


def write_patterns(out_dir, design: dict, pattern, box, landmarks) -> None:
    """Write a patterns sample: the design, the pattern (ours and GarmentCode's format, placed on
    the body with `landmarks`), its pictures and the box mesh."""
    import json

    from .draw import write_pattern_png, write_pattern_svg
    from .garmentcode import write_garmentcode

    (out_dir / DESIGN).write_text(json.dumps(design, indent=1, sort_keys=True) + "\n")
    (out_dir / PATTERN).write_text(pattern.to_json() + "\n")
    write_garmentcode(pattern, out_dir / PATTERN_GC, landmarks)
    write_pattern_svg(pattern, out_dir / PATTERN_SVG)
    write_pattern_png(pattern, out_dir / PATTERN_PNG)
    box.write_npz(out_dir / BOX_MESH)
    box.write_ply(out_dir / BOX_MESH_PLY)


def read_pattern(artifact):
    """The Pattern of a `patterns` artifact (validated by Pattern.from_json; errors name the file)."""
    from .model import Pattern, PatternError

    path = artifact.file(PATTERN)
    try:
        return Pattern.from_json(path.read_text())
    except json.JSONDecodeError as exc:
        raise PatternError(f"{path}: not JSON ({exc}); rerun the patterns stage (nabc data run --force patterns)") from None
    except PatternError as exc:
        raise PatternError(f"{path}: {exc}", exc.issues) from None


def read_box_mesh(artifact):
    """The BoxMesh of a `patterns` artifact."""
    from .boxmesh import BoxMesh

    return BoxMesh.read_npz(artifact.file(BOX_MESH))


def panel_frames(artifact, panel_names) -> list[str]:
    """The placement frame of each named panel ("body" for a panel the pattern does not name)."""
    frame_of = {p.name: p.placement.frame for p in read_pattern(artifact).panels}
    return [frame_of.get(name, "body") for name in panel_names]
