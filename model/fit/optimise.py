"""Fitting a trained four-space model to input points (a scan, or a depth map's points), coarse to
fine, with the networks frozen:

    result = fit_points(model, body, fit_input.points, FitConfig())

Unknowns: a global yaw, translation and scale; the pose theta (20, 3) rad; the shape beta_s
(sigmoid-parametrised, so it stays in [0, 1]); the identity code z_i; the clothing code z_c.
Stages (step budgets, never seconds):
1. `rigid`: yaw, translation and scale only (body at the mean shape), from each of
   `yaw_candidates` (the input as read and turned round) and each of `start_poses`; after
   `start_steps` only each yaw's best start goes on, and it goes through the first
   `candidate_steps` of the body stage, the best one kept;
2. `body`: + pose and shape (in a clothed fit without the pose-dependent displacement, whose
   skinning weights then stay fixed: the clothed stage adds it);
3. `clothed`: + both codes (skipped with `clothing=False`: the body-only baseline), the clothing
   code starting from the trained design that best explains the placed scan (`design_start`).
Each step deforms samples of the current canonical surfaces (re-extracted every
`reextract_every` steps; between extractions the body samples follow the identity code along the
SDF normal, x - f_i(x) n) to the posed world, then minimises
- chamfer both ways between the scan points and the visible samples (garment samples and the body
  samples the garment does not cover; every body sample in the body-only fit);
- in `clothed`, the unified field at the canonicalised scan points (each scan point carried back
  through the inverse of its nearest sample's skinning transform): min(|f_i|, f_c) -> 0, the
  term that moves the codes;
- priors: ||z - z_mean||^2 on the codes and ||theta||^2 on the pose;
- for a depth map (`depth=DepthTerms`): the visible samples are further only those the camera
  sees (facing it, not occluded), and every sample pays the free-space term (outside the
  silhouette, or in front of the observed depth).
- for a parsed image (`image=ImageTerms`, no points): the depth terms of its camera (visibility,
  free space outside the person), and in place of the chamfer the 2D chamfer of the seen samples
  against the silhouettes (`model.fit.image_terms`): the person's in the rigid and body stages,
  the skin's and the garment's apart in `clothed`; no unified-field term (no points to carry
  back); the clothing code starts from the design whose rendered garment best overlaps the
  parsed one (`model.fit.image.starting_design`) and stays there, and the clothed stage moves only
  the identity code and the shape (`_Unknowns.groups`); the distance to the camera and the global
  scale stay as placed (an image cannot tell them apart from the body's size).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from model.body.poses import NAMED_POSES_DEG, named_pose
from model.extract.grid import GridConfig
from model.fit.depth_terms import DepthTerms
from model.fit.image_terms import GARMENT_LABEL, SKIN_LABEL, ImageTerms
from model.fit.progress import ProgressFn
from model.fit.result import FitResult, fit_meshes  # noqa: F401 (fit_meshes: re-exported, the fit's API)
from model.fit.result import nearest as _nearest
from model.generate import compose
from model.nets.model import FourSpaceModel

STAGES = ("rigid", "body", "clothed")
DEFAULT_STEPS = {"rigid": 100, "body": 150, "clothed": 120}


@dataclass(frozen=True, kw_only=True)
class FitConfig:
    """Settings of ``fit_points``."""

    steps: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_STEPS))
    """Optimiser steps per stage."""
    lr: dict[str, float] = field(default_factory=lambda: {"rigid": 1e-2, "body": 1e-2, "clothed": 5e-3})
    """Adam learning rate per stage (one rate for every unknown of the stage)."""
    clothing: bool = True
    """False: fit the body alone (the baseline of benchmarks/fit.py)."""
    scan_points: int = 3000
    """Scan points drawn per step."""
    surface_points: int = 3000
    """Canonical surface samples (body and garment together) per extraction. With the steps and
    `field_points` at their defaults, 3,000 and 3,000 against 4,000, 4,000, 200-step stages
    and the field at every scan point took a 108k-face scan's clothed fit from 72.7 to 44.6 s
    (one thread) at the same chamfer (1.035 and 1.037 cm)."""
    image_surface_points: int = 6000
    """`surface_points` of an image fit (`fit_input` uses it): the silhouettes are matched by the
    seen samples alone, about a third of them. On rendered records 6,000 against 3,000 took the
    skin's IoU from 0.79-0.82 to 0.83-0.84 and the 3D chamfer from 4.0-5.4 to 3.4-3.6 cm; a fit
    takes about twice as long."""
    reextract_every: int = 40
    """Steps between re-extractions of the canonical surfaces in the `clothed` stage (the chamfer
    drops at each: 120 steps with 40 between fitted three real scans as well as 150 with 50)."""
    resolution: int = 64
    """Extraction grid of the canonical surfaces while fitting."""
    covered_distance: float = 0.02
    """Body samples closer than this (m) to the canonical garment count as covered (invisible)."""
    field_weight: float = 1.0
    """Weight of the unified-field term at the canonicalised scan points."""
    field_points: int = 500
    """Of a step's scan points, how many the unified-field term is evaluated at (the first ones
    of the step's random draw). 500 against 1,000: 1 s less of a 30 s fit, the chamfer of three
    real scans within 0.03 cm."""
    code_prior_weight: float = 1e-2
    """Weight of ||z - z_mean||^2 (both codes)."""
    pose_prior_weight: float = 1e-3
    """Weight of ||theta||^2."""
    free_space_weight: float = 1.0
    """Depth inputs: weight of the free-space term (`model.fit.depth_terms`)."""
    yaw_candidates: tuple[float, ...] = (0.0, float(np.pi))
    """Starting yaws (rad) of the rigid stage (the input as read, and turned round); each goes on
    through `candidate_steps` of the body stage and the best one continues."""
    start_poses: tuple[str, ...] = ("a_pose", "t_pose", "arms_up")
    """Named poses (`model.body.poses`) the rigid stage starts from at each yaw; per yaw the
    start with the lowest rigid loss goes on to the body-stage probe. From the rest pose alone
    a person with raised arms was fitted turned round and twisted, the arms never raised."""
    start_steps: int = 25
    """Rigid steps every start gets before each yaw's best start is chosen (only it takes the rest
    of the rigid budget). The rigid losses settle by then: on four real scans the order of the
    starts at step 25 was the order at step 100, and the losers' 75 steps were a tenth of a fit."""
    candidate_steps: int = 20
    """Body-stage steps each yaw's best start gets before the choice between the yaws: the rigid
    stage compares bodies whose pose has not moved yet. (On the raised-arms frame that was
    fitted turned round, these steps alone did not fix it; the start poses did.) 20 against 40:
    the same yaw chosen on four real scans, 1.5 s less."""
    design_start: bool = True
    """Start the `clothed` stage from the trained design whose clothing field best explains the
    placed scan (`_starting_design`), not from the mean code: the chamfer moves a code only
    through the deformation fields and the extracted garment only at re-extractions, so a code
    that starts at the mean stays near it."""
    seed: int = 0
    """Seed of the per-step draws."""

    def __post_init__(self) -> None:
        unknown = set(self.steps) - set(STAGES)
        if unknown or any(v < 0 for v in self.steps.values()):
            raise ValueError(f"FitConfig.steps: stages are {STAGES}, steps >= 0 (got {self.steps})")
        if not self.start_poses or set(self.start_poses) - set(NAMED_POSES_DEG):
            raise ValueError(f"FitConfig.start_poses: names of {sorted(NAMED_POSES_DEG)} (got {self.start_poses})")


class _Unknowns(torch.nn.Module):
    def __init__(self, model: FourSpaceModel, translation: np.ndarray, image_plane: bool = False) -> None:
        super().__init__()
        dev = model.device
        self.z_mean_i = model.identity_codes.codes.detach().mean(0, keepdim=True)
        self.z_mean_c = model.garment_codes.codes.detach().mean(0, keepdim=True)
        self.yaw = torch.nn.Parameter(torch.zeros((), device=dev))
        self.translation = torch.nn.Parameter(torch.as_tensor(translation, dtype=torch.float32, device=dev))
        self.log_scale = torch.nn.Parameter(torch.zeros((), device=dev))
        self.theta = torch.nn.Parameter(torch.zeros(20, 3, device=dev))
        self.shape_logit = torch.nn.Parameter(torch.zeros(6, device=dev))
        self.z_i = torch.nn.Parameter(self.z_mean_i.clone())
        self.z_c = torch.nn.Parameter(self.z_mean_c.clone())
        self.image_plane = image_plane
        if image_plane:  # an image fit: no gradient to the distance along the view (our Y) or the scale
            keep = torch.tensor([1.0, 0.0, 1.0], device=dev)
            self.translation.register_hook(lambda g: g * keep)
            self.log_scale.register_hook(torch.zeros_like)

    def groups(self, stage: str) -> list[torch.nn.Parameter]:
        rigid = [self.yaw, self.translation, self.log_scale]
        body = rigid + [self.theta, self.shape_logit]
        if self.image_plane:
            # an image fit's clothed stage moves the identity and the shape only. It keeps the
            # design it starts from: its silhouettes reach z_c only through the deformation
            # fields, and 40 steps of that took a record's garment to a code whose extraction
            # doubled the loss. It keeps the pose and placement fitted to the body: with them
            # free, a fixed design was fitted to a skirt's outline by leaning the body along the
            # view (the torso 9 cm nearer the camera, the 3D chamfer 6.6 cm against the body-only
            # fit's 5.1); kept, 4.0 cm, and 3.1-4.6 cm on three other records.
            return {"rigid": rigid, "body": body, "clothed": [self.shape_logit, self.z_i]}[stage]
        return {"rigid": rigid, "body": body, "clothed": body + [self.z_i, self.z_c]}[stage]

    @property
    def beta_s(self) -> torch.Tensor:
        return torch.sigmoid(self.shape_logit)[None]

    def rotation(self) -> torch.Tensor:
        c, s = torch.cos(self.yaw), torch.sin(self.yaw)
        zero, one = torch.zeros_like(c), torch.ones_like(c)
        return torch.stack([torch.stack([c, -s, zero]), torch.stack([s, c, zero]), torch.stack([zero, zero, one])])


class _Surfaces:
    """Canonical surface samples of the current codes: points (K, 3), part (K,) (0 body, 1
    garment), the body samples' SDF normals, outward normals (K, 3) of every sample (the body's
    SDF gradient; the garment's face normal turned to agree with it), their typical spacing (m),
    and which body samples the garment covers."""

    def __init__(self, model: FourSpaceModel, cfg: FitConfig, rng: np.random.Generator) -> None:
        self.model, self.cfg, self.rng = model, cfg, rng
        self.grid = GridConfig(resolution=cfg.resolution)
        self._body: tuple[torch.Tensor, tuple] | None = None  # (z_i, its body mesh): the body stage keeps z_i
        self._weights: torch.Tensor | None = None  # skinning weights of `points`, per extraction

    def extract(self, z_i: torch.Tensor, z_c: torch.Tensor | None) -> None:
        from core.mesh import face_normals, sample_surface, surface_points

        if self._body is None or not torch.equal(self._body[0], z_i):
            self._body = (z_i.clone(), compose.body_mesh(self.model, z_i, self.grid))
        meshes = [self._body[1]]
        if z_c is not None:
            meshes.append(compose.garment_mesh(self.model, z_c, self.grid, z_i))
        areas = [max(_area(*m), 1e-9) for m in meshes]
        counts = np.maximum((self.cfg.surface_points * np.array(areas) / sum(areas)).astype(int), 1)
        pts, part, face_n = [], [], []
        for k, ((v, f), n) in enumerate(zip(meshes, counts)):
            if len(f) == 0:
                continue
            face, bary = sample_surface(v, f, int(n), self.rng)
            pts.append(surface_points(v, f, face, bary))
            face_n.append(face_normals(v, f)[0][face])
            part.append(np.full(len(pts[-1]), k))
        dev = self.model.device
        self._weights = None
        self.points = torch.as_tensor(np.concatenate(pts), dtype=torch.float32, device=dev)
        self.part = torch.as_tensor(np.concatenate(part), device=dev)
        self.spacing = float(np.sqrt(sum(areas) / max(len(self.points), 1)))
        with torch.enable_grad():
            x = self.points.clone().requires_grad_(True)
            (g,) = torch.autograd.grad(self.model.body_sdf(x[None], z_i)[0].sum(), x)
        outward = torch.nn.functional.normalize(g, dim=-1)
        body = self.points[self.part == 0]
        self.body_normals = outward[self.part == 0]
        # a UDF mesh has no inside: its face normals point either way; outward = away from the body
        fn = torch.as_tensor(np.concatenate(face_n), dtype=torch.float32, device=dev)
        flip = torch.where((fn * outward).sum(1) < 0, -1.0, 1.0)[:, None]
        self.normals = torch.where((self.part == 0)[:, None], outward, fn * flip)
        self.covered = torch.zeros(len(body), dtype=torch.bool, device=dev)
        if z_c is not None and bool((self.part == 1).any()):
            with torch.no_grad():
                self.covered = self.model.garment_udf(body[None], z_c, z_i)[0] < self.cfg.covered_distance

    def skinning_weights(self) -> torch.Tensor:
        """(1, K, 20) skinning weights of `points` (for the stages that do not move them),
        computed once per extraction."""
        if self._weights is None:
            with torch.no_grad():
                self._weights = self.model.skinning(self.points[None])
        return self._weights


def _area(v: np.ndarray, f: np.ndarray) -> float:
    if len(f) == 0:
        return 0.0
    t = np.asarray(v, np.float64)[f]
    return float(0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())


def fit_points(model: FourSpaceModel, body, points: np.ndarray, cfg: FitConfig = FitConfig(),
               depth: DepthTerms | None = None, progress: ProgressFn | None = None,
               image: ImageTerms | None = None) -> FitResult:
    """Fit the model to points (N, 3) m in our frame (roughly placed: `model.fit.inputs`).

    body: the body model (model.body.BodyModel) for the rest joints of a shape. depth: for a
    depth map's points, its camera terms (`DepthTerms.from_input`): only the samples the camera
    sees are matched to the points, and every sample pays the free-space term. image: a parsed
    image's terms (`ImageTerms.from_input`; points then empty): the silhouettes take the points'
    place (module doc). progress: called
    after every step with the stage, the step and the loss (`model.fit.progress.FitProgress`).
    Returns the parameters and the per-stage loss history; `fit_meshes` turns them into meshes.
    """
    model.eval()
    model.requires_grad_(False)
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    scan = torch.as_tensor(np.asarray(points), dtype=torch.float32, device=model.device).reshape(-1, 3)
    if image is not None:
        image = image.to(model.device)
        depth = image.camera
    if depth is not None:
        depth = depth.to(model.device)
    if (len(scan) == 0 and image is None) or not torch.isfinite(scan).all():
        raise ValueError("fit_points: the input points are empty or not finite")
    surfaces = _Surfaces(model, cfg, rng)
    # an image fit places and poses the body alone: the mean code's garment is no design, and in a
    # silhouette its pieces pulled a record's body 12 cm up (a scan's points hold it in place)
    mean_garment = cfg.clothing and image is None
    surfaces.extract(model.identity_codes.codes.detach().mean(0, keepdim=True),
                     model.garment_codes.codes.detach().mean(0, keepdim=True) if mean_garment else None)
    # 1. The rigid stage from each yaw candidate (facing and its reverse: a front/back flip of
    #    the input is the one mistake its reading can make that a local fit cannot undo) and
    #    start pose; each yaw's best start through the first body steps; the best one kept.
    tail = lambda losses: float(np.mean(losses[-10:])) if losses else 0.0  # noqa: E731
    starts: dict[float, tuple] = {}  # per yaw, its best start: (rigid loss, its report, unknowns, losses, optimiser)
    report = []
    first = min(cfg.start_steps, cfg.steps.get("rigid", 0))
    for yaw in cfg.yaw_candidates:
        for name in cfg.start_poses:
            unk = _Unknowns(model, np.zeros(3), image_plane=image is not None)
            with torch.no_grad():
                unk.yaw.fill_(yaw)
                unk.theta.copy_(torch.as_tensor(named_pose(name), dtype=torch.float32))
            opt = _optimiser(unk, "rigid", cfg)
            rigid = _run_stage(model, body, unk, surfaces, scan, cfg, "rigid", gen, depth, image, progress,
                               f"rigid (yaw {yaw:.2f}, {name})", steps=first, opt=opt)
            report.append({"yaw": yaw, "pose": name, "rigid_loss": tail(rigid)})
            if yaw not in starts or tail(rigid) < starts[yaw][0]:
                starts[yaw] = (tail(rigid), report[-1], unk, rigid, opt)
    for yaw, (_, entry, unk, rigid, opt) in list(starts.items()):  # the rest of the budget: each yaw's best
        rigid = rigid + _run_stage(model, body, unk, surfaces, scan, cfg, "rigid", gen, depth, image, progress,
                                   f"rigid (yaw {yaw:.2f}, {entry['pose']})", steps=cfg.steps.get("rigid", 0) - first,
                                   opt=opt)
        entry["rigid_loss"] = tail(rigid)
        starts[yaw] = (tail(rigid), entry, unk, rigid, opt)
    probe = min(cfg.candidate_steps, cfg.steps.get("body", 0)) if len(starts) > 1 else 0
    candidates = []
    for yaw, (_, entry, unk, rigid, _) in starts.items():
        posed = _run_stage(model, body, unk, surfaces, scan, cfg, "body", gen, depth, image, progress,
                           f"body (yaw {yaw:.2f}, {entry['pose']})", steps=probe)
        if posed:
            entry["probe_loss"] = tail(posed)
        candidates.append((tail(posed or rigid), yaw, entry["pose"], unk, rigid, posed))
    _, yaw, name, unk, rigid, posed = min(candidates, key=lambda c: c[0])
    placement = {"yaw": yaw, "pose": name, "starts": report}
    history: dict[str, list[float]] = {"rigid": rigid}
    clothing_start: dict = {}
    # 2. Pose and shape (the rest of the stage); 3. the codes.
    for stage in STAGES[1:]:
        if stage == "clothed" and not cfg.clothing:
            continue
        if stage == "clothed" and cfg.design_start and image is not None:
            from model.fit.image import starting_design

            clothing_start = starting_design(model, body, unk, image)
        elif stage == "clothed" and cfg.design_start:
            scan_pick = scan[torch.randint(len(scan), (min(cfg.scan_points, len(scan)),), generator=gen).to(scan.device)]
            best, scores = _starting_design(model, body, unk, surfaces, scan_pick)
            if best is not None:
                with torch.no_grad():
                    unk.z_c.copy_(model.garment_codes.codes.detach()[best:best + 1])
                names = model.garment_codes.names
                clothing_start = {"design": names[best], "unified_field_m": dict(zip(names, scores))}
        if stage == "body":  # the candidates' surfaces are the mean ones still
            history[stage] = posed + _run_stage(model, body, unk, surfaces, scan, cfg, stage, gen, depth, image,
                                                progress, stage, steps=cfg.steps.get(stage, 0) - len(posed))
            continue
        surfaces.extract(unk.z_i.detach(), unk.z_c.detach() if cfg.clothing else None)
        history[stage] = _run_stage(model, body, unk, surfaces, scan, cfg, stage, gen, depth, image, progress, stage)
    return FitResult(z_i=unk.z_i.detach().cpu(), z_c=unk.z_c.detach().cpu(),
                     beta_s=unk.beta_s.detach()[0].cpu().numpy().astype(np.float64),
                     theta=unk.theta.detach().cpu().numpy().astype(np.float64), yaw=float(unk.yaw.detach()),
                     translation=unk.translation.detach().cpu().numpy().astype(np.float64),
                     scale=float(unk.log_scale.detach().exp()), history=history, clothing_start=clothing_start,
                     placement_start=placement)


def _run_stage(model: FourSpaceModel, body, unk: _Unknowns, surfaces: _Surfaces, scan: torch.Tensor,
               cfg: FitConfig, stage: str, gen: torch.Generator, depth: DepthTerms | None,
               image: ImageTerms | None = None, progress: ProgressFn | None = None, label: str = "",
               steps: int | None = None, opt: torch.optim.Optimizer | None = None) -> list[float]:
    """One stage's Adam steps (`steps`, default the stage's budget); the loss after each (also
    to `progress`, as `label`). opt: an optimiser to go on with (a stage run in two parts)."""
    clothed = stage == "clothed"
    steps = cfg.steps.get(stage, 0) if steps is None else steps
    opt = opt if opt is not None else _optimiser(unk, stage, cfg)
    # the rigid stage moves only the placement: the deformed samples are the same every step
    fixed = None
    if stage == "rigid" and steps:
        with torch.no_grad():
            fixed = _deformed(model, body, unk, surfaces.points, full=False, surfaces=surfaces)
    losses = []
    for step in range(steps):
        if clothed and step and step % cfg.reextract_every == 0:
            surfaces.extract(unk.z_i.detach(), unk.z_c.detach())
        pick = (torch.randint(len(scan), (min(cfg.scan_points, len(scan)),), generator=gen).to(scan.device)
                if len(scan) else slice(None))  # an image fit has no points
        loss = _step_loss(model, body, unk, surfaces, scan[pick], cfg, clothed, depth, fixed, image, gen)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        if progress is not None:
            progress(label or stage, step + 1, steps, losses[-1])
    return losses


def _optimiser(unk: _Unknowns, stage: str, cfg: FitConfig) -> torch.optim.Optimizer:
    return torch.optim.Adam(unk.groups(stage), lr=cfg.lr[stage])


def _deformed(model: FourSpaceModel, body, unk: _Unknowns, x: torch.Tensor, full: bool = True,
              surfaces: "_Surfaces | None" = None) -> dict[str, torch.Tensor]:
    """`model.deform` of canonical samples x (K, 3) at the current shape, pose and codes. full
    False (the rigid and body stages): without the pose-dependent displacement, so the samples'
    skinning weights are those of x itself, computed once per extraction (`surfaces.skinning_weights`)."""
    beta = unk.beta_s
    joints = body.rest_joints(beta.cpu()).float().to(beta.device)  # the body model lives on the CPU
    weights = None if full or surfaces is None else surfaces.skinning_weights()
    return model.deform(x[None], unk.z_i, unk.z_c, beta, unk.theta[None], joints, pose_displacement=full,
                        weights=weights)


def _step_loss(model: FourSpaceModel, body, unk: _Unknowns, surfaces: _Surfaces, scan: torch.Tensor,
               cfg: FitConfig, clothed: bool, depth: DepthTerms | None,
               fixed: dict[str, torch.Tensor] | None = None, image: ImageTerms | None = None,
               gen: torch.Generator | None = None) -> torch.Tensor:
    """One step's objective (see the module doc); fixed: the samples' deformation when only the
    placement moves (the rigid stage), computed once."""
    # 1. Canonical samples; body samples follow the identity code along their SDF normal.
    x = surfaces.points.clone()
    is_body = surfaces.part == 0
    if clothed:
        sdf = model.body_sdf(x[is_body][None], unk.z_i)[0]
        x[is_body] = x[is_body] - sdf[:, None] * surfaces.body_normals
    # 2. Posed, shaped, placed.
    # the body stage of a clothed fit poses without the pose-dependent displacement (its samples
    # keep their skinning weights: 40% of a step), which the clothed stage then adds; the body-only
    # fit (the baseline) has no later stage and keeps it throughout
    full = clothed or not cfg.clothing
    out = fixed if fixed is not None else _deformed(model, body, unk, x, full=full, surfaces=surfaces)
    rot, scale = unk.rotation(), torch.exp(unk.log_scale)
    world = scale * out["x_p"][0] @ rot.T + unk.translation
    # 3. Chamfer between the scan and the visible samples.
    visible = torch.ones(len(x), dtype=torch.bool, device=x.device)
    if cfg.clothing:
        visible[is_body] = ~surfaces.covered
    else:
        visible = is_body.clone()
    if depth is not None:  # the camera sees the front only; all of the fit pays for free space
        with torch.no_grad():
            skin = torch.einsum("nj,jab->nab", out["weights"][0], out["transforms"][0])[:, :3, :3]
            normals = (skin @ surfaces.normals[:, :, None])[:, :, 0] @ rot.T
        loss_free = cfg.free_space_weight * depth.free_space(world)
        seen_now = visible & depth.visible(world.detach(), torch.nn.functional.normalize(normals, dim=-1), surfaces.spacing)
        visible = seen_now if int(seen_now.sum()) >= 16 else visible  # a placement off the image: match all
    if image is not None:  # 3'. the silhouettes in place of the points (the parts' apart once clothed)
        labels = torch.where(is_body, SKIN_LABEL, GARMENT_LABEL)
        loss = image.silhouette_loss(world, labels, visible, by_part=clothed and cfg.clothing, generator=gen)
        loss = loss + loss_free
    else:
        seen = world[visible]
        d_sm, _ = _nearest(seen, scan)
        d_ms, nearest = _nearest(scan, seen)
        loss = d_sm.mean() + d_ms.mean()
        if depth is not None:
            loss = loss + loss_free
    # 4. The unified field at the canonicalised scan points (moves the codes).
    if clothed and cfg.field_weight > 0 and image is None:
        k = min(cfg.field_points, len(scan))
        q = _canonicalise(scan[:k], x, out, torch.nonzero(visible)[:, 0][nearest[:k]], unk)
        unified = torch.minimum(model.body_sdf(q[None], unk.z_i)[0].abs(), model.garment_udf(q[None], unk.z_c, unk.z_i)[0])
        loss = loss + cfg.field_weight * unified.mean()
    # 5. Priors.
    loss = loss + cfg.pose_prior_weight * (unk.theta ** 2).sum()
    if clothed:
        loss = loss + cfg.code_prior_weight * (((unk.z_i - unk.z_mean_i) ** 2).sum() + ((unk.z_c - unk.z_mean_c) ** 2).sum())
    return loss


def _canonicalise(scan: torch.Tensor, x: torch.Tensor, out: dict, idx: torch.Tensor, unk: _Unknowns) -> torch.Tensor:
    """(M, 3) scan points (M, 3) carried back to the canonical space, each through the inverse of
    the skinning transform of its nearest posed sample idx (M,) (canonical samples x (K, 3), the
    deformation `out`); no gradient."""
    rot, scale = unk.rotation(), torch.exp(unk.log_scale)
    blended = torch.einsum("nj,jab->nab", out["weights"][0][idx], out["transforms"][0])  # (M, 4, 4)
    local = ((scan - unk.translation) @ rot) / scale  # back to the posed model frame
    offset = local - out["x_p"][0][idx]
    return (x[idx] + (blended[:, :3, :3].transpose(1, 2) @ offset[:, :, None])[:, :, 0]).detach()


def _starting_design(model: FourSpaceModel, body, unk: _Unknowns, surfaces: _Surfaces, scan: torch.Tensor
                     ) -> tuple[int | None, list[float]]:
    """The trained design whose clothing field best explains the scan once the body is placed:
    the scan carried back to the canonical space (as the field term does), then per trained code
    the unified field min(|f_i|, f_c) there, averaged. Returns (its index, every design's score);
    None when the model has fewer than two designs."""
    codes = model.garment_codes.codes.detach()
    if len(codes) < 2:
        return None, []
    with torch.no_grad():
        out = _deformed(model, body, unk, surfaces.points)
        world = torch.exp(unk.log_scale) * out["x_p"][0] @ unk.rotation().T + unk.translation
        _, nearest = _nearest(scan, world)
        q = _canonicalise(scan, surfaces.points, out, nearest, unk)
        body_d = model.body_sdf(q[None], unk.z_i)[0].abs()
        scores = [float(torch.minimum(body_d, model.garment_udf(q[None], codes[k:k + 1], unk.z_i)[0]).mean())
                  for k in range(len(codes))]
    return int(np.argmin(scores)), scores
