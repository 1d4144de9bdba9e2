"""The batched mark measurement (graphcal.plates._patches, graphcal.plates._marks): the mosaic operations against
OpenCV on each tile alone, the batched ellipse fit against known ellipses, the grouped medians against numpy,
the marks measured together (windows of several sizes padded into shared stacks) against each measured alone
and against drawn truth, the exact uint8 paths of as_gray / to_uint8 / as_gray_u8, and the circle grid's single
pass."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from graphcal.cameras import DivisionCamera
from graphcal.plates import HalconCaltab, ModifiedCircleGrid, render
from graphcal.plates import _marks as marks_module
from graphcal.plates import circle_grid as circle_grid_module
from graphcal.plates._marks import circle_offsets, fit_ellipse, fit_ellipses, measure_marks
from graphcal.plates._patches import components_at, fill_holes, group_medians, l1_distance
from graphcal.plates.base import as_gray, as_gray_u8, to_uint8

_CROSS = cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3))


def _random_masks(rng, count=12, shape=(17, 21)) -> np.ndarray:
    """Blobby random masks (smoothed noise, thresholded): several components and holes per tile."""
    noise = rng.normal(size=(count, *shape)).astype(np.float32)
    smooth = np.stack([cv2.GaussianBlur(n, (0, 0), 1.2) for n in noise])
    return smooth > 0.0


def test_components_and_holes_match_each_tile_alone():
    rng = np.random.default_rng(3)
    masks = _random_masks(rng)
    seeds = np.column_stack([rng.integers(0, 17, len(masks)), rng.integers(0, 21, len(masks))])
    for connectivity in (4, 8):
        regions, found = components_at(masks, seeds, connectivity=connectivity)
        filled = fill_holes(regions)
        for k, m in enumerate(masks):
            _, labels = cv2.connectedComponents(m.astype(np.uint8), connectivity=connectivity)
            lab = labels[tuple(seeds[k])]
            assert found[k] == (lab > 0)
            want = (labels == lab) if lab else np.zeros_like(m)
            np.testing.assert_array_equal(regions[k], want)
            # Holes: what a 4-connected fill from the padded tile's border does not reach.
            padded = np.pad(want.astype(np.uint8), 1)
            cv2.floodFill(padded, None, (0, 0), 2, flags=4)
            np.testing.assert_array_equal(filled[k], padded[1:-1, 1:-1] != 2)


def test_component_search_near_the_seed_takes_the_biggest():
    masks = np.zeros((2, 15, 15), dtype=bool)
    masks[0, 2:5, 2:4] = True  # 6 pixels
    masks[0, 8:12, 8:12] = True  # 16 pixels, also within the search window
    masks[1, 0:2, 0:2] = True  # out of reach of the search
    seeds = np.array([[6, 6], [12, 12]])
    regions, found = components_at(masks, seeds, search=np.array([6, 3]))
    assert found.tolist() == [True, False]
    np.testing.assert_array_equal(regions[0], masks[0] & (np.arange(15)[:, None] >= 8))


def test_l1_distances_match_erosion_and_dilation_per_tile():
    rng = np.random.default_rng(4)
    masks = _random_masks(rng, count=9)
    inner = l1_distance(masks, to_true=False, gap=1)
    gap = 5
    outer = l1_distance(masks, to_true=True, gap=gap)
    for k, m in enumerate(masks):
        u = m.astype(np.uint8)
        for steps in (1, 2, 3):
            eroded = cv2.erode(u, _CROSS, iterations=steps, borderValue=0).astype(bool)
            np.testing.assert_array_equal(inner[k] > steps, eroded)
        for steps in range(1, gap + 1):
            dilated = cv2.dilate(u, _CROSS, iterations=steps).astype(bool)
            np.testing.assert_array_equal(outer[k] <= steps, dilated)


def test_group_medians_equal_numpy():
    rng = np.random.default_rng(5)
    sizes = np.array([0, 1, 2, 5, 8, 0, 13])
    groups = np.repeat(np.arange(len(sizes)), sizes)
    values = np.round(rng.uniform(-20.0, 300.0, groups.size), 1)
    got = group_medians(values, groups, len(sizes))
    for g, n in enumerate(sizes):
        if n == 0:
            assert np.isnan(got[g])
        else:
            assert got[g] == np.median(values[groups == g])  # the same two middle values, the same mean


def _ellipse_points(centre, a, b, angle, n, rng):
    t = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    c, s = np.cos(angle), np.sin(angle)
    x, y = a * np.cos(t), b * np.sin(t)
    return np.column_stack([centre[0] + c * x - s * y, centre[1] + s * x + c * y])


def test_fit_ellipses_recovers_known_ellipses_and_matches_single_fits():
    rng = np.random.default_rng(6)
    truth, sets = [], []
    for n in (5, 7, 40, 96, 12):  # the first set is too small for a fit
        centre = rng.uniform(-100.0, 500.0, 2)
        a = rng.uniform(3.0, 30.0)
        b = a * rng.uniform(0.3, 1.0)
        truth.append((*centre, a, b))
        sets.append(_ellipse_points(centre, a, b, rng.uniform(0.0, np.pi), n, rng))
    groups = np.repeat(np.arange(len(sets)), [len(s) for s in sets])
    fits = fit_ellipses(np.vstack(sets), groups, len(sets))
    assert np.isnan(fits[0]).all()
    for k in range(1, len(sets)):
        # Exact points: centre and axes to rounding (1e-9 of the coordinates), residual RMS ~ 0.
        np.testing.assert_allclose(fits[k, :4], truth[k], rtol=0, atol=1e-9 * 500)
        assert fits[k, 4] < 1e-9
        single = fit_ellipse(sets[k])
        np.testing.assert_allclose(single, fits[k], rtol=0, atol=1e-9 * 500)


def _dots_image(rng, centres, radius):
    """Dark discs (40) on white (210), 8x supersampled, blurred 0.5 px, noise 2 grey levels."""
    h, w, s = 120, 160, 8
    yy, xx = (np.mgrid[0 : h * s, 0 : w * s] + 0.5) / s - 0.5
    img = np.full((h * s, w * s), 210.0)
    for cx, cy in centres:
        img[(xx - cx) ** 2 + (yy - cy) ** 2 <= radius**2] = 40.0
    img = img.reshape(h, s, w, s).mean(axis=(1, 3))
    img = cv2.GaussianBlur(img, (0, 0), 0.5) + rng.normal(0.0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.float32)


def test_marks_measured_together_equal_each_alone_and_the_drawn_centres():
    rng = np.random.default_rng(7)
    centres = np.array([[20.3, 22.7], [61.1, 24.2], [100.6, 20.9], [23.4, 70.5], [66.8, 73.3], [156.5, 60.0]])
    radii = np.array([6.0, 6.0, 6.0, 6.0, 6.0, 6.0])
    gray = _dots_image(rng, centres, 6.0)
    seeds = centres + rng.uniform(-1.0, 1.0, centres.shape)
    rough = radii * np.array([1.0, 1.1, 0.9, 1.0, 1.2, 1.0])  # different window sizes: several stacks
    together, contrast, axes = measure_marks(gray, seeds, rough)
    for k in range(len(seeds)):
        alone = measure_marks(gray, seeds[k : k + 1], rough[k : k + 1])
        np.testing.assert_allclose(alone[0][0], together[k], rtol=0, atol=1e-9, equal_nan=True)
        np.testing.assert_allclose(alone[1][0], contrast[k], rtol=0, atol=1e-9)
    ok = np.isfinite(together[:, 0])
    assert ok[:5].all() and not ok[5]  # the last dot is cut by the image border: rejected
    assert np.max(np.abs(together[ok] - centres[ok])) < 0.05
    np.testing.assert_allclose(axes[ok], 6.0, atol=0.1)
    assert np.all(contrast[ok] > 150.0)


def test_uint8_paths_of_as_gray_and_to_uint8_are_exact():
    rng = np.random.default_rng(8)
    bgr = rng.integers(0, 256, (40, 50, 3)).astype(np.uint8)
    want = cv2.cvtColor(bgr.astype(np.float32), cv2.COLOR_BGR2GRAY)
    np.testing.assert_array_equal(as_gray(bgr), want)
    np.testing.assert_array_equal(as_gray(np.ascontiguousarray(bgr[:, :, 1])), bgr[:, :, 1].astype(np.float32))
    levels = np.concatenate([rng.uniform(-40.0, 300.0, 5000), np.arange(-3.0, 258.0, 0.5), [1e30, -1e30]])
    levels = levels.astype(np.float32).reshape(1, -1)
    np.testing.assert_array_equal(to_uint8(levels), np.clip(np.rint(levels), 0, 255).astype(np.uint8))
    # The 8-bit grey of the chessboard / ChArUco detectors: OpenCV's own 8-bit conversion of a colour image,
    # within one level of rounding the float conversion; a grey uint8 image as it is; others through as_gray.
    grey8 = as_gray_u8(bgr)
    np.testing.assert_array_equal(grey8, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
    assert np.abs(grey8.astype(int) - to_uint8(want).astype(int)).max() <= 1
    plain = np.ascontiguousarray(bgr[:, :, 2])
    assert as_gray_u8(plain) is plain
    wide = (bgr[:, :, 0].astype(np.uint16) * 257).astype(np.uint16)
    np.testing.assert_array_equal(as_gray_u8(wide), bgr[:, :, 0])


def test_circle_grid_takes_one_pass_over_the_image_when_the_first_search_succeeds(monkeypatch):
    cam = _camera()
    grid = ModifiedCircleGrid(8, 10, 0.01, 0.0058, 0.012)
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(np.array([2.9, 0.2, 0.1]))[0]  # seen from the printed side, a little tilted
    pose[:3, 3] = [-0.045, 0.03, 0.3]
    image = render(grid, cam, pose, white=215, black=35, background=120, blur_sigma=0.5, noise_sigma=2.0, seed=1)
    passes = []
    real = circle_grid_module._dark_components

    def counting(*args, **kwargs):
        passes.append("components")
        return real(*args, **kwargs)

    def no_blob_pass(*args, **kwargs):
        raise AssertionError("a blob-detector pass, though the first search succeeds")

    def no_grid_search(*args, **kwargs):
        raise AssertionError("OpenCV's grid search, though the first search succeeds")

    monkeypatch.setattr(circle_grid_module, "_dark_components", counting)
    monkeypatch.setattr(circle_grid_module, "_blob_detector", no_blob_pass)
    monkeypatch.setattr(cv2, "findCirclesGrid", no_grid_search)
    obs = grid.detect(image, cam)
    assert obs is not None and obs.num_points == grid.num_points
    assert passes == ["components"]
    truth = grid.project(cam, pose)
    assert np.sqrt(np.mean(np.sum((obs.pixels - truth) ** 2, axis=1))) < 0.03


@pytest.mark.parametrize("n", [0, 1])
def test_measure_marks_with_no_or_one_seed_outside(n):
    gray = np.full((30, 30), 200.0, dtype=np.float32)
    seeds = np.array([[-40.0, 10.0]])[:n]
    centres, contrast, axes = measure_marks(gray, seeds, np.full(n, 5.0))
    assert centres.shape == (n, 2) and np.isnan(centres).all() and not contrast.any()


def _camera() -> DivisionCamera:
    """640 x 512, f = 1000 px, barrel distortion (kappa r^2 = -1.5 % at the image corners)."""
    return DivisionCamera(focus=0.008, kappa=-900.0, sx=8.0e-6, sy=8.0e-6, cx=322.4, cy=251.7, width=640, height=512)


@pytest.mark.parametrize("tilt", [0.0, 0.5, 0.8])
def test_perspective_offsets_do_not_depend_on_the_contour_samples(monkeypatch, tilt):
    cam = _camera()
    for obj in (ModifiedCircleGrid(10, 10, 0.01, 0.006, 0.012), HalconCaltab(7, 7, 0.0125, 0.5)):
        pose = np.eye(4)
        pose[:3, :3] = cv2.Rodrigues(np.array([tilt, 0.3 * tilt, 0.0]))[0]
        pose[:3, 3] = -pose[:3, :3] @ obj.points.mean(axis=0) + [0.01, 0.0, 0.25]
        used = circle_offsets(cam, pose, np.array(obj.points), np.array(obj.radii))
        monkeypatch.setattr(marks_module, "_CONTOUR_SAMPLES", 96)
        dense = circle_offsets(cam, pose, np.array(obj.points), np.array(obj.radii))
        monkeypatch.undo()
        assert np.abs(used).max() > 0.004  # a correction of 0.005-0.7 px is there to be measured
        np.testing.assert_allclose(used, dense, rtol=0, atol=1e-11)  # rounding of the sums only


def test_dark_components_from_borders_match_opencv_component_statistics():
    # Discs, an ellipse and a bar (dark on bright), one disc cut by the image border: the border-polygon centres
    # against connectedComponentsWithStats' pixel centroids (the polygon through the boundary pixels' centres
    # has its centroid within a few hundredths of a pixel of the pixels' for these convex shapes).
    img = np.full((120, 160), 220, dtype=np.uint8)
    cv2.circle(img, (30, 30), 6, 30, -1)
    cv2.circle(img, (80, 40), 9, 30, -1)
    cv2.ellipse(img, (120, 80), (10, 5), 30, 0, 360, 30, -1)
    cv2.rectangle(img, (20, 90), (70, 95), 30, -1)  # 51 x 6: longer than 4 x its width, refused
    cv2.circle(img, (2, 70), 6, 30, -1)  # cut by the border, refused
    centres = circle_grid_module._dark_components(img, 128.0)
    _, _, stats, cents = cv2.connectedComponentsWithStats((img <= 128).astype(np.uint8), connectivity=8)
    want = cents[[i for i in range(1, len(stats)) if stats[i, 0] > 0 and stats[i, 2] < 4 * stats[i, 3]]]
    assert len(centres) == 3 and len(want) == 3
    d = np.linalg.norm(centres[:, None, :] - want[None, :, :], axis=2)
    assert np.all(d.min(axis=1) < 0.05)
