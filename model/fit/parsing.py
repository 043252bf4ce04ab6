"""Human-parsing maps as fit inputs (issue 36's image fits): a parser's label image read into the
parts the four-space model has, with the camera that saw it.

    parsed = load_parsing("person_parsing.png", labels="lip", intrinsics=(fx, fy, cx, cy))
    parsed.parts            # (H, W) uint8: BACKGROUND, SKIN, GARMENT or OTHER per pixel
    parsed.silhouette(GARMENT)
    parts = render_parts(body_mesh, garment_mesh, camera)    # a record's perfect parsing
    labels = parts_as_labels(parts, "lip", "dress")          # as that parser would write it

A parsing map is a single-channel image of label indices, as open parsers write it (a palette or
greyscale PNG; pixel value = class index), not the coloured picture made from it. The label sets
of the common parsers are built in, by name (their class orders as the parsers publish them):

- "lip": LIP / Self-Correction Human Parsing (SCHP) trained on LIP, 20 classes;
- "cihp": CIHP (the same 20 names, but class 10 is torso skin where LIP has jumpsuits);
- "atr": ATR / SCHP trained on ATR, 18 classes;
- "pascal": Pascal-Person-Part, 7 classes of body parts without clothing (all skin or other);
- "mask": a plain person mask, nonzero = person (parts unknown: OTHER).

Any other set is a TOML file mapping each label index to a part, e.g. `0 = "background"`,
`5 = "garment"`. Each class goes to the part the model can explain: SKIN for the bare body
(face, arms, legs, torso skin), GARMENT for what the clothing field models (upper clothes, coat,
dress, skirt, pants, jumpsuit), OTHER for the person's pixels neither explains (hair: the body
is bald; hats, glasses, gloves, socks, shoes, scarves, belts, bags): they count for the person's
silhouette, not for a part's.

The camera is given (pinhole intrinsics, pixels) or, without one, weak perspective: the person's
silhouette height in pixels over an adult's 1.7 m gives the image scale, written as a pinhole
camera 10 m away (whose perspective is nearly none); the fit's scale and placement then absorb
the guess. PIL is imported where used.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from model.fit.inputs import FitInputError

BACKGROUND, SKIN, GARMENT, OTHER = 0, 1, 2, 3
PART_NAMES = {"background": BACKGROUND, "skin": SKIN, "garment": GARMENT, "other": OTHER}

_LIP = ("background", "hat", "hair", "glove", "sunglasses", "upper-clothes", "dress", "coat", "socks", "pants",
        "jumpsuits", "scarf", "skirt", "face", "left-arm", "right-arm", "left-leg", "right-leg", "left-shoe",
        "right-shoe")
LABEL_SETS: dict[str, tuple[str, ...]] = {
    "lip": _LIP,
    "cihp": _LIP[:10] + ("torso-skin",) + _LIP[11:],
    "atr": ("background", "hat", "hair", "sunglasses", "upper-clothes", "skirt", "pants", "dress", "belt",
            "left-shoe", "right-shoe", "face", "left-leg", "right-leg", "left-arm", "right-arm", "bag", "scarf"),
    "pascal": ("background", "head", "torso", "upper-arms", "lower-arms", "upper-legs", "lower-legs"),
}
CLASS_PART = {  # every class name of LABEL_SETS -> the part it goes to (module doc)
    "background": BACKGROUND,
    **dict.fromkeys(("face", "left-arm", "right-arm", "left-leg", "right-leg", "torso-skin", "torso", "upper-arms",
                     "lower-arms", "upper-legs", "lower-legs"), SKIN),
    **dict.fromkeys(("upper-clothes", "coat", "dress", "skirt", "pants", "jumpsuits"), GARMENT),
    **dict.fromkeys(("hat", "hair", "glove", "sunglasses", "socks", "scarf", "left-shoe", "right-shoe", "belt", "bag",
                     "head"), OTHER),
}
ADULT_HEIGHT_M = 1.7  # the weak-perspective camera's guess of the person's height
WEAK_DISTANCE_M = 10.0  # the weak-perspective camera's distance: perspective under 2% over a body's depth


@dataclass
class ParsingInput:
    """A parsed image in its camera: what each pixel shows, and how it was read."""
    parts: np.ndarray  # (H, W) uint8 BACKGROUND / SKIN / GARMENT / OTHER
    intrinsics: tuple[float, float, float, float]  # fx, fy, cx, cy pixels (OpenCV pinhole)
    distance_guess: float | None  # metres: where a weak-perspective camera puts the person; None when given
    report: dict = field(default_factory=dict)

    def silhouette(self, part: int | None = None) -> np.ndarray:
        """(H, W) bool: the person (part None) or one part's pixels."""
        return self.parts != BACKGROUND if part is None else self.parts == part


def _label_table(labels, path: Path) -> tuple[np.ndarray, str]:
    """(256,) uint8 part of each label index (255 = not in the set), and the set's name."""
    table = np.full(256, 255, np.uint8)
    if isinstance(labels, str) and labels in LABEL_SETS:
        for index, name in enumerate(LABEL_SETS[labels]):
            table[index] = CLASS_PART[name]
        return table, labels
    if labels == "mask":
        table[:] = OTHER
        table[0] = BACKGROUND
        return table, "mask"
    where = Path(labels)
    if where.suffix.lower() != ".toml":
        raise FitInputError(f"{path}: --labels {labels!r}; pass one of {', '.join([*LABEL_SETS, 'mask'])} or a .toml "
                            "file mapping label indices to background / skin / garment / other")
    try:
        mapping = tomllib.loads(where.read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise FitInputError(f"{where}: cannot read the label mapping: {e}") from None
    for key, part in mapping.items():
        if not key.isdigit() or not 0 <= int(key) <= 255 or part not in PART_NAMES:
            raise FitInputError(f"{where}: entry {key} = {part!r}; each entry maps a label index 0-255 to one of "
                                f"{', '.join(PART_NAMES)}")
        table[int(key)] = PART_NAMES[part]
    return table, str(where)


def _read_labels(path: Path) -> np.ndarray:
    """(H, W) uint8 label indices of a single-channel parsing image."""
    from PIL import Image

    try:
        image = Image.open(path)
        image.load()
    except (OSError, ValueError) as e:
        raise FitInputError(f"{path}: cannot read the parsing map: {e}; pass a PNG of label indices") from None
    if image.mode in ("RGB", "RGBA"):
        raise FitInputError(f"{path}: an {image.mode} picture; a parsing map is one label index per pixel (a palette "
                            "or greyscale PNG, as the parser writes it), not its coloured rendering")
    if image.mode not in ("P", "L", "I", "I;16", "1"):
        raise FitInputError(f"{path}: image mode {image.mode}; pass a palette or greyscale PNG of label indices")
    a = np.asarray(image)
    if a.dtype != np.uint8:
        if a.min() < 0 or a.max() > 255:
            raise FitInputError(f"{path}: label values {int(a.min())}..{int(a.max())}; label indices are 0-255")
        a = a.astype(np.uint8)
    return a


def load_parsing(path: Path | str, *, labels: str = "lip", intrinsics=None) -> ParsingInput:
    """A parsing map (module doc) read into parts, with its camera (given, or weak perspective)."""
    path = Path(path)
    raw = _read_labels(path)
    table, set_name = _label_table(labels, path)
    unknown = np.unique(raw[table[raw] == 255])
    if len(unknown):
        size = len(LABEL_SETS.get(set_name, ())) or "the mapped"
        raise FitInputError(f"{path}: label values {unknown.tolist()[:8]} are not in the {set_name} set ({size} "
                            "classes); pass the parser's --labels set, or a .toml mapping of every value")
    parts = table[raw]
    h, w = parts.shape
    person = parts != BACKGROUND
    if person.sum() < 50:
        raise FitInputError(f"{path}: {int(person.sum())} person pixels of {h * w} with --labels {set_name}; check "
                            "the label set (background must be label 0 unless mapped)")
    rows = np.nonzero(person.any(1))[0]
    height_px = float(rows[-1] - rows[0] + 1)
    report = {"file": str(path), "labels": set_name, "image_size": [w, h],
              "pixels": {name: int((parts == k).sum()) for name, k in PART_NAMES.items()},
              "person_height_px": height_px}
    if rows[0] == 0 or rows[-1] == h - 1:
        report["warning"] = "the person touches the image's top or bottom edge: part of them may be out of view"
    if intrinsics is None:
        focal = height_px / ADULT_HEIGHT_M * WEAK_DISTANCE_M
        intr, distance = (focal, focal, (w - 1) / 2.0, (h - 1) / 2.0), WEAK_DISTANCE_M
        report["camera"] = {"kind": "weak perspective", "focal_px": round(focal, 2),
                            "decided_by": f"the silhouette's {height_px:.0f} px as an adult's {ADULT_HEIGHT_M} m, "
                                          f"seen from {WEAK_DISTANCE_M} m (pass --intrinsics for a real camera)"}
    else:
        from model.fit.depth import check_intrinsics

        intr, distance = check_intrinsics(path, intrinsics, w, h), None
        report["camera"] = {"kind": "pinhole", "intrinsics": list(intr), "decided_by": "given"}
    return ParsingInput(parts=parts, intrinsics=intr, distance_guess=distance, report=report)


def render_parts(body: tuple[np.ndarray, np.ndarray], garment: tuple[np.ndarray, np.ndarray], camera) -> np.ndarray:
    """(H, W) uint8 parts (BACKGROUND / SKIN / GARMENT) of a clothed body seen by a camera
    (`model.fit.inputs.Camera`): the body (V, 3), (F, 3) and garment meshes, ours, rasterised
    together, each pixel the part of the nearest face. The parsing map a perfect parser would
    give of a record, for evaluating image fits against their own ground truth."""
    from model.fit.camera import render_faces

    bv, bf = np.asarray(body[0], np.float64), np.asarray(body[1], np.int64)
    gv, gf = np.asarray(garment[0], np.float64), np.asarray(garment[1], np.int64)
    face = render_faces(np.concatenate([bv, gv]), np.concatenate([bf, gf + len(bv)]), camera)
    parts = np.full(face.shape, BACKGROUND, np.uint8)
    parts[(face >= 0) & (face < len(bf))] = SKIN
    parts[face >= len(bf)] = GARMENT
    return parts


def parts_as_labels(parts: np.ndarray, labels: str = "lip", garment_class: str = "upper-clothes",
                    skin_class: str | None = None) -> np.ndarray:
    """(H, W) uint8 label indices of `labels`' set for parts (H, W) (BACKGROUND / SKIN / GARMENT):
    what that parser would write, every garment pixel `garment_class` and every skin pixel
    `skin_class` (default: the set's first skin class). OTHER pixels are refused (their class is
    not known)."""
    names = LABEL_SETS[labels]
    skin_class = skin_class or next(n for n in names if CLASS_PART[n] == SKIN)
    for name, part in ((garment_class, GARMENT), (skin_class, SKIN)):
        if name not in names or CLASS_PART[name] != part:
            raise ValueError(f"parts_as_labels: {name!r} is not a {('garment', 'skin')[part == SKIN]} class of {labels}")
    if (parts == OTHER).any():
        raise ValueError("parts_as_labels: OTHER pixels have no single class")
    table = np.zeros(4, np.uint8)
    table[SKIN], table[GARMENT] = names.index(skin_class), names.index(garment_class)
    return table[parts]
