"""HALCON's camera operators, by their HALCON names and with HALCON's argument order.

A thin translation layer over :mod:`graphcal.cameras` and :mod:`graphcal.io.camera_files`. Camera parameters
are HALCON tuples (legacy 8/12 values or the named form, see :func:`graphcal.cameras.camera_from_halcon`);
pixels are ``(row, column)`` as in HALCON (the Pythonic API uses ``(x, y) = (column, row)``); lengths are in
the camera's unit (metres for HALCON calibrations). Outputs are returned in HALCON's order as lists.
"""

from __future__ import annotations

import numbers
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.cameras import camera_from_halcon
from graphcal.errors import InputError
from graphcal.io.camera_files import read_halcon_cam_par_file, write_halcon_cam_par_file

__all__ = ["project_3d_point", "get_line_of_sight", "read_cam_par", "write_cam_par", "cam_par_to_cam_mat"]


def _columns(parameter_names: tuple[str, ...], values: tuple[Any, ...]) -> list[np.ndarray]:
    """Equal-length 1-D float arrays from HALCON control tuples (a number counts as a 1-element tuple)."""
    out = []
    for name, v in zip(parameter_names, values):
        if isinstance(v, numbers.Real) and not isinstance(v, bool):
            v = [v]
        try:
            arr = np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise InputError(name, f"must be a number or a sequence of numbers, got {v!r}") from None
        if arr.ndim != 1:
            raise InputError(name, f"must be a flat sequence of numbers, got shape {arr.shape}")
        out.append(arr)
    n = {len(a) for a in out}
    if len(n) != 1:
        lengths = ", ".join(f"{name}: {len(a)}" for name, a in zip(parameter_names, out))
        raise InputError(parameter_names[0], f"the tuples must have the same length ({lengths})")
    return out


def project_3d_point(x: Any, y: Any, z: Any, camera_param: Any) -> tuple[list[float], list[float]]:
    """HALCON ``project_3d_point``: project camera-frame 3D points into the image.

    Parameters
    ----------
    x, y, z : float or sequence of float
        Points in the camera frame (x right, y down, z along the optical axis), in the camera's length unit.
    camera_param : list
        HALCON camera parameters (legacy or named tuple).

    Returns
    -------
    row, column : list of float
        Subpixel image coordinates, ``(0, 0)`` the centre of the top-left pixel.

    Raises
    ------
    ProjectionError
        Points behind a perspective camera (z <= 0) or outside the distortion model's valid field.
    """
    camera = camera_from_halcon(camera_param, "camera_param")
    xs, ys, zs = _columns(("x", "y", "z"), (x, y, z))
    pixels = camera.project(np.column_stack([xs, ys, zs]))
    return pixels[:, 1].tolist(), pixels[:, 0].tolist()


def get_line_of_sight(
    row: Any, column: Any, camera_param: Any
) -> tuple[list[float], list[float], list[float], list[float], list[float], list[float]]:
    """HALCON ``get_line_of_sight``: the line of sight of image points, as two points on each line.

    Parameters
    ----------
    row, column : float or sequence of float
        Image coordinates [pixel].
    camera_param : list
        HALCON camera parameters (legacy or named tuple).

    Returns
    -------
    px, py, pz, qx, qy, qz : list of float
        Camera-frame coordinates of two points on each line. Perspective cameras: P is the projection centre
        (0, 0, 0) and Q lies on the undistorted image plane, ``qz = focus`` (as HALCON documents). Telecentric
        cameras: P lies in the plane z = 0 and Q one length unit further along the optical axis (z = 1).

    Raises
    ------
    ProjectionError
        Pixels outside the distortion model's valid field.
    """
    camera = camera_from_halcon(camera_param, "camera_param")
    rows, cols = _columns(("row", "column"), (row, column))
    p, q = camera.line_of_sight_points(np.column_stack([cols, rows]))
    return (p[:, 0].tolist(), p[:, 1].tolist(), p[:, 2].tolist(), q[:, 0].tolist(), q[:, 1].tolist(), q[:, 2].tolist())


def read_cam_par(cam_par_file: Any) -> list:
    """HALCON ``read_cam_par``: read camera parameters from a HALCON text file.

    Parameters
    ----------
    cam_par_file : str or os.PathLike
        A camera-parameter file in HALCON <= 12's text layout.

    Returns
    -------
    list
        The legacy tuple the file holds, numbers as stored (see
        :func:`graphcal.io.camera_files.read_halcon_cam_par_file`).
    """
    return read_halcon_cam_par_file(cam_par_file)


def write_cam_par(camera_param: Any, cam_par_file: Any) -> None:
    """HALCON ``write_cam_par``: write camera parameters to a text file in HALCON 12's layout.

    Parameters
    ----------
    camera_param : list
        Legacy 8/12-value tuple (written as given) or named tuple (written as its legacy equivalent).
    cam_par_file : str or os.PathLike
        Target file. As HALCON does, an existing file is replaced (atomically); the Pythonic
        :func:`graphcal.io.camera_files.write_halcon_cam_par_file` refuses unless ``overwrite=True``.
    """
    write_halcon_cam_par_file(camera_param, Path(cam_par_file), overwrite=True)


def cam_par_to_cam_mat(camera_param: Any) -> tuple[list[float], int, int]:
    """HALCON ``cam_par_to_cam_mat``: the 3x3 camera matrix of a distortion-free perspective camera.

    Parameters
    ----------
    camera_param : list
        HALCON camera parameters of an area-scan perspective camera whose distortion coefficients are 0.

    Returns
    -------
    camera_matrix : list of 9 float
        Row-major ``[Focus/Sx, 0, Cx, 0, Focus/Sy, Cy, 0, 0, 1]`` [pixel].
    image_width, image_height : int

    Raises
    ------
    InputError
        Telecentric cameras or non-zero distortion (HALCON refuses both; remove the distortion first, in
        HALCON with change_radial_distortion_cam_par).
    """
    camera = camera_from_halcon(camera_param, "camera_param")
    if camera.is_telecentric:
        raise InputError("camera_param", "cam_par_to_cam_mat needs a perspective (not telecentric) camera")
    values = camera.to_halcon("legacy")
    distortion = values[1:2] if len(values) == 8 else values[1:6]
    if any(v != 0.0 for v in distortion):
        raise InputError(
            "camera_param",
            f"the distortion coefficients must be 0 for cam_par_to_cam_mat, got {distortion}",
        )
    focus, sx, sy, cx, cy = values[0], values[-6], values[-5], values[-4], values[-3]
    matrix = [focus / sx, 0.0, cx, 0.0, focus / sy, cy, 0.0, 0.0, 1.0]
    return matrix, int(values[-2]), int(values[-1])
