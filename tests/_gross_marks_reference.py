"""The gross-mark screen's fits one image at a time (graphcal.gross_marks before its fits were batched): the
reference tests/test_batched_steps.py compares the batched screen with.

Each image's own plate pose fit is a loop of small Gauss-Newton steps (``np.linalg.lstsq`` of the 6 x 6 normal
equations, ``gtsam.Pose3.Expmap``), its deleted residuals and its probe computed alone; the rounds, scales and
thresholds are those of :func:`graphcal.gross_marks.screen_marks`. Returns the fields the batched screen is
compared on.
"""

from __future__ import annotations

import math

import gtsam
import numpy as np

from graphcal import gross_marks as gm
from graphcal.initialize import plate_pose_of
from graphcal.robust import MIN_SCALE_PX


class _ImageFit:
    def __init__(self, camera, points_cal, pixels, pose):
        self.camera, self.points, self.pixels = camera, points_cal, pixels
        self.active = np.ones(len(points_cal), dtype=bool)
        self.pose, residuals, jacobian = self._solve(self.active, pose)
        self._deleted(residuals, jacobian)
        self.probe()

    def probe(self):
        n_active = int(self.active.sum())
        keep = max(n_active - math.ceil(gm._TRIM * n_active), 6)
        kept = np.zeros_like(self.active)
        kept[np.argsort(np.where(self.active, self.deleted, np.inf), kind="stable")[:keep]] = True
        self._probe_pose, residuals, _ = self._solve(kept, self.pose)
        norms = np.linalg.norm(residuals, axis=1)
        self.kept_norms = norms[kept]
        self.level = float(np.median(self.kept_norms))
        self._judged = np.where(self.active & ~kept, norms, -np.inf)
        self.worst = int(np.argmax(self._judged))
        self.worst_residual = float(norms[self.worst])

    def screen_beyond(self, threshold, cap):
        order = [int(k) for k in np.argsort(-self._judged, kind="stable") if self._judged[k] > threshold]
        order = order[: max(cap - int((~self.active).sum()), 0)]
        if not order:
            return False
        self.active[order] = False
        self.pose, residuals, jacobian = self._solve(self.active, self._probe_pose)
        self._deleted(residuals, jacobian)
        self.probe()
        return True

    def _deleted(self, residuals, jacobian):
        a = jacobian[self.active].reshape(-1, 6)
        inverse = np.linalg.pinv(a.T @ a, rcond=1e-12, hermitian=True)
        hat = (jacobian @ inverse) @ jacobian.transpose(0, 2, 1)
        lever = np.eye(2) - np.where(self.active[:, None, None], hat, 0.0)
        self.deleted = np.linalg.norm(np.linalg.solve(lever, residuals[:, :, None])[:, :, 0], axis=1)

    def _solve(self, active, pose):
        for _ in range(gm._GN_ITERATIONS):
            r, j = self._linearised(pose)
            a, b = j[active].reshape(-1, 6), r[active].reshape(-1)
            step = np.linalg.lstsq(a.T @ a, a.T @ b, rcond=None)[0]
            pose = gtsam.Pose3.Expmap(step).matrix() @ pose
            if np.max(np.abs(step)) < 1e-9:
                break
        r, j = self._linearised(pose)
        return pose, r, j

    def _linearised(self, pose):
        p = self.points @ pose[:3, :3].T + pose[:3, 3]
        projected, jp = self.camera.project_with_jacobian(p, check=False)
        x, y, z = p[:, None, 0], p[:, None, 1], p[:, None, 2]
        a0, a1, a2 = jp[..., 0], jp[..., 1], jp[..., 2]
        rot = np.stack([y * a2 - z * a1, z * a0 - x * a2, x * a1 - y * a0], axis=2)
        return self.pixels - projected, np.concatenate([rot, jp], axis=2)


def _scales(fits):
    median = max(float(np.median([f.level for f in fits.values()])), 1e-300)
    typical = [f.kept_norms for f in fits.values() if f.level <= gm._TYPICAL_LEVEL * median]
    common = max(float(np.quantile(np.concatenate(typical), 0.9)) / gm._Q_TRIMMED, MIN_SCALE_PX)
    out = {index: common * max(1.0, f.level / median) for index, f in fits.items()}
    out[None] = common
    return out


def reference_screen(problem) -> dict:
    """The screen of a problem's images with marks, one image at a time: {'marks': ((image, mark), ...),
    'residual_px': [...], 'tested': (...), 'scale_px', 'largest_sigmas', 'image_scales': {image: px}}."""
    camera = problem.camera
    fits = {}
    for i in problem.mark_images:
        obs = problem.observations[i]
        if len(obs.points_cal) < gm.MIN_MARKS:
            continue
        fit = _ImageFit(camera, np.asarray(obs.points_cal, float), np.asarray(obs.pixels, float),
                        plate_pose_of(camera, obs))  # fmt: skip
        if np.all(np.isfinite(fit.deleted)) and math.isfinite(fit.worst_residual):
            fits[i] = fit
    for _ in range(max(len(f.points) for f in fits.values())):
        scales = _scales(fits)
        screened_any = False
        for index, fit in fits.items():
            cap = min(int(gm._MAX_SCREENED_FRACTION * len(fit.points)), len(fit.points) - gm.MIN_MARKS)
            screened_any |= fit.screen_beyond(gm.GROSS_SIGMAS * scales[index], cap)
        if not screened_any:
            break
    scales = _scales(fits)
    marks = [(i, int(k)) for i, f in fits.items() for k in np.flatnonzero(~f.active)]
    return {
        "marks": tuple(marks),
        "residual_px": [float(fits[i].deleted[k]) for i, k in marks],
        "tested": tuple(fits),
        "scale_px": scales[None],
        "largest_sigmas": max(f.worst_residual / scales[i] for i, f in fits.items()),
        "image_scales": {i: scales[i] for i in fits},
    }
