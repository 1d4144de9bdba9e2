"""Gross errors of single marks: found by each image's own plate pose fit, screened from the calibration.

A mark far off where its image's other marks put it (a detector that picked a reflection, a wrongly numbered
corner) pulls the whole calibration: one mark 700 px off among 12 images x 49 marks moved the camera pose by
0.8-1.1 deg. Such a mark is found without the robot poses, so that neither a robot error nor the hand-eye chain
can hide or imitate it:

1. **Each image alone.** Its plate pose ``cam_H_cal`` is fitted to its marks (PnP, then Gauss-Newton on the pixel
   residuals through the camera model), and each mark's *deleted residual* is computed: how far the mark lies
   from where the fit of the image's *other* marks puts it, ``r_del = (I - H_kk)^-1 r_k`` (``H_kk`` the mark's
   2 x 2 block of the fit's hat matrix: exact for the linearised fit), pixels. A gross mark cannot pull its own
   prediction.
2. **The scale.** ``s = q90 / sqrt(2 ln 10)``: the 90 % quantile of all tested marks' deleted residual norms, as
   the sigma of a 2-D Gaussian whose norm has that quantile (at least ``MIN_SCALE_PX``). A quantile so low is not
   moved by a few gross marks, and on real data, whose residuals have heavier tails than a Gaussian (uncorrected
   distortion at the plate's corners), it follows the data's own spread.
3. **The test.** A mark is gross when its deleted residual exceeds ``GROSS_SIGMAS`` = 20 such sigmas. Per image,
   the worst mark beyond it is screened and the image refitted without it, one at a time (a gross mark inflates
   its neighbours' residuals through the fit: they are judged again without it), at most a quarter of an image's
   marks and never below ``MIN_MARKS`` left; the scale is recomputed after each round.

False alarms (measured, docs/quality.md "Gross marks"): a 2-D Gaussian norm exceeds 20 of its sigmas with
probability exp(-200); the real sets' largest deleted residuals are 2.2-9.9 such sigmas (rct_test_set_10x10's
corner marks, under nominal intrinsics without distortion, the largest), so the test has at least a 2x margin on
every healthy set. Only images with at least ``MIN_MARKS`` marks are tested (fewer leave too little redundancy to
say which mark is wrong); a telecentric camera is not tested (no perspective PnP).

Screened marks keep their place in the problem: :func:`graphcal.calibrate` gives them weight 0 in every fit (their
residuals are still reported) and names each in a 'gross-mark' diagnostic of severity error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import gtsam
import numpy as np

from graphcal.diagnostics import Diagnostic
from graphcal.errors import GraphcalError
from graphcal.robust import MIN_SCALE_PX

__all__ = [
    "GROSS_SIGMAS",
    "MIN_MARKS",
    "GrossMark",
    "MarkScreen",
    "screen_marks",
    "screen_problem",
]

#: A mark whose deleted residual exceeds this many sigmas (module docstring, step 2) is a gross error.
GROSS_SIGMAS = 20.0
#: Images with fewer marks are not tested.
MIN_MARKS = 8
# At most this fraction of an image's marks is screened (more is a failed detection of the image, which the
# per-image tests of the calibration name).
_MAX_SCREENED_FRACTION = 0.25
# The 90 % quantile of the norm of a 2-D standard Gaussian.
_Q90 = math.sqrt(2.0 * math.log(10.0))
_GN_ITERATIONS = 30


@dataclass(frozen=True)
class GrossMark:
    """One screened mark.

    Attributes
    ----------
    image : int
        The image's index (as the caller numbered the images).
    mark : int
        The mark's row in the image's marks (``Observation.pixels``).
    pixel : (float, float)
        Where it was measured, pixels (x = column, y = row).
    residual_px : float
        Its distance from where the image's other marks put it, pixels.
    sigmas : float
        The same in the screen's sigmas (``residual_px / MarkScreen.scale_px``).
    """

    image: int
    mark: int
    pixel: tuple
    residual_px: float
    sigmas: float


@dataclass(frozen=True)
class MarkScreen:
    """What :func:`screen_marks` found.

    Attributes
    ----------
    marks : tuple of GrossMark
        The screened marks, by image then mark.
    scale_px : float
        The scale ``s`` the test used, pixels (module docstring); NaN when no image was tested.
    threshold_px : float
        ``GROSS_SIGMAS * scale_px``, pixels.
    tested : tuple of int
        The images tested (enough marks, a plate pose found).
    largest_sigmas : float
        The largest deleted residual of a mark that was kept, in sigmas (how close a clean mark came to the
        threshold); NaN when no image was tested.
    """

    marks: tuple = ()
    scale_px: float = math.nan
    threshold_px: float = math.nan
    tested: tuple = ()
    largest_sigmas: float = math.nan

    def by_image(self) -> dict:
        """{image: tuple of screened mark rows}."""
        out: dict = {}
        for m in self.marks:
            out.setdefault(m.image, []).append(m.mark)
        return {i: tuple(v) for i, v in out.items()}

    def diagnostics(self) -> list[Diagnostic]:
        """One 'gross-mark' diagnostic (severity error) per image with screened marks, naming them."""
        out = []
        for image, rows in self.by_image().items():
            marks = [m for m in self.marks if m.image == image]
            listed = "; ".join(
                f"mark {m.mark} by {m.residual_px:.3g} px ({m.sigmas:.0f} sigma; measured at ({m.pixel[0]:.1f}, "
                f"{m.pixel[1]:.1f}) px)"
                for m in marks
            )
            one = len(marks) == 1
            out.append(
                Diagnostic(
                    "gross-mark",
                    "error",
                    "In {image[0]}, " + ("a mark lies" if one else f"{len(marks)} marks lie") + " far from where the "
                    "image's other marks put " + ("it" if one else "them") + ": " + listed + " (sigma {scale:.3g} px, "
                    "gross beyond {threshold:.3g} px). A mis-detected mark (a reflection, a wrongly numbered corner)? "
                    + "The calibration leaves "
                    + ("it" if one else "them")
                    + " out: check the detection in this image, or leave the image out.",
                    images=(image,),
                    parameters={
                        "marks": list(rows),
                        "residual_px": [m.residual_px for m in marks],
                        "sigmas": [m.sigmas for m in marks],
                        "pixels": [list(m.pixel) for m in marks],
                        "scale": self.scale_px,
                        "threshold": self.threshold_px,
                    },
                )
            )
        return out


class _ImageFit:
    """One image's own plate pose fit, pixel residuals and deleted residuals, with some marks left out."""

    def __init__(self, camera, points_cal: np.ndarray, pixels: np.ndarray, pose: np.ndarray):
        self.camera, self.points, self.pixels = camera, points_cal, pixels
        self.active = np.ones(len(points_cal), dtype=bool)
        self.pose = pose
        self.refit()

    def refit(self) -> None:
        """Gauss-Newton on the active marks' pixel residuals from the current pose; then the deleted residuals."""
        for _ in range(_GN_ITERATIONS):
            r, j = self._linearised()
            a, b = j[self.active].reshape(-1, 6), r[self.active].reshape(-1)
            step = np.linalg.lstsq(a, b, rcond=None)[0]
            self.pose = gtsam.Pose3.Expmap(step).matrix() @ self.pose
            if np.max(np.abs(step)) < 1e-12:
                break
        r, j = self._linearised()
        self.residuals = r  # (N, 2): measured minus projected, pixels
        # Deleted residuals: (I - H_kk)^-1 r_k for the marks in the fit; a mark left out is predicted as it is.
        a = j[self.active].reshape(-1, 6)
        inverse = np.linalg.pinv(a.T @ a, rcond=1e-12, hermitian=True)
        hat = np.einsum("nik,kl,njl->nij", j, inverse, j)  # (N, 2, 2) diagonal blocks of the hat matrix
        lever = np.eye(2) - np.where(self.active[:, None, None], hat, 0.0)
        deleted = np.linalg.solve(lever, r[:, :, None])[:, :, 0]
        self.deleted = np.linalg.norm(deleted, axis=1)

    def _linearised(self) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (N, 2) and their Jacobian (N, 2, 6) with respect to a left perturbation [rot, trans] of the
        plate pose (camera frame)."""
        p = self.points @ self.pose[:3, :3].T + self.pose[:3, 3]
        projected, jp = self.camera.project_with_jacobian(p, check=False)
        skew = np.zeros((len(p), 3, 3))
        skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -p[:, 2], p[:, 1], -p[:, 0]
        skew[:, 1, 0], skew[:, 2, 0], skew[:, 2, 1] = p[:, 2], -p[:, 1], p[:, 0]
        dp = np.concatenate([-skew, np.broadcast_to(np.eye(3), (len(p), 3, 3))], axis=2)  # d p_cam / d [rot, trans]
        return self.pixels - projected, np.einsum("nij,njk->nik", jp, dp)


def screen_marks(camera, points_cal: Sequence, pixels: Sequence, images: Sequence[int] | None = None) -> MarkScreen:
    """Find the gross marks of a set of images (module docstring).

    Parameters
    ----------
    camera : graphcal.cameras.CameraModel
        The images' camera (a telecentric camera is not tested: an empty screen).
    points_cal : sequence of (N_i, 3) float
        Per image, the plate's points (plate frame, any length unit).
    pixels : sequence of (N_i, 2) float
        Per image, their measured marks, pixels (x = column, y = row).
    images : sequence of int, optional
        How the caller numbers the images (default 0, 1, ...); the screen's ``image`` fields use it.

    Returns
    -------
    MarkScreen
    """
    from graphcal.initialize import plate_poses_from_marks

    images = list(range(len(points_cal))) if images is None else [int(i) for i in images]
    if camera is None or camera.is_telecentric:
        return MarkScreen()
    fits = {}
    for index, pts, pix in zip(images, points_cal, pixels):
        pts, pix = np.asarray(pts, dtype=float), np.asarray(pix, dtype=float)
        if len(pts) < MIN_MARKS:
            continue
        try:
            pose = plate_poses_from_marks(camera, [pts], [pix])[0]
            fit = _ImageFit(camera, pts, pix, pose)
        except (GraphcalError, np.linalg.LinAlgError):  # no plate pose: the image is not tested
            continue
        if np.all(np.isfinite(fit.deleted)):
            fits[index] = fit
    if not fits:
        return MarkScreen()
    scale = _scale(fits)
    for _ in range(max(len(f.points) for f in fits.values())):
        screened_any = False
        for fit in fits.values():
            cap = min(int(_MAX_SCREENED_FRACTION * len(fit.points)), len(fit.points) - MIN_MARKS)
            if int((~fit.active).sum()) >= cap:
                continue
            worst = int(np.argmax(np.where(fit.active, fit.deleted, -np.inf)))
            if fit.deleted[worst] > GROSS_SIGMAS * scale:
                fit.active[worst] = False
                fit.refit()
                screened_any = True
        if not screened_any:
            break
        scale = _scale(fits)
    marks = []
    kept = []
    for index, fit in fits.items():
        kept.append(fit.deleted[fit.active])
        for k in np.flatnonzero(~fit.active):
            marks.append(
                GrossMark(
                    index,
                    int(k),
                    (float(fit.pixels[k, 0]), float(fit.pixels[k, 1])),
                    float(fit.deleted[k]),
                    float(fit.deleted[k] / scale),
                )  # fmt: skip
            )
    return MarkScreen(
        marks=tuple(marks),
        scale_px=scale,
        threshold_px=GROSS_SIGMAS * scale,
        tested=tuple(fits),
        largest_sigmas=float(np.max(np.concatenate(kept))) / scale,
    )


def _scale(fits: dict) -> float:
    """The screen's sigma from the kept marks' deleted residuals, pixels (module docstring, step 2)."""
    deleted = np.concatenate([f.deleted[f.active] for f in fits.values()])
    return max(float(np.quantile(deleted, 0.9)) / _Q90, MIN_SCALE_PX)


def screen_problem(problem) -> MarkScreen:
    """:func:`screen_marks` of a :class:`graphcal.HandEyeProblem`'s images with marks (their problem indices)."""
    marks = list(problem.mark_images)
    obs = [problem.observations[i] for i in marks]
    return screen_marks(problem.camera, [o.points_cal for o in obs], [o.pixels for o in obs], images=marks)
