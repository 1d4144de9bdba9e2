"""Blobs put in grid order by growing their lattice (graphcal.plates._lattice), against lattices of known order:
projected through a tilted homography with barrel distortion, with clutter, duplicates, a missing dot."""

from __future__ import annotations

import numpy as np
import pytest

from graphcal.plates._lattice import grow_cells, match_lattice


def _view(rows: int, cols: int, rng, tilt: float = 0.35, bend: float = 0.04):
    """Image positions (rows * cols, 2) of a rows x cols lattice (point k = i * cols + j) seen under perspective
    with barrel distortion and 0.2 px of jitter, and the object's lattice coordinates (j, i)."""
    i, j = np.divmod(np.arange(rows * cols), cols)
    xy = np.column_stack([j, i]).astype(float) - [(cols - 1) / 2, (rows - 1) / 2]
    c, s = np.cos(0.4), np.sin(0.4)
    h = np.array([[c, -s, 0.0], [s, c, 0.0], [tilt / cols, 0.5 * tilt / rows, 1.0]])
    q = np.column_stack([xy, np.ones(len(xy))]) @ h.T
    p = q[:, :2] / q[:, 2:3]
    r2 = np.sum(p**2, axis=1, keepdims=True) / np.max(np.sum(p**2, axis=1))
    p = p * (1.0 - bend * r2)  # barrel distortion: the corners pulled in by up to 4 %
    pixels = 320.0 + 22.0 * p + rng.normal(0.0, 0.2, p.shape)
    return pixels, np.column_stack([j, i])


def _clutter(rng, pixels: np.ndarray, count: int) -> np.ndarray:
    """Random points at least 5 px from every lattice point."""
    out = []
    while len(out) < count:
        q = rng.uniform(0.0, 640.0, 2)
        if np.min(np.linalg.norm(pixels - q, axis=1)) > 5.0:
            out.append(q)
    return np.array(out)


@pytest.mark.parametrize("rows, cols", [(10, 10), (6, 9)])
def test_lattice_found_among_clutter_in_an_order_of_the_grid(rows, cols):
    rng = np.random.default_rng(11)
    pixels, lattice = _view(rows, cols, rng)
    blobs = np.vstack([pixels, _clutter(rng, pixels, 40)])
    blobs = blobs[rng.permutation(len(blobs))]
    grown = grow_cells(blobs, int(np.ptp(lattice, axis=0).max()))
    assert grown is not None
    placements = match_lattice(*grown, lattice)
    assert len(placements) == 1
    found = blobs[placements[0]]
    # Every object point on its own dot, and the order one of the grid's symmetric orders: neighbours in the
    # object's lattice are neighbours in the image (the grid order up to the lattice symmetries).
    d = np.linalg.norm(found[:, None, :] - pixels[None, :, :], axis=2)
    assert np.all(d.min(axis=1) < 1e-9) and len(np.unique(d.argmin(axis=1))) == rows * cols
    grid = found.reshape(rows, cols, 2)
    along = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    across = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    assert 10.0 < along.min() and along.max() < 40.0 and 10.0 < across.min() and across.max() < 40.0


def test_lattice_with_a_missing_dot_or_too_few_blobs_is_not_placed():
    rng = np.random.default_rng(12)
    pixels, lattice = _view(10, 10, rng)
    grown = grow_cells(np.delete(pixels, 37, axis=0), 9)
    assert grown is not None and len(grown[0]) == 99
    assert match_lattice(*grown, lattice) == []
    assert grow_cells(pixels[:4], 9) is None
    line = np.column_stack([np.arange(20.0) * 15.0, np.full(20, 100.0)])
    assert grow_cells(line, 9) is None  # no second lattice direction


def test_a_blob_reported_twice_takes_one_cell():
    rng = np.random.default_rng(13)
    pixels, lattice = _view(10, 10, rng)
    blobs = np.vstack([pixels, pixels[55] + [1.5, -1.0]])  # the detector saw dot 55 twice, 1.8 px apart
    grown = grow_cells(blobs, 9)
    assert grown is not None
    placements = match_lattice(*grown, lattice)
    assert len(placements) == 1
    assert len(np.unique(placements[0])) == 100
