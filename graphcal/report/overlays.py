"""The report's per-image overlays: the plate projected through the calibrated chain over each image.

One PNG per image observed through marks: the plate's outline and marks predicted by the chain, the measured
marks and their residual vectors (magnified; the factor is printed), as HALCON's ``disp_caltab`` draws the plate;
without the image file, over an empty frame of the image's size. Drawn with OpenCV at the image's resolution
(reduced to at most 1000 pixels wide): anti-aliased lines with sub-pixel coordinates; (0, 0) is the centre of the
top-left pixel, as everywhere in graphcal.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.errors import FileFormatError
from graphcal.io.atomic import write_atomic
from graphcal.io.limits import read_image
from graphcal.report.geometry import plate_outline, project

__all__ = ["Overlay", "load_image", "residual_scale", "draw_overlays", "overlay_png"]

# Overlay colours (BGR, for OpenCV) and sizes.
_CV = {
    "outline": (255, 229, 0),
    "predicted": (255, 229, 0),
    "measured": (0, 212, 255),
    "residual": (45, 45, 255),
    "outlier": (255, 0, 255),
    "x": (40, 39, 214),
    "y": (44, 160, 44),
    "text": (20, 20, 20),
    "bad": (40, 39, 214),
}
_OVERLAY_WIDTH = 1000  # pixels: larger images are shown reduced
_SHIFT = 4  # fractional bits of OpenCV's drawing coordinates
_FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class Overlay:
    """One image's overlay as written.

    Attributes
    ----------
    index : int
        The problem's image index.
    path : pathlib.Path
        The PNG file written.
    png : bytes
        Its content (the page embeds it).
    caption : str
    bad : bool
        The image was dropped or does not fit the others (shown in red).
    """

    index: int
    path: Path
    png: bytes
    caption: str
    bad: bool


def load_image(source: Any) -> np.ndarray | None:
    """An image as a numpy array: an array is returned as it is, a path is read with OpenCV (None if unreadable)."""
    if source is None:
        return None
    if isinstance(source, np.ndarray):
        return source
    path = Path(os.fspath(source))
    if not path.is_file():
        return None
    import cv2

    try:
        img = read_image(path)
    except FileFormatError:
        return None
    if img is None:
        return None
    if img.ndim == 3 and img.shape[2] >= 3:
        img = cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2RGB)
    if img.dtype != np.uint8:  # 16-bit images: scale to 8 bit for display
        img = img.astype(float)
        top = np.percentile(img, 99.9) or 1.0
        img = np.clip(255.0 * img / top, 0, 255).astype(np.uint8)
    return img


def residual_scale(result, problem) -> float:
    """How many times the residual vectors are magnified: 1, 2 or 5 times a power of ten.

    The 99th percentile of the residuals [px] becomes about 3 % of the image width.
    """
    residual_of = {idx: k for k, idx in enumerate(result.images)}
    mark_images = [i for i in range(problem.num_images) if hasattr(problem.observations[i], "pixels")]
    all_norms = [
        np.sqrt(np.sum(result.residuals[residual_of[i]] ** 2, axis=1)) for i in mark_images if i in residual_of
    ]
    top = float(np.percentile(np.concatenate(all_norms), 99)) if all_norms and sum(len(n) for n in all_norms) else 1.0
    cam = problem.camera
    scale = 1.0
    if cam is not None and top > 0:
        raw = 0.03 * cam.width / top
        scale = float(
            10 ** math.floor(math.log10(raw))
            * (
                5
                if raw / 10 ** math.floor(math.log10(raw)) >= 5
                else 2
                if raw / 10 ** math.floor(math.log10(raw)) >= 2
                else 1
            )
        )
    return scale


def draw_overlays(
    folder: Path,
    result,
    problem,
    names: Sequence[str],
    *,
    images: Sequence | None,
    target,
    scale: float,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[Overlay]:
    """Draw and write the overlay of every image observed through marks (dropped images included), in image order.

    Parameters
    ----------
    folder : pathlib.Path
        Where the PNGs go (``NNN-<image name>.png``).
    result : graphcal.Result
    problem : graphcal.HandEyeProblem
        The problem the result was computed from.
    names : sequence of str
        Per problem image, its name.
    images : sequence, optional
        Per problem image: a numpy image, a path to an image file, or None.
    target : CalibrationObject or None
        The plate (its points and outline are drawn); without it the marks' points and their bounding box.
    scale : float
        The residual vectors' magnification (:func:`residual_scale`).
    progress : callable(i, n, name), optional
        Called before each image is drawn.
    """
    mark_images = [i for i in range(problem.num_images) if hasattr(problem.observations[i], "pixels")]
    overlays = []
    for n_done, i in enumerate(mark_images):
        if progress is not None:
            progress(n_done, len(mark_images), names[i])
        image = load_image(images[i]) if images is not None else None
        png, caption, bad = _image_overlay(result, problem, i, names[i], image, target, scale)
        path = write_atomic(folder / f"{i:03d}-{_safe(Path(str(names[i])).stem)}.png", png, overwrite=True)
        overlays.append(Overlay(i, path, png, caption, bad))
    return overlays


def _image_overlay(result, problem, i: int, name: str, image, target, scale: float) -> tuple[bytes, str, bool]:
    """Image ``i``'s overlay: its PNG, its caption and whether it is shown as bad."""
    x_name, z_name = result.unknown_names
    residual_of = {idx: k for k, idx in enumerate(result.images)}
    outlier_set = {f.image for f in result.outlier_images}
    cam = problem.camera
    obs = problem.observations[i]
    dropped = i in result.dropped_images
    chain = result.poses[x_name] @ problem.chain_middles[i] @ result.poses[z_name]
    plate_pts = target.points if target is not None and hasattr(target, "points") else obs.points_cal
    predicted = project(cam, chain, plate_pts)
    outline = project(cam, chain, plate_outline(target, obs.points_cal))
    axes_len = 0.4 * float(np.max(np.ptp(plate_pts[:, :2], axis=0))) if len(plate_pts) > 1 else 0.02
    ax_pts = project(cam, chain, np.array([[0, 0, 0], [axes_len, 0, 0], [0, axes_len, 0]], dtype=float))
    axes_px = tuple(ax_pts) if ax_pts is not None and len(ax_pts) == 3 else None
    if i in residual_of:
        k = residual_of[i]
        residual = result.residuals[k]
        outliers = result.outlier_points[k]
        rms = math.sqrt(np.mean(np.sum(residual**2, axis=1)))
        status = ""
    else:  # a dropped image: its residuals against the final chain
        proj = project(cam, chain, obs.points_cal, keep_all=True)
        residual = proj - obs.pixels
        outliers = np.zeros(0, dtype=int)
        rms = math.sqrt(np.nanmean(np.sum(residual**2, axis=1)))
        residual = np.nan_to_num(residual)
        status = " - DROPPED (does not fit the others)"
    bad = dropped or i in outlier_set
    if i in outlier_set and not dropped:
        status = " - does not fit the others"
    caption = f"{i}: {name} - {obs.num_points} marks, RMS {rms:.3g} px{status}"
    png = overlay_png(image, cam, obs, residual, predicted, outline, axes_px, caption, scale, outliers, bad)
    return png, caption, bad


def _ascii(text: str) -> str:
    return text.encode("ascii", "replace").decode("ascii")


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)[:60]


def overlay_png(
    image, camera, obs, residual, predicted, outline_px, axes_px, title: str, scale: float, outliers, bad: bool
) -> bytes:
    """The plate drawn over one image (HALCON's disp_caltab), with marks and magnified residual vectors, as PNG.

    Parameters
    ----------
    image : (H, W) or (H, W, 3) uint8 RGB ndarray or None
        The image (None: an empty grey frame of the camera's size).
    camera : CameraModel
    obs : Observation
        The marks (``pixels``, (N, 2)).
    residual : (N, 2) float
        Predicted minus measured, pixels.
    predicted, outline_px : (K, 2) float or None
        The plate's points and outline projected through the chain, pixels.
    axes_px : tuple of three (2,) or None
        The plate's origin and the ends of its x and y axes, pixels.
    title : str
    scale : float
        The residual vectors' magnification.
    outliers : sequence of int
        Indices of the outlier marks.
    bad : bool
        Title in red.
    """
    import cv2

    w, h = int(camera.width), int(camera.height)
    f = min(1.0, _OVERLAY_WIDTH / w)
    W, H = int(round(w * f)), int(round(h * f))
    canvas = _canvas(image, W, H)
    _draw_plate(
        canvas, f, obs, residual, predicted, outline_px, axes_px, scale, outliers, measured_on_image=image is not None
    )
    ok, data = cv2.imencode(".png", np.vstack([_title_band(title, W, bad), canvas, _legend_band(W, scale, outliers)]))
    if not ok:  # pragma: no cover
        raise RuntimeError("PNG encoding failed")
    return data.tobytes()


def _canvas(image, W: int, H: int) -> np.ndarray:
    """The image as BGR at the shown size, or an empty grey frame with a note."""
    import cv2

    if image is not None:
        img = np.asarray(image)
        if img.ndim == 2:
            img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        else:
            img = cv2.cvtColor(img[:, :, :3], cv2.COLOR_RGB2BGR)
        if img.shape[:2] != (H, W):
            img = cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA)
        return img.copy()
    canvas = np.full((H, W, 3), 238, np.uint8)
    cv2.putText(
        canvas,
        "no image file: marks and residual vectors only",
        (10, H - 12),
        _FONT,
        0.5,
        (110, 110, 110),
        1,
        cv2.LINE_AA,
    )
    return canvas


def _draw_plate(
    canvas, f: float, obs, residual, predicted, outline_px, axes_px, scale: float, outliers, measured_on_image: bool
) -> None:
    """Outline, predicted marks, measured marks, residual vectors, outliers and the plate's axes, in that order."""
    import cv2

    one = float(1 << _SHIFT)

    def q(p):  # image pixel -> canvas fixed point
        p = np.asarray(p, dtype=float)
        return np.round(((p + 0.5) * f - 0.5) * one).astype(np.int32)

    aa = cv2.LINE_AA
    if outline_px is not None and len(outline_px) > 1:
        cv2.polylines(canvas, [q(outline_px).reshape(-1, 1, 2)], True, _CV["outline"], 2, aa, _SHIFT)
    pix = np.asarray(obs.pixels, dtype=float)
    if len(pix) > 1:  # mark glyphs scale with the marks' spacing in the shown image
        d = np.sqrt(np.sum((pix[:, None] - pix[None]) ** 2, axis=2)) if len(pix) <= 1500 else None
        if d is not None:
            np.fill_diagonal(d, np.inf)
            spacing = float(np.median(d.min(axis=1))) * f
        else:
            spacing = 20.0
        r = float(np.clip(0.16 * spacing, 3.0, 9.0))
    else:
        r = 4.0
    if predicted is not None:
        for p in q(predicted):
            cv2.circle(canvas, (int(p[0]), int(p[1])), int(r * one), _CV["predicted"], 1, aa, _SHIFT)
    arm = r * 0.9 * one
    measured = _CV["measured"] if measured_on_image else (0, 120, 230)  # yellow on images, orange on the grey canvas
    for p in q(pix):
        x, y = int(p[0]), int(p[1])
        cv2.line(canvas, (int(x - arm), y), (int(x + arm), y), measured, 1, aa, _SHIFT)
        cv2.line(canvas, (x, int(y - arm)), (x, int(y + arm)), measured, 1, aa, _SHIFT)
    tips = q(pix + scale * np.asarray(residual, dtype=float))
    for a, b in zip(q(pix), tips):
        cv2.line(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), _CV["residual"], 2, aa, _SHIFT)
    for k in np.asarray(outliers, dtype=int):
        c = q(pix[k])
        half = int(1.8 * r * one)
        cv2.rectangle(
            canvas,
            (int(c[0]) - half, int(c[1]) - half),
            (int(c[0]) + half, int(c[1]) + half),
            _CV["outlier"],
            2,
            aa,
            _SHIFT,
        )
    if axes_px is not None:
        o = np.asarray(axes_px[0], dtype=float)
        for end, key in ((axes_px[1], "x"), (axes_px[2], "y")):
            a, b = q(o), q(end)
            cv2.arrowedLine(canvas, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), _CV[key], 2, aa, _SHIFT, 0.15)
            tip = (o + 1.2 * (np.asarray(end, dtype=float) - o) + 0.5) * f - 0.5
            cv2.putText(canvas, key, (int(tip[0]) - 5, int(tip[1]) + 5), _FONT, 0.6, _CV[key], 2, aa)


def _title_band(title: str, W: int, bad: bool) -> np.ndarray:
    """The white band above the image with the caption (red and bold for a bad image)."""
    import cv2

    top = np.full((34, W, 3), 255, np.uint8)
    cv2.putText(
        top,
        _ascii(title)[: max(20, W // 8)],
        (8, 23),
        _FONT,
        0.55,
        _CV["bad"] if bad else _CV["text"],
        2 if bad else 1,
        cv2.LINE_AA,
    )
    return top


def _legend_band(W: int, scale: float, outliers) -> np.ndarray:
    """The white band below the image with the legend of the glyphs."""
    import cv2

    aa = cv2.LINE_AA
    legend = [
        ("outline", "plate outline (calibrated chain)"),
        ("predicted", "marks predicted by the chain"),
        ("measured", "measured marks"),
        ("residual", f"residual (predicted - measured) x {scale:.3g}"),
    ]
    if len(outliers):
        legend.append(("outlier", "outlier marks (> 3.7 sigma)"))
    rows = [legend[:3], legend[3:]]
    foot = np.full((26 * len(rows) + 6, W, 3), 255, np.uint8)
    for j, row in enumerate(rows):
        x = 10
        y = 20 + 26 * j
        for key, text in row:
            if key == "predicted":
                cv2.circle(foot, (x + 9, y - 5), 5, _CV[key], 1, aa)
            elif key == "measured":
                cv2.line(foot, (x + 3, y - 5), (x + 15, y - 5), _CV[key], 2, aa)
                cv2.line(foot, (x + 9, y - 11), (x + 9, y + 1), _CV[key], 2, aa)
            elif key == "outlier":
                cv2.rectangle(foot, (x + 3, y - 11), (x + 15, y + 1), _CV[key], 2, aa)
            else:
                cv2.line(foot, (x, y - 5), (x + 18, y - 5), _CV[key], 2, aa)
            cv2.putText(foot, text, (x + 24, y), _FONT, 0.45, _CV["text"], 1, aa)
            x += 24 + cv2.getTextSize(text, _FONT, 0.45, 1)[0][0] + 22
    return foot
