"""A 3D sensor's point measurements in the same graph (extension API)."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import exp_so3, perturb, pose_errors

from graphcal.calibration import calibrate
from graphcal.errors import InputError
from graphcal.extensions import PointSensor
from graphcal.synthetic import make_scene


def _sensor_scene(sigma_m, seed=3):
    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=seed)
    depth_H_cam = np.eye(4)
    depth_H_cam[:3, :3] = exp_so3([0.02, -0.03, 0.01])
    depth_H_cam[:3, 3] = [0.025, 0.0, 0.0]
    s_true = depth_H_cam @ scene.truth["cam_H_tool"]
    rng = np.random.default_rng(seed)
    pts, meas = [], []
    for i, (c, o) in enumerate(zip(scene.cam_H_cal, scene.problem.observations)):
        if i % 3 == 2:  # the sensor misses some images
            pts.append(None)
            meas.append(None)
            continue
        d = depth_H_cam @ c
        q = o.points_cal @ d[:3, :3].T + d[:3, 3]
        pts.append(o.points_cal)
        meas.append(q + rng.normal(0, sigma_m, q.shape))
    return scene, s_true, pts, meas


def test_point_sensor_pose_is_recovered():
    scene, s_true, pts, meas = _sensor_scene(0.0)
    sensor = PointSensor("depth_H_tool", pts, meas, perturb(s_true, 5.0, 20.0, np.random.default_rng(1)), sigma=1e-3)
    result = calibrate(scene.problem, pixel_sigma=0.2, extensions=[sensor])
    out = result.extensions["depth_H_tool"]
    rot, trans = pose_errors(out["pose"], s_true)
    assert np.degrees(rot) < 0.02 and trans < 1e-4
    assert out["rms_metres"] < 1e-4 and len(out["images"]) == 8 and out["pose_covariance"].shape == (6, 6)


def test_noisy_points_land_within_their_uncertainty():
    scene, s_true, pts, meas = _sensor_scene(0.001, seed=4)
    sensor = PointSensor("depth_H_tool", pts, meas, s_true, sigma=0.001)
    out = calibrate(scene.problem, pixel_sigma=0.2, extensions=[sensor]).extensions["depth_H_tool"]
    d = np.linalg.inv(s_true) @ out["pose"]
    sd = np.sqrt(np.diag(out["pose_covariance"]))
    assert np.all(np.abs(d[:3, 3]) < 4 * sd[3:] + 1e-12)
    assert 0.0008 < out["rms_metres"] / np.sqrt(3) < 0.0012


def test_bad_point_sensor():
    scene, s_true, pts, meas = _sensor_scene(0.0)
    with pytest.raises(InputError, match="points_sensor"):
        PointSensor("d", pts, meas[:-1], s_true, 0.001)
    bad = list(meas)
    bad[0] = bad[0][:5]
    with pytest.raises(InputError, match=r"points_sensor\[0\]"):
        PointSensor("d", pts, bad, s_true, 0.001)
    with pytest.raises(InputError, match="sigma"):
        PointSensor("d", pts, meas, s_true, 0.0)
