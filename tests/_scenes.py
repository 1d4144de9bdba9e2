"""Helpers shared by the solver tests: cameras of every model, perturbations, independent error measures."""

from __future__ import annotations

import numpy as np

from graphcal.cameras import DivisionCamera, PinholeCamera, PolynomialCamera


def perspective_cameras() -> dict:
    """One camera of each perspective model, 1280 x 1024, about 2000 px focal length, visible distortion."""
    return {
        "division": DivisionCamera(
            focus=0.012, kappa=-600.0, sx=6.0e-6, sy=6.0e-6, cx=641.3, cy=509.8, width=1280, height=1024
        ),
        "polynomial": PolynomialCamera(
            focus=0.012,
            k1=-600.0,
            k2=2.0e5,
            k3=0.0,
            p1=0.3,
            p2=-0.2,
            sx=6.0e-6,
            sy=6.1e-6,
            cx=638.0,
            cy=515.0,
            width=1280,
            height=1024,
        ),
        "pinhole": PinholeCamera(
            K=np.array([[2000.0, 0.0, 640.0], [0.0, 2003.0, 512.0], [0.0, 0.0, 1.0]]),
            dist=np.array([-0.08, 0.05, 0.001, -0.0005, 0.0]),
            width=1280,
            height=1024,
        ),
    }


def exp_so3(w) -> np.ndarray:
    """Rodrigues' formula, written out here independently of the library."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w)
    if theta < 1e-15:
        return np.eye(3)
    k = w / theta
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(theta) * kx + (1 - np.cos(theta)) * kx @ kx


def perturb(h: np.ndarray, deg: float, mm: float, rng) -> np.ndarray:
    """h moved by a random rotation of exactly ``deg`` degrees and a translation of exactly ``mm`` millimetres."""
    w = rng.normal(size=3)
    w *= np.radians(deg) / np.linalg.norm(w)
    v = rng.normal(size=3)
    v *= mm / 1000.0 / np.linalg.norm(v)
    out = h.copy()
    out[:3, :3] = h[:3, :3] @ exp_so3(w)
    out[:3, 3] = h[:3, 3] + v
    return out


def rotation_error_rad(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Geodesic angle between two rotations (independent of the library).

    atan2 of sine (from the skew part) and cosine (from the trace): arccos of the trace alone cannot resolve
    angles below ~1.5e-8 rad in double precision.
    """
    d = r_a.T @ r_b
    s = 0.5 * np.linalg.norm([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
    c = (np.trace(d) - 1.0) / 2.0
    return float(np.arctan2(s, c))


def pose_errors(h_est: np.ndarray, h_true: np.ndarray) -> tuple[float, float]:
    """(rotation error in rad, translation error in the poses' unit)."""
    return rotation_error_rad(h_est[:3, :3], h_true[:3, :3]), float(np.linalg.norm(h_est[:3, 3] - h_true[:3, 3]))


def log_so3(r: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (independent of the library; fine away from 180 degrees)."""
    angle = rotation_error_rad(np.eye(3), r)
    if angle < 1e-12:
        return np.zeros(3)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return angle * v / (2 * np.sin(angle))


def tangent_error(h_est: np.ndarray, h_true: np.ndarray) -> np.ndarray:
    """(6,) [rotation vector, translation] of inv(h_true) h_est to first order: the gtsam tangent of the error."""
    d = np.linalg.inv(h_true) @ h_est
    return np.r_[log_so3(d[:3, :3]), d[:3, 3]]


_REAL_PROBLEMS: dict = {}


def real_problem(data_dir, name: str):
    """The HandEyeProblem of a real set in ``data_dir`` (../shared/data) with its shipped manifest, loaded once per
    session; skips when the set is not there."""
    from pathlib import Path

    import pytest

    from graphcal.datasets import load_dataset

    folder = Path(data_dir) / name
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    if name not in _REAL_PROBLEMS:
        manifests = Path(__file__).resolve().parents[1] / "examples" / "datasets"
        _REAL_PROBLEMS[name] = load_dataset(folder, manifest=manifests / f"{name}.yaml").problem()
    return _REAL_PROBLEMS[name]


def quiet_calibrate(problem, **options):
    """:func:`graphcal.calibrate` with its GraphcalWarnings silenced (the tests read the result's diagnostics)."""
    import warnings

    from graphcal import calibrate
    from graphcal.errors import GraphcalWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        return calibrate(problem, **options)


def noisy_robot(problem, sigma=2e-3, seed=9):
    """The problem with each robot pose moved by a random right perturbation ``Exp(sigma * n)``, ``n`` standard
    normal in the tangent [rot rad, trans m] (a per-image error of about ``sigma`` per axis)."""
    from dataclasses import replace

    import gtsam

    rng = np.random.default_rng(seed)
    noisy = [t @ gtsam.Pose3.Expmap(rng.normal(size=6) * sigma).matrix() for t in problem.base_H_tool]
    return replace(problem, base_H_tool=np.array(noisy))


def solution_batch(problem, result):
    """A plain :class:`graphcal.engine.chain_batch.ChainBatch` of ``problem``'s marks (its images with marks, in
    order) with the unknowns at ``result``'s poses (HALCON type 0, nothing held), and those poses as gtsam.Pose3:
    (batch, x, z)."""
    import gtsam

    from graphcal.engine import PoseUnknown
    from graphcal.engine.chain_batch import ChainBatch
    from graphcal.pose import PoseType

    images = list(problem.mark_images)
    obs = [problem.observations[i] for i in images]
    x, z = (result.poses[name] for name in problem.unknown_names)
    unknowns = [PoseUnknown(n, h, PoseType.from_code(0)) for n, h in zip(problem.unknown_names, (x, z))]
    batch = ChainBatch(problem.camera, problem.chain_middles[images], [o.points_cal for o in obs],
                       [o.pixels for o in obs], *unknowns)  # fmt: skip
    return batch, gtsam.Pose3(x), gtsam.Pose3(z)


def screen_starts(problem) -> np.ndarray:
    """(M, 4, 4) the mark screen's own plate pose of each of ``problem``'s images with marks (NaN where it has
    none): where the images' own fits start in a calibration (graphcal.budget.image_systems)."""
    from graphcal.gross_marks import screen_problem

    poses = screen_problem(problem).poses
    return np.array([poses.get(i, np.full((4, 4), np.nan)) for i in problem.mark_images])
