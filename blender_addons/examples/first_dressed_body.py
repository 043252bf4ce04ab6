"""The README's artists' walk-through as a script, in headless Blender (the `bpy` module): install the
extension .zip, make a body, a T-shirt made to it, drape it, key a pose, export .glb and .fbx, render.

    nabc blender build-addon --out dist
    python blender_addons/examples/first_dressed_body.py dist/neural_abc-0.1.0.zip OUT [--nabc PATH]

Blender's user folders go to OUT/blender_user (your own Blender setup is not touched). Writes
OUT/dressed.glb, OUT/dressed.fbx and OUT/dressed.png. Takes a few minutes on a CPU (the drape).
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("zip", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--nabc", default=shutil.which("nabc") or str(Path(sys.executable).parent / "nabc"))
    ap.add_argument("--edge-length", type=float, default=0.02)
    args = ap.parse_args()
    out = args.out.resolve()
    for var, sub in (("BLENDER_USER_CONFIG", "config"), ("BLENDER_USER_SCRIPTS", "scripts"),
                     ("BLENDER_USER_EXTENSIONS", "extensions")):
        os.environ[var] = str(out / "blender_user" / sub)  # before bpy starts
    import bpy

    # 1. Install and enable the extension; point it at the project's nabc.
    bpy.ops.extensions.package_install_files(filepath=str(args.zip.resolve()), repo="user_default",
                                             enable_on_install=True)
    prefs = bpy.context.preferences.addons["bl_ext.user_default.neural_abc"].preferences
    prefs.nabc_path, prefs.work_dir = args.nabc, str(out / "work")
    bpy.ops.wm.read_homefile(use_empty=True)
    props = bpy.context.scene.neural_abc
    # 2. Body: a tall, slim body (the Body section's sliders).
    props.body.height, props.body.weight = 0.7, 0.4
    bpy.ops.neural_abc.body_create()
    # 3. Garment: the T-shirt program at its default design, made to the body's measurements.
    props.garment.program = "tshirt"
    bpy.ops.neural_abc.garment_create()
    # 4. Drape: the physics drape on the body; the garment comes back skinned to its armature.
    props.drape.edge_length, props.drape.poses = args.edge_length, "walk"
    bpy.ops.neural_abc.drape()
    # 5. Pose: arms up, keyed at frame 10 (the walk stays at frame 1).
    bpy.context.scene.frame_set(10)
    props.pose.pose_name = "arms_up"
    bpy.ops.neural_abc.pose_apply()
    # 6. Export the dressed, rigged result.
    for fmt, ext in (("GLB", "glb"), ("FBX", "fbx")):
        bpy.ops.neural_abc.export(filepath=str(out / f"dressed.{ext}"), format=fmt)
    render(bpy, out / "dressed.png", frames=(1, 10))
    print(bpy.context.window_manager.neural_abc_report)


def render(bpy, path: Path, frames) -> None:
    """Workbench renders of `frames`, front view, side by side in one PNG."""
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = 360, 480
    shading = scene.display.shading
    shading.light, shading.color_type, shading.background_type = "STUDIO", "OBJECT", "VIEWPORT"
    shading.background_color = (1.0, 1.0, 1.0)
    scene.render.film_transparent = False
    scene.world = scene.world or bpy.data.worlds.new("world")
    scene.world.color = (1.0, 1.0, 1.0)
    for obj in scene.objects:  # skin for the body, blue for the cloth
        if obj.type == "MESH":
            obj.color = (0.80, 0.62, 0.52, 1.0) if obj.name.startswith("body") else (0.20, 0.38, 0.70, 1.0)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.data.type, cam.data.ortho_scale = "ORTHO", 2.4
    cam.location, cam.rotation_euler = (0.0, -6.0, 0.05), (math.pi / 2, 0.0, 0.0)
    shots = []
    for f in frames:
        scene.frame_set(f)
        scene.render.filepath = str(path.with_name(f"{path.stem}_{f}.png"))
        bpy.ops.render.render(write_still=True)
        shots.append(bpy.data.images.load(scene.render.filepath))
    w, h = shots[0].size
    sheet = bpy.data.images.new("sheet", w * len(shots), h)
    pixels = [0.0] * (4 * w * h * len(shots))
    for k, img in enumerate(shots):
        src = list(img.pixels)
        for row in range(h):
            start = 4 * (row * w * len(shots) + k * w)
            pixels[start:start + 4 * w] = src[4 * row * w:4 * (row + 1) * w]
    sheet.pixels = pixels
    sheet.filepath_raw, sheet.file_format = str(path), "PNG"
    sheet.save()
    for f in frames:
        Path(path.with_name(f"{path.stem}_{f}.png")).unlink()


if __name__ == "__main__":
    main()
