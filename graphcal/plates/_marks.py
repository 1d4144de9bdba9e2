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

import cv2
import numpy as np

from graphcal.cameras import CameraModel

__all__ = ["fit_ellipse", "measure_marks", "circle_offsets", "refine_marks"]

_CONTOUR_SAMPLES = 96
_MIN_EDGE_POINTS = 10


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
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 6:
        return None
    m = pts.mean(axis=0)
    s = float(np.sqrt(np.mean(np.sum((pts - m) ** 2, axis=1)))) or 1.0
    x = (pts[:, 0] - m[0]) / s
    y = (pts[:, 1] - m[1]) / s
    d1 = np.column_stack([x * x, x * y, y * y])
    d2 = np.column_stack([x, y, np.ones_like(x)])
    s1 = d1.T @ d1
    s2 = d1.T @ d2
    s3 = d2.T @ d2
    try:
        t = -np.linalg.solve(s3, s2.T)
    except np.linalg.LinAlgError:
        return None
    mm = s1 + s2 @ t
    mm = np.array([mm[2] / 2.0, -mm[1], mm[0] / 2.0])
    try:
        vals, vecs = np.linalg.eig(mm)
    except np.linalg.LinAlgError:
        return None
    vecs = np.real(vecs)
    cond = 4.0 * vecs[0] * vecs[2] - vecs[1] ** 2
    good = np.flatnonzero(cond > 0)
    if good.size == 0:
        return None
    a1 = vecs[:, good[0]]
    a2 = t @ a1
    A, B, C = a1
    D, E, F = a2
    det = 4.0 * A * C - B * B
    if det <= 0:
        return None
    cx = (B * E - 2.0 * C * D) / det
    cy = (B * D - 2.0 * A * E) / det
    # Value at the centre and the axes from the quadratic form.
    f0 = A * cx * cx + B * cx * cy + C * cy * cy + D * cx + E * cy + F
    q = np.array([[A, B / 2.0], [B / 2.0, C]])
    ev = np.linalg.eigvalsh(q)
    if f0 == 0 or np.any(-f0 / ev <= 0):
        return None
    axes = np.sqrt(-f0 / ev)
    # Approximate geometric distance |Q| / |grad Q| at the points.
    qv = A * x * x + B * x * y + C * y * y + D * x + E * y + F
    gx = 2 * A * x + B * y + D
    gy = B * x + 2 * C * y + E
    dist = qv / np.maximum(np.hypot(gx, gy), 1e-300)
    rms = float(np.sqrt(np.mean(dist * dist))) * s
    a, b = float(axes.max()) * s, float(axes.min()) * s
    return np.array([cx * s + m[0], cy * s + m[1], a, b, rms])


def fit_ellipse_centres(points: np.ndarray) -> np.ndarray:
    """Centres of direct least-squares ellipses through N point sets at once (as :func:`fit_ellipse`).

    Parameters
    ----------
    points : (N, M, 2) float
        N point sets of M >= 6 points each.

    Returns
    -------
    (N, 2) ndarray
        Ellipse centres; NaN where no ellipse fits.
    """
    pts = np.asarray(points, dtype=np.float64)
    m = pts.mean(axis=1, keepdims=True)
    s = np.sqrt(np.mean(np.sum((pts - m) ** 2, axis=2), axis=1))[:, None]
    s = np.where(s > 0, s, 1.0)
    x = (pts[..., 0] - m[..., 0]) / s
    y = (pts[..., 1] - m[..., 1]) / s
    d1 = np.stack([x * x, x * y, y * y], axis=2)
    d2 = np.stack([x, y, np.ones_like(x)], axis=2)
    s1 = np.einsum("nmi,nmj->nij", d1, d1)
    s2 = np.einsum("nmi,nmj->nij", d1, d2)
    s3 = np.einsum("nmi,nmj->nij", d2, d2)
    out = np.full((len(pts), 2), np.nan)
    try:
        t = -np.linalg.solve(s3, np.transpose(s2, (0, 2, 1)))
    except np.linalg.LinAlgError:
        return np.array([(fit_ellipse(p)[:2] if fit_ellipse(p) is not None else [np.nan, np.nan]) for p in pts])
    mm = s1 + s2 @ t
    mm = np.stack([mm[:, 2] / 2.0, -mm[:, 1], mm[:, 0] / 2.0], axis=1)
    vals, vecs = np.linalg.eig(mm)
    vecs = np.real(vecs)
    cond = 4.0 * vecs[:, 0, :] * vecs[:, 2, :] - vecs[:, 1, :] ** 2  # (N, 3) per eigenvector
    pick = np.argmax(cond > 0, axis=1)
    ok = (cond > 0).any(axis=1)
    a1 = vecs[np.arange(len(pts)), :, pick]  # (N, 3)
    a2 = np.einsum("nij,nj->ni", t, a1)
    A, B, C = a1[:, 0], a1[:, 1], a1[:, 2]
    D, E = a2[:, 0], a2[:, 1]
    det = 4.0 * A * C - B * B
    ok &= det > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        cx = (B * E - 2.0 * C * D) / det
        cy = (B * D - 2.0 * A * E) / det
    out[ok, 0] = cx[ok] * s[ok, 0] + m[ok, 0, 0]
    out[ok, 1] = cy[ok] * s[ok, 0] + m[ok, 0, 1]
    return out


def _edge_points(patch: np.ndarray, region: np.ndarray, level: float) -> np.ndarray:
    """Sub-pixel crossings of ``level`` on the pixel segments leaving ``region`` (patch coordinates x, y)."""
    out = []
    # horizontal neighbours
    a, b = region[:, :-1], region[:, 1:]
    for inside_left in (True, False):
        sel = (a & ~b) if inside_left else (~a & b)
        r, c = np.nonzero(sel)
        if r.size == 0:
            continue
        v0 = patch[r, c]
        v1 = patch[r, c + 1]
        vi, vo = (v0, v1) if inside_left else (v1, v0)
        t = np.clip((level - vi) / np.where(vo != vi, vo - vi, 1.0), 0.0, 1.0)
        xi = c if inside_left else c + 1
        xs = xi + np.where(inside_left, t, -t)
        out.append(np.column_stack([xs, r.astype(float)]))
    a, b = region[:-1, :], region[1:, :]
    for inside_top in (True, False):
        sel = (a & ~b) if inside_top else (~a & b)
        r, c = np.nonzero(sel)
        if r.size == 0:
            continue
        v0 = patch[r, c]
        v1 = patch[r + 1, c]
        vi, vo = (v0, v1) if inside_top else (v1, v0)
        t = np.clip((level - vi) / np.where(vo != vi, vo - vi, 1.0), 0.0, 1.0)
        yi = r if inside_top else r + 1
        ys = yi + np.where(inside_top, t, -t)
        out.append(np.column_stack([c.astype(float), ys]))
    return np.vstack(out) if out else np.empty((0, 2))


_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _fill_holes(region: np.ndarray) -> np.ndarray:
    """The region with its holes filled (background = what the patch border reaches, 4-connected)."""
    padded = np.zeros((region.shape[0] + 2, region.shape[1] + 2), np.uint8)
    padded[1:-1, 1:-1] = region
    mask = np.zeros((padded.shape[0] + 2, padded.shape[1] + 2), np.uint8)
    cv2.floodFill(padded, mask, (0, 0), 2, flags=4)
    return padded[1:-1, 1:-1] != 2


def _component_at(mask: np.ndarray, seed_rc: tuple[int, int], search: int) -> np.ndarray | None:
    """The 4-connected component of ``mask`` at the seed (or the largest one within ``search`` pixels),
    holes filled."""
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)
    if n <= 1:
        return None
    r, c = seed_rc
    lab = labels[r, c]
    if lab == 0:
        r0, r1 = max(r - search, 0), min(r + search + 1, mask.shape[0])
        c0, c1 = max(c - search, 0), min(c + search + 1, mask.shape[1])
        near = labels[r0:r1, c0:c1]
        near = near[near > 0]
        if near.size == 0:
            return None
        lab = int(np.bincount(near).argmax())
    return _fill_holes((labels == lab).astype(np.uint8))


def _dilate(region: np.ndarray, steps: int) -> np.ndarray:
    return cv2.dilate(region.astype(np.uint8), _CROSS, iterations=int(steps)).astype(bool)


def _erode(region: np.ndarray, steps: int) -> np.ndarray:
    return cv2.erode(region.astype(np.uint8), _CROSS, iterations=int(steps), borderValue=0).astype(bool)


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
    """
    h, w = gray.shape
    n = len(seeds)
    centres = np.full((n, 2), np.nan)
    contrast = np.zeros(n)
    axes = np.full((n, 2), np.nan)
    for k in range(n):
        sx, sy = seeds[k]
        r = max(float(radii[k]), 1.5)
        half = int(np.ceil(2.0 * r + 4))
        x0, y0 = int(round(sx)) - half, int(round(sy)) - half
        x1, y1 = x0 + 2 * half + 1, y0 + 2 * half + 1
        if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
            # Clip the window; a mark cut by the image border is rejected below (region touches the border).
            x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w), min(y1, h)
            if x1 - x0 < 5 or y1 - y0 < 5:
                continue
        patch = gray[y0:y1, x0:x1].astype(np.float64)
        seed_rc = (int(round(sy)) - y0, int(round(sx)) - x0)
        if not (0 <= seed_rc[0] < patch.shape[0] and 0 <= seed_rc[1] < patch.shape[1]):
            continue
        flat = patch.ravel()
        k_lo, k_hi = int(0.02 * (flat.size - 1)), int(0.98 * (flat.size - 1))
        part = np.partition(flat, (k_lo, k_hi))
        lo, hi = float(part[k_lo]), float(part[k_hi])
        if hi - lo < 1.0:
            continue
        region0 = _component_at(patch < 0.5 * (lo + hi), seed_rc, max(2, int(r / 2)))
        if region0 is None:
            continue
        depth = max(1, int(round(0.3 * r)))
        core = _erode(region0, depth)
        if not core.any():
            core = region0
        dark = float(np.median(patch[core]))
        grow1 = _dilate(region0, 2)
        grow2 = _dilate(grow1, max(2, int(round(0.3 * r))))
        ring = grow2 & ~grow1 & (patch >= 0.5 * (lo + hi))
        if ring.sum() < 8:
            continue
        bright = float(np.median(patch[ring]))
        if bright - dark < 1.0:
            continue
        level = 0.5 * (dark + bright)
        region = _component_at(patch < level, seed_rc, max(2, int(r / 2)))
        if region is None:
            continue
        if region[0, :].any() or region[-1, :].any() or region[:, 0].any() or region[:, -1].any():
            continue  # the mark is not inside its window (or merges with something larger)
        pts = _edge_points(patch, region, level)
        if len(pts) < _MIN_EDGE_POINTS:
            continue
        fit = fit_ellipse(pts)
        if fit is None or fit[4] > 0.25 * max(fit[3], 1.0) + 0.3:
            continue
        centres[k] = (fit[0] + x0, fit[1] + y0)
        axes[k] = fit[2:4]
        contrast[k] = bright - dark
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
        fits = fit_ellipse_centres(cont_px[cont_ok])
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
        Correction rounds after the first pose.

    Returns
    -------
    pixels : (N, 2) ndarray
        Measured centres minus the perspective offsets of the last pose.
    cam_H_obj : (4, 4) ndarray or None
        The pose from the corrected pixels (None if PnP failed or the camera is telecentric, in which case
        the measured centres are returned unchanged: an affine projection maps circle centres to ellipse
        centres, up to the distortion).
    """
    if camera.is_telecentric:
        return measured.copy(), None
    pose = pose_fn(centres_obj, measured)
    if pose is None:
        return measured.copy(), None
    pixels = measured
    for _ in range(iterations):
        pixels = measured - circle_offsets(camera, pose, centres_obj, radii_obj)
        new = pose_fn(centres_obj, pixels)
        if new is None:
            break
        pose = new
    return pixels, pose
