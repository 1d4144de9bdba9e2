"""ViSP's files: ``vpPoseVector`` YAML poses, camera XML (``vpXmlParserCamera``), the hand-eye apps' pattern notes.

Units: metres and radians (ViSP's definitions). Frames as ViSP names them: ``aMb`` / ``aPb`` is graphcal's
``a_H_b``.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from graphcal.cameras import PinholeCamera
from graphcal.datasets.readers._common import _key_line, _load_yaml, _number, _read_text, theta_u_to_matrix
from graphcal.errors import FileFormatError, InputError
from graphcal.robot import UNITS

__all__ = ["read_visp_pose_vector", "read_visp_camera_xml", "read_visp_pattern_text"]


def read_visp_pose_vector(path: Any) -> np.ndarray:
    """A ViSP ``vpPoseVector`` YAML file as a (4, 4) transform.

    The file (``vpPoseVector::saveYAML``)::

        rows: 6
        cols: 1
        data:
          - [tx]    # metres
          - [ty]
          - [tz]
          - [tux]   # theta-u: rotation axis * angle, radians (Rodrigues vector)
          - [tuy]
          - [tuz]

    Units: metres and radians by ViSP's definition. Frames: ``a_H_b`` as ViSP names it ``aPb`` / ``aMb``:
    ``pose_fPe_N.yaml`` and ``franka_pose_rPe_N.yaml`` hold the end-effector in the robot base (**base_H_tool**),
    ``pose_cPo_N.yaml`` the object in the camera (**cam_H_target**).

    Returns
    -------
    (4, 4) float ndarray
        Translation in metres.

    Raises
    ------
    FileFormatError
        Not YAML, ``rows``/``cols`` not 6/1, ``data`` not six one-number rows, non-finite values.
    """
    p, data = _load_yaml(path)
    if not isinstance(data, dict) or "data" not in data:
        raise FileFormatError(p, "is not a ViSP vpPoseVector YAML (expected 'rows: 6', 'cols: 1' and 'data:')")
    _, text = _read_text(p)
    for key, want in (("rows", 6), ("cols", 1)):
        if key in data and data[key] != want:
            raise FileFormatError(
                p, f"'{key}' must be {want} for a vpPoseVector, got {data[key]!r}", line=_key_line(text, key)
            )
    rows = data["data"]
    line0 = _key_line(text, "data")
    if not isinstance(rows, list) or len(rows) != 6:
        n = len(rows) if isinstance(rows, list) else type(rows).__name__
        raise FileFormatError(p, f"'data' must hold 6 rows (tx ty tz tux tuy tuz), got {n}", line=line0)
    values = []
    for k, row in enumerate(rows):
        line = None if line0 is None else line0 + 1 + k
        if isinstance(row, list) and len(row) == 1:
            row = row[0]
        values.append(_number(p, row, f"data row {k + 1}", line))
    return theta_u_to_matrix(values)


def read_visp_camera_xml(path: Any, *, camera_name: str | None = None, projection: str | None = None) -> PinholeCamera:
    """A ViSP camera XML file (``vpXmlParserCamera``) as a pinhole camera.

    Parameters
    ----------
    path : str or os.PathLike
    camera_name : str, optional
        The ``<name>`` of the camera to read (default: the first camera).
    projection : {None, 'perspectiveProjWithDistortion', 'perspectiveProjWithoutDistortion'}
        The model to read (default: with distortion if the file has it, else without).

    Returns
    -------
    PinholeCamera
        ``K = [[px, 0, u0], [0, py, v0], [0, 0, 1]]`` (pixels) and ``dist = (kud, 0, 0, 0, 0)``: ViSP's model
        ``u = u0 + px x (1 + kud r^2)`` (x, y normalised undistorted coordinates, r^2 = x^2 + y^2) is OpenCV's
        with k1 = kud. ``kdu`` (ViSP's approximate inverse) is not needed and not read. Image size from
        ``image_width``/``image_height``.

    Raises
    ------
    FileFormatError
        Not XML, no ``<camera>``, the named camera or model missing, a missing or non-numeric field, or a
        Kannala-Brandt model (not supported).
    """
    p, text = _read_text(path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise FileFormatError(p, f"is not valid XML: {exc}", line=exc.position[0] if exc.position else None) from None
    cameras = root.findall("camera") if root.tag != "camera" else [root]
    if not cameras:
        raise FileFormatError(p, "has no <camera> element (not a ViSP camera file)")
    cam = cameras[0]
    if camera_name is not None:
        named = [c for c in cameras if (c.findtext("name") or "").strip() == camera_name]
        if not named:
            have = [(c.findtext("name") or "").strip() for c in cameras]
            raise FileFormatError(p, f"has no camera named {camera_name!r} (it has {have})")
        cam = named[0]

    def field(elem, tag, integer=False):
        txt = elem.findtext(tag)
        if txt is None:
            raise FileFormatError(p, f"misses <{tag}>")
        try:
            v = float(txt.strip())
        except ValueError:
            raise FileFormatError(p, f"<{tag}> must be a number, got {txt.strip()!r}") from None
        if not math.isfinite(v) or (integer and (v != int(v) or v <= 0)):
            raise FileFormatError(
                p, f"<{tag}> must be a {'positive integer' if integer else 'finite number'}, got {txt.strip()!r}"
            )
        return int(v) if integer else v

    width, height = field(cam, "image_width", True), field(cam, "image_height", True)
    models = {(m.findtext("type") or "").strip(): m for m in cam.findall("model")}
    if not models:
        raise FileFormatError(p, "the camera has no <model>")
    if projection is None:
        for want in ("perspectiveProjWithDistortion", "perspectiveProjWithoutDistortion"):
            if want in models:
                projection = want
                break
        else:
            raise FileFormatError(
                p,
                f"has no perspective model graphcal reads (models: {sorted(models)}); Kannala-Brandt is not supported",
            )
    if projection not in models:
        raise FileFormatError(p, f"has no model {projection!r} (models: {sorted(models)})")
    m = models[projection]
    K = np.array([[field(m, "px"), 0.0, field(m, "u0")], [0.0, field(m, "py"), field(m, "v0")], [0.0, 0.0, 1.0]])
    kud = field(m, "kud") if projection == "perspectiveProjWithDistortion" else 0.0
    try:
        return PinholeCamera(K, [kud, 0.0, 0.0, 0.0, 0.0], width, height)
    except InputError as exc:
        raise FileFormatError(p, f"does not give a valid camera: {exc}") from None


_PATTERN_SIZE_RE = re.compile(r"(\d+)\s*[xX]\s*(\d+)")
_PATTERN_LENGTH_RE = re.compile(r"size\s*:\s*([0-9.eE+-]+)\s*(mm|m)\b")


def read_visp_pattern_text(path: Any) -> dict:
    """The pattern note of ViSP's hand-eye apps (``chessboard-data.txt``, ``apriltag-data.txt``).

    The files are free text, e.g. ``"Chessboard / 9 x 6 / square size: 0.0236 m"`` (inner corners, square side)
    or ``"36h11 Ariltag / size: 0.048 m"`` (tag family, black square side).

    Returns
    -------
    dict
        ``{'kind': 'chessboard', 'cols': 9, 'rows': 6, 'square': 0.0236}`` or
        ``{'kind': 'apriltag', 'family': '36h11', 'size': 0.048}``, lengths in metres.

    Raises
    ------
    FileFormatError
        Neither a chessboard nor an AprilTag note, or no size with a unit.
    """
    p, text = _read_text(path)
    length = _PATTERN_LENGTH_RE.search(text)
    if length is None:
        raise FileFormatError(p, "gives no 'size: <number> m' (the pattern's length and its unit)")
    value = float(length.group(1)) * UNITS[length.group(2)]
    low = text.lower()
    if "chessboard" in low:
        size = _PATTERN_SIZE_RE.search(text)
        if size is None:
            raise FileFormatError(p, "names a chessboard but gives no 'C x R' inner-corner counts")
        return {"kind": "chessboard", "cols": int(size.group(1)), "rows": int(size.group(2)), "square": value}
    fam = re.search(r"(\d+h\d+)", low)
    if fam is not None and ("tag" in low or "april" in low):
        return {"kind": "apriltag", "family": fam.group(1), "size": value}
    raise FileFormatError(p, "describes neither a chessboard nor an AprilTag")
