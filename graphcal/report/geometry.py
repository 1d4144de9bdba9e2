"""Plate geometry for the figures and overlays: the plate's outline in its own frame, points projected to pixels."""

from __future__ import annotations

import numpy as np

__all__ = ["plate_outline", "first_points", "project"]


def plate_outline(target, points: np.ndarray | None) -> np.ndarray:
    """(K, 3) closed outline of the plate in its own frame (its length unit, metres in graphcal).

    HALCON's plate: its printed outline (the black frame's edge). Other objects (chessboards, grids): the points'
    bounding box grown by one point spacing (a chessboard's outer squares), since their sheets' margins vary.
    """
    bbox, z = None, 0.0
    drawing = getattr(target, "drawing", None) if target is not None else None
    if drawing is not None and type(target).__name__ == "HalconCaltab":
        try:
            bbox = drawing.bbox
            z = float(getattr(drawing, "z", 0.0))
        except Exception:  # noqa: BLE001 - any drawing problem: fall back to the points
            bbox = None
    if bbox is None:
        pts = getattr(target, "points", None) if target is not None else None
        pts = np.asarray(pts if pts is not None else points if points is not None else np.zeros((0, 3)), dtype=float)
        if len(pts) >= 2:
            lo, hi = pts[:, :2].min(axis=0), pts[:, :2].max(axis=0)
            d = np.sqrt(np.sum((pts[:, None, :2] - pts[None, :, :2]) ** 2, axis=2)) if len(pts) <= 400 else None
            if d is not None:
                np.fill_diagonal(d, np.inf)
                pad = float(np.median(d.min(axis=1)))
            else:
                pad = 0.05 * float(max(hi - lo))
            bbox = (lo[0] - pad, lo[1] - pad, hi[0] + pad, hi[1] + pad)
            z = float(np.median(pts[:, 2]))
    if bbox is None:
        bbox = (-0.05, -0.05, 0.05, 0.05)
    x0, y0, x1, y1 = bbox
    t = np.linspace(0.0, 1.0, 16)
    edges = [
        np.column_stack([x0 + (x1 - x0) * t, np.full_like(t, y0)]),
        np.column_stack([np.full_like(t, x1), y0 + (y1 - y0) * t]),
        np.column_stack([x1 - (x1 - x0) * t, np.full_like(t, y1)]),
        np.column_stack([np.full_like(t, x0), y1 - (y1 - y0) * t]),
    ]
    xy = np.vstack(edges)
    return np.column_stack([xy, np.full(len(xy), z)])


def first_points(problem) -> np.ndarray | None:
    """(N, 3) plate points of the problem's first image observed through marks (plate frame), or None."""
    for obs in problem.observations:
        if hasattr(obs, "points_cal"):
            return np.asarray(obs.points_cal)
    return None


def project(camera, cam_H_obj: np.ndarray, points: np.ndarray, keep_all: bool = False) -> np.ndarray | None:
    """(N, 2) pixels of (N, 3) points given in an object frame, through ``cam_H_obj`` (4, 4) and the camera.

    Points the camera cannot project are left out (NaN with ``keep_all``); None without a camera.
    """
    if camera is None:
        return None
    pts = np.asarray(points, dtype=float) @ cam_H_obj[:3, :3].T + cam_H_obj[:3, 3]
    try:
        ok = camera.valid_mask(pts)
    except Exception:  # noqa: BLE001
        ok = pts[:, 2] > 0
    uv = np.full((len(pts), 2), np.nan)
    if ok.any():
        uv[ok] = camera.project(pts[ok], check=False)
    return uv if keep_all else uv[np.all(np.isfinite(uv), axis=1)]
