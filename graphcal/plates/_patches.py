"""Many small image windows processed at once: OpenCV's whole-image operations on a mosaic of tiles.

The marks of a plate are measured in one window each (about 2 radii around the mark). Looping over hundreds
of windows in Python costs far more than the arithmetic; here equal-size windows are stacked, ``(N, H, W)``,
and laid out as the tiles of one image, each tile surrounded by ``gap`` background pixels (0), so that a
single call of ``connectedComponents``, ``floodFill`` or ``distanceTransform`` treats every tile as if it were
alone:

* regions cannot connect across a gap of 1 pixel or more (4- or 8-connected);
* a flood fill from the mosaic's corner reaches, through the gaps, exactly what a fill from each tile's own
  padded border would reach;
* an L1 distance to the nearest *background* pixel is the same as in the tile padded with background, and an
  L1 distance to the nearest *region* pixel is the same as in the tile alone for distances up to ``gap``
  (a region pixel of another tile is at least ``gap + 1`` away).

Coordinates inside a tile are ``(row, col)`` of the window; the window's position in the image is the caller's.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import cv2
import numpy as np

__all__ = ["Mosaic", "windows", "padded_windows", "components_at", "fill_holes", "l1_distance", "group_medians"]


class Mosaic:
    """Layout of ``count`` tiles of ``shape`` (H, W) in one image, ``gap`` pixels apart and from the edges."""

    def __init__(self, count: int, shape: tuple[int, int], gap: int = 1):
        self.count = int(count)
        self.h, self.w = int(shape[0]), int(shape[1])
        self.gap = int(gap)
        self.cols = max(1, math.ceil(math.sqrt(self.count)))
        self.rows = max(1, math.ceil(self.count / self.cols))

    def join(self, tiles: np.ndarray, fill: int = 0) -> np.ndarray:
        """(count, H, W) tiles -> the mosaic image (2-D, same dtype), gaps set to ``fill``."""
        g, ph, pw = self.gap, self.h + self.gap, self.w + self.gap
        body = np.full((self.rows * self.cols, ph, pw), fill, dtype=tiles.dtype)
        body[: self.count, : self.h, : self.w] = tiles
        body = body.reshape(self.rows, self.cols, ph, pw).transpose(0, 2, 1, 3).reshape(self.rows * ph, self.cols * pw)
        out = np.full((g + self.rows * ph, g + self.cols * pw), fill, dtype=tiles.dtype)
        out[g:, g:] = body
        return out

    def split(self, image: np.ndarray) -> np.ndarray:
        """A mosaic-shaped image -> its (count, H, W) tiles."""
        g, ph, pw = self.gap, self.h + self.gap, self.w + self.gap
        body = image[g:, g:].reshape(self.rows, ph, self.cols, pw).transpose(0, 2, 1, 3)
        return body.reshape(self.rows * self.cols, ph, pw)[: self.count, : self.h, : self.w]


def windows(
    gray: np.ndarray, centres_rc: np.ndarray, half: np.ndarray, min_side: int = 5
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Square windows of ``2 * half + 1`` pixels around integer centres, grouped into stacks of equal shape.

    Parameters
    ----------
    gray : (H, W) array
    centres_rc : (N, 2) int
        Window centres (row, col).
    half : (N,) int
        Half sizes. A window that leaves the image is clipped to it (and forms a stack of its own).

    Yields
    ------
    (indices (K,) int, stack (K, h, w) of gray's dtype, origin (K, 2) int (row, col) of each window)
        Windows with a side shorter than ``min_side`` after clipping are not yielded.
    """
    h, w = gray.shape
    r0 = centres_rc[:, 0] - half
    c0 = centres_rc[:, 1] - half
    r1, c1 = r0 + 2 * half + 1, c0 + 2 * half + 1
    inside = (r0 >= 0) & (c0 >= 0) & (r1 <= h) & (c1 <= w)
    for size in np.unique(half[inside]):
        idx = np.flatnonzero(inside & (half == size))
        view = np.lib.stride_tricks.sliding_window_view(gray, (2 * size + 1, 2 * size + 1))
        yield idx, view[r0[idx], c0[idx]], np.column_stack([r0[idx], c0[idx]])
    for k in np.flatnonzero(~inside):
        a0, b0, a1, b1 = max(r0[k], 0), max(c0[k], 0), min(r1[k], h), min(c1[k], w)
        if a1 - a0 < min_side or b1 - b0 < min_side:
            continue
        yield np.array([k]), gray[a0:a1, b0:b1][None], np.array([[a0, b0]])


def padded_windows(
    gray: np.ndarray, centres_rc: np.ndarray, half: np.ndarray, min_side: int = 5, spread: float = 1.4
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Square windows of ``2 * half + 1`` pixels around integer centres (clipped to the image), in few stacks.

    Windows whose sides differ by at most ``spread`` (largest / smallest) share a stack: each at the top-left
    of its tile, the rest of the tile NaN. (A stack costs a fixed dozen of whole-mosaic operations; a few
    sizes of window, and every window clipped by the image border, would each take one.)

    Parameters
    ----------
    gray : (H, W) array
    centres_rc : (N, 2) int
        Window centres (row, col).
    half : (N,) int
        Half sizes.
    min_side : int
        Windows with a side shorter than this after clipping are left out.
    spread : float

    Yields
    ------
    (indices (K,) int, stack (K, h, w) of gray's dtype (float32 for integer images), origin (K, 2) int
    (row, col) and shape (K, 2) int (rows, cols) of each window)
    """
    h, w = gray.shape
    r0 = np.maximum(centres_rc[:, 0] - half, 0)
    c0 = np.maximum(centres_rc[:, 1] - half, 0)
    r1 = np.minimum(centres_rc[:, 0] + half + 1, h)
    c1 = np.minimum(centres_rc[:, 1] + half + 1, w)
    rows, cols = r1 - r0, c1 - c0
    keep = np.flatnonzero((rows >= min_side) & (cols >= min_side))
    side = np.maximum(rows, cols)[keep]
    order = keep[np.argsort(side, kind="stable")]
    side = np.sort(side, kind="stable")
    dtype = gray.dtype if np.issubdtype(gray.dtype, np.floating) else np.float32
    start = 0
    while start < len(order):
        stop = int(np.searchsorted(side, spread * side[start], side="right"))
        idx = np.sort(order[start:stop])
        start = stop
        th, tw = int(rows[idx].max()), int(cols[idx].max())
        stack = np.full((len(idx), th, tw), np.nan, dtype=dtype)
        shapes = rows[idx] * (w + 1) + cols[idx]
        for code in np.unique(shapes):
            sel = np.flatnonzero(shapes == code)
            rr, cc = divmod(int(code), w + 1)
            view = np.lib.stride_tricks.sliding_window_view(gray, (rr, cc))
            stack[sel, :rr, :cc] = view[r0[idx[sel]], c0[idx[sel]]]
        yield idx, stack, np.column_stack([r0[idx], c0[idx]]), np.column_stack([rows[idx], cols[idx]])


def _bytes(masks: np.ndarray) -> np.ndarray:
    """A bool array as uint8 0 / 1 without a copy (a bool is one byte holding 0 or 1)."""
    return masks.view(np.uint8) if masks.dtype == np.bool_ else masks.astype(np.uint8)


def components_at(
    masks: np.ndarray, seeds_rc: np.ndarray, search: np.ndarray | None = None, connectivity: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """The connected component of each tile's mask at its seed.

    Parameters
    ----------
    masks : (N, H, W) bool
    seeds_rc : (N, 2) int
        Seed (row, col) in each tile, inside it.
    search : (N,) int, optional
        Where the seed is not in the mask, take the component with the most pixels within ``search`` pixels
        (a square) of it (ties: the one met first in the tile's row-major order). None: no search.
    connectivity : 4 or 8

    Returns
    -------
    regions : (N, H, W) bool
        The components (all False where none was found).
    found : (N,) bool
    """
    n = len(masks)
    mosaic = Mosaic(n, masks.shape[1:], gap=1)
    _, labels = cv2.connectedComponents(mosaic.join(_bytes(masks)), connectivity=connectivity)
    tiles = mosaic.split(labels)
    sr, sc = seeds_rc[:, 0], seeds_rc[:, 1]
    lab = tiles[np.arange(n), sr, sc].copy()
    if search is not None:
        for k in np.flatnonzero(lab == 0):
            s = int(search[k])
            near = tiles[k, max(sr[k] - s, 0) : sr[k] + s + 1, max(sc[k] - s, 0) : sc[k] + s + 1]
            near = near[near > 0]
            if near.size == 0:
                continue
            values, counts = np.unique(near, return_counts=True)
            best = values[counts == counts.max()]
            if len(best) > 1:
                flat = tiles[k].ravel()
                best = best[[int(np.argmin([np.flatnonzero(flat == b)[0] for b in best]))]]
            lab[k] = best[0]
    found = lab > 0
    return (tiles == lab[:, None, None]) & found[:, None, None], found


def fill_holes(regions: np.ndarray) -> np.ndarray:
    """(N, H, W) bool regions with their holes filled (background = what each tile's border reaches,
    4-connected)."""
    mosaic = Mosaic(len(regions), regions.shape[1:], gap=1)
    image = mosaic.join(_bytes(regions))
    cv2.floodFill(image, None, (0, 0), 2, flags=4)
    return mosaic.split(image) != 2


def l1_distance(masks: np.ndarray, to_true: bool, gap: int) -> np.ndarray:
    """City-block distance of every tile pixel to the nearest True (``to_true``) or False pixel.

    Parameters
    ----------
    masks : (N, H, W) bool
    to_true : bool
        True: distance to the nearest True pixel of the same tile (exact up to ``gap``; beyond it a True pixel
        of another tile may be nearer). False: distance to the nearest False pixel, pixels outside the tile
        counting as False (exact).
    gap : int
        Background between tiles, >= 1.

    Returns
    -------
    (N, H, W) float32
    """
    mosaic = Mosaic(len(masks), masks.shape[1:], gap=gap)
    if to_true:
        src = mosaic.join(_bytes(~masks), fill=1)
    else:
        src = mosaic.join(_bytes(masks), fill=0)
    return mosaic.split(cv2.distanceTransform(src, cv2.DIST_L1, 3))


def group_medians(values: np.ndarray, groups: np.ndarray, count: int) -> np.ndarray:
    """Median of the values of each group (as ``np.median``: the mean of the two middle values for an even
    count).

    Parameters
    ----------
    values : (P,) float
    groups : (P,) int
        Group of each value, 0 <= g < count, in non-decreasing order.
    count : int

    Returns
    -------
    (count,) float64
        NaN for empty groups.
    """
    out = np.full(count, np.nan)
    if values.size == 0:
        return out
    v = np.asarray(values, dtype=np.float64)
    sizes = np.bincount(groups, minlength=count)
    start = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    # One sort of all groups at once: key = group * stride + value, with the stride a power of two at least
    # twice the values' range, so groups cannot mix; a tie created by rounding is detected and resorted.
    shifted = v - v.min()
    span = float(shifted.max())
    stride = 2.0 ** (math.ceil(math.log2(span)) + 1) if span > 0 else 1.0
    order = np.argsort(groups * stride + shifted, kind="stable")
    ordered = v[order]
    if np.any((np.diff(ordered) < 0) & (groups[1:] == groups[:-1])):
        ordered = v[np.lexsort((v, groups))]
    ok = sizes > 0
    lo = start[ok] + (sizes[ok] - 1) // 2
    hi = start[ok] + sizes[ok] // 2
    out[ok] = 0.5 * (ordered[lo] + ordered[hi])
    return out
