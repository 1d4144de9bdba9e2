"""Sub-pixel centres of dark circular marks, corrected for perspective.

Measurement (per mark, in a window around a seed):
1. local dark and bright levels: medians of the mark's eroded interior and of a ring around it;
2. the iso-contour at their mean (the edge of a blurred step lies at half height): crossing points on every
   pixel-to-pixel segment (horizontal and vertical) leaving the mark's connected region, linearly
   interpolated;
3. a direct least-squares ellipse fit (Halir and Flusser's stable form of Fitzgibbon's method) to those points.

Perspective correction: a projected circle's ellipse centre is not the projection of the circle's centre
(the difference grows with the tilt and the mark size, and lens distortion adds to it). Given the object's
pose, the same ellipse fit is applied to the projected contour of each model circle; the difference between
that fit's centre and the projected centre is subtracted from the measured centre. Pose and correction are
iterated (:func:`refine_marks`), so the returned pixels are projections of the circle centres, which is what
the calibration's point model expects.
"""

from __future__ import annotations

import numpy as np

from graphcal.cameras import CameraModel
from graphcal.plates._patches import components_at, fill_holes, group_medians, l1_distance, padded_windows

__all__ = ["fit_ellipse", "fit_ellipses", "measure_marks", "circle_offsets", "refine_marks"]

# Samples of each projected circle for its ellipse fit. They are uniform in the circle's angle, so the fit's sums
# are trapezoidal rules of smooth periodic functions, exact to rounding long before 32 samples (32 and 96 agree
# to 1e-12 pixel at 45 degrees of tilt with lens distortion: tests/test_plates_patches.py).
_CONTOUR_SAMPLES = 32
_MIN_EDGE_POINTS = 10
# The perspective correction has settled when a round changes it by less than this [pixel].
_SETTLED_PX = 1e-6


def fit_ellipse(points: np.ndarray) -> np.ndarray | None:
    """Direct least-squares ellipse through points.

    Parameters
    ----------
    points : (M, 2) float
        Points (x, y), M >= 6.

    Returns
    -------
    (5,) ndarray or None
        ``(cx, cy, a, b, rms)``: centre, semi-axes (a >= b) and the RMS of the approximate geometric
        distance of the points from the ellipse (same unit as the points); None if no ellipse fits.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(pts) < 6:
        return None
    fit = fit_ellipses(pts, np.zeros(len(pts), dtype=np.intp), 1)[0]
    return None if np.isnan(fit[0]) else fit


def fit_ellipses(points: np.ndarray, groups: np.ndarray, count: int, with_rms: bool = True) -> np.ndarray:
    """Direct least-squares ellipses through ``count`` point sets at once (as :func:`fit_ellipse`).

    Parameters
    ----------
    points : (P, 2) float
        Points (x, y) of all sets.
    groups : (P,) int
        Set of each point, 0 <= g < count, in non-decreasing order.
    count : int
    with_rms : bool
        False: the rms column is NaN (not computed; the centres and axes are the same).

    Returns
    -------
    (count, 5) ndarray
        ``(cx, cy, a, b, rms)`` per set as :func:`fit_ellipse`; NaN rows where no ellipse fits (or the set has
        fewer than 6 points).
    """
    pts = np.asarray(points, dtype=np.float64)
    out = np.full((count, 5), np.nan)
    sizes = np.bincount(groups, minlength=count)
    sets = np.flatnonzero(sizes >= 6)
    keep = sizes[groups] >= 6
    pts, grp = pts[keep], groups[keep]
    if len(sets) == 0:
        return out
    # Renumber the kept sets 0..K-1 (grp stays sorted) and sum per set over contiguous runs.
    grp = np.searchsorted(sets, grp)
    starts = np.concatenate([[0], np.cumsum(sizes[sets])[:-1]])
    n = sizes[sets].astype(np.float64)

    def total(cols: np.ndarray) -> np.ndarray:
        return np.add.reduceat(cols, starts, axis=0)

    m = total(pts) / n[:, None]
    d = pts - m[grp]
    s = np.sqrt(total(np.sum(d * d, axis=1)) / n)
    s = np.where(s > 0, s, 1.0)
    x, y = d[:, 0] / s[grp], d[:, 1] / s[grp]
    # Scatter matrix of the monomials (x^2, xy, y^2, x, y, 1) per set: the sets padded with zero rows to one
    # length (zero rows add nothing) and multiplied as one batch.
    design = np.empty((len(x), 6))
    design[:, 0], design[:, 1], design[:, 2], design[:, 3], design[:, 4], design[:, 5] = x * x, x * y, y * y, x, y, 1.0
    length = int(sizes[sets].max())
    if np.all(sizes[sets] == length):
        padded = design.reshape(len(sets), length, 6)
    else:
        padded = np.zeros((len(sets), length, 6))
        padded[grp, np.arange(len(grp)) - starts[grp]] = design
    scatter = np.matmul(np.transpose(padded, (0, 2, 1)), padded)
    s1, s2, s3 = scatter[:, :3, :3], scatter[:, :3, 3:], scatter[:, 3:, 3:]
    k = len(sets)
    ok = np.ones(k, dtype=bool)
    t = np.zeros((k, 3, 3))
    try:
        t = -np.linalg.solve(s3, np.transpose(s2, (0, 2, 1)))
    except np.linalg.LinAlgError:
        for i in range(k):  # a singular set (e.g. collinear points) fails alone
            try:
                t[i] = -np.linalg.solve(s3[i], s2[i].T)
            except np.linalg.LinAlgError:
                ok[i] = False
    mm = s1 + s2 @ t
    mm = np.stack([mm[:, 2] / 2.0, -mm[:, 1], mm[:, 0] / 2.0], axis=1)
    mm[~ok] = np.eye(3)
    vecs = np.zeros((k, 3, 3))
    try:
        vecs = np.real(np.linalg.eig(mm)[1])
    except np.linalg.LinAlgError:
        for i in range(k):
            try:
                vecs[i] = np.real(np.linalg.eig(mm[i])[1])
            except np.linalg.LinAlgError:
                ok[i] = False
    cond = 4.0 * vecs[:, 0, :] * vecs[:, 2, :] - vecs[:, 1, :] ** 2  # (K, 3), per eigenvector
    ok &= (cond > 0).any(axis=1)
    a1 = vecs[np.arange(k), :, np.argmax(cond > 0, axis=1)]  # the first eigenvector with cond > 0
    a2 = np.einsum("kij,kj->ki", t, a1)
    A, B, C = a1[:, 0], a1[:, 1], a1[:, 2]
    D, E, F = a2[:, 0], a2[:, 1], a2[:, 2]
    det = 4.0 * A * C - B * B
    ok &= det > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = (B * E - 2.0 * C * D) / det
        cy = (B * D - 2.0 * A * E) / det
        # Value at the centre and the axes from the quadratic form.
        f0 = A * cx * cx + B * cx * cy + C * cy * cy + D * cx + E * cy + F
        q = np.stack([np.stack([A, B / 2.0], axis=1), np.stack([B / 2.0, C], axis=1)], axis=1)
        q[~ok] = np.eye(2)
        ev = np.linalg.eigvalsh(q)
        ratio = -f0[:, None] / ev
        ok &= (f0 != 0) & np.all(ratio > 0, axis=1)
        axes = np.sqrt(np.where(ok[:, None], ratio, 1.0))
        rms = np.full(k, np.nan)
        if with_rms:
            # Approximate geometric distance |Q| / |grad Q| at the points (padding rows give Q = 0).
            px, py = padded[:, :, 3], padded[:, :, 4]
            qv = np.matmul(padded, np.column_stack([A, B, C, D, E, F])[:, :, None])[:, :, 0]
            gx = 2 * A[:, None] * px + B[:, None] * py + D[:, None]
            gy = B[:, None] * px + 2 * C[:, None] * py + E[:, None]
            dist = qv / np.maximum(np.hypot(gx, gy), 1e-300)
            rms = np.sqrt(np.sum(dist * dist, axis=1) / n) * s
    res = np.column_stack([cx * s + m[:, 0], cy * s + m[:, 1], axes.max(axis=1) * s, axes.min(axis=1) * s, rms])
    out[sets[ok]] = res[ok]
    return out


def _edge_points(patches: np.ndarray, regions: np.ndarray, levels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel crossings of each tile's level on the pixel segments leaving its region.

    The regions must not touch their tile's border (so that no segment crosses from one row or tile into the
    next in the flattened stack). Returns the points (P, 2) as (x, y) tile coordinates and their tiles (P,),
    sorted by tile.
    """
    k_count, h, w = regions.shape
    flat = regions.ravel()
    values = patches.ravel()
    pts, tiles = [], []
    # Horizontal neighbours (flat step 1), then vertical ones (step w).
    for step in (1, w):
        a, b = flat[:-step], flat[step:]
        for inside_first in (True, False):
            i = np.flatnonzero((a & ~b) if inside_first else (~a & b))
            if i.size == 0:
                continue
            v0, v1 = values[i].astype(np.float64), values[i + step].astype(np.float64)
            vi, vo = (v0, v1) if inside_first else (v1, v0)
            tile, rest = np.divmod(i, h * w)
            r, c = np.divmod(rest, w)
            t = np.clip((levels[tile] - vi) / np.where(vo != vi, vo - vi, 1.0), 0.0, 1.0)
            along = (c if step == 1 else r).astype(np.float64)
            along = along + t if inside_first else along + 1 - t
            pts.append(np.column_stack([along, r.astype(float)] if step == 1 else [c.astype(float), along]))
            tiles.append(tile)
    if not pts:
        return np.empty((0, 2)), np.empty(0, dtype=np.intp)
    tiles_all = np.concatenate(tiles)
    order = np.argsort(tiles_all, kind="stable")
    return np.vstack(pts)[order], tiles_all[order]


def _medians_in(patches: np.ndarray, masks: np.ndarray) -> np.ndarray:
    """Median grey level of each tile's masked pixels (NaN where none)."""
    counts = np.count_nonzero(masks.reshape(len(masks), -1), axis=1)
    return group_medians(patches[masks], np.repeat(np.arange(len(masks)), counts), len(patches))


def _measure_stack(patches: np.ndarray, seeds_rc: np.ndarray, r: np.ndarray, shape: np.ndarray):
    """The measurement of the module notes on a stack of windows (K, h, w), window k in the top-left
    ``shape[k]`` (rows, cols) of its tile and NaN beyond -> (centres (K, 2) as (x, y) window coordinates,
    contrast (K,), axes (K, 2)), NaN / 0 where it failed. Each tile's result is the same as on its window
    alone (the NaN pixels are in no mask and beyond every region's border)."""
    k_count, ph, pw = patches.shape
    vals = patches.reshape(k_count, -1)
    count = shape[:, 0] * shape[:, 1]
    k_lo, k_hi = (0.02 * (count - 1)).astype(int), (0.98 * (count - 1)).astype(int)
    ordered = np.sort(vals, axis=1)  # (NaN last)
    tiles = np.arange(k_count)
    lo, hi = ordered[tiles, k_lo].astype(np.float64), ordered[tiles, k_hi].astype(np.float64)
    # (The grey levels stay in their float32: every comparison and interpolation below is with float64
    # levels, which numpy makes in float64, exactly as with the levels converted first.)
    ok = hi - lo >= 1.0
    mid = (0.5 * (lo + hi))[:, None, None]
    search = np.maximum(2, (r / 2).astype(int))
    region0, found = components_at(patches < mid, seeds_rc, search)
    region0 = fill_holes(region0)
    ok &= found
    depth = np.maximum(1, np.rint(0.3 * r)).astype(int)
    core = l1_distance(region0, to_true=False, gap=1) > depth[:, None, None]
    core = np.where(core.any(axis=(1, 2))[:, None, None], core, region0)
    dark = _medians_in(patches, core)
    grow = 2 + np.maximum(2, np.rint(0.3 * r)).astype(int)  # two dilations: 2 steps, then max(2, 0.3 r)
    reach = l1_distance(region0, to_true=True, gap=int(grow.max()))
    ring = (reach <= grow[:, None, None]) & (reach > 2) & (patches >= mid)
    ok &= ring.sum(axis=(1, 2)) >= 8
    bright = _medians_in(patches, ring & ok[:, None, None])
    with np.errstate(invalid="ignore"):
        ok &= bright - dark >= 1.0
    level = 0.5 * (dark + bright)
    region, found = components_at(patches < np.where(ok, level, -np.inf)[:, None, None], seeds_rc, search)
    region = fill_holes(region)
    ok &= found
    # The mark must lie inside its window (else it is cut off or merges with something larger).
    border = region[:, 0, :].any(axis=1) | region[tiles, shape[:, 0] - 1, :].any(axis=1)
    border |= region[:, :, 0].any(axis=1) | region[tiles, :, shape[:, 1] - 1].any(axis=1)
    ok &= ~border
    region &= ok[:, None, None]
    pts, tiles = _edge_points(patches, region, level)
    ok &= np.bincount(tiles, minlength=k_count) >= _MIN_EDGE_POINTS
    fits = fit_ellipses(pts, tiles, k_count)
    with np.errstate(invalid="ignore"):
        ok &= np.isfinite(fits[:, 0]) & ~(fits[:, 4] > 0.25 * np.maximum(fits[:, 3], 1.0) + 0.3)
    centres = np.where(ok[:, None], fits[:, :2], np.nan)
    axes = np.where(ok[:, None], fits[:, 2:4], np.nan)
    contrast = np.where(ok, bright - dark, 0.0)
    return centres, contrast, axes


def measure_marks(gray: np.ndarray, seeds: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Sub-pixel ellipse centres of dark marks on a bright background.

    Parameters
    ----------
    gray : (H, W) float
        Image grey levels.
    seeds : (N, 2) float
        Approximate centres (x = col, y = row) [pixel].
    radii : (N,) float
        Approximate mean radii [pixel] (the window is about 2 radii + 4 pixels around the seed).

    Returns
    -------
    centres : (N, 2) ndarray
        Ellipse centres (x, y) [pixel]; NaN where the measurement failed.
    contrast : (N,) ndarray
        Local bright minus dark level [grey levels] (0 where failed).
    axes : (N, 2) ndarray
        Semi-axes (a >= b) of the fitted ellipses [pixel].

    Notes
    -----
    The windows are measured together, in a few stacks of similar sizes (:mod:`graphcal.plates._patches`); a
    window cut by the image border is measured clipped (a mark it cuts is rejected: its region touches the
    window's border).
    """
    seeds = np.asarray(seeds, dtype=np.float64).reshape(-1, 2)
    n = len(seeds)
    centres = np.full((n, 2), np.nan)
    contrast = np.zeros(n)
    axes = np.full((n, 2), np.nan)
    if n == 0:
        return centres, contrast, axes
    r = np.maximum(np.asarray(radii, dtype=np.float64), 1.5)
    half = np.ceil(2.0 * r + 4).astype(int)
    finite = np.isfinite(seeds).all(axis=1)
    seed_rc = np.zeros((n, 2), dtype=int)
    seed_rc[finite] = np.rint(seeds[finite, ::-1]).astype(int)
    for idx, stack, origin, shape in padded_windows(gray, seed_rc[finite], half[finite]):
        idx = np.flatnonzero(finite)[idx]
        local = seed_rc[idx] - origin
        inside = np.all((local >= 0) & (local < shape), axis=1)  # (a clipped window's seed)
        if not inside.all():
            idx, stack, origin, local, shape = idx[inside], stack[inside], origin[inside], local[inside], shape[inside]
            if len(idx) == 0:
                continue
        c, con, ax = _measure_stack(stack, local, r[idx], shape)
        centres[idx] = c + origin[:, ::-1]
        contrast[idx] = con
        axes[idx] = ax
    return centres, contrast, axes


def circle_offsets(
    camera: CameraModel,
    cam_H_obj: np.ndarray,
    centres_obj: np.ndarray,
    radii_obj: np.ndarray,
    normal_obj=(0.0, 0.0, 1.0),
) -> np.ndarray:
    """Ellipse-fit centre of each projected circle minus the projection of its centre [pixel].

    Parameters
    ----------
    camera : CameraModel
    cam_H_obj : (4, 4) float
        Object pose in the camera frame [m].
    centres_obj : (N, 3) float
        Circle centres in the object frame [m].
    radii_obj : (N,) float
        Circle radii [m].
    normal_obj : (3,) float
        The circles' plane normal in the object frame (the object's z axis).

    Returns
    -------
    (N, 2) ndarray
        Offsets (x, y) [pixel]; zero where the contour cannot be projected.
    """
    nrm = np.asarray(normal_obj, dtype=float)
    e1 = np.array([1.0, 0.0, 0.0]) if abs(nrm[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = e1 - nrm * (e1 @ nrm)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    ang = np.linspace(0.0, 2 * np.pi, _CONTOUR_SAMPLES, endpoint=False)
    ring = np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2  # (S, 3)
    n = len(centres_obj)
    contour = centres_obj[:, None, :] + radii_obj[:, None, None] * ring[None, :, :]  # (N, S, 3)
    rot, trans = cam_H_obj[:3, :3], cam_H_obj[:3, 3]
    all_pts = np.concatenate([contour.reshape(-1, 3), centres_obj]) @ rot.T + trans
    valid = camera.valid_mask(all_pts)
    proj = camera.project(all_pts, check=False)
    cont_px = proj[: n * _CONTOUR_SAMPLES].reshape(n, _CONTOUR_SAMPLES, 2)
    cont_ok = valid[: n * _CONTOUR_SAMPLES].reshape(n, _CONTOUR_SAMPLES).all(axis=1) & valid[n * _CONTOUR_SAMPLES :]
    centre_px = proj[n * _CONTOUR_SAMPLES :]
    out = np.zeros((n, 2))
    if cont_ok.any():
        count = int(cont_ok.sum())
        groups = np.repeat(np.arange(count), _CONTOUR_SAMPLES)
        fits = fit_ellipses(cont_px[cont_ok].reshape(-1, 2), groups, count, with_rms=False)[:, :2]
        good = np.isfinite(fits[:, 0])
        idx = np.flatnonzero(cont_ok)[good]
        out[idx] = fits[good] - centre_px[idx]
    return out


def refine_marks(
    camera: CameraModel,
    centres_obj: np.ndarray,
    radii_obj: np.ndarray,
    measured: np.ndarray,
    pose_fn,
    iterations: int = 3,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Perspective-corrected mark pixels and the object pose, iterating pose <-> correction.

    Parameters
    ----------
    camera : CameraModel
    centres_obj : (N, 3) float
        Mark centres in the object frame [m].
    radii_obj : (N,) float
        Mark radii [m].
    measured : (N, 2) float
        Measured ellipse centres (x, y) [pixel].
    pose_fn : callable
        ``pose_fn(points_obj, pixels) -> (4, 4) or None`` (PnP).
    iterations : int
        Most correction rounds after the first pose (fewer when a round changes the correction by less than
        1e-6 pixel).

    Returns
    -------
    pixels : (N, 2) ndarray
        Measured centres minus the perspective offsets of the last pose.
    cam_H_obj : (4, 4) ndarray or None
        The pose from the corrected pixels (of the round before, when the last round changed the correction by
        less than 1e-6 pixel; None if PnP failed or the camera is telecentric, in which case
        the measured centres are returned unchanged: an affine projection maps circle centres to ellipse
        centres, up to the distortion).
    """
    if camera.is_telecentric:
        return measured.copy(), None
    pose = pose_fn(centres_obj, measured)
    if pose is None:
        return measured.copy(), None
    pixels, offsets = measured, None
    for _ in range(iterations):
        latest = circle_offsets(camera, pose, centres_obj, radii_obj)
        pixels = measured - latest
        if offsets is not None and np.max(np.abs(latest - offsets)) < _SETTLED_PX:
            # Settled: the pose of these pixels would differ from the last one by what a change of less than
            # that in the pixels makes, and a further round would move them by less again.
            break
        new = pose_fn(centres_obj, pixels)
        if new is None:
            break
        pose = new
        offsets = latest
    return pixels, pose
