"""Gross errors of single marks: found by each image's own plate pose fit, screened from the calibration.

A mark far off where its image's other marks put it (a detector that picked a reflection, a wrongly numbered
corner) pulls the whole calibration: one mark 700 px off among 12 images x 49 marks moved the camera pose by
0.8-1.1 deg. Such a mark is found without the robot poses, so that neither a robot error nor the hand-eye chain
can hide or imitate it:

1. **Each image alone.** Its plate pose ``cam_H_cal`` is fitted to its marks (PnP, then Gauss-Newton on the pixel
   residuals through the camera model), and each mark's *deleted residual* is computed: how far the mark lies
   from where the fit of the image's *other* marks puts it, ``r_del = (I - H_kk)^-1 r_k`` (``H_kk`` the mark's
   2 x 2 block of the fit's hat matrix: exact for the linearised fit), pixels. The image is then refitted without
   the quarter of its marks with the largest deleted residuals (the *trimmed fit*: a few gross marks cannot pull
   it, nor inflate their neighbours' residuals through it): its *level* is the median residual of the marks it
   fitted, and the marks it left out are judged by their distance from it.
2. **The scale.** The common sigma ``s``: the 90 % quantile of the trimmed fits' residual norms, pooled over the
   typical images (a level within 3 times the median image's), as the sigma of a 2-D Gaussian whose smallest
   75 % of norms have that quantile (its 67.5 % quantile, ``1.4996 s``), at least ``MIN_SCALE_PX``. Neither a few
   gross marks nor an image whose marks all scatter moves it; on real data, whose residuals have heavier tails
   than a Gaussian (uncorrected distortion at the plate's corners), it follows the data's own spread. An image
   whose level is above the median image's is judged by ``s`` times that ratio: its marks scatter more (blur,
   distance), which is not a gross error of one of them.
3. **The test.** A mark is gross when its distance from its image's trimmed fit exceeds ``GROSS_SIGMAS`` = 20 of
   its image's sigmas. Per image and round such marks are screened (the worst first) and the image refitted
   without them, at most a quarter of an image's marks and never below ``MIN_MARKS`` left; the scales are
   recomputed after each round, until no mark is beyond.

False alarms (measured, docs/quality.md "Gross marks"): a 2-D Gaussian norm exceeds 20 of its sigmas with
probability exp(-200) (clean synthetic scenes: at most 5 sigma); on the real sets with marks the largest
test statistics are 3.2-6.5 such sigmas (the largest at the corners of a low-resolution camera with nominal
intrinsics without distortion), a margin of 3 times at least. Only images with at least ``MIN_MARKS`` marks are
tested (fewer leave too little redundancy to say which mark is wrong); a telecentric camera is not tested (no
perspective PnP).

Screened marks keep their place in the problem: :func:`graphcal.calibrate` gives them weight 0 in every fit (their
residuals are still reported) and names each in a 'gross-mark' diagnostic of severity error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from graphcal import _linalg
from graphcal.diagnostics import Diagnostic
from graphcal.errors import GraphcalError
from graphcal.robust import MIN_SCALE_PX
from graphcal.transforms import (
    _c_einsum,  # (np.einsum's arithmetic without its wrapper)
    left_perturbation_rows,
)
from graphcal.transforms import exp_se3 as _exp_se3

__all__ = [
    "GROSS_SIGMAS",
    "MIN_MARKS",
    "GrossMark",
    "MarkScreen",
    "screen_marks",
    "screen_observations",
    "screen_problem",
]

#: A mark farther than this many of its image's sigmas from its image's trimmed fit is a gross error (step 3).
GROSS_SIGMAS = 20.0
#: Images with fewer marks are not tested.
MIN_MARKS = 8
# At most this fraction of an image's marks is screened (more is a failed detection of the image, which the
# per-image tests of the calibration name).
_MAX_SCREENED_FRACTION = 0.25
# Images whose level is within this factor of the median image's set the common scale.
_TYPICAL_LEVEL = 3.0
# The probe leaves out this fraction of an image's marks, those with the largest deleted residuals.
_TRIM = 0.25
# The 90 % quantile of the smallest 75 % of the norms of a 2-D standard Gaussian: its 67.5 % quantile.
_Q_TRIMMED = math.sqrt(-2.0 * math.log(1.0 - 0.9 * (1.0 - _TRIM)))
# Gauss-Newton steps per fit, at most: each starts at a pose near its minimum (PnP, or the fit of more marks).
_GN_ITERATIONS = 4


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
        Its distance from where the image's other marks put it (the image's final fit, which left it out), pixels.
    sigmas : float
        The same in its image's sigmas (``residual_px / MarkScreen.image_scales[image]``).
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
        The common sigma (module docstring, step 2), pixels; NaN when no image was tested.
    threshold_px : float
        ``GROSS_SIGMAS * scale_px``, pixels.
    tested : tuple of int
        The images tested (enough marks, a plate pose found).
    largest_sigmas : float
        The largest test statistic of a mark that was kept (its distance from its image's trimmed fit, in its
        image's sigmas): how close a clean mark came to the threshold; NaN when no image was tested.
    image_scales : dict of int to float
        Each tested image's sigma, pixels: the common one, or larger for an image whose marks scatter more
        (module docstring, step 2).
    poses : dict of int to (4, 4) float
        Each tested image's own plate pose fit ``cam_H_cal`` to the marks kept (length unit of the plate
        points): where the calibration's own fits of the images start (:func:`graphcal.budget.image_systems`).
    """

    marks: tuple = ()
    scale_px: float = math.nan
    threshold_px: float = math.nan
    tested: tuple = ()
    largest_sigmas: float = math.nan
    image_scales: dict = field(default_factory=dict)
    poses: dict = field(default_factory=dict)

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
                        "scale": self.image_scales.get(image, self.scale_px),
                        "threshold": GROSS_SIGMAS * self.image_scales.get(image, self.scale_px),
                    },
                )
            )
        return out


class _ImageFits:
    """The images' own plate pose fits, all in one batch (their marks padded to a common count): per image its
    pose, pixel residuals and deleted residuals with some marks left out, and its worst mark's probe, the fit
    without the quarter of its marks with the largest deleted residuals. Each image's arithmetic is its own:
    the batch only runs the images' small fits together.

    State, per image (rows; columns the marks, padding beyond ``counts``): ``active`` (M, N) the marks in the
    fit, ``pose`` (M, 4, 4), ``deleted`` (M, N) deleted residual norms, pixels; the probe's ``level`` (M,),
    ``kept`` (M, N) the marks it fitted, ``norms`` (M, N) the residual norms of its fit, ``judged`` (M, N)
    the distances of the marks it left out (-inf for the others), ``worst`` (M,) and ``worst_residual`` (M,).
    """

    def __init__(self, camera, points_cal: list, pixels: list, poses: np.ndarray):
        self.camera = camera
        self.counts = np.array([len(p) for p in points_cal])
        m, n = len(points_cal), int(self.counts.max())
        self.mask = np.arange(n)[None, :] < self.counts[:, None]
        if (self.counts == n).all():  # (no padding)
            self.points, self.pixels = np.array(points_cal, dtype=float), np.array(pixels, dtype=float)
        else:
            self.points, self.pixels = np.empty((m, n, 3)), np.empty((m, n, 2))
            for i, (pts, pix) in enumerate(zip(points_cal, pixels)):
                # Padding repeats the image's first mark (it projects like a real one) and is never in a fit.
                self.points[i], self.pixels[i] = pts[0], pix[0]
                self.points[i, : len(pts)], self.pixels[i, : len(pix)] = pts, pix
        # Homogeneous points (M, N, 4), and as coordinate planes (M, 4, N): a pose's camera coordinates of the
        # points are one product.
        self._points_h = np.ones((m, n, 4))
        self._points_h[:, :, :3] = self.points
        self._points_planar = np.ascontiguousarray(self._points_h.transpose(0, 2, 1))
        # The marks as coordinate planes (2, M, N): a residual coordinate is one flat difference.
        self._pixel_planes = np.ascontiguousarray(self.pixels.transpose(2, 0, 1))
        self.active = self.mask.copy()
        self.deleted, self.judged = np.empty((m, n)), np.empty((m, n))
        self.level, self.worst_residual = np.empty(m), np.empty(m)
        self.worst = np.zeros(m, dtype=int)
        self.kept, self.norms = np.zeros((m, n), dtype=bool), np.empty((m, n))
        self._probe_pose = np.empty((m, 4, 4))
        every = np.arange(m)
        normal = np.empty((m, 6, 6))
        self.pose, residuals, jacobian = self._solve(every, self.active, np.asarray(poses, dtype=float),
                                                     normals=normal)  # fmt: skip
        self._deleted(every, residuals, jacobian, normal)
        self.probe(every, (residuals, jacobian))

    def take(self, rows: np.ndarray) -> _ImageFits:
        """The fits of the images ``rows`` only (positions in this batch)."""
        out = object.__new__(_ImageFits)
        out.camera = self.camera
        for name in ("counts", "mask", "points", "_points_h", "_points_planar", "pixels", "active", "deleted",
                     "judged", "level", "worst_residual", "worst", "_probe_pose", "pose", "kept", "norms"):  # fmt: skip
            setattr(out, name, getattr(self, name)[rows].copy())
        out._pixel_planes = self._pixel_planes[:, rows].copy()
        return out

    def finite(self) -> np.ndarray:
        """(M,) whether each image's deleted residuals and worst probed residual are finite."""
        finite = np.logical_and.reduce(np.isfinite(np.where(self.mask, self.deleted, 0.0)), axis=1)
        return finite & np.isfinite(self.worst_residual)

    def probe(self, rows: np.ndarray, linearised: tuple | None = None) -> None:
        """The images ``rows`` refitted to their active marks but the quarter with the largest deleted residuals
        (so that a few gross marks cannot pull them): their level, the median residual norm of the marks fitted
        (pixels), and the worst mark left out, with its distance from that fit (pixels). ``linearised``: their
        residuals and Jacobian at their current fit, as :meth:`_solve` returned them (its first step's)."""
        # (rows are distinct and ascending: as many as the images are every image, its arrays read as they are)
        whole = len(rows) == len(self.active)
        active, pose_now = (self.active, self.pose) if whole else (self.active[rows], self.pose[rows])
        order = np.argsort(np.where(active, self.deleted if whole else self.deleted[rows], np.inf), axis=1,
                           kind="stable")  # fmt: skip
        n_active = np.add.reduce(active, axis=1)
        keep = np.maximum(n_active - np.ceil(_TRIM * n_active).astype(int), 6)  # per image, the marks fitted
        m, n = active.shape
        if np.minimum.reduce(keep) == np.maximum.reduce(keep):  # (as a rule) the kept marks gathered: no weights
            # The first keep of each image's order, by mark (image by image, each in its own order); gathered by
            # np.take (a third of fancy indexing's time here, the same copies)
            at = (np.sort(order[:, : int(keep[0])], axis=1) + (np.arange(m) * n)[:, None]).reshape(-1)
            kept = np.zeros(m * n, dtype=bool)
            kept[at] = True
            kept = kept.reshape(m, n)
            planar = np.take((self._points_h if whole else self._points_h[rows]).reshape(m * n, 4), at, axis=0)
            marks = (np.ascontiguousarray(planar.reshape(m, -1, 4).transpose(0, 2, 1)),
                     np.take((self._pixel_planes if whole else self._pixel_planes[:, rows]).reshape(2, m * n), at,
                             axis=1).reshape(2, m, -1))  # fmt: skip
            if linearised is not None:
                linearised = (np.take(linearised[0].reshape(m * n, 2), at, axis=0).reshape(m, -1, 2),
                              np.take(linearised[1].reshape(m * n, 12), at, axis=0).reshape(m, -1, 2, 6))  # fmt: skip
            pose, _, _ = self._solve(rows, None, pose_now, linearised, jacobian=False, marks=marks, residuals=False)
            self._probe_pose[rows] = pose
            residuals = self._linearised(rows, pose, jacobian=False)[0]  # (every mark's, the judged ones too)
        else:
            kept = np.zeros((m, n), dtype=bool)  # the first keep of each image's order
            kept[np.arange(m)[:, None], order] = np.arange(n)[None, :] < keep[:, None]
            self._probe_pose[rows], residuals, _ = self._solve(rows, kept, pose_now, linearised, False)
        r0, r1 = residuals[..., 0], residuals[..., 1]
        # (np.linalg.norm's arithmetic, as a sum of the two squares: a reduction over an axis of two costs 20 us)
        norms = np.sqrt(r0 * r0 + r1 * r1)
        judged = np.where(active & ~kept, norms, -np.inf)  # the marks left out: their distances
        self.judged[rows] = judged
        worst = np.argmax(judged, axis=1)
        self.worst[rows] = worst
        self.worst_residual[rows] = norms[np.arange(m), worst]
        # The median of each image's kept norms (np.median's: the middle one, or the mean of the middle two).
        ordered = np.sort(np.where(kept, norms, np.inf), axis=1)
        count, images = np.add.reduce(kept, axis=1), np.arange(m)
        low, high = ordered[images, (count - 1) // 2], ordered[images, count // 2]
        self.level[rows] = np.where(count % 2 == 1, low, (low + high) / 2)
        self.kept[rows], self.norms[rows] = kept, norms

    def screen_beyond(self, thresholds: np.ndarray, caps: np.ndarray) -> bool:
        """Leave out, per image, the marks its probe judged beyond its ``thresholds`` (pixels), the worst first,
        until its ``caps`` marks are out; refit those images and probe them again. Whether any was left out."""
        beyond = self.judged > thresholds[:, None]
        changed = []
        for i in np.flatnonzero(beyond.any(axis=1)).tolist():  # (most images have no mark beyond)
            judged = self.judged[i]
            order = [int(k) for k in np.argsort(-judged, kind="stable") if judged[k] > thresholds[i]]
            order = order[: max(int(caps[i]) - int((self.mask[i] & ~self.active[i]).sum()), 0)]
            if order:
                self.active[i, order] = False
                changed.append(i)
        if not changed:
            return False
        rows = np.array(changed)
        normal = np.empty((len(rows), 6, 6))
        self.pose[rows], residuals, jacobian = self._solve(rows, self.active[rows], self._probe_pose[rows],
                                                           normals=normal)  # fmt: skip
        self._deleted(rows, residuals, jacobian, normal)
        self.probe(rows, (residuals, jacobian))
        return True

    def _deleted(self, rows: np.ndarray, residuals: np.ndarray, jacobian: np.ndarray,
                 normal: np.ndarray | None = None) -> None:  # fmt: skip
        """Deleted residual norms of the images ``rows``: ``(I - H_kk)^-1 r_k`` for the marks in the fit; a mark
        left out is predicted as it is. ``normal``: the fit's normal matrices ``J^T J`` of its active marks
        (:meth:`_solve`'s ``normals``), when the caller has them."""
        active = self.active if len(rows) == len(self.active) else self.active[rows]  # (every image: as it is)
        m, n = active.shape
        every = bool(np.logical_and.reduce(active, axis=None))  # (then the masks below would change nothing: skipped)
        if normal is None:
            a = jacobian.reshape(m, -1, 6)
            a = a if every else np.where(active[:, :, None, None], jacobian, 0.0).reshape(m, -1, 6)
            normal = a.transpose(0, 2, 1) @ a
        inverse = _pinv_spd(normal, rcond=1e-12)
        # The (2, 2) diagonal blocks of the hat matrix, J_k P J_k^T, entry by entry: (J P) is one product per image;
        # the blocks are symmetric (P is), their off-diagonal entry formed once.
        spread = (jacobian.reshape(m, -1, 6) @ inverse).reshape(m, n, 2, 6)
        h01 = _c_einsum("mnc,mnc->mn", spread[:, :, 0], jacobian[:, :, 1])
        h = [[_c_einsum("mnc,mnc->mn", spread[:, :, 0], jacobian[:, :, 0]), h01],
             [h01, _c_einsum("mnc,mnc->mn", spread[:, :, 1], jacobian[:, :, 1])]]  # fmt: skip
        if not every:
            on = active.astype(float)
            h = [[h_ij * on for h_ij in row] for row in h]
        # (I - H_kk) x = r_k, by Cramer's rule (LU's verdict kept: an exactly singular block is an error)
        l00, l01, l10, l11 = 1.0 - h[0][0], -h[0][1], -h[1][0], 1.0 - h[1][1]
        det = l00 * l11 - l01 * l10
        if not np.logical_and.reduce(det, axis=None):
            raise np.linalg.LinAlgError("Singular matrix")
        r0, r1 = residuals[..., 0].copy(), residuals[..., 1].copy()  # (flat: the products below are flat passes)
        x0, x1 = (l11 * r0 - l01 * r1) / det, (l00 * r1 - l10 * r0) / det
        self.deleted[rows] = np.sqrt(x0 * x0 + x1 * x1)

    def _solve(self, rows: np.ndarray, active: np.ndarray | None, pose: np.ndarray, linearised: tuple | None = None,
               jacobian: bool = True, marks: tuple | None = None, residuals: bool = True,
               normals: np.ndarray | None = None):  # fmt: skip
        """Gauss-Newton on the ``active`` (M, N) marks' pixel residuals of the images ``rows`` from ``pose``
        (M, 4, 4), each image until its own step is negligible: (pose, residuals (M, N, 2) measured minus
        projected, pixels, their Jacobian (M, N, 2, 6), or None without ``jacobian``). ``linearised``: the
        residuals and Jacobian at ``pose``, when the caller has them (another fit of the same images ended there).
        ``marks``: (plate points (M, 4, K) as homogeneous coordinate planes, pixels as planes (2, M, K)) of the images
        ``rows`` to fit instead of theirs (all of them active: ``active`` None). Without ``residuals`` only the
        pose is returned (residuals and Jacobian None): the caller evaluates other marks at it. ``normals``
        (M, 6, 6), with
        ``jacobian``: filled with the normal matrices ``J^T J`` of the active marks' Jacobian returned (for
        :meth:`_deleted`: the products the steps formed, not formed again).

        An image whose step fell below 1e-9 (rad and length unit) takes it, and its residuals are moved by the
        linearisation that gave it (``r - J step``: off the residuals at the new pose by the step squared, about
        1e-18), its Jacobian kept (off by the step, relative): no linearisation more. Only an image still moving
        after ``_GN_ITERATIONS`` steps is linearised again."""
        pose = pose.copy()
        m, n = len(rows), self.points.shape[1] if marks is None else marks[1].shape[1]
        out_r = np.empty((m, n, 2))
        out_j = np.empty((m, n, 2, 6)) if jacobian else None
        moving = np.arange(m)  # positions (in rows) of the images still moving
        # A weight of one leaves a product as it is: with every mark active the products are skipped.
        weight = (
            None
            if active is None or np.logical_and.reduce(active, axis=None)
            else active[:, :, None, None].astype(float)
        )

        def linearised_at(at: np.ndarray, pose: np.ndarray, jacobian: bool = True) -> tuple:
            """The linearisation of the images at positions ``at`` of ``rows``."""
            return (
                self._linearised(rows[at], pose, jacobian)
                if marks is None
                else self._linearised(at, pose, jacobian, marks)
            )

        for k in range(_GN_ITERATIONS):
            every = len(moving) == m  # (whole arrays instead of index copies)
            if k or linearised is None:
                r, j = linearised_at(moving, pose if every else pose[moving])
            else:
                r, j = linearised
            j_flat = j.reshape(len(r), -1, 6)
            if weight is None:
                a, b = j_flat, r.reshape(len(r), -1, 1)
            else:
                w = weight if every else weight[moving]
                a = (j * w).reshape(len(r), -1, 6)
                b = (r * w[..., 0]).reshape(len(r), -1, 1)
            at = a.transpose(0, 2, 1)
            # (A copy as the second factor: numpy's matmul then takes BLAS's gemm instead of syrk for the same
            # data, a third faster here and the same products: measured bit for bit, tests/test_r2screen.py.)
            normal = at @ a.copy()
            step = _normal_step(normal, at @ b)
            if every:
                pose = _exp_se3(step) @ pose
            else:
                pose[moving] = _exp_se3(step) @ pose[moving]
            done = np.maximum.reduce(np.abs(step), axis=1) < 1e-9  # rad and length unit (np.max's reduction)
            if np.logical_or.reduce(done):
                if not residuals:  # (the caller evaluates its marks at the poses: nothing to move or keep)
                    moving = moving[~done]
                    if not len(moving):
                        return pose, None, None
                    continue
                every_done = bool(np.logical_and.reduce(done))
                stop = moving[done] if not every_done else moving
                moved = r - (j_flat @ step[:, :, None]).reshape(r.shape)  # (every mark's: the fit predicts all)
                if every_done and every:
                    if normals is not None:
                        normals[:] = normal
                    return pose, moved, j if jacobian else None
                out_r[stop] = moved[done]
                if jacobian:
                    out_j[stop] = j[done]
                if normals is not None:
                    normals[stop] = normal[done]
                moving = moving[~done]
                if not len(moving):
                    return pose, out_r, out_j
        if not residuals:
            return pose, None, None
        # The images the iteration cap stopped: linearised at their last pose
        r, j = linearised_at(moving, pose[moving], jacobian)
        out_r[moving] = r
        if jacobian:
            out_j[moving] = j
        if normals is not None:
            a = (j if weight is None else j * weight[moving]).reshape(len(r), -1, 6)
            normals[moving] = a.transpose(0, 2, 1) @ a
        return pose, out_r, out_j

    def _linearised(self, rows: np.ndarray, pose: np.ndarray, jacobian: bool = True, marks: tuple | None = None
                    ) -> tuple:  # fmt: skip
        """Residuals (M, N, 2) and their Jacobian (M, N, 2, 6) (None without ``jacobian``) of the images ``rows``
        at plate poses ``pose`` (M, 4, 4) with respect to a left perturbation [rot, trans] of the plate pose
        (camera frame): a point moves by ``w x p + v``, so a pixel row ``a`` of ``d pixel / d p`` gives
        ``[p x a, a]``. ``marks``: other marks (:meth:`_solve`'s), ``rows`` their rows."""
        planar, measured = (self._points_planar, self._pixel_planes) if marks is None else marks
        m, n = len(rows), planar.shape[2]
        if m < len(planar):  # (all of them: the arrays as they are, no copies)
            planar, measured = planar[rows], measured[:, rows]
        # Coordinate planes (each coordinate of all points contiguous: every product below is one flat pass).
        planes = (pose[:, :3] @ planar).transpose(1, 0, 2).reshape(3, -1)
        x, y, z = planes
        pixels, jp, _ = self.camera.project_planes(x, y, z, jacobian)  # (2, K), (6, K): d pixel_k / d p_i, 3 k + i
        residuals = np.empty((m, n, 2))  # (each coordinate a flat difference of planes, assigned interleaved)
        residuals[..., 0] = measured[0] - pixels[0].reshape(m, n)
        residuals[..., 1] = measured[1] - pixels[1].reshape(m, n)
        if not jacobian:
            return residuals, None
        rows_j = left_perturbation_rows(x, y, z, jp)  # (2, 6, K)
        return residuals, np.ascontiguousarray(rows_j.transpose(2, 0, 1)).reshape(m, n, 2, 6)


def _pinv_spd(normal: np.ndarray, rcond: float) -> np.ndarray:
    """``pinv(normal, rcond, hermitian=True)`` of (M, 6, 6) normal matrices by their inverse when
    ``||N||_F ||N^-1||_F`` (at least the condition number) is below ``1 / rcond`` for every image, so that no
    eigenvalue is under the cut-off (one LU per image instead of an eigendecomposition); the pseudo-inverse
    otherwise."""
    try:  # (numpy.linalg's gufunc and norm's arithmetic without their wrappers: the same bits)
        inverse = _linalg.inv(normal)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(normal, rcond=rcond, hermitian=True)
    condition = np.sqrt(np.add.reduce(normal * normal, axis=(1, 2))) * np.sqrt(
        np.add.reduce(inverse * inverse, axis=(1, 2))
    )
    if np.logical_and.reduce(condition < 1.0 / rcond):  # (False for NaN)
        return inverse
    return np.linalg.pinv(normal, rcond=rcond, hermitian=True)


def _normal_step(normal: np.ndarray, gradient: np.ndarray) -> np.ndarray:
    """(M, 6) Gauss-Newton steps of M images from their 6 x 6 normal equations ``normal`` (M, 6, 6) and
    ``gradient`` (M, 6, 1); least squares (lstsq's SVD cut-off) when some image's are singular."""
    try:  # (numpy.linalg.solve's gufunc without its wrapper: the same bits)
        return _linalg.solve(normal, gradient[..., 0])
    except np.linalg.LinAlgError:
        return (np.linalg.pinv(normal, rcond=6 * float(np.finfo(float).eps)) @ gradient)[..., 0]


def screen_marks(
    camera, points_cal: Sequence, pixels: Sequence, images: Sequence[int] | None = None, poses=None
) -> MarkScreen:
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
    poses : callable, optional
        ``poses(k)`` is the PnP plate pose (4, 4) of the k-th image listed, as
        :func:`graphcal.initialize.plate_poses_from_marks` gives it (the caller's cached one,
        :func:`graphcal.initialize.plate_pose_of`); default: computed here.

    Returns
    -------
    MarkScreen
    """
    images = list(range(len(points_cal))) if images is None else [int(i) for i in images]
    if camera is None or camera.is_telecentric:
        return MarkScreen()
    found = _image_fits(camera, images, points_cal, pixels, poses)
    if found is None:
        return MarkScreen()
    tested, fits = found
    counts = fits.counts
    caps = np.minimum((_MAX_SCREENED_FRACTION * counts).astype(int), counts - MIN_MARKS)
    changed = True
    for _ in range(int(counts.max())):
        common, own = _scales(fits)
        changed = fits.screen_beyond(GROSS_SIGMAS * own, caps)
        if not changed:
            break
    if changed:  # (else the fits are those the last scales were computed from)
        common, own = _scales(fits)
    marks = []
    screened = fits.mask & ~fits.active
    for row in np.flatnonzero(screened.any(axis=1)).tolist():  # (most images have none)
        for k in np.flatnonzero(screened[row]).tolist():
            pixel = (float(fits.pixels[row, k, 0]), float(fits.pixels[row, k, 1]))
            residual = float(fits.deleted[row, k])
            marks.append(GrossMark(tested[row], k, pixel, residual, float(residual / own[row])))
    kept = max((fits.worst_residual / own).tolist())  # the largest test statistic not screened
    poses = _read_only(fits.pose)  # (each image's a read-only view of one copy)
    return MarkScreen(
        marks=tuple(marks),
        scale_px=common,
        threshold_px=GROSS_SIGMAS * common,
        tested=tuple(tested),
        largest_sigmas=kept,
        image_scales=dict(zip(tested, own.tolist())),
        poses={i: poses[row] for row, i in enumerate(tested)},
    )


def _read_only(pose: np.ndarray) -> np.ndarray:
    """A read-only copy (the record's poses must not share the fits' working array; views of it are read-only
    too)."""
    out = np.array(pose, copy=True)
    out.flags.writeable = False
    return out


def _image_fits(camera, images, points_cal, pixels, poses=None) -> tuple[list, _ImageFits] | None:
    """(the images tested, their :class:`_ImageFits`): those with at least ``MIN_MARKS`` marks, a plate pose and
    a finite fit; None when there is none."""
    from graphcal.initialize import plate_poses_from_marks

    listed, pts_list, pix_list, start = [], [], [], []
    for k, (index, pts, pix) in enumerate(zip(images, points_cal, pixels)):
        pts, pix = np.asarray(pts, dtype=float), np.asarray(pix, dtype=float)
        if len(pts) < MIN_MARKS:
            continue
        try:
            pose = plate_poses_from_marks(camera, [pts], [pix])[0] if poses is None else poses(k)
        except GraphcalError:  # no plate pose: the image is not tested
            continue
        listed.append(index)
        pts_list.append(pts)
        pix_list.append(pix)
        start.append(pose)
    if not listed:
        return None
    try:
        fits = _ImageFits(camera, pts_list, pix_list, np.array(start))
    except np.linalg.LinAlgError:  # some image's fit failed: fit each alone to find which, and leave it out
        fine = []
        for k in range(len(listed)):
            try:
                _ImageFits(camera, pts_list[k : k + 1], pix_list[k : k + 1], np.array(start[k : k + 1]))
                fine.append(k)
            except np.linalg.LinAlgError:
                pass
        if not fine:
            return None
        listed = [listed[k] for k in fine]
        fits = _ImageFits(camera, [pts_list[k] for k in fine], [pix_list[k] for k in fine], np.array(start)[fine])
    finite = np.flatnonzero(fits.finite())
    if len(finite) == 0:
        return None
    if len(finite) < len(listed):
        listed, fits = [listed[k] for k in finite], fits.take(finite)
    return listed, fits


def _scales(fits: _ImageFits) -> tuple[float, np.ndarray]:
    """The screen's sigma (pixels, module docstring step 2): (the common one, from the 90 % quantile of the
    typical images' trimmed fits' residuals; each image's own (M,), larger when the image's level
    (:meth:`_ImageFits.probe`) is above the median image's)."""
    median = max(_median(fits.level), 1e-300)
    typical = fits.level <= _TYPICAL_LEVEL * median
    # The typical images' kept norms, as one array (row by row, as their concatenation)
    common = max(_linear_quantile(fits.norms[fits.kept & typical[:, None]], 0.9) / _Q_TRIMMED, MIN_SCALE_PX)
    return common, common * np.maximum(1.0, fits.level / median)


def _median(values: np.ndarray) -> float:
    """``np.median(values)`` of a 1-D array, with the same arithmetic (the middle one, or the mean of the middle
    two), by one sort."""
    if not np.isfinite(values).all():  # (numpy's NaN handling)
        return float(np.median(values))
    ordered = np.sort(values)
    half = len(ordered) // 2
    return float(ordered[half]) if len(ordered) % 2 else float((ordered[half - 1] + ordered[half]) / 2)


def _linear_quantile(values: np.ndarray, q: float) -> float:
    """``np.quantile(values, q)`` (its default, linear method) of a 1-D array, with the same arithmetic (one
    sort instead of numpy's argument handling and partitions: the same order statistics and the same
    interpolation, ``a + (b - a) g``, or ``b - (b - a) (1 - g)`` for ``g >= 0.5``)."""
    if not np.isfinite(values).all():  # (numpy's NaN handling)
        return float(np.quantile(values, q))
    ordered = np.sort(values)
    index = (len(ordered) - 1) * q
    low = math.floor(index)
    gamma = index - low
    a, b = float(ordered[low]), float(ordered[min(low + 1, len(ordered) - 1)])
    return b - (b - a) * (1.0 - gamma) if gamma >= 0.5 else a + (b - a) * gamma


def screen_observations(camera, observations: Sequence, images: Sequence[int]) -> MarkScreen:
    """:func:`screen_marks` of the mark observations ``observations[i]`` for ``i`` in ``images`` (named by those
    indices), their plate poses from the shared PnP cache (:func:`graphcal.initialize.plate_pose_of`)."""
    from graphcal.initialize import plate_pose_stack_reader

    marks = list(images)
    obs = [observations[i] for i in marks]
    if camera is None or camera.is_telecentric:
        return MarkScreen()
    pose_of = plate_pose_stack_reader(camera, obs)  # (all images' poses in one batch; _image_fits stacks them)
    return screen_marks(camera, [o.points_cal for o in obs], [o.pixels for o in obs], images=marks, poses=pose_of)


def screen_problem(problem) -> MarkScreen:
    """:func:`screen_marks` of a :class:`graphcal.HandEyeProblem`'s images with marks (their problem indices)."""
    return screen_observations(problem.camera, problem.observations, problem.mark_images)
