"""Place triangulated panels around a body: rigid placement from landmarks, then a wrap of the
flat panel around its body part at a clearance, then a push-out of any vertex still too close.

Wraps (see model.Wrap), in the part frame (axis d from frames.py, n the panel's outward
normal made perpendicular to d, t = d x n the panel's across direction):
- revolve: a point at axial position s and across coordinate w (both from the rigid placement)
  goes to radius R(s) at angle w / R(s) about the axis: rows keep their length, so the panel's
  rest shape is kept across. R(s) per 2 cm row = the farthest relevant body point in the
  panel's angular sector plus the clearance, at least the radius that keeps the panel within
  `max_angle`.
- trouser (a revolve wrap with `crotch` set, leg frames): around the pelvis above the crotch
  band, around the panel's own leg below it, blended in between (_trouser_leg).
- cone: an annular-sector panel (flared skirt) rolls onto an elliptical cone about the axis at
  rest size: every ring keeps its rest length (sin alpha = total_angle / 2 pi), shaped like the
  body's waist section, and each generator keeps its rest length from the waist; a ring grows
  only where the body would come closer than `waist_clearance`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import curves
from .frames import frame_axes, panel_transform
from .model import Panel

ARM_GROUPS = {"arm_l", "arm_r"}
RELEVANT = {"torso": {"torso", "head", "leg_l", "leg_r"}, "leg_l": {"torso", "leg_l"},
            "leg_r": {"torso", "leg_r"}, "arm_l": {"arm_l"}, "arm_r": {"arm_r"}}
MIDLINE_GAP = 0.003  # m: how close a trouser leg may start to the body's midline (the other leg's half)
LEG_SMOOTH_ROWS = 4  # a trouser leg hangs over the knee and calf: body profile enveloped over +-4 rows
# (measured on a wide trouser leg: the start's 90th-percentile shear strain 0.34 -> 0.29)
SIN_MAX = 0.85  # steepest cone flank: a full circle skirt becomes a cone of ~58 deg, not a flat disc


@dataclass(frozen=True, kw_only=True)
class PlacementConfig:
    """Settings of the panel wrap."""

    clearance: float = 0.02
    """Gap (m) kept between wrapped panels and the relevant body part."""
    row_height: float = 0.02
    """Height (m) of the rows in which the revolve radius is chosen."""
    min_radius: float = 0.03
    """Smallest wrap radius (m)."""
    waist_clearance: float = 0.007
    """Gap (m) a cone-wrapped (flared) panel keeps from the body: its waistline is drafted to fit
    the waist, so it is placed at rest size where simulated cloth rests (pipeline.patterns.programs.
    common.CLOTH_OFFSET), not `clearance` away (which would start it stretched)."""


def body_groups(body_v: np.ndarray, lm) -> np.ndarray:
    """Body part of each body vertex (torso, head, arm_l, arm_r, leg_l, leg_r) by its nearest
    skeleton segment, distances scaled by each segment's typical radius: (V,) str."""
    up = lm["neck_base"] - lm["pelvis"]
    segs = [("torso", lm["pelvis"] - 0.15 * up, lm["neck_base"]), ("head", lm["neck_base"], lm["neck_base"] + 0.8 * up)]
    for s in ("l", "r"):
        hand = lm[f"wrist_{s}"] + 0.35 * (lm[f"wrist_{s}"] - lm[f"elbow_{s}"])
        foot = lm[f"ankle_{s}"] + np.array([0.0, -0.15, -0.04])
        segs += [(f"arm_{s}", lm[f"shoulder_{s}"], lm[f"elbow_{s}"]), (f"arm_{s}", lm[f"elbow_{s}"], lm[f"wrist_{s}"]),
                 (f"arm_{s}", lm[f"wrist_{s}"], hand), (f"leg_{s}", lm[f"hip_{s}"], lm[f"knee_{s}"]),
                 (f"leg_{s}", lm[f"knee_{s}"], lm[f"ankle_{s}"]), (f"leg_{s}", lm[f"ankle_{s}"], foot)]
    a = np.array([p for _, p, _ in segs])
    ab = np.array([q for _, _, q in segs]) - a
    t = np.clip(np.einsum("vsk,sk->vs", body_v[:, None] - a[None], ab) / (ab ** 2).sum(1), 0, 1)
    dist = np.linalg.norm(body_v[:, None] - (a[None] + t[..., None] * ab[None]), axis=2)
    near = dist.argmin(1)
    radius = np.array([np.percentile(dist[near == k, k], 75) if (near == k).sum() > 10 else 0.05
                       for k in range(len(segs))])
    near = (dist / np.maximum(radius, 0.02)).argmin(1)  # a wide torso should not lose its sides to the arms
    return np.array([segs[k][0] for k in near])


def _part_frame(panel: Panel, lm, P: np.ndarray):
    """Axis root, axis d, outward n (perpendicular to d) and across t of the panel's wrap."""
    root, F = frame_axes(panel.placement.frame, lm)
    d = F[:, 2]
    Q, _ = panel_transform(panel.placement, lm)
    n = Q[:, 2] - (Q[:, 2] @ d) * d
    if np.linalg.norm(n) < 1e-6:  # panel lies across the axis: face it along the mean offset
        off = P.mean(0) - root
        n = off - (off @ d) * d
    n = n / np.linalg.norm(n)
    return root, d, n, np.cross(d, n)


def _envelope(x: np.ndarray, k: int) -> np.ndarray:
    """A smooth upper envelope of a row profile x (rows,): the max over +-k rows, then its mean
    over +-k rows (edge-padded), so a panel hangs over bumps instead of following them."""
    if k <= 0:
        return x
    pad = np.pad(x, k, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * k + 1)
    upper = np.pad(win.max(1), k, mode="edge")
    return np.lib.stride_tricks.sliding_window_view(upper, 2 * k + 1).mean(1)


def _row_ellipses(s, w, sb, xb, yb, h, max_angle, clearance, min_radius, smooth: int = 0):
    """Per row of height h: ellipse centre (cx, cy) and semi-axes (A along n, B along t) around
    the body points of the row plus the clearance, enlarged so the panel's row fits within the
    max_angle share of the perimeter. `smooth` > 0 replaces the body's profile by its smooth
    upper envelope over +-smooth rows (_envelope) before that. Returns the row centres and
    (rows, 4) parameters."""
    edges = np.arange(s.min() - h, s.max() + 2 * h, h)
    centres = 0.5 * (edges[:-1] + edges[1:])
    k = np.clip(np.digitize(s, edges) - 1, 0, len(centres) - 1)
    reach = np.zeros(len(centres))
    np.maximum.at(reach, k, np.abs(w))
    rows = np.flatnonzero(reach > 0)
    reach = np.interp(np.arange(len(centres)), rows, reach[rows])
    prm = np.zeros((len(centres), 4))
    near = np.abs(sb[None, :] - centres[:, None]) <= 1.5 * h          # (rows, body points)
    for r in range(len(centres)):
        x, y = xb[near[r]], yb[near[r]]
        if len(x) < 3:
            prm[r] = (0.0, 0.0, min_radius, min_radius)
            continue
        cx, cy = 0.5 * (x.max() + x.min()), 0.5 * (y.max() + y.min())
        A, B = max(0.5 * (x.max() - x.min()), 0.01), max(0.5 * (y.max() - y.min()), 0.01)
        grow = np.sqrt((((x - cx) / A) ** 2 + ((y - cy) / B) ** 2).max())  # contain every point
        prm[r] = (cx, cy, A * grow, B * grow)
    has = np.array([near[r].sum() >= 3 for r in range(len(centres))])
    if has.any():  # rows beyond the body part take the nearest row that has one
        idx = np.flatnonzero(has)
        prm[~has] = prm[idx[np.abs(np.flatnonzero(~has)[:, None] - idx[None]).argmin(1)]]
    if smooth > 0:  # extents per side (n+, n-, t+, t-) enveloped separately, so the centre stays put
        ext = np.stack([prm[:, 0] + prm[:, 2], prm[:, 2] - prm[:, 0], prm[:, 1] + prm[:, 3], prm[:, 3] - prm[:, 1]], 1)
        ext = np.stack([_envelope(e, smooth) for e in ext.T], 1)
        prm = np.stack([0.5 * (ext[:, 0] - ext[:, 1]), 0.5 * (ext[:, 2] - ext[:, 3]),
                        0.5 * (ext[:, 0] + ext[:, 1]), 0.5 * (ext[:, 2] + ext[:, 3])], 1)
    prm[:, 2:] = np.maximum(prm[:, 2:] + clearance, min_radius)
    A, B = prm[:, 2], prm[:, 3]
    perimeter = np.pi * (3 * (A + B) - np.sqrt((3 * A + B) * (A + 3 * B)))   # Ramanujan
    scale = np.maximum(1.0, 2 * reach / (max_angle / (2 * np.pi) * perimeter))
    prm[:, 2:] *= scale[:, None]
    ab = np.concatenate([prm[:1, 2:], prm[:, 2:], prm[-1:, 2:]])  # edge-padded, not wrapped around
    prm[:, 2:] = np.maximum.reduce([ab[:-2], ab[1:-1], ab[2:]])
    return centres, prm


def _ellipse_arc_table(A, B, samples: int = 129):
    """psi grid (samples,) on [0, pi] and arc length from psi = 0 on each ellipse (N, samples)."""
    psi = np.linspace(0.0, np.pi, samples)
    speed = np.sqrt((A[:, None] * np.sin(psi)) ** 2 + (B[:, None] * np.cos(psi)) ** 2)
    steps = 0.5 * (speed[:, 1:] + speed[:, :-1]) * (psi[1] - psi[0])
    return psi, np.concatenate([np.zeros((len(A), 1)), np.cumsum(steps, 1)], 1)


def _ellipse_at_arclength(A, B, w, psi0=None, samples: int = 129):
    """Angle psi (N,) on ellipses (A cos psi, B sin psi) at signed arc length w from psi0
    (default 0)."""
    psi, L = _ellipse_arc_table(A, B, samples)
    r = np.arange(len(A))
    if psi0 is not None:  # arc length of psi0, added to w
        j0 = np.clip(np.searchsorted(psi, np.abs(psi0)), 1, samples - 1)
        f0 = (np.abs(psi0) - psi[j0 - 1]) / (psi[j0] - psi[j0 - 1])
        w = w + np.sign(psi0) * (L[r, j0 - 1] + f0 * (L[r, j0] - L[r, j0 - 1]))
    target = np.minimum(np.abs(w), L[:, -1])
    j = np.clip((L < target[:, None]).sum(1), 1, samples - 1)
    f = (target - L[r, j - 1]) / np.maximum(L[r, j] - L[r, j - 1], 1e-300)
    return np.sign(w) * (psi[j - 1] + f * (psi[j] - psi[j - 1]))


def _revolve(P, body, frame, wrap, cfg: PlacementConfig, w_from=None, y_anchor: float = 0.0,
             max_angle: float | None = None, smooth: int = 0):
    """Rows of the panel on ellipses about the part axis. The panel's across coordinate w, minus
    `w_from` (per vertex, default 0: the rigid placement's axis), is arc length from where the
    ellipse crosses the line y = y_anchor (part frame t coordinate) on the panel's side (beyond
    the ellipse: its extreme there). max_angle overrides the wrap's; `smooth`: see _row_ellipses."""
    root, d, n, t = frame
    rel = P - root
    s, w = rel @ d, rel @ t
    if w_from is not None:
        w = w - w_from
    B_rel = body - root
    clearance = cfg.clearance if wrap.clearance is None else wrap.clearance
    centres, prm = _row_ellipses(s, w, B_rel @ d, B_rel @ n, B_rel @ t, cfg.row_height,
                                 wrap.max_angle if max_angle is None else max_angle, clearance, cfg.min_radius,
                                 smooth)
    cx, cy, A, B = (np.interp(s, centres, prm[:, i]) for i in range(4))
    psi0 = np.arcsin(np.clip((y_anchor - cy) / B, -1.0, 1.0))  # the ellipse crossing y = y_anchor (front side)
    psi = _ellipse_at_arclength(A, B, w, psi0)
    x, y = cx + A * np.cos(psi), cy + B * np.sin(psi)
    return root + s[:, None] * d + x[:, None] * n + y[:, None] * t


def _outline_span(panel: Panel, Q, T, root, d, t, s):
    """Per query height s (N,): the smallest and largest across coordinate w (N,) of the panel's
    outline at that height (rigid placement), so a row's extent is exact at any mesh density."""
    out, _ = curves.panel_outline(panel)
    O = T + np.c_[out, np.zeros(len(out))] @ Q.T - root
    so, wo = O @ d, O @ t
    s0, s1, w0, w1 = so, np.roll(so, -1), wo, np.roll(wo, -1)
    f = (s[:, None] - s0[None]) / np.where(np.abs(s1 - s0) < 1e-12, np.nan, s1 - s0)[None]
    cross = (f >= 0) & (f <= 1)
    w = np.where(cross, w0[None] + f * (w1 - w0)[None], np.nan)
    near = np.abs(so[None] - s[:, None]) < 1e-9        # outline points at exactly that height
    w = np.concatenate([w, np.where(near, wo[None], np.nan)], 1)
    return np.nanmin(w, 1), np.nanmax(w, 1)


def _trouser_leg(P, body_lower, frame, wrap, cfg: PlacementConfig, lm, panel):
    """A trouser panel (wrap.crotch set): below the crotch each row wraps its leg from the leg's
    innermost point, at rest size (front and back panels meet at the inseam and the outer side);
    above the crotch band's top it wraps the whole pelvis with its inner edge on the body's
    midline, so the four panels close around the hips at rest size and the crotch seams start
    together; in between the two placements blend smoothly (the crotch extension turns under)."""
    root, d, n, t = frame
    rel = P - root
    s, w = rel @ d, rel @ t
    Q, T = panel_transform(panel.placement, lm)
    s_top, s_crotch = ((T + Q @ np.array([0.0, v, 0.0]) - root) @ d for v in wrap.crotch)
    lo, hi = _outline_span(panel, Q, T, root, d, t, s)
    y_mid = float((lm["pelvis"] - root) @ t)               # the body's midline, across the part
    inner = np.where(y_mid > 0, hi, lo)                    # the panel's edge on the midline side
    # rows at rest size: measured from its inner edge, a leg row may span half its ring (front and
    # back close the leg), a pelvis row a quarter (four panels close the hips): max_angle 2 pi, pi
    # below the crotch the inner (crotch, inseam) edge starts at the leg's innermost point, so the
    # front and back panels meet there and, at rest size, at the leg's outer side; above it the
    # leg's section is the body's half on the leg's side of the midline (the buttock included)
    y_b = (body_lower - root) @ t
    s_ankle = float((lm["ankle_l" if panel.placement.frame == "leg_l" else "ankle_r"] - root) @ d)
    # the foot is left out: a hem at the ankle hangs over it (the push-out lifts it off the
    # instep) instead of opening its seams around the whole foot
    half = body_lower[((y_b - y_mid) * np.sign(y_mid) < 0) & ((body_lower - root) @ d >= s_ankle)]
    leg = _revolve(P, half, frame, wrap, cfg, w_from=inner, y_anchor=np.sign(y_mid) * 1e3, max_angle=2 * np.pi,
                   smooth=LEG_SMOOTH_ROWS)
    # where the thighs touch, the ellipse reaches past the midline: keep each leg on its own side
    # (the two legs would start interpenetrating), MIDLINE_GAP from the plane
    y_leg = (leg - root) @ t
    past = (y_leg - (y_mid - np.sign(y_mid) * MIDLINE_GAP)) * np.sign(y_mid)
    leg -= np.maximum(past, 0.0)[:, None] * np.sign(y_mid) * t
    pelvis = _revolve(P, body_lower, frame, wrap, cfg, w_from=inner, y_anchor=y_mid, max_angle=np.pi)
    x = np.clip((s - s_crotch) / max(s_top - s_crotch, 1e-6), 0.0, 1.0)
    lam = (x * x * (3 - 2 * x))[:, None]                   # smoothstep: 0 at the crotch, 1 at the band top
    return lam * pelvis + (1 - lam) * leg


def _ring_shape(body_nt: np.ndarray, clearance: float) -> tuple[float, float, float]:
    """(cx, cy, aspect B/A): centre (in the part frame's n, t) and aspect ratio of the ellipse that
    best encloses body points (K, 2) at the waist, each grown by `clearance`."""
    x, y = body_nt[:, 0], body_nt[:, 1]
    cx, cy = 0.5 * (x.max() + x.min()), 0.5 * (y.max() + y.min())
    A = 0.5 * (x.max() - x.min()) + clearance
    B = 0.5 * (y.max() - y.min()) + clearance
    return cx, cy, B / max(A, 1e-6)


def _ring_scale(s, A, B, cx, cy, body_snt, clearance) -> np.ndarray:
    """(N,) factor >= 1 per vertex: how much its ring (axial s, ellipse semi-axes A, B about
    (cx, cy)) must grow so the body points (K, 3) (s, n, t) at that height lie at least
    `clearance` inside it; 1 where the ring already clears the body (the usual case)."""
    order = np.argsort(s)
    ss, aa, bb = s[order], A[order], B[order]
    sb, xb, yb = body_snt[:, 0], body_snt[:, 1] - cx, body_snt[:, 2] - cy
    inside = (sb >= ss[0]) & (sb <= ss[-1])
    if not inside.any():
        return np.ones(len(s))
    a_b, b_b = np.interp(sb[inside], ss, aa), np.interp(sb[inside], ss, bb)
    # a point (x, y) is `clearance` inside the ellipse scaled by k when it is inside the ellipse
    # (k A - clearance, k B - clearance): solve for k with the point on that ellipse (per point)
    r = np.hypot(xb[inside] / a_b, yb[inside] / b_b)
    need = r + clearance / np.minimum(a_b, b_b)
    rows = np.linspace(ss[0], ss[-1], 40)
    k = np.ones(len(rows))
    bin_of = np.clip(np.searchsorted(rows, sb[inside]), 0, len(rows) - 1)
    np.maximum.at(k, bin_of, need)
    pad = np.r_[k[0], k, k[-1]]  # edge-padded: the waist row's growth must not wrap onto the hem
    k = np.maximum.reduce([pad[:-2], pad[1:-1], pad[2:]])  # no ring squeezes between bins
    return np.interp(s, rows, k)


def _cone(uv, P, body, frame, wrap, cfg: PlacementConfig, lm, panel):
    """An annular-sector panel on an elliptical cone at rest size: the ring of pattern radius rho
    keeps its rest length (2 pi rho sin a for a cone of half-angle a, isometric while the sectors
    close to at most a full circle), shaped as an ellipse of the body's aspect at the waist, and
    grows only where the body would otherwise be closer than the clearance (so a waistline drafted
    to fit the waist rests on it instead of starting stretched)."""
    root, d, n, t = frame
    rel2 = uv - np.asarray(wrap.apex)
    rho = np.linalg.norm(rel2, axis=1)
    phi = np.arctan2(rel2[:, 0], -rel2[:, 1])       # from straight down, towards +u
    sin_a = min(wrap.total_angle / (2 * np.pi), SIN_MAX)
    cos_a = np.sqrt(1 - sin_a ** 2)
    c = min(1 / sin_a, 2 * np.pi / wrap.total_angle)
    Q, T = panel_transform(panel.placement, lm)
    s_apex_rigid = (T + Q @ np.array([*wrap.apex, 0.0]) - root) @ d
    rho_w = rho.min()
    s_apex = s_apex_rigid - rho_w + rho_w * cos_a   # the waist stays at its rigid height
    s = s_apex - rho * cos_a
    rel_b = body - root
    body_snt = np.stack([rel_b @ d, rel_b @ n, rel_b @ t], 1)
    s_w = s_apex - rho_w * cos_a
    waist = np.abs(body_snt[:, 0] - s_w) <= cfg.row_height
    if waist.sum() >= 3:
        cx, cy, q = _ring_shape(body_snt[waist, 1:], cfg.waist_clearance)
    else:
        cx, cy, q = 0.0, 0.0, 1.0
    r_c = rho * sin_a                                # radius of the isometric circular ring
    unit = np.pi * (3 * (1 + q) - np.sqrt((3 + q) * (1 + 3 * q)))  # Ramanujan: perimeter of (1, q)
    A = 2 * np.pi * r_c / unit
    B = q * A
    k = _ring_scale(s, A, B, cx, cy, body_snt, cfg.waist_clearance)
    A, B = A * k, B * k
    # angle about the axis -> signed arc length on the ring, measured from the panel's centre (n)
    psi = _ellipse_at_arclength(A, B, c * phi * r_c * k)
    x, y = cx + A * np.cos(psi), cy + B * np.sin(psi)
    # Each generator keeps its rest length (rho - rho_w) from the waist: where the ellipse lies
    # farther out than the circular cone it flares more, so it drops less (and the reverse), which
    # keeps the panel from starting compressed at the front and back (cloth buckles at once there).
    flare = sin_a * np.hypot(A * np.cos(psi), B * np.sin(psi)) / np.maximum(r_c, 1e-9)
    s = s_w - (rho - rho_w) * np.sqrt(np.clip(1.0 - flare ** 2, 0.0, 1.0))
    return root + s[:, None] * d + x[:, None] * n + y[:, None] * t


def place_panel(panel: Panel, uv: np.ndarray, lm, body_v: np.ndarray, groups: np.ndarray,
                cfg: PlacementConfig = PlacementConfig()) -> np.ndarray:
    """3-D positions (N, 3) of a panel's mesh vertices with 2-D rest coordinates uv (N, 2).

    lm: completed landmarks; body_v (V, 3) body vertices and their part `groups` (V,)."""
    Q, T = panel_transform(panel.placement, lm)
    P = T + np.c_[uv, np.zeros(len(uv))] @ Q.T
    wrap = panel.placement.wrap
    if wrap is None or panel.placement.frame == "body":
        return P
    frame = _part_frame(panel, lm, P)
    body = body_v[np.isin(groups, list(RELEVANT[panel.placement.frame]))]
    if wrap.crotch is not None:
        if panel.placement.frame not in ("leg_l", "leg_r"):
            raise ValueError(f"panel {panel.name!r}: a crotch wrap needs a leg frame, not {panel.placement.frame!r}")
        return _trouser_leg(P, body_v[np.isin(groups, ["torso", "leg_l", "leg_r"])], frame, wrap, cfg, lm, panel)
    if wrap.kind == "cone":
        return _cone(uv, P, body, frame, wrap, cfg, lm, panel)
    return _revolve(P, body, frame, wrap, cfg)
