"""Images that repeat a pose: robot poses the same within the robot's repeatability, image files the same bytes.

A repeated pose adds no information about the hand-eye poses that its first image did not give: the robot's error at
that pose, and with the same image file the marks' error too, are the same in every copy. Counted as independent
views they make the error bars too small (by the square root of the copies), and a copied image paired with
another robot pose is simply wrong. Typical causes: a manifest's ``indices`` that repeats a number, a pose file
copied to several names, an image copied over another.

:func:`find_repeats` gives the groups (image indices), :func:`repeat_diagnostics` the findings:
'repeated-poses', severity 'error' when a group repeats a picture too and 'warning' for images re-shot at one
pose (the error budget counts them as one draw of the pose's error); 'repeated-images', one picture for
different poses, 'error'. Robot poses repeat when both their tool positions and their tool
orientations agree within :data:`REPEAT_TRANSLATION` and :data:`REPEAT_ROTATION`: a robot's pose repeatability
(ISO 9283; 0.01-0.1 mm for industrial arms) and far below the motion between calibration views (tens of mm and
degrees). docs/quality.md lists the codes.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from graphcal.diagnostics import Diagnostic
from graphcal.errors import InputError
from graphcal.pose import as_transforms

__all__ = ["REPEAT_ROTATION", "REPEAT_TRANSLATION", "Repeats", "find_repeats", "pose_labels", "repeat_diagnostics"]

#: Robot poses closer than this in orientation (radians, 0.01 deg) ...
REPEAT_ROTATION = math.radians(0.01)
#: ... and in tool position (metres, 0.05 mm) are the same pose.
REPEAT_TRANSLATION = 0.05e-3
_BLOCK = 512  # rows of the pairwise comparison at a time (memory: _BLOCK x M)


@dataclass(frozen=True)
class Repeats:
    """The images that repeat a pose, as groups of image indices (each ascending, groups by their first image).

    Attributes
    ----------
    poses : tuple of tuple of int
        Images whose robot poses are the same (within the tolerances, linked pairwise).
    files : tuple of tuple of int
        Images whose files hold the same bytes (empty without image files).
    listed : tuple of tuple of int
        Images that are the same file (the same path listed more than once), a part of ``files``.
    rotation_tolerance, translation_tolerance : float
        The tolerances the robot poses were compared with (radians, metres).
    """

    poses: tuple = ()
    files: tuple = ()
    listed: tuple = ()
    rotation_tolerance: float = REPEAT_ROTATION
    translation_tolerance: float = REPEAT_TRANSLATION

    @property
    def groups(self) -> tuple:
        """Both kinds joined: the images that are one view, not independent ones (a group shares an image with
        another group of the other kind: they are one). Each image not in a group is a view of its own."""
        return _components([*self.poses, *self.files])

    def __bool__(self) -> bool:
        return bool(self.poses or self.files)


def find_repeats(
    base_H_tool,
    image_files: Sequence | None = None,
    *,
    rotation_tolerance: float = REPEAT_ROTATION,
    translation_tolerance: float = REPEAT_TRANSLATION,
) -> Repeats:
    """The images that repeat a robot pose or an image file.

    Parameters
    ----------
    base_H_tool : (M, 4, 4) float
        The robot poses, metres.
    image_files : sequence of str or os.PathLike, optional
        Each pose's image file (length M); files that cannot be read are left out of the comparison.
    rotation_tolerance : float
        Radians: orientations closer than this are the same (default :data:`REPEAT_ROTATION`).
    translation_tolerance : float
        Metres: tool positions closer than this are the same (default :data:`REPEAT_TRANSLATION`).

    Returns
    -------
    Repeats
        The groups, indices into ``base_H_tool``.
    """
    poses = as_transforms(base_H_tool, "base_H_tool")
    for name, value in (("rotation_tolerance", rotation_tolerance), ("translation_tolerance", translation_tolerance)):
        if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise InputError(name, f"must be a finite number >= 0, got {value!r}")
    if image_files is not None and len(image_files) != len(poses):
        raise InputError("image_files", f"has {len(image_files)} files for {len(poses)} robot poses")
    same = _same_poses(poses, rotation_tolerance, translation_tolerance)
    files = _same_files(image_files) if image_files is not None else ()
    listed = _same_paths(image_files) if image_files is not None else ()
    return Repeats(
        _components(same),
        _components(files),
        _components(listed),
        float(rotation_tolerance),
        float(translation_tolerance),
    )


def pose_labels(base_H_tool, groups: Sequence[Sequence[int]] | None = None, *, checked: bool = False) -> np.ndarray:
    """(M,) int: per image, the label of its robot pose (0, 1, ... in order of first appearance): images that repeat
    a pose (:func:`find_repeats`' ``poses``, or the ``groups`` given) share a label; the error budget counts each
    pose's error once (:mod:`graphcal.budget`).

    ``base_H_tool`` is (M, 4, 4), the tool in the base frame, metres (the tolerances of :func:`find_repeats`);
    ``groups`` are sequences of indices into it; ``checked``: ``base_H_tool`` is a float array of rigid transforms
    checked before (a problem's robot poses), not checked again."""
    m = len(base_H_tool)
    if groups is None:
        poses = base_H_tool if checked else as_transforms(base_H_tool, "base_H_tool")
        pairs = _same_poses(poses, REPEAT_ROTATION, REPEAT_TRANSLATION)
        if not pairs:  # (no pose repeats: each its own label)
            return np.arange(m)
        groups = _components(pairs)
    first = np.arange(m)
    for g in groups:
        first[list(g)] = min(g)
    return np.unique(first, return_inverse=True)[1].astype(int).reshape(-1)


def _same_poses(poses: np.ndarray, rotation_tolerance: float, translation_tolerance: float) -> list[tuple[int, int]]:
    """Pairs (i < j) of poses within both tolerances."""
    m = len(poses)
    r = poses[:, :3, :3].reshape(m, 9)
    t = poses[:, :3, 3]
    # angle(R_i^T R_j) < tol  <=>  trace(R_i^T R_j) = sum(R_i * R_j) > 1 + 2 cos(tol)
    min_trace = 1.0 + 2.0 * math.cos(min(rotation_tolerance, math.pi))
    out = []
    for start in range(0, m, _BLOCK):
        stop = min(m, start + _BLOCK)
        # The rotations first (one product per block); distances only for the pairs they leave (few, usually).
        # (np.flatnonzero of the flat block: the same pairs in the same order as np.nonzero, which costs ten times
        # more on a block of a thousand images.)
        hits = np.flatnonzero((r[start:stop] @ r.T) >= min_trace)
        # (Only the block's diagonal, each pose with itself: the usual case, no pair to test.)
        if len(hits) == stop - start and (hits == np.arange(start, start + len(hits) * (m + 1), m + 1)).all():
            continue
        rows, cols = np.divmod(hits, m)
        rows = rows + start
        keep = cols > rows
        rows, cols = rows[keep], cols[keep]
        near = np.linalg.norm(t[rows] - t[cols], axis=1) <= translation_tolerance
        out.extend(zip(rows[near].tolist(), cols[near].tolist()))
    return out


def _same_files(image_files: Sequence) -> list[tuple[int, ...]]:
    """Groups of indices whose files have the same SHA-256 (the same bytes). Only files of the same size are read
    and hashed: files of different sizes differ (an image set seldom has two of one size, so its images are not
    read once more)."""
    by_size: dict[int, list[int]] = {}
    for k, path in enumerate(image_files):
        try:
            by_size.setdefault(os.path.getsize(path), []).append(k)
        except OSError:
            continue  # the detection reports a file it cannot read
    by_hash: dict[tuple[int, str], list[int]] = {}
    for size, group in by_size.items():
        for k in group if len(group) > 1 else ():
            try:
                key = (size, _sha256(image_files[k]))
            except OSError:
                continue
            by_hash.setdefault(key, []).append(k)
    return [tuple(sorted(g)) for g in by_hash.values() if len(g) > 1]


def _same_paths(image_files: Sequence) -> list[tuple[int, ...]]:
    """Groups of indices that name the same file."""
    by_path: dict[str, list[int]] = {}
    for k, path in enumerate(image_files):
        by_path.setdefault(os.path.normpath(os.path.abspath(path)), []).append(k)
    return [tuple(g) for g in by_path.values() if len(g) > 1]


def _sha256(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _components(links: Sequence[Sequence[int]]) -> tuple:
    """Connected components of the images linked by ``links`` (each a pair or a group), only those of 2 or more."""
    parent: dict[int, int] = {}

    def root(a: int) -> int:
        parent.setdefault(a, a)
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for link in links:
        first = root(int(link[0]))
        for other in link[1:]:
            parent[root(int(other))] = first
    groups: dict[int, list[int]] = {}
    for a in list(parent):
        groups.setdefault(root(a), []).append(a)
    return tuple(sorted(tuple(sorted(g)) for g in groups.values() if len(g) > 1))


def repeat_diagnostics(
    repeats: Repeats, images: Sequence[int] | None = None, *, pose_pairs: bool = False
) -> list[Diagnostic]:
    """The findings of :func:`find_repeats`: 'repeated-poses' (robot poses; severity 'error' when a group repeats a
    picture as well, 'warning' for distinct pictures) and 'repeated-images' (files whose robot poses differ, 'error'),
    each listing its groups.

    Parameters
    ----------
    repeats : Repeats
    images : sequence of int, optional
        The number of each pose's image (default: the indices themselves), which the diagnostics' ``images`` (the
        groups' members, group after group) and ``parameters['groups']`` refer to.
    pose_pairs : bool
        The poses are pose pairs (a measured target pose each, no images): the sentences say "pairs".
    """
    number = (lambda k: int(k)) if images is None else (lambda k: int(images[k]))
    out = []
    if repeats.poses:
        notes = [_file_note(g, repeats) for g in repeats.poses]
        tolerance = "(within {translation_mm:.3g} mm and {rotation_deg:.3g} deg, a robot's repeatability)"
        things = "pose pairs" if pose_pairs else "images"
        if len(repeats.poses) == 1:
            lead = things.capitalize() + " {groups} repeat one robot pose " + tolerance + "."
        else:
            lead = "{count} groups of " + things + " repeat a robot pose each " + tolerance + ": {groups}."
        # The same picture again is a mistake in the image list; a re-shot image at one pose is a deliberate
        # re-measurement, which the error budget counts as one draw of the pose's error (graphcal.budget).
        copied = any(note for note in notes)
        out.append(
            _group_diagnostic(
                "repeated-poses",
                repeats,
                repeats.poses,
                notes,
                number,
                lead
                + " A repeated pose is not an independent view: the error bars count its robot error once"
                + (
                    " and a repeated picture once. Check the manifest's indices and the pose files (a number listed "
                    "twice, a pose file copied to another name)."
                    if copied
                    else "; keep one pair per pose unless its poses were measured again on purpose."
                    if pose_pairs
                    else "; keep one image per pose unless the images were re-shot on purpose."
                ),
                "error" if copied else "warning",
            )
        )
    in_pose_group = {frozenset(g) for g in repeats.poses}
    other_files = tuple(g for g in repeats.files if not any(frozenset(g) <= p for p in in_pose_group))
    if other_files:
        if len(other_files) == 1:
            lead = "Image files {groups} hold the same picture for different robot poses."
        else:
            lead = "{count} groups of image files hold the same picture for different robot poses each: {groups}."
        out.append(
            _group_diagnostic(
                "repeated-images",
                repeats,
                other_files,
                [""] * len(other_files),
                number,
                lead + " At most one image of a group shows its own pose: an image copied over another? Replace "
                "the copies by the images taken at their poses, or leave them out.",
            )
        )
    return out


def _file_note(group: Sequence[int], repeats: Repeats) -> str:
    """What a group of repeated robot poses shares besides: the same file listed again, or the same picture."""
    members = set(group)
    if any(members <= set(g) for g in repeats.listed):
        return f" (one image file listed {len(members)} times)"
    shared = max((len(members & set(g)) for g in repeats.files), default=0)
    if shared == len(members):
        return " (the same picture too)"
    return " (some of them the same picture)" if shared >= 2 else ""


def _group_diagnostic(code: str, repeats: Repeats, groups, notes, number, sentence: str,
                      severity: str = "error") -> Diagnostic:  # fmt: skip
    members = [k for g in groups for k in g]
    fields = []
    position = 0
    for g, note in zip(groups, notes):
        fields.append(", ".join(f"{{image[{position + n}]}}" for n in range(len(g))) + note)
        position += len(g)
    return Diagnostic(
        code,
        severity,
        sentence.replace("{groups}", "; ".join(fields)),
        images=tuple(number(k) for k in members),
        parameters={
            "count": len(groups),
            "groups": [[number(k) for k in g] for g in groups],
            "translation_mm": 1000.0 * repeats.translation_tolerance,
            "rotation_deg": math.degrees(repeats.rotation_tolerance),
        },
    )
