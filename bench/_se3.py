"""The small SE(3) helpers the bench scripts share: 4 x 4 transforms, rotations, SO(3) / SE(3) log and exp.

Written independently of graphcal (rotations by cv2.Rodrigues), so that the benchmarks' truth and errors do not
come from the code under test. Rotations in radians, translations in the caller's unit (metres here);
tangent vectors in gtsam's order ``[w, v]`` (rotation first).
"""

from __future__ import annotations

import math

import cv2
import numpy as np


def transform(r, t) -> np.ndarray:
    """(4, 4) ``[[r, t], [0, 0, 0, 1]]`` of a (3, 3) rotation and a 3-vector translation."""
    h = np.eye(4)
    h[:3, :3] = r
    h[:3, 3] = t
    return h


def inv(h: np.ndarray) -> np.ndarray:
    """Rigid inverse of a (4, 4) transform: ``a_H_b -> b_H_a``."""
    return transform(h[:3, :3].T, -h[:3, :3].T @ h[:3, 3])


def rot(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about ``axis`` (any length; the identity for a zero axis or angle)."""
    axis = np.asarray(axis, dtype=float)
    n = np.linalg.norm(axis)
    if n == 0.0 or angle == 0.0:
        return np.eye(3)
    return cv2.Rodrigues(axis / n * angle)[0]


def unit(rng) -> np.ndarray:
    """A (3,) direction drawn uniformly on the sphere from ``rng`` (numpy Generator)."""
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def log_so3(r: np.ndarray) -> np.ndarray:
    """(3,) rotation vector [rad] of a (3, 3) rotation (fine away from 180 degrees)."""
    s = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    angle = math.atan2(np.linalg.norm(s), (np.trace(r) - 1.0) / 2.0)
    n = np.linalg.norm(s)
    return np.zeros(3) if n < 1e-15 else s / n * angle


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """SE(3) exponential of [w, v] (gtsam's order): R = Rodrigues(w), t = V(w) v."""
    w, v = xi[:3], xi[3:]
    theta = np.linalg.norm(w)
    wx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if theta < 1e-12:
        vm = np.eye(3) + 0.5 * wx
    else:
        vm = np.eye(3) + (1 - math.cos(theta)) / theta**2 * wx + (theta - math.sin(theta)) / theta**3 * wx @ wx
    return transform(rot(w, theta) if theta > 0 else np.eye(3), vm @ v)


def tangent_error(est: np.ndarray, true: np.ndarray) -> np.ndarray:
    """(6,) ``[log R, t]`` of ``inv(true) @ est``: the right-perturbation error, first order."""
    d = inv(true) @ est
    return np.r_[log_so3(d[:3, :3]), d[:3, 3]]


def project_to_rotation(m: np.ndarray) -> np.ndarray:
    """The rotation nearest to a (3, 3) matrix (SVD, determinant +1)."""
    u, _, vt = np.linalg.svd(m)
    return u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
