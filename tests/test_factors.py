"""The projection factors' gradients and Hessians against central differences of the total error."""

from __future__ import annotations

import gtsam
import numpy as np
import pytest
from _scenes import perspective_cameras, perturb

from graphcal.engine import X_KEY, Z_KEY, PoseUnknown
from graphcal.engine.chain_batch import ChainBatch, image_factors
from graphcal.pose import PoseType
from graphcal.synthetic import make_scene


def _graph(scene, x, z, weights=None):
    p = scene.problem
    batch = ChainBatch(
        p.camera, p.chain_middles, [o.points_cal for o in p.observations], [o.pixels for o in p.observations], x, z, 0.5
    )
    if weights is not None:
        batch.set_point_weights(weights)
    graph = gtsam.NonlinearFactorGraph()
    for f in image_factors(batch, X_KEY, Z_KEY):
        graph.add(f)
    values = gtsam.Values()
    x.values_insert(values, X_KEY, x.initial_value())
    z.values_insert(values, Z_KEY, z.initial_value())
    return graph, values


def _numeric_gradient(graph, values, x, z, h=1e-6):
    """d(total error)/d(variables), X then Z, by central differences in the variables' own coordinates."""
    grads = []
    for key, unknown in ((X_KEY, x), (Z_KEY, z)):
        if unknown.kind == "constant":
            continue
        base = unknown.values_at(values, key)
        for k in range(unknown.dim):
            d = np.zeros(unknown.dim)
            d[k] = h
            errs = []
            for sign in (1, -1):
                v = gtsam.Values(values)
                v.erase(key)
                unknown.values_insert(v, key, unknown.retract_perturbation(base, sign * d))
                errs.append(graph.error(v))
            grads.append((errs[0] - errs[1]) / (2 * h))
    return np.array(grads)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize("model", ["division", "polynomial", "pinhole"])
@pytest.mark.parametrize("held", [(frozenset(), frozenset()), (frozenset({2, 4}), frozenset({0, 5}))])
def test_gradient_matches_central_differences(setup, model, held):
    scene = make_scene(setup, camera=perspective_cameras()[model], num_images=6, pixel_noise=0.5, seed=2)
    rng = np.random.default_rng(3)
    x_name, z_name = scene.problem.unknown_names
    x = PoseUnknown(x_name, perturb(scene.truth[x_name], 2.0, 5.0, rng), PoseType.from_code(0), held[0])
    z = PoseUnknown(z_name, perturb(scene.truth[z_name], 2.0, 5.0, rng), PoseType.from_code(2), held[1])
    weights = rng.uniform(0.2, 1.0, (6, 49))
    graph, values = _graph(scene, x, z, weights)
    lin = graph.linearize(values)
    ordering = gtsam.Ordering()
    ordering.push_back(X_KEY)
    ordering.push_back(Z_KEY)
    hessian, eta = lin.hessian(ordering)
    numeric = _numeric_gradient(graph, values, x, z)
    # gtsam's eta is minus the gradient of the error 0.5 |r|^2.
    np.testing.assert_allclose(-eta, numeric, rtol=2e-5, atol=1e-6 * np.abs(numeric).max())
    # The Gauss-Newton Hessian equals J^T J of the per-point rows (compression is exact): positive definite.
    assert np.all(np.linalg.eigvalsh(hessian) > 0)


def test_batch_equals_per_image_rows_written_out_for_ragged_images_and_invalid_points():
    # Images with different point counts (padding), per-point weights, sigma != 1 and points that cannot be projected:
    # the batch's residuals, line-of-sight distances and compressed normal equations against each image's full
    # rows [p_cam x g, g | r] built here point by point from project_with_jacobian.
    scene = make_scene("moving", num_images=5, pixel_noise=0.3, seed=8)
    p = scene.problem
    rng = np.random.default_rng(4)
    points = [o.points_cal[: 49 - 7 * i] for i, o in enumerate(p.observations)]
    marks = [o.pixels[: 49 - 7 * i] for i, o in enumerate(p.observations)]
    x_name, z_name = p.unknown_names
    x = PoseUnknown(x_name, scene.truth[x_name], PoseType.from_code(0))
    z = PoseUnknown(z_name, scene.truth[z_name], PoseType.from_code(0))
    sigma = 0.4
    weights = rng.uniform(0.3, 1.0, (5, 49))
    chain = x.matrix(x.initial_value()) @ p.chain_middles @ z.matrix(z.initial_value())
    # Move two plate points of image 1 behind the camera (through the plate's own coordinates).
    inv = np.linalg.inv(chain[1])
    behind = (inv[:3, :3] @ np.array([[0.01, 0.0, -0.2], [0.0, 0.02, -0.1]]).T).T + inv[:3, 3]
    points[1] = points[1].copy()
    points[1][[3, 9]] = behind
    batch = ChainBatch(p.camera, p.chain_middles, points, marks, x, z, sigma)
    batch.set_point_weights(weights)
    batch.ensure(x.initial_value(), z.initial_value(), jacobians=True)
    ad_c = [gtsam.Pose3(c).AdjointMap() for c in chain]
    for i, (pts, uv) in enumerate(zip(points, marks)):
        p_cam = pts @ chain[i][:3, :3].T + chain[i][:3, 3]
        pix, jac = p.camera.project_with_jacobian(p_cam, check=False)
        valid = p.camera.valid_mask(p_cam)
        assert valid.sum() == len(pts) - (2 if i == 1 else 0)
        res = (pix - uv) / sigma
        res[~valid] = 1e6
        np.testing.assert_array_equal(batch.valid[i, : len(pts)], valid)
        np.testing.assert_allclose(batch.point_residuals(i), res * sigma, rtol=0, atol=1e-9)
        w = np.sqrt(weights[i, : len(pts)])
        rows, rhs = [], []
        for j in range(len(pts)):
            for k in range(2):
                g = jac[j, k] * w[j] / sigma if valid[j] else np.zeros(3)
                rows.append(np.concatenate([np.cross(p_cam[j], g), g]))
                rhs.append(res[j, k] * w[j])
        jl, r = np.array(rows), np.array(rhs)
        a = batch.a_left[i]
        np.testing.assert_allclose(a.T @ a, jl.T @ jl, rtol=1e-9, atol=1e-9 * np.abs(jl.T @ jl).max())
        np.testing.assert_allclose(a.T @ batch.b[i], jl.T @ r, rtol=1e-9, atol=1e-9 * np.abs(jl.T @ r).max())
        assert batch.sq_norms[i] == pytest.approx(r @ r, rel=1e-12)
        # Z's Jacobian is the camera-frame one mapped by Ad(C_i) (right perturbation of the chain).
        np.testing.assert_allclose(
            batch.jac_z[i].T @ batch.jac_z[i],
            ad_c[i].T @ (jl.T @ jl) @ ad_c[i],
            rtol=1e-8,
            atol=1e-9 * np.abs(ad_c[i].T @ (jl.T @ jl) @ ad_c[i]).max(),
        )
        o, d = p.camera.line_of_sight(uv)
        perp = (p_cam - o) - np.sum((p_cam - o) * d, axis=1)[:, None] * d
        np.testing.assert_allclose(
            batch.line_of_sight_distances()[i, : len(pts)], np.linalg.norm(perp, axis=1), rtol=1e-12, atol=1e-15
        )
