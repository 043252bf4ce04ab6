"""Garments for the add-on's commands: a program's design made to a body's measurements, or a
pattern file (GarmentCode, either format, or ours), validated and drawn.

garment.json (what `nabc blender dress` reads back):
  {"source": "program", "design": {"type": ..., field: value}}  re-drafted to the body by the pipeline
  {"source": "file", "file": <abs path of a GarmentCode file>, "format": "garmentcode" | "ours"}
  (ours is converted to GarmentCode's format, pattern_gc.json beside it, which the pipeline imports).
"""
from __future__ import annotations

import json
from pathlib import Path


class GarmentError(ValueError):
    """A design or pattern file the pipeline cannot use (names the file or field and the fix)."""


def make_garment(out: Path, body: dict, program: str | None, design: dict, pattern_file: Path | None) -> dict:
    """Write out/pattern.json and out/pattern.png (the flat pattern); return garment.json's data."""
    from pipeline.patterns import build_pattern, design_from_dict
    from pipeline.patterns.draw import write_pattern_png
    from pipeline.patterns.model import PatternError

    try:
        if program is not None:
            d = design_from_dict({**design, "type": program}).to_dict()
            pattern = build_pattern(d, _measurements(body))
            info = {"source": "program", "design": d}
        else:
            pattern, info = _read_pattern_file(Path(pattern_file).resolve(), out)
    except (PatternError, ValueError, TypeError) as exc:
        raise GarmentError(str(exc)) from None
    (out / "pattern.json").write_text(pattern.to_json() + "\n")
    write_pattern_png(pattern, out / "pattern.png")
    return {**info, "name": pattern.name, "garment_type": pattern.garment_type}


def _measurements(body: dict) -> dict[str, float]:
    if "measurements" in body:
        return body["measurements"]
    from .bodies_io import built_body

    return built_body(body).measurements


def _read_pattern_file(path: Path, out: Path):
    """(Pattern, garment.json data) of a pattern file: ours (has 'panels' as a list) or GarmentCode."""
    from pipeline.patterns import read_garmentcode
    from pipeline.patterns.garmentcode import write_garmentcode
    from pipeline.patterns.model import Pattern
    from pipeline.patterns.validate import ValidationConfig, validate_pattern

    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise GarmentError(f"pattern file '{path}': cannot read: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise GarmentError(f"pattern file '{path}': not JSON ({exc}); fix the syntax at that line/column") from None
    if isinstance(doc, dict) and isinstance(doc.get("panels"), list):  # ours
        try:
            pattern = Pattern.from_dict(doc)
        except (KeyError, TypeError, ValueError) as exc:
            raise GarmentError(f"pattern file '{path}': {exc}") from None
        validate_pattern(pattern, ValidationConfig(), source=str(path))
        gc_file = write_garmentcode(pattern, out / "pattern_gc.json")
        return pattern, {"source": "file", "file": str(gc_file), "format": "ours", "original": str(path)}
    pattern = read_garmentcode(path)
    validate_pattern(pattern, ValidationConfig(imported=True), source=str(path))
    return pattern, {"source": "file", "file": str(path), "format": "garmentcode"}
