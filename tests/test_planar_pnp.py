"""The batched planar PnP (graphcal/planar_pnp.py) against known plate poses and against OpenCV's PnP.

Truth: synthetic views of a 7 x 7 plate (oblique up to 60 deg, near face-on, 0.2-1.5 m away). Without noise the
batch returns the true poses (to 1e-9; measured 5e-14). With noise it returns the minimum of the squared distances
in ideal coordinates, which OpenCV's ``solvePnP`` (IPPE) + ``solvePnPRefineLM`` approaches and stops short of (its
LM ends when a step is below float epsilon): the batch's sum of squares is never above OpenCV's (beyond 1e-12 of it,
rounding), and its pose is OpenCV's minimum, not IPPE's other pose: within 1e-3 of OpenCV's (rotation entries, m;
OpenCV stops short by up to 1.1e-4 with 0.6 px of noise on a 7.5 cm plate face-on at 1.5 m, where the sum is flat
in the tilt, 1e-6 with 0.1 px oblique; IPPE's two poses differ by degrees).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graphcal import PinholeCamera
from graphcal.errors import InputError
from graphcal.initialize import _PNP_POSES, plate_pose_of, plate_poses, plate_poses_from_marks
from graphcal.planar_pnp import MIN_POINTS, planar_poses
from graphcal.problem import Observation
from graphcal.synthetic import make_scene

_K = np.diag([1000.0, 1000.0, 1.0])  # OpenCV's PnP on ideal coordinates scaled by a virtual focal length


def _plate(n: int = 7, pitch: float = 0.0125) -> np.ndarray:
    gx, gy = np.meshgrid(np.arange(n), np.arange(n))
    return np.c_[gx.ravel() * pitch, gy.ravel() * pitch, np.zeros(n * n)]


def _views(rng, count: int, tilt_rad: float, distance=(0.2, 1.5)):
    """``count`` plate poses (cam_H_cal) looking at the plate's centre, tilted by up to ``tilt_rad``."""
    out = []
    for _ in range(count):
        axis = rng.normal(size=3)
        axis[2] = 0.0
        angle = rng.uniform(0.0, tilt_rad)
        r = (
            cv2.Rodrigues(angle * axis / np.linalg.norm(axis))[0]
            @ cv2.Rodrigues(np.array([0.0, 0.0, rng.uniform(-3, 3)]))[0]
        )
        h = np.eye(4)
        h[:3, :3] = r
        centre = np.array([0.0375, 0.0375, 0.0])
        h[:3, 3] = np.r_[rng.normal(size=2) * 0.05, rng.uniform(*distance)] - r @ centre
        out.append(h)
    return np.array(out)


def _ideal(points, pose, rng=None, noise=0.0):
    q = points @ pose[:3, :3].T + pose[:3, 3]
    uv = q[:, :2] / q[:, 2:3]
    return uv if rng is None else uv + rng.normal(size=uv.shape) * noise


def _cost(points, uv, pose) -> float:
    return float(((_ideal(points, pose) - uv) ** 2).sum())


def _opencv(points, uv) -> np.ndarray:
    obj, img = np.ascontiguousarray(points), np.ascontiguousarray(1000.0 * uv)
    _, r, t = cv2.solvePnP(obj, img, _K, None, flags=cv2.SOLVEPNP_IPPE)
    r, t = cv2.solvePnPRefineLM(obj, img, _K, None, r, t)
    h = np.eye(4)
    h[:3, :3] = cv2.Rodrigues(r)[0]
    h[:3, 3] = t.ravel()
    return h


@pytest.mark.parametrize("tilt_deg", [0.0, 1.0, 20.0, 60.0])
def test_noise_free_views_give_the_true_poses(tilt_deg):
    rng = np.random.default_rng(int(tilt_deg) + 1)
    truth = _views(rng, 40, np.radians(tilt_deg))
    plate = _plate()
    # Unequal mark counts in one call (a partly seen plate): each count is its own batch
    points = [plate[: 49 - (i % 4) * 5] for i in range(len(truth))]
    uv = [_ideal(p, h) for p, h in zip(points, truth)]
    got, served = planar_poses(points, uv)
    assert served.all()
    assert np.abs(got - truth).max() < 1e-9  # measured 5e-14
    assert np.abs(got[:, :3, :3] @ got[:, :3, :3].transpose(0, 2, 1) - np.eye(3)).max() < 1e-12


@pytest.mark.parametrize(("tilt_deg", "noise"), [(0.0, 5e-4), (2.0, 5e-4), (30.0, 1e-4), (60.0, 2e-4)])
def test_noisy_views_reach_the_minimum_opencv_approaches(tilt_deg, noise):
    """``noise`` in ideal coordinates (5e-4 is 0.6 px at a 1200 px focal length); face-on views are where IPPE's
    two poses are close and the sum of squares is flat in the tilt."""
    rng = np.random.default_rng(7)
    truth = _views(rng, 60, np.radians(tilt_deg))
    plate = _plate()
    uv = [_ideal(plate, h, rng, noise) for h in truth]
    got, served = planar_poses([plate] * len(uv), uv)
    assert served.all()
    for pose, marks in zip(got, uv):
        ours, theirs = _cost(plate, marks, pose), _cost(plate, marks, _opencv(plate, marks))
        assert ours <= theirs * (1.0 + 1e-12)  # at least as close a fit: OpenCV's LM stops short
        assert np.abs(pose - _opencv(plate, marks)).max() < 1e-3  # the same minimum, not IPPE's other pose


def test_the_mirror_pose_is_not_taken_for_an_oblique_view():
    """IPPE's second pose (the plate's tilt mirrored about the line of sight) projects the marks worse: the batch
    keeps the true one, as OpenCV does."""
    rng = np.random.default_rng(3)
    truth = _views(rng, 30, np.radians(50.0), distance=(0.8, 1.5))  # far: the two poses' projections are close
    plate = _plate()
    uv = [_ideal(plate, h, rng, 2e-4) for h in truth]
    got, _ = planar_poses([plate] * len(uv), uv)
    normals = np.einsum("mi,mi->m", got[:, :3, 2], truth[:, :3, 2])
    assert np.degrees(np.arccos(np.clip(normals, -1, 1))).max() < 5.0


def test_what_the_batch_cannot_serve_is_left_to_the_caller():
    rng = np.random.default_rng(5)
    plate = _plate()
    pose = _views(rng, 1, 0.5)[0]
    uv = _ideal(plate, pose)
    off_plane = plate.copy()
    off_plane[::3, 2] += 1e-3
    line = plate[:7]  # one row of marks: no homography
    few = plate[: MIN_POINTS - 1]
    got, served = planar_poses([plate, off_plane, line, few], [uv, uv, uv[:7], uv[: MIN_POINTS - 1]])
    assert served.tolist() == [True, False, False, False]
    assert np.abs(got[0] - pose).max() < 1e-9


def test_plate_poses_from_marks_serves_a_mixed_list_in_one_call():
    """Planar images through the batch, an off-plane one through OpenCV's iterative PnP, in the caller's order;
    each pose as computed alone (bit for bit: the batch groups images by mark count, without padding)."""
    camera = PinholeCamera(np.array([[1200.0, 0, 640], [0, 1180.0, 512], [0, 0, 1]]),
                           np.array([-0.1, 0.05, 1e-3, 0.0, 0.0]), 1280, 1024)  # fmt: skip
    scene = make_scene("moving", camera=camera, num_images=8, seed=2)
    points = [o.points_cal.copy() for o in scene.problem.observations]
    pixels = [o.pixels for o in scene.problem.observations]
    points[3][::3, 2] += 1e-3
    points[5], pixels[5] = points[5][:40], pixels[5][:40]
    got = plate_poses_from_marks(camera, points, pixels)
    alone = np.array([plate_poses_from_marks(camera, [p], [q])[0] for p, q in zip(points, pixels)])
    assert np.array_equal(got, alone)
    assert np.abs(got[:, :3, 3] - scene.cam_H_cal[:, :3, 3]).max() < 2e-3  # 0.2 px of noise
    with pytest.raises(InputError, match="telecentric"):
        plate_poses_from_marks(_Telecentric(), points, pixels)


class _Telecentric:
    is_telecentric = True


def test_plate_poses_computes_a_problem_in_one_batch(monkeypatch):
    from graphcal import initialize

    scene = make_scene("stationary", num_images=7, seed=9)
    problem = scene.problem
    calls = []
    original = initialize.planar_poses
    monkeypatch.setattr(initialize, "planar_poses", lambda *a: calls.append(len(a[0])) or original(*a))
    first = plate_poses(problem)
    assert calls == [problem.num_images]
    assert all(id(o) in _PNP_POSES for o in problem.observations)
    single = [plate_pose_of(problem.camera, Observation(o.points_cal, o.pixels)) for o in problem.observations]
    assert np.array_equal(first, np.array(single))


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_the_closed_form_start_is_exact_without_noise(setup):
    """Shah's method in numpy (initialize._kronecker_start): noise-free plate poses give the true X and Z (1e-9;
    measured 1e-14), as OpenCV's calibrateRobotWorldHandEye SHAH does."""
    from graphcal.initialize import closed_form_start

    scene = make_scene(setup, num_images=12, seed=3, pixel_noise=0.0)
    problem = scene.problem
    x, z = closed_form_start(problem.chain_middles, scene.cam_H_cal)
    assert np.abs(x - scene.truth[problem.unknown_names[0]]).max() < 1e-9
    assert np.abs(z - scene.truth[problem.unknown_names[1]]).max() < 1e-9


def test_a_mark_without_a_line_of_sight_fails_its_image_only():
    """A mark outside the distortion model's valid field (division model, kappa > 0): the lines of sight of all
    images in one call fail, so each image is asked alone; that image raises the camera's error as before (from
    OpenCV's path), the others are served, and the gross-mark screen leaves the image out untested."""
    from graphcal.cameras import DivisionCamera
    from graphcal.errors import ProjectionError
    from graphcal.gross_marks import screen_observations

    camera = DivisionCamera(focus=0.012, kappa=2000.0, sx=6e-6, sy=6e-6, cx=640.0, cy=512.0, width=1280, height=1024)
    scene = make_scene("moving", camera=camera, num_images=5, seed=1)
    obs = list(scene.problem.observations)
    pixels = obs[2].pixels.copy()
    pixels[0] = (40000.0, 40000.0)  # 1 - 4 kappa r^2 < 0 there
    obs[2] = Observation(obs[2].points_cal, pixels)
    with pytest.raises(ProjectionError):
        plate_poses_from_marks(camera, [o.points_cal for o in obs], [o.pixels for o in obs])
    good = plate_poses_from_marks(camera, [o.points_cal for i, o in enumerate(obs) if i != 2],
                                  [o.pixels for i, o in enumerate(obs) if i != 2])  # fmt: skip
    assert np.abs(good[:, :3, 3] - scene.cam_H_cal[[0, 1, 3, 4], :3, 3]).max() < 2e-3
    assert screen_observations(camera, obs, range(5)).tested == (0, 1, 3, 4)
