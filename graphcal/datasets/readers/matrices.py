"""4 x 4 matrices in JSON (nested lists, MoveIt calibration) and in OpenCV FileStorage files (camodocal).

Neither format fixes its length unit: the readers take a REQUIRED ``unit`` ('m' or 'mm') and return metres.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from graphcal.datasets.patterns import parse_pattern
from graphcal.datasets.readers._common import _matrix4, _read_text, _scale
from graphcal.errors import FileFormatError, InputError
from graphcal.io.yaml_text import parse_json

__all__ = ["read_json_matrices", "read_opencv_matrices", "opencv_transforms"]


def read_json_matrices(path: Any, *, unit: str) -> np.ndarray:
    """A JSON file of nested 4 x 4 matrices (row-major, last row 0 0 0 1) as an (..., 4, 4) array in metres.

    MoveIt calibration's ``pose_samples.json`` is a list of samples ``[eef_wrt_world, obj_wrt_sensor]``: shape
    (M, 2, 4, 4), element 0 = **base_H_tool**, element 1 = **cam_H_target**, metres.

    Parameters
    ----------
    unit : {'m', 'mm'}
        The file's length unit, REQUIRED (JSON does not say).

    Raises
    ------
    FileFormatError
        Not JSON (with the line), not nested lists of numbers ending in 4 x 4, non-rigid matrices.
    """
    p, text = _read_text(path)
    scale = _scale(unit, p)
    data = parse_json(text, p)
    try:
        arr = np.array(data, dtype=float)
    except (TypeError, ValueError):
        raise FileFormatError(p, "must hold nested lists of numbers of equal lengths (4 x 4 matrices)") from None
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise FileFormatError(p, f"must hold 4 x 4 matrices, got an array of shape {arr.shape}")
    flat = arr.reshape(-1, 4, 4)
    out = np.array([_matrix4(p, m, scale, f"matrix {np.unravel_index(k, arr.shape[:-2])}") for k, m in enumerate(flat)])
    return out.reshape(arr.shape)


def read_opencv_matrices(path: Any) -> dict:
    """The matrices (``!!opencv-matrix``) and scalars at the top level of an OpenCV FileStorage file.

    camodocal's ``TransformPairsInput.yml`` holds ``frameCount`` and, per frame i, ``T1_i`` (base_H_tool: tf
    base_link <- ee_link) and ``T2_i`` (cam_H_target: camera_link <- ar_marker), 4 x 4, metres;
    ``CalibratedTransform.yml`` holds ``ArmTipToMarkerTagTransform`` (tool_H_target). No unit conversion is
    done here (matrices are returned as stored); see :func:`opencv_transforms`.

    Returns
    -------
    dict of str to ndarray or float
        By node name, in file order.

    Raises
    ------
    FileFormatError
        A file OpenCV cannot parse, or one without any top-level node.
    """
    p, text = _read_text(path)
    if not text.strip():
        raise FileFormatError(p, "is empty")
    if "\0" in text:
        raise FileFormatError(p, "holds NUL bytes (not a text file)", line=text.count("\n", 0, text.index("\0")) + 1)
    try:
        # (From memory: the bytes were read within the size limit; OpenCV would read any file to its end.)
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError) as exc:
        # OpenCV's Python binding raises SystemError with the cv2.error as its cause on parse errors; the message
        # ends "in function '<source>(<line>): <problem>'", where <source> is the text itself when read from memory.
        err = exc.__cause__ if isinstance(exc, SystemError) and exc.__cause__ is not None else exc
        message = str(err).strip()
        found = list(re.finditer(r"\((\d+)\): ([^\n]*?)'?$", message, flags=re.MULTILINE))
        msg = found[-1].group(2).strip() if found else (message.splitlines()[-1] if message else "parse error")
        line = int(found[-1].group(1)) if found else None
        raise FileFormatError(p, f"is not an OpenCV FileStorage file OpenCV can parse ({msg})", line=line) from None
    try:
        if not fs.isOpened():
            raise FileFormatError(p, "cannot be opened by OpenCV's FileStorage")
        root = fs.root()
        out: dict = {}
        for name in root.keys():
            node = fs.getNode(name)
            if node.isMap() and not node.empty():
                mat = node.mat()
                if mat is not None:
                    out[name] = np.array(mat, dtype=float)
                    continue
            if node.isReal() or node.isInt():
                out[name] = float(node.real())
            elif node.isString():
                out[name] = node.string()
        if not out:
            raise FileFormatError(p, "holds no matrices or numbers")
        return out
    finally:
        fs.release()


def opencv_transforms(path: Any, pattern: str, *, unit: str, indices: Sequence | None = None) -> np.ndarray:
    """The 4 x 4 matrices named by ``pattern`` (``'T1_{i}'``) of an OpenCV FileStorage file, in metres.

    With ``indices`` the nodes of exactly those indices are read, in that order; without, indices run from 0 (or
    1 if there is no 0) while the names exist, and a ``frameCount`` node, when present, must agree. ``pattern``
    holds ``{i}`` or ``{i:0Nd}`` (graphcal.datasets.patterns). ``unit`` ('m' or 'mm') is the file's length
    unit, REQUIRED.

    Returns
    -------
    (M, 4, 4) float ndarray

    Raises
    ------
    InputError
        A pattern without a field or with another field (naming ``matrix``), an index the pattern cannot take
        (naming ``indices``).
    FileFormatError
        No matrix of that name, a node of ``indices`` missing, ``frameCount`` that disagrees, a matrix that is
        not rigid.
    """
    p = Path(path)
    scale = _scale(unit, p)
    parsed = parse_pattern(pattern, lambda problem: InputError("matrix", problem))
    nodes = read_opencv_matrices(p)

    def name(i: Any) -> str:
        return parsed.fill(i, lambda problem: InputError("indices", problem))

    if indices is not None:
        missing = [name(i) for i in indices if name(i) not in nodes]
        if missing:
            raise FileFormatError(
                p, f"has no matrix {missing[0]!r} ({len(missing)} of the {len(indices)} indices name no node)"
            )
        return np.array([_matrix4(p, nodes[name(i)], scale, name(i)) for i in indices])
    start = 0 if name(0) in nodes else 1
    mats = []
    i = start
    while name(i) in nodes:
        mats.append(_matrix4(p, nodes[name(i)], scale, name(i)))
        i += 1
    if not mats:
        raise FileFormatError(p, f"has no matrix named {name(start)!r}")
    count = nodes.get("frameCount")
    if isinstance(count, float) and int(count) != len(mats):
        raise FileFormatError(p, f"frameCount is {int(count)} but {len(mats)} matrices {pattern!r} were found")
    return np.array(mats)
