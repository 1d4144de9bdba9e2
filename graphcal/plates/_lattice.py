"""Putting blobs in grid order by growing their square lattice (circle grids).

A plate's dots lie on a square lattice (the asymmetric grid's on one turned by 45 degrees), which the image
shows through a perspective map bent a little by distortion. :func:`grow_cells` links blobs into lattice cells
from a seed, in blocks that triple in size, each predicted by a homography fitted to the cells found so far
(whole-array steps); :func:`match_lattice` finds the object's lattice among the cells under the eight lattice
symmetries. :func:`grow_lattice` is the older cell-by-cell growth of the strong-perspective fallback.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

__all__ = ["D4", "grow_cells", "match_lattice", "grow_lattice"]

# The eight symmetries of the square lattice (rotations by 90 degrees, with and without a mirror).
D4 = [
    np.array(m)
    for m in (
        [[1, 0], [0, 1]], [[0, -1], [1, 0]], [[-1, 0], [0, -1]], [[0, 1], [-1, 0]],
        [[1, 0], [0, -1]], [[-1, 0], [0, 1]], [[0, 1], [1, 0]], [[0, -1], [-1, 0]],
    )
]  # fmt: skip

# A blob joins a predicted cell within this fraction of the local lattice step.
_CAPTURE = 0.3


def _squared_distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) squared distances between points (., 2); a point and itself (same arrays) at infinity."""
    d = (a[:, None, 0] - b[None, :, 0]) ** 2 + (a[:, None, 1] - b[None, :, 1]) ** 2
    if a is b:
        np.fill_diagonal(d, np.inf)
    return d


def _seed(blobs: np.ndarray, d: np.ndarray) -> tuple[int, np.ndarray, np.ndarray] | None:
    """The blob that looks most like an inner lattice point, and its two lattice steps (2,) each.

    An inner point's four nearest neighbours come in two opposite pairs of about equal length: their vectors
    sum to about zero. Among the blobs whose four neighbours are within a factor 1.5 in distance, the one with
    the smallest sum (relative to the step), ties to the one nearest the blobs' median.
    """
    if len(blobs) < 5:
        return None
    near = np.argpartition(d, 3, axis=1)[:, :4]  # the four nearest (d: squared distances), in any order
    near = np.take_along_axis(near, np.argsort(np.take_along_axis(d, near, axis=1), axis=1), axis=1)
    vec = blobs[near] - blobs[:, None, :]  # (M, 4, 2)
    length = np.linalg.norm(vec, axis=2)
    even = length[:, 3] <= 1.5 * length[:, 0]
    score = np.linalg.norm(vec.sum(axis=1), axis=1) / np.maximum(length.mean(axis=1), 1e-12)
    centre = np.linalg.norm(blobs - np.median(blobs, axis=0), axis=1)
    centre = centre / max(float(centre.max()), 1e-12)
    score = np.where(even, score + 1e-3 * centre, np.inf)
    seed = int(np.argmin(score))
    if not score[seed] < 0.25:
        return None
    u = vec[seed, 0]
    others = vec[seed, 1:]
    sines = np.abs(u[0] * others[:, 1] - u[1] * others[:, 0]) / (length[seed, 0] * length[seed, 1:])
    if sines.max() < 0.7:
        return None  # no second lattice direction among the nearest neighbours
    return seed, u, others[int(np.argmax(sines))]


@functools.lru_cache(maxsize=16)
def _block(half: int) -> tuple[np.ndarray, np.ndarray]:
    """The cells (n, 2) float of the square block of half side ``half`` around (0, 0), and (3 n, 2) the cells,
    then each cell's neighbour along the first axis, then along the second. (Read-only.)"""
    a, b = np.mgrid[-half : half + 1, -half : half + 1]
    grid = np.column_stack([a.ravel(), b.ravel()]).astype(np.float64)
    probe = np.concatenate([grid, grid + (1.0, 0.0), grid + (0.0, 1.0)])
    grid.setflags(write=False)
    probe.setflags(write=False)
    return grid, probe


def grow_cells(blobs: np.ndarray, reach: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Blobs linked into lattice cells around an inner-looking seed.

    The seed's steps give an affine map lattice -> image for the seed's 3 x 3 block; then, with the block's
    half side tripled each round up to ``reach`` (and a last round at that size), a homography fitted to the
    cells found so far predicts every cell of the block, and each cell takes the nearest blob within 0.3 of
    its local step (of the cells that want one blob, the nearest). A prediction that is off by more than that
    (perspective or distortion beyond what the homography of the smaller block foresaw) leaves the cell empty
    until a later round; it never
    takes a neighbour's blob, which is at least 0.7 steps away.

    Parameters
    ----------
    blobs : (M, 2) float
        Blob centres [pixel].
    reach : int
        Most cells from the seed along each lattice axis (the object's largest extent in cells, less one).

    Returns
    -------
    (cells (n, 2) int, index (n,) int) or None
        Lattice coordinates of the cells found (the seed at (0, 0)) and the blob in each.
    """
    pts = np.asarray(blobs, dtype=np.float64)
    start = _seed(pts, _squared_distances(pts, pts))
    if start is None:
        return None
    seed, u, v = start
    h = np.array([[u[0], v[0], pts[seed, 0]], [u[1], v[1], pts[seed, 1]], [0.0, 0.0, 1.0]])
    half, final = 1, False
    while True:
        grid, probe = _block(half)
        # The cells and their neighbours along both axes through the map: predicted positions, local steps.
        q = probe @ h[:, :2].T + h[:, 2]
        q = q[:, :2] / q[:, 2:3]
        g = len(grid)
        pred, along_a, along_b = q[:g], q[g : 2 * g], q[2 * g :]
        step2 = np.minimum(np.sum((along_a - pred) ** 2, axis=1), np.sum((along_b - pred) ** 2, axis=1))
        dist = _squared_distances(pred, pts)  # (cells, blobs)
        best = np.argmin(dist, axis=1)
        gap = dist[np.arange(len(grid)), best]
        want = np.flatnonzero(gap < _CAPTURE**2 * step2)
        # One blob for one cell: of the cells that want the same blob, the nearest.
        order = want[np.lexsort((gap[want], best[want]))]
        win = order[np.concatenate([[True], best[order][1:] != best[order][:-1]])] if len(order) else order
        cells, index = grid[win].astype(np.intp), best[win]
        if final or len(cells) < 6:
            break
        h, _ = cv2.findHomography(grid[win], pts[index], 0)
        if h is None:
            return None
        final = half >= reach  # (one more round at full size, with the homography of the whole block)
        half = min(3 * half, reach)
    return (cells, index) if len(cells) >= 6 else None


def match_lattice(cells: np.ndarray, index: np.ndarray, lattice: np.ndarray) -> list[np.ndarray]:
    """The placements of the object's lattice on the cells found, one per set of blobs it covers.

    Parameters
    ----------
    cells : (n, 2) int
        Lattice coordinates of the cells found.
    index : (n,) int
        The blob in each cell.
    lattice : (N, 2) int
        The object's lattice coordinates, in its point order.

    Returns
    -------
    list of (N,) int arrays
        For each placement (a lattice symmetry and a translation that put every object point on a found cell),
        the blob of each object point; placements that cover the same blobs are listed once (the grid's
        symmetric orders are tried later by :func:`graphcal.plates.base.grid_candidates`).
    """
    lo = cells.min(axis=0)
    span = cells.max(axis=0) - lo + 1
    grid = np.full(tuple(span), -1, dtype=np.intp)
    grid[cells[:, 0] - lo[0], cells[:, 1] - lo[1]] = index
    out, seen = [], set()
    for g in D4:
        mapped = lattice @ g.T
        mapped = mapped - mapped.min(axis=0)
        extent = mapped.max(axis=0) + 1
        if np.any(extent > span):
            continue
        for t0 in range(span[0] - extent[0] + 1):
            for t1 in range(span[1] - extent[1] + 1):
                blobs = grid[mapped[:, 0] + t0, mapped[:, 1] + t1]
                if np.all(blobs >= 0):
                    key = np.sort(blobs).tobytes()
                    if key not in seen:
                        seen.add(key)
                        out.append(blobs)
    return out


def grow_lattice(blobs: np.ndarray) -> dict | None:
    """Lattice cells (a, b) -> blob index, grown from the blob nearest the blobs' median position (the
    homography-predicted growth of the strong-perspective fallback)."""
    n = len(blobs)
    d = np.linalg.norm(blobs[:, None, :] - blobs[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    seed = int(np.argmin(np.linalg.norm(blobs - np.median(blobs, axis=0), axis=1)))
    near = np.argsort(d[seed])[:4]
    vecs = blobs[near] - blobs[seed]
    u = vecs[0]
    others = vecs[1:]
    sines = np.abs(u[0] * others[:, 1] - u[1] * others[:, 0]) / (np.linalg.norm(u) * np.linalg.norm(others, axis=1))
    if sines.max() < 0.5:
        return None  # no second lattice direction among the nearest neighbours
    v = others[int(np.argmax(sines))]
    cells = {(0, 0): seed}
    taken = {seed}
    origin = blobs[seed]
    for _ in range(4 * int(np.sqrt(n)) + 10):
        keys = np.array(list(cells.keys()), dtype=np.float64)
        pts = blobs[list(cells.values())]
        if len(cells) >= 8:
            h, _ = cv2.findHomography(keys, pts, 0)
            if h is None:
                return None

            def predict(c, h=h):
                q = h @ np.array([c[0], c[1], 1.0])
                return q[:2] / q[2]
        else:

            def predict(c):
                return origin + c[0] * u + c[1] * v

        frontier = {
            (a + da, b + db)
            for a, b in cells
            for da, db in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if (a + da, b + db) not in cells
        }
        added = 0
        for c in sorted(frontier):
            q = predict(c)
            step = min(np.linalg.norm(predict((c[0] + 1, c[1])) - q), np.linalg.norm(predict((c[0], c[1] + 1)) - q))
            dist = np.linalg.norm(blobs - q, axis=1)
            k = int(np.argmin(dist))
            if dist[k] < 0.3 * step and k not in taken:
                cells[c] = k
                taken.add(k)
                added += 1
        if not added:
            break
    return cells
