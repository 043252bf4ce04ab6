"""Images as fit inputs (issue 36): a picture of a person with its human-parsing map, placed in
our frame by a camera, and what a fit of it is judged by.

    data = load_image("photo.jpg", "photo_parsing.png", labels="lip")   # a FitInput, source "image"
    m = image_metrics(body, garment, data)   # per-part silhouette IoUs of a fit
    overlay_png(body, garment, data, "overlay.png")

The image has no 3D points. Its camera is placed so that the person stands where the fit starts
(as `load_depth` places a depth map's points): the camera on our -Y looking along +Y (image up =
+Z; on +Y looking along -Y with facing "away"), the silhouette's lowest row on the soles' plane
(z = -0.819 m) and its median column at x = 0, at a distance that makes the silhouette 1.7 m tall
(the weak-perspective camera's 10 m; with given intrinsics fy x 1.7 m / silhouette rows). An
image cannot tell a small near person from a large far one: the fit keeps that distance and the
global scale fixed and explains the size with the body's shape (`optimise`, image fits).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from model.fit.inputs import SOLE_Z, Camera, FitInput, FitInputError, _frame
from model.fit.parsing import ADULT_HEIGHT_M, BACKGROUND, GARMENT, OTHER, SKIN, load_parsing, render_parts

FACINGS = ("camera", "away")
PART_COLOURS = {BACKGROUND: (255, 255, 255), SKIN: (236, 188, 150), GARMENT: (70, 110, 190), OTHER: (150, 150, 150)}


def _read_picture(path: Path, size: tuple[int, int]) -> np.ndarray:
    """(H, W, 3) uint8 of an image file, which must have the parsing map's size (W, H)."""
    from PIL import Image

    try:
        with Image.open(path) as image:
            picture = np.asarray(image.convert("RGB"))
    except (OSError, ValueError) as e:
        raise FitInputError(f"{path}: cannot read the image: {e}") from None
    if picture.shape[1::-1] != tuple(size):
        raise FitInputError(f"{path}: the image is {picture.shape[1]} x {picture.shape[0]} pixels, its parsing map "
                            f"{size[0]} x {size[1]}; pass the parsing of this image, at its size")
    return picture


def image_camera(parts: np.ndarray, intrinsics: tuple[float, float, float, float], distance: float,
                 facing: str = "camera") -> Camera:
    """The camera (module doc) that puts the person of parts (H, W) at the fit's start, at
    `distance` metres."""
    fx, fy, cx, cy = intrinsics
    rows, cols = np.nonzero(parts != BACKGROUND)
    bottom = np.array([(np.median(cols) - cx) * distance / fx, (rows.max() - cy) * distance / fy, distance])
    rot = _frame(np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0 if facing == "away" else -1.0]))
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = np.array([0.0, 0.0, SOLE_Z]) - rot @ bottom
    return Camera(pose=pose, intrinsics=tuple(float(x) for x in intrinsics), size=(parts.shape[1], parts.shape[0]))


def load_image(image: Path | str | None, parsing: Path | str, *, labels: str = "lip", intrinsics=None,
               facing: str | None = None) -> FitInput:
    """An image (any picture PIL reads, for the overlay; None: the parsing alone) and its parsing
    map (`model.fit.parsing.load_parsing`: labels, intrinsics) as a fit input in our frame."""
    parsing = Path(parsing)
    if facing not in (None, *FACINGS):
        raise FitInputError(f"{parsing}: facing={facing!r}; an image's person faces the 'camera' or 'away' from it")
    parsed = load_parsing(parsing, labels=labels, intrinsics=intrinsics)
    h, w = parsed.parts.shape
    picture = None if image is None else _read_picture(Path(image), (w, h))
    fy = parsed.intrinsics[1]
    distance = parsed.distance_guess or fy * ADULT_HEIGHT_M / parsed.report["person_height_px"]
    camera = image_camera(parsed.parts, parsed.intrinsics, distance, facing or "camera")
    report = {**parsed.report, "image": None if image is None else str(image),
              "distance_m": {"value": round(float(distance), 4),
                             "decided_by": "the weak-perspective camera's" if parsed.distance_guess else
                             f"the silhouette's {parsed.report['person_height_px']:.0f} rows as {ADULT_HEIGHT_M} m "
                             f"(fy {fy:g}); an image cannot tell size from distance, the body's shape takes the rest"},
              "facing": {"value": "-y", "decided_by": "given: away from the camera" if facing == "away" else
                         "the person faces the camera" + ("" if facing else " (override with --facing away)")},
              "camera": {**parsed.report["camera"], "position": np.round(camera.pose[:3, 3], 6).tolist(),
                         "forward": np.round(camera.pose[:3, 2], 6).tolist()}}
    return FitInput(points=np.zeros((0, 3)), normals=None, faces=None, vertices=None, to_ours=camera.pose.copy(),
                    source="image", report=report, camera=camera, mask=parsed.parts != BACKGROUND,
                    parts=parsed.parts, picture=picture)


def image_metrics(body: tuple[np.ndarray, np.ndarray], garment: tuple[np.ndarray, np.ndarray],
                  data: FitInput) -> dict[str, float]:
    """Silhouette IoUs of a fit's meshes (ours) rendered into the input's camera against its parts:
    iou_skin, iou_garment (OTHER pixels left out: what hides a part there is not modelled), and
    silhouette_iou, the person's (the fit's pixels against every person pixel)."""
    fitted = render_parts(body, garment, data.camera)
    observed, judged = data.parts, data.parts != OTHER
    out = {}
    for name, part in (("skin", SKIN), ("garment", GARMENT)):
        a, b = (fitted == part) & judged, (observed == part) & judged
        union = int((a | b).sum())
        out[f"iou_{name}"] = float((a & b).sum() / union) if union and b.any() else float("nan")
    a, b = fitted != BACKGROUND, observed != BACKGROUND
    out["silhouette_iou"] = float((a & b).sum() / max(int((a | b).sum()), 1))
    return out


def _outline(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: a mask's boundary pixels, two pixels wide."""
    from scipy.ndimage import binary_dilation, binary_erosion

    return binary_dilation(mask & ~binary_erosion(mask))


def overlay_png(body, garment, data: FitInput, path: Path | str) -> Path:
    """The input image (or its parsing, coloured) with the fitted garment's outline in red and the
    fitted skin's in green | the parsing against the fit: agreeing pixels in their part's colour,
    the fit where the parsing has none in green, the parsing the fit misses in black (a person
    pixel of no part: grey). Framed on the person, at least 360 pixels high."""
    from PIL import Image

    fitted = render_parts(body, garment, data.camera)
    parts = data.parts
    colour = np.array([PART_COLOURS[k] for k in range(4)], np.uint8)
    base = data.picture.copy() if data.picture is not None else colour[parts]
    base[_outline(fitted == SKIN)] = (40, 200, 60)
    base[_outline(fitted == GARMENT)] = (220, 40, 40)
    # a person pixel of unknown part (a plain mask's, hair, shoes) agrees with any part of the fit
    agree = colour[np.where((fitted == parts) | ((parts == OTHER) & (fitted != BACKGROUND)), fitted, BACKGROUND)]
    agree[(fitted != BACKGROUND) & (parts == BACKGROUND)] = (60, 170, 75)
    agree[(fitted != parts) & (parts != BACKGROUND) & (parts != OTHER)] = (0, 0, 0)
    agree[(parts == OTHER) & (fitted == BACKGROUND)] = PART_COLOURS[OTHER]
    rows, cols = np.nonzero((parts != BACKGROUND) | (fitted != BACKGROUND))
    r0, r1 = max(rows.min() - 8, 0), min(rows.max() + 9, parts.shape[0])
    c0, c1 = max(cols.min() - 8, 0), min(cols.max() + 9, parts.shape[1])
    zoom = max(1, int(np.ceil(360 / (r1 - r0))))
    panels = [p[r0:r1, c0:c1].repeat(zoom, 0).repeat(zoom, 1) for p in (base, agree)]
    gap = np.full((panels[0].shape[0], 8, 3), 255, np.uint8)
    path = Path(path)
    Image.fromarray(np.concatenate([panels[0], gap, panels[1]], axis=1)).save(path)
    return path


def starting_design(model, body, unk, image, resolution: int = 64) -> dict:
    """Start an image fit's clothing code from the trained design whose garment, extracted at
    `resolution`, dressed on the placed body and rendered into the camera, best overlaps the
    parsed parts (the mean of the garment's and the skin's IoU; a plain mask's: the person's
    IoU): an image has no points to carry into the canonical space, where the scan fit's
    `_starting_design` asks the clothing field. Sets unk.z_c in place; returns {"design",
    "iou": per design} ({} with fewer than two designs)."""
    import torch

    from model.extract.grid import GridConfig
    from model.fit.result import FitResult, fit_meshes
    from model.generate import compose

    codes = model.garment_codes.codes.detach()
    if len(codes) < 2:
        return {}
    data = FitInput(points=np.zeros((0, 3)), normals=None, faces=None, vertices=None, to_ours=image.view.pose,
                    source="image", camera=image.view, parts=image.parts)
    placed = dict(beta_s=unk.beta_s.detach()[0].cpu().numpy().astype(np.float64),
                  theta=unk.theta.detach().cpu().numpy().astype(np.float64), yaw=float(unk.yaw.detach()),
                  translation=unk.translation.detach().cpu().numpy().astype(np.float64),
                  scale=float(unk.log_scale.detach().exp()), history={})
    z_i = unk.z_i.detach()
    canonical_body = compose.body_mesh(model, z_i, GridConfig(resolution=resolution))  # one body, every design on it
    scores = []
    for k in range(len(codes)):
        result = FitResult(z_i=z_i.cpu(), z_c=codes[k:k + 1].cpu(), **placed)
        meshes = fit_meshes(model, body, result, resolution, canonical_body=canonical_body)
        m = image_metrics(meshes.body, meshes.garment, data)
        scores.append(0.5 * (m["iou_garment"] + m["iou_skin"]) if image.has_parts else m["silhouette_iou"])
    best = int(np.nanargmax(scores))
    with torch.no_grad():
        unk.z_c.copy_(codes[best:best + 1])
    names = model.garment_codes.names
    return {"design": names[best], "iou": dict(zip(names, [round(float(s), 4) for s in scores])),
            "decided_by": ("the best mean of the garment's and the skin's silhouette IoU" if image.has_parts
                           else "the best person silhouette IoU (a mask has no parts)") + ", each design rendered"}

