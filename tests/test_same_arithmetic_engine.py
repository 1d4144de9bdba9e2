"""The engine's functions rewritten for speed (issue 17, session 9) compute what their former code computed.

Each former implementation is kept here as it was (the reference) and compared on inputs that cover its branches.
Bit for bit where the rewrite only drops Python overhead (wrappers, copies, look-ups) and keeps every floating-point
operation in its order: the motion analysis, the per-image residual lists and norms, the own fits' condition
numbers, the solve's final information, decrement and cost (taken from the loop's last linearisation instead of
computed again). One rewrite hands the same products to another BLAS path: the Gram matrix of each image's rows is
now ``rows @ contiguous(rows^T)`` (BLAS) where it was ``rows @ rows^T`` on a strided view (numpy's own loop). The
two sum the same 2N products per entry, possibly in another order: the compressed systems are compared within
1e-13 of their largest entry (on this project's machine they are identical, and so are the poses, covariances,
budgets and diagnostics of 15 synthetic scenes and the ten real sets: docs/benchmarks.md, branch i17-solve).
"""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from graphcal import PinholeCamera
from graphcal.engine import PoseUnknown, Unknowns
from graphcal.engine.chain_batch import ChainBatch, compress, triangular_pinv_solve
from graphcal.engine.observability import SIGNIFICANT_ROTATION_DEG, SINGLE_AXIS_SPREAD_DEG, analyse_motion
from graphcal.engine.terms.marks import MarksTerm
from graphcal.pose import PoseType
from graphcal.synthetic import make_scene

_REFERENCES = 8


def _former_analyse_motion(middles: np.ndarray):
    m = len(middles)
    refs = np.unique(np.linspace(0, m - 1, min(m, _REFERENCES)).round().astype(int))
    inv = np.linalg.inv(middles[refs])
    rel = np.matmul(inv[:, None, :3, :3], middles[None, :, :3, :3]).reshape(-1, 3, 3)
    w = np.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]], axis=1)
    sin = 0.5 * np.linalg.norm(w, axis=1)
    cos = (np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0
    angle = np.arctan2(sin, cos)
    max_angle = float(angle.max()) if len(angle) else 0.0
    significant = np.degrees(angle) >= SIGNIFICANT_ROTATION_DEG
    if not significant.any():
        return ("translation_only", None, float(np.degrees(max_angle)), 0.0)
    regular = significant & (sin > 1e-9)
    axes = [w[regular] / (2.0 * sin[regular, None])]
    for r in rel[significant & ~regular]:
        axes.append(np.linalg.eigh(r + r.T)[1][:, -1][None])
    a = np.concatenate(axes)
    _, v = np.linalg.eigh(a.T @ a)
    mean = v[:, -1]
    spread = float(np.degrees(np.sqrt(np.mean(np.arccos(np.clip(np.abs(a @ mean), -1.0, 1.0)) ** 2))))
    kind = "single_axis" if spread <= SINGLE_AXIS_SPREAD_DEG else "general"
    return (kind, mean if kind == "single_axis" else None, float(np.degrees(max_angle)), spread)


def _motions(rng: np.random.Generator):
    """Robot chains of every kind the analysis tells apart, as (name, (M, 4, 4))."""

    def poses(rotvecs, translations):
        out = np.zeros((len(rotvecs), 4, 4))
        for i, (w, t) in enumerate(zip(rotvecs, translations)):
            out[i] = gtsam.Pose3(gtsam.Rot3.Expmap(w), t).matrix()
        return out

    for m in (1, 2, 3, 8, 9, 20, 57):
        t = rng.normal(size=(m, 3))
        yield f"general {m}", poses(rng.normal(size=(m, 3)) * 0.6, t)
        axis = np.array([0.3, -0.2, 0.93]) / np.linalg.norm([0.3, -0.2, 0.93])
        angles = rng.uniform(-2.0, 2.0, size=m)
        yield f"single axis {m}", poses(angles[:, None] * axis + rng.normal(size=(m, 3)) * 2e-3, t)
        yield f"translations {m}", poses(rng.normal(size=(m, 3)) * 1e-3, t)
        half = rng.normal(size=(m, 3)) * 0.5
        half[::3] = [np.pi, 0.0, 0.0]  # half turns relative to the unrotated images: the axis from the symmetric
        half[1::3] = 0.0  # part
        yield f"half turns {m}", poses(half, t)


def test_analyse_motion_is_the_former_code_bit_for_bit():
    rng = np.random.default_rng(17)
    for name, middles in _motions(rng):
        got = analyse_motion(middles)
        kind, axis, max_deg, spread = _former_analyse_motion(middles)
        assert (got.kind, got.max_rotation_deg, got.axis_spread_deg) == (kind, max_deg, spread), name
        assert (got.axis is None and axis is None) or got.axis.tobytes() == axis.tobytes(), name


def _former_triangular_pinv_solve(r, b, rcond=1e-12):
    try:
        inverse = np.linalg.inv(r)
    except np.linalg.LinAlgError:
        inverse = None
    if inverse is not None:
        condition = np.linalg.norm(r, axis=(1, 2)) * np.linalg.norm(inverse, axis=(1, 2))
        if np.all(condition < 1.0 / rcond):
            return (inverse @ b[:, :, None])[:, :, 0]
    return (np.linalg.pinv(r, rcond=rcond) @ b[:, :, None])[:, :, 0]


def test_triangular_pinv_solve_is_the_former_code_bit_for_bit():
    rng = np.random.default_rng(3)
    r = np.triu(rng.normal(size=(40, 6, 6))) + 3.0 * np.eye(6)
    b = rng.normal(size=(40, 6))
    assert triangular_pinv_solve(r, b).tobytes() == _former_triangular_pinv_solve(r, b).tobytes()
    r[7, 5, 5] = 1e-14  # ill-conditioned: the pseudo-inverse
    assert triangular_pinv_solve(r, b).tobytes() == _former_triangular_pinv_solve(r, b).tobytes()


class _FormerRowsBatch(ChainBatch):
    """The batch with its former ``_rows_block`` (the Gram matrix on a strided view)."""

    def _rows_block(self, sl, p_cam, jpix, valid, sqrt_w, res_w) -> None:
        m = sl.stop - sl.start
        n = self.mask.shape[1]
        scale = sqrt_w if valid is None else np.where(valid, sqrt_w, 0.0)
        if self.sigma != 1.0:
            scale = scale / self.sigma
        g = jpix.reshape(2, 3, m, n) * scale
        gx, gy, gz = g[:, 0], g[:, 1], g[:, 2]
        px, py, pz = p_cam
        cross = np.empty((3, 2, m, n))
        np.multiply(py, gz, out=cross[0])
        cross[0] -= pz * gy
        np.multiply(pz, gx, out=cross[1])
        cross[1] -= px * gz
        np.multiply(px, gy, out=cross[2])
        cross[2] -= py * gx
        rows = np.empty((m, 7, 2, n))
        rows[:, 0:3] = cross.transpose(2, 0, 1, 3)
        rows[:, 3:6] = g.transpose(2, 1, 0, 3)
        rows[:, 6] = res_w.transpose(1, 0, 2)
        rows = rows.reshape(m, 7, 2 * n)
        if self._compressing:
            self.a_left[sl], self.b[sl] = compress(rows @ rows.transpose(0, 2, 1))
        if self.rows is not None:
            self.rows[sl] = rows


def _scene_term(camera, num_images, seed, sigma=1.0, uneven=False):
    scene = make_scene("moving", camera=camera, num_images=num_images, seed=seed)
    problem = scene.problem
    points = [o.points_cal for o in problem.observations]
    pixels = [o.pixels for o in problem.observations]
    if uneven:  # images with fewer marks: the padded layout
        points = [p[: len(p) - (i % 5)] for i, p in enumerate(points)]
        pixels = [p[: len(p) - (i % 5)] for i, p in enumerate(pixels)]
    term = MarksTerm(camera, problem.chain_middles, points, pixels, sigma)
    x_name, z_name = problem.unknown_names
    unknowns = Unknowns(PoseUnknown(x_name, scene.truth[x_name], PoseType()),
                        PoseUnknown(z_name, scene.truth[z_name], PoseType()))  # fmt: skip
    term.bind(unknowns)
    # (a point off the truth: residuals of all sizes)
    x = gtsam.Pose3(scene.truth[x_name]).retract(np.full(6, 2e-3))
    z = gtsam.Pose3(scene.truth[z_name]).retract(np.full(6, -3e-3))
    return term, x, z


_CAMERAS = {
    "pinhole": PinholeCamera(np.array([[1200.0, 0, 640], [0, 1200.0, 512], [0, 0, 1]]), np.zeros(5), 1280, 1024),
    "distorted": PinholeCamera(
        np.array([[1500.0, 0, 630], [0, 1490.0, 520], [0, 0, 1]]), np.array([-0.1, 0.05, 1e-3, -5e-4, 0.0]), 1280, 1024
    ),  # fmt: skip
}


@pytest.mark.parametrize("camera", list(_CAMERAS))
@pytest.mark.parametrize(("num_images", "sigma", "uneven"), [(20, 1.0, False), (150, 0.3, True)])
def test_compressed_systems_are_the_former_ones(camera, num_images, sigma, uneven):
    """Within 1e-13 of the largest entry (another BLAS path for the same products: module docstring); the rows
    themselves bit for bit."""
    term, x, z = _scene_term(_CAMERAS[camera], num_images, 5, sigma, uneven)
    new = term.batch
    new.keep_rows = True
    new.ensure(x, z, True)
    old = _FormerRowsBatch(new.camera, term.middles, term.points_cal, term.pixels, new.x, new.z, new.sigma)
    old.keep_rows = True
    old.ensure(x, z, True)
    assert new.rows.tobytes() == old.rows.tobytes()
    for a, b in ((new.a_left, old.a_left), (new.b, old.b), (new.jac_x, old.jac_x), (new.jac_z, old.jac_z)):
        assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max()
    assert new.sq_norms.tobytes() == old.sq_norms.tobytes()


@pytest.mark.parametrize(("sigma", "uneven"), [(1.0, False), (0.25, True)])
def test_per_image_lists_are_the_former_ones_bit_for_bit(sigma, uneven):
    """Residuals, their norms, line-of-sight distances and weights per image (fitting._per_image's inputs)."""
    term, x, z = _scene_term(_CAMERAS["distorted"], 12, 8, sigma, uneven)
    batch = term.batch
    rng = np.random.default_rng(1)
    batch.set_point_weights(rng.uniform(0.2, 1.0, size=batch.mask.shape))
    batch.ensure(x, z, True)
    residuals = term.point_residuals()
    former = [batch._residuals[:, i, : batch.counts[i]].T * batch.sigma for i in range(batch.num_images)]
    assert [r.tobytes() for r in residuals] == [r.tobytes() for r in former]
    norms = term.residual_norms()
    assert [n.tobytes() for n in norms] == [np.sqrt(np.sum(r**2, axis=1)).tobytes() for r in former]
    d = batch.line_of_sight_distances()
    assert [s.tobytes() for s in term.sight_distances()] == [d[i, :n].tobytes() for i, n in enumerate(batch.counts)]
    w = batch.point_weights
    assert [v.tobytes() for v in term.weights()] == [w[i, :n].tobytes() for i, n in enumerate(batch.counts)]
    # The lists are the caller's: changing one leaves the batch as it was.
    term.weights()[0][:] = -1.0
    term.sight_distances()[0][:] = -1.0
    term.point_residuals()[0][:] = -1.0
    assert (batch.point_weights[0, : batch.counts[0]] > 0).all() and (batch.sight_sq >= 0).all()
    assert np.array_equal(term.point_residuals()[0], former[0])
