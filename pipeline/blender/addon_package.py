"""The artists' add-on as an installable Blender extension package (standard library only, no bpy).

    path = build_addon_zip(Path("dist"))     # dist/neural_abc-0.1.0.zip

An extension package is a zip with `blender_manifest.toml` at its root (what Blender's own
`blender --command extension build` writes too). Ours is reproducible: sorted entries, one fixed
timestamp, fixed permissions, no caches, so the same sources give the same bytes.
"""
from __future__ import annotations

import tomllib
import zipfile
from pathlib import Path

ADDON_DIR = Path(__file__).resolve().parents[2] / "blender_addons" / "neural_abc"
MANIFEST = "blender_manifest.toml"
#: zip's earliest representable time: the archive does not depend on when or where it was built
_EPOCH = (1980, 1, 1, 0, 0, 0)
_SKIPPED_DIRS = {"__pycache__", ".pytest_cache", ".ruff_cache", ".mypy_cache"}
_SKIPPED_SUFFIXES = {".pyc", ".pyo", ".orig", ".rej", ".swp", ".blend1"}


def read_manifest(addon_dir: Path = ADDON_DIR) -> dict:
    """The extension's manifest as a dict (ValueError naming the file if it is missing or invalid)."""
    path = Path(addon_dir) / MANIFEST
    try:
        manifest = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the extension manifest: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    missing = [k for k in ("id", "version", "blender_version_min") if k not in manifest]
    if missing:
        raise ValueError(f"{path}: the manifest lacks {missing}")
    return manifest


def package_files(addon_dir: Path = ADDON_DIR) -> list[Path]:
    """The files that go into the package, sorted by their path inside it."""
    root = Path(addon_dir)
    files = [p for p in root.rglob("*") if p.is_file()
             and not any(part in _SKIPPED_DIRS or part.startswith(".") for part in p.relative_to(root).parts)
             and p.suffix not in _SKIPPED_SUFFIXES]
    return sorted(files, key=lambda p: p.relative_to(root).as_posix())


def build_addon_zip(out_dir: Path, addon_dir: Path = ADDON_DIR) -> Path:
    """Write `<out_dir>/<id>-<version>.zip` (the manifest at the archive's root); returns its path."""
    manifest = read_manifest(addon_dir)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{manifest['id']}-{manifest['version']}.zip"
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        for file in package_files(addon_dir):
            info = zipfile.ZipInfo(file.relative_to(addon_dir).as_posix(), date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3  # unix, whatever builds it, so the permissions above are read back
            zf.writestr(info, file.read_bytes(), compresslevel=9)
    tmp.replace(path)
    return path
