"""Depth maps as fit inputs (`load_depth`): a 16-bit PNG (millimetres) or a float .npy (metres)
with pinhole intrinsics, or an organised PCD cloud (a depth sensor's frame as PCL writes it: its
intrinsics are fitted to its own points), back-projected (OpenCV camera: x right, y down, z forward, pixel centres
at integer coordinates), the camera's up (image -y) as our +Z, the camera looking along our +Y
(the person faces it, so faces -Y), then placed as scans are (`model.fit.inputs.normalise_points`:
centred horizontally, soles at z = -0.819 m). Normals come from the image gradients, toward the
camera. PIL is imported where used."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from model.fit.inputs import (
    HEIGHT_RANGE,
    Camera,
    FitInput,
    FitInputError,
    _apply,
    _axis,
    _extent,
    _frame,
    _name,
    normalise_points,
)


PINHOLE_RESIDUAL_PX = 0.5  # an organised cloud whose points miss one pinhole by more was moved


def _pcd_depth(path: Path) -> tuple[np.ndarray, tuple[float, float, float, float], dict, np.ndarray | None]:
    """(depth (H, W) metres (z), 0 = no data; intrinsics fitted to the points; report; its colours
    (H, W, 3) uint8 or None) of an organised PCD cloud in its sensor's frame: u = fx x / z + cx and v = fy y / z + cy by least
    squares over the valid pixels."""
    from core.pcd import PcdError, read_pcd

    try:
        cloud = read_pcd(path)
    except PcdError as e:
        raise FitInputError(f"{e}; pass an organised PCD (a depth sensor's frame), a 16-bit PNG or a float .npy") from None
    if not cloud.organised:
        raise FitInputError(f"{path}: an unorganised point cloud (HEIGHT 1); fit it as a scan: without --intrinsics "
                            "or --box, an unorganised .pcd is read as one")
    p = cloud.points
    valid = np.isfinite(p).all(-1) & (p[..., 2] > 0)
    if valid.sum() < 100:
        raise FitInputError(f"{path}: {int(valid.sum())} valid points in the {p.shape[1]}x{p.shape[0]} cloud")
    v, u = np.nonzero(valid)
    fitted, residual = [], []
    for pixel, ratio in ((u, p[..., 0][valid] / p[..., 2][valid]), (v, p[..., 1][valid] / p[..., 2][valid])):
        design = np.stack([ratio, np.ones_like(ratio)], 1)
        coef = np.linalg.lstsq(design, pixel.astype(np.float64), rcond=None)[0]
        fitted.append(coef)
        residual.append(float(np.sqrt(np.mean((design @ coef - pixel) ** 2))))
    if max(residual) > PINHOLE_RESIDUAL_PX:
        raise FitInputError(f"{path}: the cloud's points miss one pinhole camera by {max(residual):.2f} pixels (RMS): "
                            "it is not in its sensor's frame (VIEWPOINT or a transform moved it); pass the cloud as "
                            "the sensor wrote it, or its depth as a PNG with --intrinsics")
    intrinsics = (float(fitted[0][0]), float(fitted[1][0]), float(fitted[0][1]), float(fitted[1][1]))
    depth = np.where(valid, p[..., 2], 0.0)
    return depth, intrinsics, {"format": f"organised PCD ({' '.join(cloud.header['DATA'])})",
                               "depth_scale_m_per_unit": 1.0,
                               "intrinsics_fit_residual_px": round(max(residual), 4)}, cloud.colours


def _read_depth(path: Path, depth_scale: float | None) -> tuple[np.ndarray, dict]:
    """(depth (H, W) float64 metres, 0 = no data, report): a 16-bit greyscale PNG (default
    0.001 m per unit) or an .npy (float: metres; integers: 0.001 m per unit) times depth_scale."""
    ext = path.suffix.lower()
    try:
        if ext == ".png":
            with open(path, "rb") as fh:
                head = fh.read(26)
            if head[:8] != b"\x89PNG\r\n\x1a\n" or len(head) < 26:
                raise FitInputError(f"{path}: not a PNG file; pass a 16-bit PNG (millimetres) or a float .npy (metres)")
            if head[24] != 16 or head[25] != 0:
                kind = {0: "greyscale", 2: "RGB", 3: "palette", 4: "greyscale+alpha", 6: "RGBA"}.get(head[25], "?")
                raise FitInputError(f"{path}: {head[24]}-bit {kind} PNG; a depth map must be 16-bit greyscale "
                                    "(millimetres) or pass a float .npy in metres")
            from PIL import Image

            raw, fmt, default = np.asarray(Image.open(path)).astype(np.float64), "16-bit PNG", 0.001
        elif ext == ".npy":
            a = np.load(path, allow_pickle=False)
            a = a[..., 0] if a.ndim == 3 and a.shape[2] == 1 else a
            if a.ndim != 2 or a.dtype.kind not in "fiu":
                raise FitInputError(f"{path}: expected an (H, W) float (metres) or integer array, got {a.dtype} "
                                    f"{a.shape}; pass a depth image")
            raw, fmt, default = a.astype(np.float64), f"{a.dtype} .npy", (1.0 if a.dtype.kind == "f" else 0.001)
        else:
            raise FitInputError(f"{path}: unknown depth format {ext!r}; pass a 16-bit .png, a float .npy or an "
                                "organised .pcd")
    except OSError as e:
        raise FitInputError(f"{path}: cannot read: {e}") from None
    scale = default if depth_scale is None else float(depth_scale)
    depth = np.where(np.isfinite(raw) & (raw > 0), raw * scale, 0.0)
    return depth, {"format": fmt, "depth_scale_m_per_unit": scale}


def _read_mask(mask, shape: tuple[int, int], path: Path) -> np.ndarray:
    """(H, W) bool from a PNG path (nonzero = person; colour: any channel) or an array."""
    where = path
    if not isinstance(mask, np.ndarray):
        from PIL import Image

        where = Path(mask)
        try:
            mask = np.asarray(Image.open(where))
        except (OSError, ValueError) as e:
            raise FitInputError(f"{where}: cannot read the mask: {e}; pass a PNG, nonzero = person") from None
    m = mask[..., :3].any(-1) if mask.ndim == 3 else mask != 0
    if m.shape != shape:
        raise FitInputError(f"{where}: the mask is {m.shape[1]}x{m.shape[0]} but {path.name} is {shape[1]}x{shape[0]}; "
                            "pass a mask of the depth map's size")
    return m


def check_intrinsics(path: Path, intrinsics, w: int, h: int) -> tuple[float, float, float, float]:
    """fx, fy, cx, cy checked: finite, fx, fy > 0, the principal point in the image, a 5-170 deg view."""
    try:
        fx, fy, cx, cy = (float(x) for x in intrinsics)
    except (TypeError, ValueError):
        raise FitInputError(f"{path}: intrinsics={intrinsics!r}; pass --intrinsics fx fy cx cy (pixels)") from None
    if not np.isfinite([fx, fy, cx, cy]).all() or fx <= 0 or fy <= 0:
        raise FitInputError(f"{path}: intrinsics fx={fx:g}, fy={fy:g} must be positive focal lengths in pixels; "
                            "pass --intrinsics fx fy cx cy")
    if not (0 <= cx < w and 0 <= cy < h):
        raise FitInputError(f"{path}: intrinsics put the principal point outside the {w}x{h} image: cx={cx:g}, "
                            f"cy={cy:g} (must lie in [0, {w}) x [0, {h})); pass --intrinsics fx fy cx cy in pixels "
                            "of this image (scaled with it if it was resized)")
    fov = np.degrees(2 * np.arctan(0.5 * w / fx))
    if not 5 <= fov <= 170:
        raise FitInputError(f"{path}: fx={fx:g} gives a {fov:.1f} deg horizontal view of the {w}-pixel image; "
                            "pass --intrinsics with fx in pixels")
    return fx, fy, cx, cy


def backproject(depth: np.ndarray, intrinsics: tuple[float, float, float, float]) -> np.ndarray:
    """(H, W, 3) camera-frame points (metres; x right, y down, z forward), NaN where depth (H, W)
    metres is 0: X = (u - cx) z / fx, Y = (v - cy) z / fy, pixel (v, u) centres at integers."""
    fx, fy, cx, cy = intrinsics
    v, u = np.mgrid[0:depth.shape[0], 0:depth.shape[1]]
    z = np.where(depth > 0, depth, np.nan)
    return np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], -1)


def image_normals(points: np.ndarray, max_jump: float = 0.05) -> np.ndarray:
    """(H, W, 3) unit normals, pointing toward the camera, of a camera-frame point map (H, W, 3)
    (NaN = no data) from its image gradients: central differences where both neighbours are
    valid and within max_jump metres in depth, one-sided where one is; the view ray's reverse
    where neither."""
    p = np.pad(points, ((1, 1), (1, 1), (0, 0)), constant_values=np.nan)

    def tangent(after, before):
        fwd, bwd = after - points, points - before
        fwd[~(np.abs(fwd[..., 2]) <= max_jump)] = np.nan
        bwd[~(np.abs(bwd[..., 2]) <= max_jump)] = np.nan
        both = np.stack([fwd, bwd])
        n = np.isfinite(both[..., 2]).sum(0)[..., None]
        return np.where(n > 0, np.nansum(both, 0) / np.maximum(n, 1), np.nan)

    tu = tangent(p[1:-1, 2:], p[1:-1, :-2])
    tv = tangent(p[2:, 1:-1], p[:-2, 1:-1])
    n = np.cross(tv, tu)  # dP/dv x dP/du points toward the camera for a facing surface
    n = np.where((np.einsum("hwc,hwc->hw", n, points) > 0)[..., None], -n, n)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    ray = -points / np.linalg.norm(points, axis=-1, keepdims=True)
    return np.where(np.isfinite(length) & (length > 0), n / np.where(length > 0, length, 1.0), ray)


FACINGS = ("camera", "away")


def load_depth(path: Path | str, *, intrinsics=None, mask=None, box=None, depth_scale: float | None = None, up=None,
               facing: str | None = None, max_depth: float | None = None, max_jump: float = 0.05,
               max_points: int = 200_000, seed: int = 0) -> FitInput:
    """A depth map of a person, back-projected into our frame.

    Args:
        path: 16-bit greyscale PNG (0.001 m per unit unless depth_scale), .npy (float: metres)
            or an organised .pcd (metres, its intrinsics fitted to its points unless given).
        intrinsics: (fx, fy, cx, cy) pixels, OpenCV pinhole. mask: PNG path or (H, W) array,
            nonzero = person; else box (u0, v0, u1, v1) pixels around the person
            (`model.fit.person.select_person`); else pixels closer than max_depth metres; else
            every valid pixel.
        up: our +Z in camera axes (default: the floor's normal when a box found a floor, else
            "-y", the image's up).
        facing: "camera" (default: the person faces it) or "away" (seen from behind).
        max_jump: metres of depth between neighbours beyond which normals ignore the neighbour.
    """
    path, rng = Path(path), np.random.default_rng(seed)
    if path.suffix.lower() == ".pcd":
        depth, fitted, read, picture = _pcd_depth(path)
        if depth_scale is not None:
            depth, read["depth_scale_m_per_unit"] = depth * float(depth_scale), float(depth_scale)
        if intrinsics is None:
            intrinsics, read["intrinsics_from"] = fitted, "fitted to the cloud's points"
    else:
        depth, read = _read_depth(path, depth_scale)
        picture = None
        if intrinsics is None:
            raise FitInputError(f"{path}: a depth image needs its camera: pass --intrinsics fx fy cx cy (pixels)")
    h, w = depth.shape
    intr = check_intrinsics(path, intrinsics, w, h)
    if facing not in (None, *FACINGS):
        raise FitInputError(f"{path}: facing={facing!r}; a depth input's person faces the 'camera' or 'away' from it")
    up_c = _axis("-y" if up is None else up, path, "--up")
    up_how = "given" if up is not None else "the image's up (camera -y); override with --up"
    if abs(up_c[2]) > 0.99:
        raise FitInputError(f"{path}: --up {up} is along the camera's view; pass the image's up, e.g. -y")
    valid = depth > 0
    cloud = backproject(depth, intr)
    selection = None
    if mask is not None:
        person, how = valid & _read_mask(mask, (h, w), path), "the mask"
    elif box is not None:
        from model.fit.person import select_person

        person, selection = select_person(cloud, box, up_c, seed=seed, where=str(path))
        how = f"the region above the floor filling the middle of the box {selection['box']}"
        if up is None and selection["floor"] is not None:  # a tilted camera: the floor says where up is
            up_c, up_how = np.array(selection["floor"]["normal"], np.float64), "the floor's normal (from the box's frame)"
        if max_depth is not None:
            person &= depth < max_depth
    elif max_depth is not None:
        person, how = valid & (depth < max_depth), f"valid pixels closer than {max_depth} m"
    else:
        person, how = valid, "every valid pixel (no mask or max_depth: any background is kept)"
    if person.sum() < 50:
        raise FitInputError(f"{path}: {int(person.sum())} person pixels ({int(valid.sum())} of {h * w} have depth, "
                            f"selected by {how}); pass --mask, --box or a larger --max-depth, or check --depth-scale")
    pts = cloud[person]
    height = _extent(pts @ up_c)
    if not HEIGHT_RANGE[0] <= height <= HEIGHT_RANGE[1]:
        raise FitInputError(f"{path}: the person's points are {height:.3f} m tall along the camera's up; a standing "
                            f"adult is {HEIGHT_RANGE[0]}-{HEIGHT_RANGE[1]} m: check --depth-scale (now "
                            f"{read['depth_scale_m_per_unit']:g} m per unit) and --intrinsics (fx={intr[0]:g}, "
                            f"fy={intr[1]:g}), or that the whole person is in view and --mask / --box / --max-depth "
                            "cut out the background")
    away = facing == "away"  # seen from behind, the person faces along the camera's view
    to_ours, place = normalise_points(pts, _frame(up_c, np.array([0.0, 0.0, 1.0 if away else -1.0])), 1.0)
    normals = image_normals(cloud, max_jump)[person]
    pixels = np.argwhere(person)
    if len(pts) > max_points:
        idx = np.sort(rng.choice(len(pts), max_points, replace=False))
        pts, normals, pixels = pts[idx], normals[idx], pixels[idx]
    camera = Camera(pose=to_ours.copy(), intrinsics=intr, size=(w, h))
    report = {"file": str(path), **read, "image_size": [w, h], "intrinsics": list(intr),
              "pixels": {"image": h * w, "valid": int(valid.sum()), "person": int(person.sum()), "kept": len(pts),
                         "selected_by": how},
              **({"person_selection": selection} if selection else {}),
              "depth_range_m": [round(float(depth[person].min()), 4), round(float(depth[person].max()), 4)],
              "up": {"value": _name(up_c) + " (camera axes)", "decided_by": up_how},
              "facing": {"value": "-y", "decided_by": ("given: away from the camera, which looks along our -Y" if away
                                                        else "the person faces the camera, which looks along our +Y"
                                                        + ("" if facing else " (override with --facing away)"))},
              "camera": {"position": np.round(to_ours[:3, 3], 6).tolist(),
                         "forward": np.round(to_ours[:3, 2], 6).tolist(),
                         "up": np.round(-to_ours[:3, 1], 6).tolist()}, **place}
    return FitInput(points=_apply(to_ours, pts), normals=_apply(to_ours, normals, normals=True), faces=None,
                    vertices=None, to_ours=to_ours, source="depth", report=report, camera=camera,
                    mask=person, depth=depth, pixels=pixels, picture=picture)
