"""The glue around calibrate()'s steps, each input checked once (session 10, branch s10-r2glue): every shortcut
against the former code it replaced, bit for bit (the former code is written out here or is the public function
the shortcut skips).

- ``PoseUnknown`` checks its start once (one ``as_transform`` for its parameters and its Pose3 instead of one in
  ``matrix_to_pose_params`` and another in ``to_pose3``);
- ``plate_poses`` stacks the cached poses at once; ``repeats._same_poses`` skips the pair tests without repeats;
- ``HandEyeProblem.subset`` takes the images of a checked problem without the constructor's checks;
- ``mark_images`` / ``pose_images`` are cached on the frozen problem;
- ``_check_planes`` written out without a generator.
"""

from __future__ import annotations

import dataclasses

import gtsam
import numpy as np
import pytest

from graphcal.cameras._checks import _check_planes
from graphcal.engine import PoseUnknown
from graphcal.errors import InputError
from graphcal.pose import PoseType, matrix_to_pose_params, pose_params_to_matrix
from graphcal.problem import HandEyeProblem, Observation, PoseObservation
from graphcal.synthetic import make_scene
from graphcal.transforms import to_pose3

_CODES = list(range(6)) + list(range(8, 14))


def _random_pose(rng) -> np.ndarray:
    q = rng.normal(size=4)
    pose = gtsam.Pose3(gtsam.Rot3.Quaternion(*(q / np.linalg.norm(q))), rng.normal(size=3))
    return pose.matrix()


@pytest.mark.parametrize("code", _CODES)
def test_pose_unknown_start_as_before(code):
    rng = np.random.default_rng(code)
    pt = PoseType.from_code(code)
    for k in range(30):
        start = _random_pose(rng)
        if k % 3 == 1:  # off the rotation group by more than rounding: as_transform re-orthonormalises it
            start[:3, :3] += 1e-9 * rng.normal(size=(3, 3))
        for held in (frozenset(), frozenset({2}), frozenset({0, 4, 5}), frozenset(range(6))):
            if pt.order_of_rotation == "rodriguez" and np.trace(start[:3, :3]) < -0.9:
                continue  # (near 180 deg: no Gibbs vector)
            u = PoseUnknown("x", start, pt, held)
            former = matrix_to_pose_params(start, pt)
            assert u.start_params.tobytes() == former.tobytes()
            if held:
                assert u.start.tobytes() == pose_params_to_matrix(former, pt).tobytes()
                assert u.initial_value() is None or u.kind == "reduced"
            else:
                assert u.start is start  # (kept as given, as before)
                assert u.initial_value().matrix().tobytes() == to_pose3(start).matrix().tobytes()
            assert u.kind == ("pose3" if not held else "constant" if len(held) == 6 else "reduced")
            # start parameters given: the Pose3 from the start, the parameters as written
            given = PoseUnknown("x", start, pt, held, start_params=former + 0.0)
            assert given.start_params.tobytes() == former.tobytes()
            if not held:
                assert given.initial_value().matrix().tobytes() == to_pose3(start).matrix().tobytes()


def test_pose_unknown_bad_start_same_errors():
    pt = PoseType.from_code(0)
    bad = np.eye(4)
    bad[0, 0] = 2.0
    for start in (bad, np.eye(3), np.full((4, 4), np.nan)):
        with pytest.raises(InputError) as former:
            matrix_to_pose_params(start, pt)
        for held in (frozenset(), frozenset({1})):
            with pytest.raises(InputError) as now:
                PoseUnknown("x", start, pt, held)
            assert str(now.value) == str(former.value)
        with pytest.raises(InputError) as now:  # start parameters given, nothing held: the Pose3's check
            PoseUnknown("x", start, pt, start_params=np.zeros(6))
        with pytest.raises(InputError) as former_pose3:
            to_pose3(start)
        assert str(now.value) == str(former_pose3.value)


def _mixed_problem(names: bool) -> HandEyeProblem:
    scene = make_scene("moving", num_images=9, seed=5).problem
    obs = list(scene.observations)
    obs[2] = PoseObservation(np.eye(4))
    obs[6] = PoseObservation(np.eye(4))
    image_names = [f"im{i}.png" for i in range(9)] if names else None
    return HandEyeProblem("moving", scene.camera, obs, scene.base_H_tool, image_names=image_names)


@pytest.mark.parametrize("names", [False, True])
def test_subset_as_constructed(names):
    problem = _mixed_problem(names)
    for idx in ([0, 1, 2], [8, 3, 2, 5], [1, 1, 4], list(range(9)), [np.int64(7), 0, 6]):
        now = problem.subset(idx)
        sel = [int(i) for i in idx]
        former = HandEyeProblem(
            problem.setup,
            problem.camera,
            [problem.observations[i] for i in sel],
            problem.base_H_tool[sel],
            image_names=None if problem.image_names is None else [problem.image_names[i] for i in sel],
        )
        assert now.observations == former.observations and isinstance(now.observations, tuple)
        assert all(a is b for a, b in zip(now.observations, former.observations))
        assert now.image_names == former.image_names
        assert now.base_H_tool.tobytes() == former.base_H_tool.tobytes()
        assert now.chain_middles.tobytes() == former.chain_middles.tobytes()
        assert not now.base_H_tool.flags.writeable and not now.chain_middles.flags.writeable
        assert now.mark_images == former.mark_images and now.pose_images == former.pose_images
        assert now.camera is problem.camera and now.setup == problem.setup
        # subset() sets the fields by name: a field added to HandEyeProblem must be set there too
        assert {f.name for f in dataclasses.fields(HandEyeProblem)} <= set(vars(now))


def test_subset_refusals_unchanged():
    problem = _mixed_problem(True)
    with pytest.raises(InputError, match="index 9 is outside 0..8"):
        problem.subset([0, 1, 9])
    with pytest.raises(InputError, match="at least 3 images, got 2"):
        problem.subset([0, 1])


def test_image_indices_cached():
    problem = _mixed_problem(False)
    assert problem.mark_images == (0, 1, 3, 4, 5, 7, 8)
    assert problem.pose_images == (2, 6)
    assert problem.mark_images is problem.mark_images  # (computed once)


def test_check_planes_messages():
    x = np.zeros(3)
    _check_planes(x, x, x)
    for args in ((x, x, [0.0, 0.0, 0.0]), (x, x, np.zeros((3, 1))), (x, x, np.zeros(3, dtype=np.float32))):
        with pytest.raises(InputError, match="must be three 1-D float64 arrays"):
            _check_planes(*args)
    with pytest.raises(InputError, match="must have one length, got 3, 3, 4"):
        _check_planes(x, x, np.zeros(4))


def test_plate_poses_cached_stack_as_before():
    from graphcal.initialize import plate_pose_of, plate_poses

    problem = _mixed_problem(False)
    first = plate_poses(problem)  # (computes the marks' poses: the former path)
    again = plate_poses(problem)  # (every pose cached: stacked at once)
    former = np.array(
        [
            plate_pose_of(problem.camera, o) if isinstance(o, Observation) else np.array(o.cam_H_cal)
            for o in problem.observations
        ]
    )
    assert again.tobytes() == first.tobytes() == former.tobytes()
    assert again.flags.writeable and again.shape == (9, 4, 4)
    assert plate_poses(problem, [6, 1]).tobytes() == former[[6, 1]].tobytes()
    assert plate_poses(problem, []).shape == np.array([]).shape


def test_same_poses_as_brute_force():
    """The pairs of robot poses within the repeat tolerances: the block's diagonal-only shortcut against every pair
    tested one by one (repeated poses, poses moved below and above the translation tolerance, blocks of 1-49)."""
    import math

    from graphcal import repeats

    base = make_scene("moving", num_images=20, seed=11).problem.base_H_tool
    rng = np.random.default_rng(0)
    for _ in range(200):
        m = int(rng.integers(1, 40))
        poses = base[rng.integers(0, 20, m)].copy()
        if rng.random() < 0.5:
            poses[:, :3, 3] += rng.normal(0, 3e-5, (m, 3))
        block, repeats._BLOCK = repeats._BLOCK, int(rng.integers(1, 50))
        try:
            got = repeats._same_poses(poses, repeats.REPEAT_ROTATION, repeats.REPEAT_TRANSLATION)
        finally:
            repeats._BLOCK = block
        r, t = poses[:, :3, :3].reshape(m, 9), poses[:, :3, 3]
        min_trace = 1.0 + 2.0 * math.cos(repeats.REPEAT_ROTATION)
        want = [
            (i, j)
            for i in range(m)
            for j in range(i + 1, m)
            if float(r[i] @ r[j]) >= min_trace and np.linalg.norm(t[i] - t[j]) <= repeats.REPEAT_TRANSLATION
        ]
        assert got == want
