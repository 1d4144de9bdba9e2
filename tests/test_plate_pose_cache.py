"""The PnP plate pose of an image is computed once (issue 17) and is bit for bit the pose computed afresh (alone
or in a batch: the batch groups images by mark count, graphcal/planar_pnp.py)."""

from __future__ import annotations

import gc

import numpy as np
import pytest

from graphcal import initialize
from graphcal.initialize import plate_pose_of, plate_poses, plate_poses_from_marks
from graphcal.problem import Observation
from graphcal.synthetic import make_scene


@pytest.fixture
def scene():
    return make_scene("moving", num_images=6, seed=4)


def _fresh(camera, obs) -> np.ndarray:
    return plate_poses_from_marks(camera, [obs.points_cal], [obs.pixels])[0]


def test_the_cached_pose_is_the_fresh_one_and_is_computed_once(scene, monkeypatch):
    problem = scene.problem
    calls = []
    original = initialize.planar_poses
    monkeypatch.setattr(initialize, "planar_poses", lambda *a: calls.append(len(a[0])) or original(*a))
    first = plate_poses(problem)
    again = plate_poses(problem)
    sub = plate_poses(problem.subset([4, 1, 2]))  # a sub-problem holds the same observations
    assert calls == [problem.num_images]  # once per image (all in one batch), not three times
    fresh = np.array([_fresh(problem.camera, o) for o in problem.observations])
    assert np.array_equal(first, fresh) and np.array_equal(again, fresh)  # exactly, not approximately
    assert np.array_equal(sub, fresh[[4, 1, 2]])
    # The truth is near (the pose is a PnP of noisy marks: 0.2 px on a 7 x 7 plate at 0.25-0.45 m).
    assert np.abs(first[:, :3, 3] - scene.cam_H_cal[:, :3, 3]).max() < 2e-3


def test_a_caller_cannot_change_the_cached_pose(scene):
    obs, camera = scene.problem.observations[0], scene.problem.camera
    pose = plate_pose_of(camera, obs)
    pose[:3, 3] += 1.0
    assert np.array_equal(plate_pose_of(camera, obs), _fresh(camera, obs))


def test_another_camera_or_a_changed_one_gets_its_own_pnp(scene):
    obs, camera = scene.problem.observations[0], scene.problem.camera
    before = plate_pose_of(camera, obs)
    other = camera.with_parameters(cx=camera.cx + 40.0)
    moved = plate_pose_of(other, obs)
    assert np.array_equal(moved, _fresh(other, obs)) and not np.array_equal(moved, before)
    camera.cx += 40.0  # changed in place (the models are not frozen): the cache must not answer for it
    try:
        assert np.array_equal(plate_pose_of(camera, obs), _fresh(camera, obs))
    finally:
        camera.cx -= 40.0
    assert np.array_equal(plate_pose_of(camera, obs), before)


def test_an_entry_goes_with_its_observation(scene):
    camera = scene.problem.camera
    obs = Observation(scene.problem.observations[0].points_cal.copy(), scene.problem.observations[0].pixels.copy())
    plate_pose_of(camera, obs)
    key = id(obs)
    assert key in initialize._PNP_POSES
    del obs
    gc.collect()
    assert key not in initialize._PNP_POSES
