"""The input-pose check on many poses (a stream of pose pairs, issue 18): each pose against PARTNERS others.

Truth: synthetic pose pairs from a known chain (``cam_H_cal_i = cam_H_tool inv(base_H_tool_i) base_H_cal``) with
pose noise, one pose made wrong; and the check over every pair, which the subsampled check must agree with.
"""

from __future__ import annotations

import numpy as np
import pytest

import graphcal.input_check as ic
from graphcal.input_check import ALL_PAIRS_LIMIT, PARTNERS, input_pose_diagnostics, pair_indices
from graphcal.pose import rotation_about_axis


def _pose(rng, angle_deg: float, shift: float) -> np.ndarray:
    h = np.eye(4)
    axis = rng.normal(size=3)
    h[:3, :3] = rotation_about_axis(axis / np.linalg.norm(axis), np.radians(rng.uniform(0, angle_deg)))
    h[:3, 3] = rng.normal(scale=shift, size=3)
    return h


def _pose_pairs(m: int, seed: int, rotation_noise=0.05, translation_noise=2e-4):
    """m consistent moving-camera pose pairs with noise on the plate poses (deg, m)."""
    rng = np.random.default_rng(seed)
    x, z = _pose(rng, 30, 0.1), _pose(rng, 30, 0.5)
    robot = np.array([_pose(rng, 60, 0.3) for _ in range(m)])
    plates = np.array([x @ np.linalg.inv(b) @ z for b in robot])
    for p in plates:  # noise: a small rotation and shift
        p[:] = p @ _pose(rng, rotation_noise * 2, translation_noise)
    return robot, plates


@pytest.mark.parametrize("m", [ALL_PAIRS_LIMIT + 1, 400, 1001])
def test_many_poses_each_have_partners_pairs_without_repeats(m):
    i, j = pair_indices(m)
    assert len(i) == m * PARTNERS // 2 and np.all(i < j)
    assert len({(a, b) for a, b in zip(i, j)}) == len(i)  # no pair twice
    assert np.all(np.bincount(np.concatenate([i, j]), minlength=m) == PARTNERS)
    gaps = np.unique(np.minimum(j - i, m - (j - i)))  # index distances (mod m): from neighbours to across the set
    assert gaps[0] == 1 and gaps[-1] == (m - 1) // 2 and len(gaps) == PARTNERS // 2


def test_few_poses_compare_every_pair():
    i, j = pair_indices(ALL_PAIRS_LIMIT)
    assert len(i) == ALL_PAIRS_LIMIT * (ALL_PAIRS_LIMIT - 1) // 2


def test_a_wrong_pose_among_many_is_named_as_by_the_check_of_every_pair(monkeypatch):
    robot, plates = _pose_pairs(400, seed=4)
    turn = np.eye(4)
    turn[:3, :3] = rotation_about_axis(np.array([0.0, 0.6, 0.8]), np.radians(3.0))
    robot[123] = robot[123] @ turn  # 3 deg off: ten times the check's floor on the rotation noise (0.29 deg)
    found = input_pose_diagnostics(robot, plates)
    assert [(d.code, d.images) for d in found] == [("input-pose-image", (123,))]
    assert found[0].parameters["pairs"] == PARTNERS
    sampled = ic.data_tolerances(robot, plates)
    monkeypatch.setattr(ic, "ALL_PAIRS_LIMIT", 10**6)
    every = input_pose_diagnostics(robot, plates)
    assert [(d.code, d.images) for d in every] == [("input-pose-image", (123,))]
    full = ic.data_tolerances(robot, plates)
    # The noise from 120 partners per pose against all 399: robust medians of different samples, within 10 %.
    assert sampled.rotation_noise == pytest.approx(full.rotation_noise, rel=0.1)
    assert sampled.translation_noise == pytest.approx(full.translation_noise, rel=0.1)


def test_clean_many_poses_give_no_warning():
    robot, plates = _pose_pairs(600, seed=6)
    assert input_pose_diagnostics(robot, plates) == []


def test_the_vectorised_median_is_numpys_nanmedian():
    """Per image, the sorted middle of its values equals numpy's nanmedian (the same two values averaged)."""
    robot, plates = _pose_pairs(40, seed=7)
    pairs = ic._pairs(robot, plates)
    rng = np.random.default_rng(8)
    values = rng.normal(size=pairs.count)
    values[rng.random(pairs.count) < 0.3] = np.nan
    table = np.full((40, 40), np.nan)
    table[pairs.i, pairs.j] = values
    table[pairs.j, pairs.i] = values
    assert ic._per_image_median(values, pairs, 40) == float(np.median(np.nanmedian(table, axis=1)))
